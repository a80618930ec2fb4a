"""The demo's course (data/demo_course.yaml: a lateral jump out of a corridor, then a
side-on landing on a shallow ledge).

Run as a user with a real robot would (`omnijump.mission`): the robot scans with its depth
camera, plans on the map fused from its scans only, walks and jumps in MuJoCo, scans again
at each stop and landing, and replans as the map grows, until the goal. Then, for
comparison, the planner on the scene's own map: the plan with omnidirectional jumps, each
jump's feasible-set slices, and none with sagittal jumps only (the paper's argument).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from omnijump.demo.record import DemoRecord
from omnijump.execute import PlanExecutor
from omnijump.execute.record import RunRecord
from omnijump.jump import JumpProblem
from omnijump.mission import MissionOptions, run_mission
from omnijump.mission.report import plot_snapshots
from omnijump.plan import (
    JumpSegment,
    PlanOptions,
    PlanSettings,
    SelectionMethod,
    plan_scene,
    terrain_of,
)
from omnijump.plan.plan import jump_edge_index
from omnijump.robot.model import Robot
from omnijump.robust import JumpSelector, crossing_on_edge
from omnijump.terrain import Scene, Terrain, load_scene
from omnijump.viz.pia_plot import plot_selection
from omnijump.viz.plan_plot import plot_plan
from omnijump.viz.run_video import render_run

Part = tuple[list[str], dict[str, Any]]  # report lines, and the part's report entry


def course_path() -> Path:
    return Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))


def load_course() -> Scene:
    return load_scene(course_path())


DEMO_COARSE_ITERATIONS = 5000  # RRT-Connect iterations per coarse attempt


def plan_course_on_map(scene: Scene, rec: DemoRecord) -> Part:
    """For comparison, plan the course on the scene's own map with omnidirectional jumps,
    save and draw it and each jump's feasible-set slices, and try it with sagittal jumps
    only. Nothing of it is executed: the run plans from the robot's scans."""
    with rec.timed("segment_course"):
        terrain = terrain_of(scene)
    selector = JumpSelector()
    # Bounded by work, not by the clock: the demo's plans are the same on any machine.
    limit_s, iterations = 60.0, DEMO_COARSE_ITERATIONS
    result = plan_scene(
        scene,
        PlanOptions(PlanSettings(time_limit_s=limit_s, coarse_iterations=iterations)),
        terrain=terrain,
        selector=selector,
    )
    rec.timings_s["plan_course"] = result.planning_time_s
    lines = [
        f"on the scene's own map ({len(terrain.surfaces)} surfaces, {len(terrain.edges)} "
        "edges), for comparison:"
    ]
    report: dict[str, Any] = {"found": result.found, "reason": result.reason}
    if result.plan is not None:
        plan = result.plan
        plan.save(rec.out / "map_plan.json")
        rec.image(
            "course_plan_on_map", plot_plan(terrain, plan, rec.out / "map_plan.png", result.coarse)
        )
        check = plan.verify(terrain, selector)
        lines.append(
            f"  plan: {plan.jumps} jumps, {plan.path_length_m:.2f} m, in "
            f"{result.planning_time_s * 1e3:.0f} ms ({result.attempts} attempts), "
            f"verified: {check.ok}"
        )
        for k, seg in enumerate(s for s in plan.segments if isinstance(s, JumpSegment)):
            lines.append(_jump_line(k, seg))
            _plot_jump_selection(k, seg, terrain, selector, rec)
        report |= {"jumps": plan.jumps, "verified": check.ok, "path_length_m": plan.path_length_m}
    else:
        lines.append(f"  no plan: {result.reason}")
    sagittal = plan_scene(
        scene,
        # The scene's start and goal point, its goal yaw left free.
        PlanOptions(
            PlanSettings(
                SelectionMethod.SAGITTAL, time_limit_s=limit_s, coarse_iterations=iterations
            ),
            goal_xy=(scene.goal.x_m, scene.goal.y_m) if scene.goal is not None else None,
        ),
        terrain=terrain,
        selector=selector,
        scene_name="",
    )
    lines.append(
        "  with sagittal jumps only: "
        + ("a plan" if sagittal.found else "no plan, as the paper argues")
    )
    report["sagittal_found"] = sagittal.found
    return lines, report


