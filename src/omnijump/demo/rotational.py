"""The demo's first part: the robot model, its symbolic kinematics checked against MuJoCo,
and the paper's rotational jump (Fig. 4: onto 22 cm, turning about 85 deg in the air)
judged by the classifier, optimised (cold and warm-started), simulated and animated."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from omnijump.demo.record import DemoRecord
from omnijump.jump import REFERENCE_JUMPS, JumpProblem, JumpTrajectory
from omnijump.learn import JFC, WarmStartModel
from omnijump.learn.jfc import load_labelled
from omnijump.learn.modelfile import shipped_path
from omnijump.robot import SymbolicKinematics, load_robot
from omnijump.robot.checks import KinematicsCheck, compare_with_mujoco
from omnijump.robot.model import Robot, RobotSummary
from omnijump.sim.jump_sim import simulate_jump
from omnijump.sim.scene import jump_scene_boxes, jump_scene_ground_m
from omnijump.viz import render_pose
from omnijump.viz.jfc_plot import plot_slices
from omnijump.viz.jump_plot import plot_jump
from omnijump.viz.sim_plot import plot_tracking
from omnijump.viz.sim_video import render_video


@dataclass(frozen=True)
class RobotPart:
    robot: Robot
    summary: RobotSummary
    check: KinematicsCheck
    check_line: str


@dataclass(frozen=True)
class JumpPart:
    problem: JumpProblem  # built once, reused by the course's executor
    ok: bool  # solved to a checked optimum and landed in simulation
    lines: list[str]
    report: dict[str, Any]


def robot_part(rec: DemoRecord) -> RobotPart:
    """Load the model, build its symbolic kinematics, check them and render the stand."""
    with rec.timed("load_robot"):
        robot = load_robot()
    with rec.timed("build_symbolic_kinematics"):
        kin = SymbolicKinematics(robot)
    check = compare_with_mujoco(kin, n_samples=20, seed=0)
    line = (
        f"symbolic model vs MuJoCo at {check.n_samples} random states: max error "
        f"CoM {check.com_err_m:.1e} m, feet {check.foot_err_m:.1e} m, "
        f"angular momentum {check.angmom_err:.1e} kg m^2/s"
    )
    with rec.timed("render_stand"):
        rec.image("stand", render_pose(robot, "stand", rec.out / "stand.png"))
    return RobotPart(robot, robot.summary(), check, line)


def rotational_jump_part(robot: Robot, rec: DemoRecord) -> JumpPart:
    """The classifier's verdict and feasible set, the optimised jump (and from the learned
    warm start), then the jump simulated, plotted and animated."""
    with rec.timed("build_jump_optimisation"):
        problem = JumpProblem(robot)
    rotational = REFERENCE_JUMPS["rotational"]
    # What the shipped classifier says of the jump before anything is solved, and its
    # feasible set around it (the paper's Fig. 5).
    jfc = JFC.load()
    row = rotational.to_array()[None, :]
    decision = float(jfc.decision(row)[0])
    lines = [
        f"classifier: rotational jump {'feasible' if jfc.feasible(row)[0] else 'infeasible'} "
        f"(decision {decision:.2f}, threshold {jfc.threshold:.2f})"
    ]
    rec.image(
        "feasible_set_slices",
        plot_slices(
            jfc,
            rotational,
            rec.out / "feasible_set_slices.png",
            points=load_labelled(shipped_path("train_rows"))[:2],
        ),
    )
    jump = problem.solve(rotational)
    rec.timings_s["solve_rotational_jump"] = jump.info.solve_time_s
    warm = WarmStartModel.load()
    warm.check_problem(problem)
    warm_jump = problem.solve(rotational, initial_guess_x=warm.guess(rotational))
    rec.timings_s["solve_rotational_jump_warm_start"] = warm_jump.info.solve_time_s
    lines.append(f"rotational jump {jump.params.to_dict()}: {jump.status}")
    warm_line = (
        f"  from the learned warm start: {warm_jump.status} in "
        f"{warm_jump.info.solve_time_s:.3f} s ({warm_jump.info.iterations} iterations)"
    )
    ok = jump.optimal
    sim_report: dict[str, Any] = {}
    if jump.n_knots:
        sim_ok, sim_lines, sim_report = _check_and_simulate(robot, problem, jump, rec)
        ok = ok and sim_ok
        lines += [sim_lines[0], warm_line, *sim_lines[1:]]
    report = {
        "rotational_jump": jump.to_dict() | sim_report,
        "classifier": {"feasible": bool(jfc.feasible(row)[0]), "decision": decision},
        "warm_start": {
            "status": warm_jump.status,
            "solve_time_s": warm_jump.info.solve_time_s,
            "iterations": warm_jump.info.iterations,
        },
    }
    return JumpPart(problem, ok, lines, report)


def _check_and_simulate(
    robot: Robot, problem: JumpProblem, jump: JumpTrajectory, rec: DemoRecord
) -> tuple[bool, list[str], dict[str, Any]]:
    """The solved jump's self-check, then the jump executed in MuJoCo, judged, animated and
    plotted against the plan: (checked and landed, report lines, the simulation's summary)."""
    jump_check = jump.check(robot, problem.config)
    jump.save(rec.out / "rotational_jump.npz")
    rec.image("rotational_jump", plot_jump(jump, rec.out / "rotational_jump.png"))
    lines = [
        f"  solved in {jump.info.solve_time_s:.3f} s ({jump.info.iterations} iterations), "
        f"flight {jump.flight_time_s:.3f} s, worst self-check residual {jump_check.worst():.1e}"
    ]
    sim = simulate_jump(robot, jump)
    rec.timings_s["simulate_rotational_jump"] = sim.wall_time_s
    err = sim.landing_pose_error
    lines.append(
        "  simulated: "
        + ("lands" if sim.success else f"fails ({sim.failure_reason})")
        + f", landing error d_f {err['d_f_m']:+.3f} m, psi_f {err['psi_f_rad']:+.3f} rad"
    )
    rec.image(
        "rotational_jump_tracking",
        plot_tracking(jump, sim, rec.out / "rotational_jump_tracking.png"),
    )
    with rec.timed("render_animation"):
        video = render_video(
            robot,
            sim.t_s,
            sim.qpos,
            rec.out / "rotational_jump.gif",
            boxes=jump_scene_boxes(jump.params.h_obs_m),
            ground_height_m=jump_scene_ground_m(jump.params.h_obs_m),
            fps=20,
            width=480,
            height=360,
        )
        rec.image("rotational_jump_animation", video)
    return jump_check.ok() and sim.success, lines, sim.to_dict()
