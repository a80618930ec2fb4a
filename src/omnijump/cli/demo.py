"""``omnijump demo``: the main job, end to end.

The robot model and its symbolic kinematics (checked against MuJoCo); the paper's rotational
jump optimised, simulated and animated; then the embedded course (data/demo_course.yaml, a
lateral jump out of a corridor, then a side-on landing on a shallow ledge): scanned with the
simulated depth camera from its start, segmented, planned with RRT-Connect and robust jumps
(and shown impossible with sagittal jumps only), and executed in MuJoCo: walking, each jump
re-optimised at its take-off from the robot's actual state, landing, walking on to the goal.
Writes a folder with the plan, its plots, the feasible-set slices of each jump, a video of
the run and a report.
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

    scan_lines, scan_report = _scan_course(out, images, timings_s)
    print("\n".join(scan_lines))
    plan_lines, plan_report = _plan_course(out, images, timings_s)
    print("\n".join(plan_lines))
    run_lines, run_report = _execute_course(robot, problem, out, images, timings_s)
    print("\n".join(run_lines))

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
        "course_scan": scan_report,
        "course_plan": plan_report,
        "course_run": run_report,
        "timings_s": timings_s,
        "images": images,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2))
    outcome = (
        "**reached the goal**"
        if run_report.get("success")
        else f"**did not reach the goal** ({run_report.get('failure_reason')})"
    )
    md = [
        "# omnijump demo\n",
        f"The course ({plan_report.get('jumps', 0)} jumps): the simulated Mini Cheetah "
        f"{outcome}; {run_report.get('jumps_ok', 0)}/{run_report.get('jumps', 0)} jumps "
        f"landed, {run_report.get('sim_time_s', 0.0):.1f} s simulated.\n",
        f"Video of the run: [{images.get('course_run_video', '(none)')}]"
        f"({images.get('course_run_video', '')})\n",
        "## The course\n",
        "\n".join(f"    {line}" for line in scan_lines) + "\n",
        "\n".join(f"    {line}" for line in plan_lines) + "\n",
        "\n".join(f"    {line}" for line in run_lines) + "\n",
    ]
    for key in (
        "course_scan",
        "course_plan",
        *sorted(k for k in images if k.startswith("course_jump_")),
    ):
        if key in images:
            md.append(f"![{key.replace('_', ' ')}]({images[key]})\n")
    md += [
        "## The robot and one jump (the paper's rotational jump, Fig. 4)\n",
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
    md.append("## Timing of every stage (wall clock, this machine)\n")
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
    if not run_report.get("success"):
        print(f"the course run failed: {run_report.get('failure_reason')}", file=sys.stderr)
        return 1
    return 0


def _plan_course(
    out: Path, images: dict[str, str], timings_s: dict[str, float]
) -> tuple[list[str], dict[str, Any]]:
    """Plan the embedded course (data/demo_course.yaml) with omnidirectional jumps, draw it
    and each jump's feasible-set slices, and try it with sagittal jumps only."""
    from omnijump.plan import JumpSegment, make_plan
    from omnijump.plan.plan import jump_edge_index
    from omnijump.robust import JumpSelector, crossing_on_edge
    from omnijump.terrain import load_scene, rasterize_scene, segment
    from omnijump.viz.pia_plot import plot_selection
    from omnijump.viz.plan_plot import plot_plan

    scene = load_scene(_course_path())
    assert scene.goal is not None
    t0 = time.perf_counter()
    terrain = segment(rasterize_scene(scene))
    timings_s["segment_course"] = time.perf_counter() - t0
    selector = JumpSelector()
    start = (scene.start.x_m, scene.start.y_m, scene.start.yaw_rad)
    goal = (scene.goal.x_m, scene.goal.y_m)
    result = make_plan(
        terrain, start, goal, selector, goal_yaw=scene.goal.yaw_rad, scene_name=scene.name
    )
    timings_s["plan_course"] = result.planning_time_s
    lines = [f"course {scene.name}: {len(terrain.surfaces)} surfaces, {len(terrain.edges)} edges"]
    report: dict[str, Any] = {"found": result.found, "reason": result.reason}
    if result.plan is not None:
        plan = result.plan
        plan.save(out / "plan.json")
        images["course_plan"] = plot_plan(terrain, plan, out / "plan.png", result.coarse).name
        check = plan.verify(terrain, selector)
        lines.append(
            f"  plan: {plan.jumps} jumps, {plan.path_length_m:.2f} m, in "
            f"{result.planning_time_s * 1e3:.0f} ms ({result.attempts} attempts), "
            f"verified: {check.ok}"
        )
        for k, seg in enumerate(s for s in plan.segments if isinstance(s, JumpSegment)):
            p = seg.params
            lines.append(
                f"  jump {k + 1}: h_obs {p.h_obs_m:.2f} m, psi_i {p.psi_i_rad:+.2f} rad, "
                f"psi_f {p.psi_f_rad:+.2f} rad, margin {seg.gamma_sigma:.2f} sigma"
            )
            edge = jump_edge_index(terrain, seg)
            if edge is not None:
                crossing = crossing_on_edge(terrain, edge, seg.frame.origin_world_m)
                sel = selector.select(terrain, crossing)
                name = f"course_jump_{k + 1}_slices"
                images[name] = plot_selection(sel, terrain, out / f"{name}.png").name
        report |= {"jumps": plan.jumps, "verified": check.ok, "path_length_m": plan.path_length_m}
    else:
        lines.append(f"  no plan: {result.reason}")
    sagittal = make_plan(terrain, start, goal, selector, jumps="sagittal", time_limit_s=1.0)
    lines.append(
        "  with sagittal jumps only: "
        + ("a plan" if sagittal.found else "no plan, as the paper argues")
    )
    report["sagittal_found"] = sagittal.found
    return lines, report