def _jump_line(k: int, seg: JumpSegment) -> str:
    p = seg.params
    return (
        f"  jump {k + 1}: h_obs {p.h_obs_m:.2f} m, psi_i {p.psi_i_rad:+.2f} rad, "
        f"psi_f {p.psi_f_rad:+.2f} rad, margin {seg.gamma_sigma:.2f} sigma"
    )


def _plot_jump_selection(
    k: int, seg: JumpSegment, terrain: Terrain, selector: JumpSelector, rec: DemoRecord
) -> None:
    """The feasible-set slices at the jump's crossing."""
    edge = jump_edge_index(terrain, seg)
    if edge is None:
        return
    sel = selector.select(terrain, crossing_on_edge(terrain, edge, seg.frame.origin_world_m))
    name = f"course_jump_{k + 1}_slices"
    rec.image(name, plot_selection(sel, terrain, rec.out / f"{name}.png"))


def run_course_from_scans(
    robot: Robot, problem: JumpProblem, scene: Scene, rec: DemoRecord
) -> tuple[list[str], dict[str, Any], dict[str, Any]]:
    """Reach the course's goal planning only on the robot's scans, in MuJoCo; draw the map
    as it grew, save what the robot did (plan.json, run.npz) and render it. The lines, the
    mission's report entry and the run's (the simulated execution's figures)."""
    executor = PlanExecutor(robot, scene, problem=problem)
    lines = ["from the robot's own depth scans (the planner never sees the scene's map):"]
    with rec.timed("course_mission"):
        result = run_mission(
            scene, MissionOptions(seed=0), robot=robot, executor=executor,
            log=lambda line: lines.append(f"  {line}"),
        )  # fmt: skip
    for key, name in plot_snapshots(result, rec.out).items():
        rec.images[f"course_{key}"] = name
    run = result.execution_result
    assert run is not None  # a mission in MuJoCo
    for stage, seconds in result.stage_times_s.items():
        rec.timings_s[f"mission_{stage}"] = seconds
    for stage, seconds in run.stage_times_s.items():
        rec.timings_s[f"run_{stage}"] = seconds
    if result.executed is not None:
        # What the robot did (the pieces of each plan it followed): `omnijump view OUT`
        # replays it in 3-D (states, path, scene, CoM paths).
        done = result.executed
        done.save(rec.out / "plan.json")
        RunRecord.of_run(robot, done, scene, run, executor.nominal).save(rec.out / "run.npz")
        with rec.timed("render_run_video"):
            rec.image(
                "course_run_video", render_run(robot, run, scene, rec.out / "run.mp4", plan=done)
            )
    ok, made = result.truth_verified
    lines.append(
        ("  reached the goal" if result.success else f"  failed: {result.failure_reason}")
        + f": {result.replans} replans, {result.scans} scans, {ok}/{made} plans verified on "
        f"the scene's ground truth; {run.jumps_ok}/{run.n_jumps} jumps landed, "
        f"{run.sim_time_s:.1f} s simulated in {result.wall_time_s:.1f} s"
    )
    for j in run.jumps:
        if (rest := j.realised) is not None:
            lines.append(
                f"  jump {j.index + 1}: planned d_f {j.planned.d_f_m:.3f} m, psi_f "
                f"{j.planned.psi_f_rad:+.2f} rad; landed d_f {rest['d_f_m']:.3f} m, psi_f "
                f"{rest['psi_f_rad']:+.2f} rad (re-optimised in {j.solve_time_s:.2f} s)"
            )
    mission = {k: v for k, v in result.to_dict().items() if k != "execution"}
    return lines, mission, run.to_dict()
