"""``omnijump demo``: the main job, end to end as far as the pipeline reaches today.

Today: load the robot, check the symbolic model against MuJoCo, render the stand pose,
optimise the paper's rotational jump, execute it in MuJoCo (judged, plotted against the plan,
animated) and write a short report. Later stages (terrain, planning, execution of whole
plans) join here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from omnijump.cli.robot import format_summary
from omnijump.errors import InvalidInputError

MAX_KINEMATICS_ERROR = 1e-8


def register(commands: Any) -> None:
    parser = commands.add_parser("demo", help="run the main job and write a report folder")
    parser.add_argument(
        "--out", type=Path, default=Path("omnijump_demo"), help="folder for the demo's results"
    )
    parser.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Run the omnijump demo and write its results to a folder."""
    out: Path = args.out
    from omnijump.robot import SymbolicKinematics, load_robot
    from omnijump.robot.checks import compare_with_mujoco
    from omnijump.viz import render_pose

    if out.exists() and not out.is_dir():
        raise InvalidInputError("--out", str(out), "a folder (it exists as a file)")
    out.mkdir(parents=True, exist_ok=True)
    timings_s: dict[str, float] = {}

    t0 = time.perf_counter()
    robot = load_robot()
    timings_s["load_robot"] = time.perf_counter() - t0
    summary = robot.summary()
    print(format_summary(summary))

    t0 = time.perf_counter()
    kin = SymbolicKinematics(robot)
    timings_s["build_symbolic_kinematics"] = time.perf_counter() - t0
    check = compare_with_mujoco(kin, n_samples=20, seed=0)
    print(
        f"symbolic model vs MuJoCo at {check.n_samples} random states: max error "
        f"CoM {check.com_err_m:.1e} m, feet {check.foot_err_m:.1e} m, "
        f"angular momentum {check.angmom_err:.1e} kg m^2/s"
    )

    t0 = time.perf_counter()
    image = render_pose(robot, "stand", out / "stand.png")
    timings_s["render_stand"] = time.perf_counter() - t0

    # The paper's rotational jump (Fig. 4): onto 22 cm, turning about 85 deg in the air.
    from omnijump.jump import REFERENCE_JUMPS, JumpProblem
    from omnijump.viz.jump_plot import plot_jump

    t0 = time.perf_counter()
    problem = JumpProblem(robot)
    timings_s["build_jump_optimisation"] = time.perf_counter() - t0
    # What the shipped classifier says of the jump before anything is solved, and its
    # feasible set around it (the paper's Fig. 5).
    from omnijump.learn import JFC, WarmStartModel
    from omnijump.learn.jfc import load_labelled
    from omnijump.learn.modelfile import shipped_path
    from omnijump.viz.jfc_plot import plot_slices

    rotational = REFERENCE_JUMPS["rotational"]
    jfc = JFC.load()
    row = rotational.to_array()[None, :]
    decision = float(jfc.decision(row)[0])
    jfc_line = (
        f"classifier: rotational jump {'feasible' if jfc.feasible(row)[0] else 'infeasible'} "
        f"(decision {decision:.2f}, threshold {jfc.threshold:.2f})"
    )
    images = {
        "stand": image.name,
        "feasible_set_slices": plot_slices(
            jfc,
            rotational,
            out / "feasible_set_slices.png",
            points=load_labelled(shipped_path("train_rows"))[:2],
        ).name,
    }

    jump = problem.solve(rotational)
    timings_s["solve_rotational_jump"] = jump.info.solve_time_s
    warm = WarmStartModel.load()
    warm.check_problem(problem)
    warm_jump = problem.solve(rotational, initial_guess_x=warm.guess(rotational))
    timings_s["solve_rotational_jump_warm_start"] = warm_jump.info.solve_time_s
    jump_ok = jump.optimal
    jump_lines = [
        jfc_line,
        f"rotational jump {jump.params.as_dict()}: {jump.status}",
    ]
    warm_line = (
        f"  from the learned warm start: {warm_jump.status} in "
        f"{warm_jump.info.solve_time_s:.3f} s ({warm_jump.info.iterations} iterations)"
    )
    if jump.n_knots:
        jump_check = jump.check(robot, problem.config)
        jump_ok = jump_ok and jump_check.ok()
        jump.save(out / "rotational_jump.npz")
        images["rotational_jump"] = plot_jump(jump, out / "rotational_jump.png").name
        jump_lines.append(
            f"  solved in {jump.info.solve_time_s:.3f} s ({jump.info.iterations} iterations), "
            f"flight {jump.flight_time_s:.3f} s, worst self-check residual {jump_check.worst():.1e}"
        )
        jump_lines.append(warm_line)
        # Executed in MuJoCo, judged, animated and plotted against the plan.
        from omnijump.sim.jump_sim import simulate_jump
        from omnijump.sim.scene import jump_scene_boxes
        from omnijump.viz.sim_plot import plot_tracking
        from omnijump.viz.sim_video import render_video

        sim = simulate_jump(robot, jump)
        timings_s["simulate_rotational_jump"] = sim.wall_time_s
        jump_ok = jump_ok and sim.success
        err = sim.landing_pose_error
        jump_lines.append(
            "  simulated: "
            + ("lands" if sim.success else f"fails ({sim.failure_reason})")
            + f", landing error d_f {err['d_f_m']:+.3f} m, psi_f {err['psi_f_rad']:+.3f} rad"
        )
        images["rotational_jump_tracking"] = plot_tracking(
            jump, sim, out / "rotational_jump_tracking.png"
        ).name
        t0 = time.perf_counter()
        boxes = jump_scene_boxes(jump.params.h_obs_m)
        video = render_video(
            robot,
            sim.t_s,
            sim.qpos,
            out / "rotational_jump.gif",
            boxes=boxes,
            fps=20,
            width=480,
            height=360,
        )
        images["rotational_jump_animation"] = video.name
        timings_s["render_animation"] = time.perf_counter() - t0
    print("\n".join(jump_lines))

    report = {
        "robot": summary.to_dict(),
        "symbolic_check": check.to_dict(),
        "rotational_jump": jump.summary() | (sim.summary() if jump.n_knots else {}),
        "classifier": {"feasible": bool(jfc.feasible(row)[0]), "decision": decision},
        "warm_start": {
            "status": warm_jump.status,
            "solve_time_s": warm_jump.info.solve_time_s,
            "iterations": warm_jump.info.iterations,
        },
        "timings_s": timings_s,
        "images": images,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2))
    md = [
        "# omnijump demo\n",
        "Stage reached: robot model, symbolic kinematics, the jump feasibility classifier, "
        "jump optimisation (cold and from the learned warm start) and its execution in MuJoCo "
        "(terrain and planning are not in the demo yet).\n",
        f"![stand pose]({image.name})\n",
        f"```\n{format_summary(summary)}\n```\n",
        "\n".join(f"    {line}" for line in jump_lines) + "\n",
    ]
    keys = (
        "feasible_set_slices",
        "rotational_jump",
        "rotational_jump_tracking",
        "rotational_jump_animation",
    )
    for key in keys:
        if key in images:
            md.append(f"![{key.replace('_', ' ')}]({images[key]})\n")
    md.append(
        f"Symbolic kinematics vs MuJoCo, {check.n_samples} random states: CoM "
        f"{check.com_err_m:.1e} m, feet {check.foot_err_m:.1e} m, angular momentum "
        f"{check.angmom_err:.1e} kg m^2/s.\n"
    )
    md.append("".join(f"- {k}: {v:.3f} s\n" for k, v in timings_s.items()))
    (out / "report.md").write_text("\n".join(md))
    print(f"stand pose rendered: {image}")
    print(f"report: {(out / 'report.md').resolve()}")
    if not check.max_error < MAX_KINEMATICS_ERROR:  # also catches NaN
        print(
            f"symbolic model disagrees with MuJoCo beyond {MAX_KINEMATICS_ERROR}", file=sys.stderr
        )
        return 1
    if not jump_ok:
        print(
            "the rotational jump did not solve to a checked optimum or failed in simulation",
            file=sys.stderr,
        )
        return 1
    return 0
