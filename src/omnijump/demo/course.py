"""The demo's course (data/demo_course.yaml: a lateral jump out of a corridor, then a
side-on landing on a shallow ledge): scanned, planned (and shown impossible with sagittal
jumps only), and executed in MuJoCo."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from omnijump.demo.record import DemoRecord
from omnijump.execute import PlanExecutor
from omnijump.execute.record import RunRecord
from omnijump.jump import JumpProblem
from omnijump.plan import (
    JumpSegment,
    Plan,
    PlanOptions,
    PlanSettings,
    SelectionMethod,
    plan_scene,
    terrain_of,
)
from omnijump.plan.plan import jump_edge_index
from omnijump.robot.model import Robot
from omnijump.robust import JumpSelector, crossing_on_edge
from omnijump.terrain import Scene, Terrain, load_scene, segment
from omnijump.terrain.plot import plot_terrain
from omnijump.terrain.pointcloud import heightmap_from_cloud
from omnijump.terrain.scan import scan_scene
from omnijump.viz.pia_plot import plot_selection
from omnijump.viz.plan_plot import plot_plan
from omnijump.viz.run_video import render_run

Part = tuple[list[str], dict[str, Any]]  # report lines, and the part's report entry


def course_path() -> Path:
    return Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))


def load_course() -> Scene:
    return load_scene(course_path())


def scan_course(scene: Scene, rec: DemoRecord) -> Part:
    """Scan the course from its start with the simulated depth camera and segment the scan.

    What a scan from the start shows: the corridor and the platform beside it; the ledge's
    top lies above the camera's line of sight. The plan is made on the scene's own map (the
    paper, too, mapped its courses by hand).
    """
    with rec.timed("scan_course"):
        scan = scan_scene(scene)
    with rec.timed("segment_scan"):
        terrain = segment(heightmap_from_cloud(scan.cloud).heightmap)
    rec.image(
        "course_scan",
        plot_terrain(terrain, rec.out / "scan.png", scene, "segmented depth scan from the start"),
    )
    heights = sorted(round(s.height_m, 2) for s in terrain.surfaces)
    info = scan.to_dict()
    lines = [
        f"depth scan from the start: {info['points']} points from {info['poses']} poses, "
        f"surfaces at {heights} m (the ledge's top, 0.42 m, is above the camera's view: the "
        "plan uses the scene's map)"
    ]
    return lines, {"points": info["points"], "surface_heights_m": heights}


DEMO_COARSE_ITERATIONS = 5000  # RRT-Connect iterations per coarse attempt


def plan_course(scene: Scene, rec: DemoRecord) -> Part:
    """Plan the course with omnidirectional jumps, save and draw it and each jump's
    feasible-set slices, and try it with sagittal jumps only."""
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
    lines = [f"course {scene.name}: {len(terrain.surfaces)} surfaces, {len(terrain.edges)} edges"]
    report: dict[str, Any] = {"found": result.found, "reason": result.reason}
    if result.plan is not None:
        plan = result.plan
        plan.save(rec.out / "plan.json")
        rec.image("course_plan", plot_plan(terrain, plan, rec.out / "plan.png", result.coarse))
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


def execute_course(robot: Robot, problem: JumpProblem, scene: Scene, rec: DemoRecord) -> Part:
    """Execute the course's plan (out/plan.json) in MuJoCo and render it."""
    if not (rec.out / "plan.json").is_file():
        return ["  no plan to execute"], {"success": False, "failure_reason": "no plan"}
    plan = Plan.load(rec.out / "plan.json")
    executor = PlanExecutor(robot, scene, problem=problem)
    lines = ["execution in MuJoCo (walking error only, no extra noise):"]
    result = executor.execute(plan, log=lambda line: lines.append(f"  {line}"))
    for stage, seconds in result.stage_times_s.items():
        rec.timings_s[f"run_{stage}"] = seconds
    rec.timings_s["run_total"] = result.wall_time_s
    # The run's file: `omnijump view OUT` replays it in 3-D (states, plan, scene, CoM paths).
    RunRecord.of_run(robot, plan, scene, result, executor.nominal).save(rec.out / "run.npz")
    with rec.timed("render_run_video"):
        video = render_run(robot, result, scene, rec.out / "run.mp4", plan=plan)
        rec.image("course_run_video", video)
    lines.append(
        ("  reached the goal" if result.success else f"  failed: {result.failure_reason}")
        + f": {result.jumps_ok}/{result.n_jumps} jumps landed, {result.sim_time_s:.1f} s "
        f"simulated in {result.wall_time_s:.1f} s"
    )
    for j in result.jumps:
        if (rest := j.realised) is not None:
            lines.append(
                f"  jump {j.index + 1}: planned d_f {j.planned.d_f_m:.3f} m, psi_f "
                f"{j.planned.psi_f_rad:+.2f} rad; landed d_f {rest['d_f_m']:.3f} m, psi_f "
                f"{rest['psi_f_rad']:+.2f} rad (re-optimised in {j.solve_time_s:.2f} s)"
            )
    return lines, result.to_dict()