def _course_path() -> Path:
    from importlib import resources

    return Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))


def _scan_course(
    out: Path, images: dict[str, str], timings_s: dict[str, float]
) -> tuple[list[str], dict[str, Any]]:
    """Scan the course from its start with the simulated depth camera and segment the scan.

    What a scan from the start shows: the corridor and the platform beside it; the ledge's
    top lies above the camera's line of sight. The plan is made on the scene's own map (the
    paper, too, mapped its courses by hand).
    """
    from omnijump.terrain import load_scene, segment
    from omnijump.terrain.plot import plot_terrain
    from omnijump.terrain.pointcloud import heightmap_from_cloud
    from omnijump.terrain.scan import scan_scene

    scene = load_scene(_course_path())
    t0 = time.perf_counter()
    scan = scan_scene(scene)
    timings_s["scan_course"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    terrain = segment(heightmap_from_cloud(scan.cloud).heightmap)
    timings_s["segment_scan"] = time.perf_counter() - t0
    images["course_scan"] = plot_terrain(
        terrain, out / "scan.png", scene, "segmented depth scan from the start"
    ).name
    heights = sorted(round(s.height_m, 2) for s in terrain.surfaces)
    info = scan.summary()
    lines = [
        f"depth scan from the start: {info['points']} points from {info['poses']} poses, "
        f"surfaces at {heights} m (the ledge's top, 0.42 m, is above the camera's view: the "
        "plan uses the scene's map)"
    ]
    return lines, {"points": info["points"], "surface_heights_m": heights}


def _execute_course(
    robot: Any, problem: Any, out: Path, images: dict[str, str], timings_s: dict[str, float]
) -> tuple[list[str], dict[str, Any]]:
    """Execute the course's plan (out/plan.json) in MuJoCo and render it."""
    from omnijump.cli.execute import render_run
    from omnijump.execute import PlanExecutor
    from omnijump.plan import Plan
    from omnijump.terrain import load_scene

    if not (out / "plan.json").is_file():
        return ["  no plan to execute"], {"success": False, "failure_reason": "no plan"}
    scene = load_scene(_course_path())
    plan = Plan.load(out / "plan.json")
    executor = PlanExecutor(robot, scene, problem=problem)
    lines = ["execution in MuJoCo (walking error only, no extra noise):"]
    result = executor.execute(plan, log=lambda line: lines.append(f"  {line}"))
    for stage, seconds in result.stage_times_s.items():
        timings_s[f"run_{stage}"] = seconds
    timings_s["run_total"] = result.wall_time_s
    t0 = time.perf_counter()
    video = render_run(robot, result, scene, out / "run.mp4")
    timings_s["render_run_video"] = time.perf_counter() - t0
    images["course_run_video"] = video.name
    lines.append(
        ("  reached the goal" if result.success else f"  failed: {result.failure_reason}")
        + f": {result.jumps_ok}/{result.n_jumps} jumps landed, {result.sim_time_s:.1f} s "
        f"simulated in {result.wall_time_s:.1f} s"
    )
    for j in result.jumps:
        if j.realised is not None:
            lines.append(
                f"  jump {j.index + 1}: planned d_f {j.planned.d_f_m:.3f} m, psi_f "
                f"{j.planned.psi_f_rad:+.2f} rad; landed d_f {j.realised.d_f_m:.3f} m, psi_f "
                f"{j.realised.psi_f_rad:+.2f} rad (re-optimised in {j.solve_time_s:.2f} s)"
            )
    return lines, result.summary()
