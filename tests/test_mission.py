"""Maps from the robot's own scans, replanning on map changes, and ``omnijump run``."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.cli.main import main
from omnijump.errors import InvalidInputError
from omnijump.geometry import Box, Pose2
from omnijump.mission import MissionOptions, map_change, run_mission, transfer_plan, viewpoints
from omnijump.mission.bodies import KinematicBody
from omnijump.mission.explore import Exploring
from omnijump.mission.run import MISSION_SCAN_POSES
from omnijump.mission.transfer import label_at
from omnijump.plan import Plan, PlanSettings, PlanTask, WalkSegment, make_plan
from omnijump.plan.plan import walk_map
from omnijump.robot import Robot
from omnijump.robust import JumpSelector
from omnijump.robust.terrain_set import crossing_on_edge, footprint_samples
from omnijump.terrain import HeightMap, load_scene, rasterize_scene, segment
from omnijump.terrain.fusion import FusedMap, FusionConfig, MapFusion, _level_gaps
from omnijump.terrain.pointcloud import PointCloud
from omnijump.terrain.scan import DepthCamera, Scanner
from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M, Bounds, Scene
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _step_scene() -> Scene:
    """A small scene: a 0.10 m step 0.9 m ahead, the goal on it."""
    return Scene(
        "step", (Box((1.4, 0.0, 0.05), (1.0, 1.2, 0.10)),), Pose2(0.0, 0.0, 0.0),
        Bounds((-0.8, 2.2), (-1.0, 1.0)), Pose2(1.5, 0.0, 0.0),
    )  # fmt: skip


def _fused_from_start(scene: Scene, robot: Robot) -> FusedMap:
    fusion = MapFusion(scene.bounds.x_m, scene.bounds.y_m)
    fusion.add(Scanner(scene, robot).scan(scene.start, np.random.default_rng(0)).cloud)
    return fusion.fused()


def test_fusion_keeps_the_unseen_unknown_and_the_seen_true(robot: Robot) -> None:
    # A 0.6 m wall in front of the robot: the ground behind it is in its shadow.
    scene = Scene(
        "wall", (Box((1.0, 0.0, 0.3), (0.2, 1.0, 0.6)),), Pose2(0.0, 0.0, 0.0),
        Bounds((-1.0, 3.0), (-1.5, 1.5)), Pose2(2.0, 0.0, 0.0),
    )  # fmt: skip
    fused = _fused_from_start(scene, robot)
    hm = fused.heightmap
    assert hm.observed is not None and fused.known is hm.observed
    assert 0 < fused.cells_with_points <= fused.cells_known < hm.heights_m.size
    for x in (1.4, 1.8):  # behind the wall: never seen, on no surface
        assert not fused.known_at(x, 0.0)
        assert label_at(fused.terrain(), x, 0.0) < 0
    # Seen cells away from the wall's edges hold the true height within a cell's worth.
    truth = rasterize_scene(scene, hm.resolution_m)
    interior = np.ones(hm.shape, dtype=bool)
    xs = hm.cell_centers_x_m()
    interior[:, (xs > 0.8) & (xs < 1.2)] = False
    err = np.abs(hm.heights_m - truth.heights_m)[fused.known & interior]
    assert err.size > 5000 and np.percentile(err, 99) < hm.resolution_m
    # A second scan from another place only adds what is new and knows more.
    fusion = MapFusion(scene.bounds.x_m, scene.bounds.y_m)
    scanner = Scanner(scene, robot)
    rng = np.random.default_rng(0)
    fusion.add(scanner.scan(scene.start, rng).cloud)
    first = fusion.fused()
    fusion.add(scanner.scan(Pose2(1.0, 1.0, 0.0), rng).cloud)
    second = fusion.fused()
    assert second.cells_known > first.cells_known and second.scans == 2
    assert second.known_at(1.6, 0.0)


def test_unknown_cells_join_no_surface() -> None:
    heights = np.zeros((40, 60))
    known = np.ones_like(heights, dtype=bool)
    known[:, 30:] = False
    hm = HeightMap(heights, 0.02, (0.0, 0.0), known)
    everything = segment(hm)
    seen = segment(hm, known=known)
    assert np.all(everything.labels[:, 30:] >= 0)
    assert np.all(seen.labels[:, 30:] < 0) and np.all(seen.labels[5:-5, 5:25] == 0)


def _flat(known_cols: int, step_from: int | None = None) -> tuple[FusedMap, object]:
    heights = np.zeros((60, 150))
    if step_from is not None:
        heights[:, step_from:] = 0.12
    known = np.zeros_like(heights, dtype=bool)
    known[:, :known_cols] = True
    hm = HeightMap(heights, 0.02, (0.0, 0.0), known)
    fused = FusedMap(hm, int(known.sum()), 1, 1000)
    return fused, fused.terrain()


def test_the_map_changes_that_call_for_a_new_plan() -> None:
    old_map, old = _flat(100)
    walk = WalkSegment(0, 0.0, ((0.4, 0.6, 0.0), (1.2, 0.6, 0.0), (1.6, 0.6, 0.0)))
    plan = Plan("flat", walk.waypoints[0], (1.6, 0.6), (walk,))
    same = transfer_plan(plan, old)
    assert isinstance(same, Plan) and same.segments == plan.segments
    assert plan.verify(old, check_jfa=False).ok
    # The same map again: nothing to replan.
    assert not map_change(plan, (old_map, old), (old_map, old), (2.5, 0.6)).replan
    # The walk's far end turns out to be a step up: its footprint lost its support.
    step_map, step = _flat(150, step_from=85)
    change = map_change(plan, (old_map, old), (step_map, step), (2.5, 0.6))
    assert change.replan and any("lost its support" in r for r in change.reasons)
    assert any("a surface appeared at 0.12 m" in r for r in change.reasons)
    # Exploring towards an unseen goal: its surface coming into view calls for a plan to it.
    more_map, more = _flat(150)
    heading = Exploring((1.6, 0.6), 0.32, [(0.4, 0.6)])
    change = map_change(plan, (old_map, old), (more_map, more), (2.8, 0.6), heading)
    assert "the goal's surface came into view" in change.reasons
    # The plan still holds there: its remainder is kept to fall back on; not where it lost
    # its support.
    assert change.kept is not None and change.kept.segments == plan.segments
    assert map_change(plan, (old_map, old), (step_map, step), (2.5, 0.6)).kept is None
    # ... which, without exploring, a plan that still holds does not need.
    assert not map_change(plan, (old_map, old), (more_map, more), (2.8, 0.6)).replan
    # A viewpoint well nearer the unseen goal comes into view: an opportunity, unless a plan
    # to it (to within the visited radius) was not found before.
    wider_map, wider = _flat(120)
    unseen = (2.9, 0.6)
    change = map_change(plan, (old_map, old), (wider_map, wider), unseen, heading)
    nearer = [r for r in change.reasons if "nearer the goal" in r]
    assert nearer and change.kept is not None
    best = viewpoints(wider_map, wider, unseen, 0.32, heading.visited)[0]
    tried = dataclasses.replace(heading, unreached=[best])
    assert not map_change(plan, (old_map, old), (wider_map, wider), unseen, tried).replan
    # ... nor where a plan to another spot of the same surface was not found: the surface
    # offers one viewpoint, and no plan reached it.
    elsewhere = dataclasses.replace(heading, unreached=[(0.6, 0.6)])
    assert not map_change(plan, (old_map, old), (wider_map, wider), unseen, elsewhere).replan


def test_viewpoints_prefer_a_place_that_sees_over_what_hides_the_goal(robot: Robot) -> None:
    scene = load_scene(SCENES / "staircase.yaml")
    fused = _fused_from_start(scene, robot)
    terrain = fused.terrain()
    goal = (scene.goal.x_m, scene.goal.y_m)  # type: ignore[union-attr]
    assert label_at(terrain, *goal) < 0  # the top step is not seen from the start
    best = viewpoints(fused, terrain, goal, 0.32, [(0.0, 0.0)])
    assert best
    # The first viewpoint is on the first step (0.12 m): from the ground beside the stairs
    # the camera (0.32 m up) cannot look onto a top that hides the goal at 0.3 m or more.
    x, y = best[0]
    assert abs(scene.surface_height_m(x, y) - 0.12) < 1e-6


def test_a_plan_made_on_scans_is_read_and_verified_on_the_ground_truth(robot: Robot) -> None:
    scene = _step_scene()
    fused = _fused_from_start(scene, robot)
    terrain = fused.terrain()
    selector = JumpSelector()
    task = PlanTask((0.0, 0.0, 0.0), (1.2, 0.0))
    result = make_plan(
        terrain, task, selector, PlanSettings(time_limit_s=20, coarse_iterations=3000)
    )
    assert result.plan is not None and result.plan.jumps == 1, result.reason
    truth = segment(rasterize_scene(scene))
    moved = transfer_plan(result.plan, truth)
    assert isinstance(moved, Plan)
    assert moved.verify(truth, selector).ok
    # On a terrain without the step the jump has no edge to name.
    flat = segment(rasterize_scene(Scene("flat", (), scene.start, scene.bounds, scene.goal)))
    assert isinstance(transfer_plan(result.plan, flat), str)


def test_run_cli_fast_reaches_the_goal_with_the_json_keys(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "step.yaml"
    path.write_text(
        "omnijump_scene: 1\nname: step\nbounds_m: {x: [-0.8, 2.2], y: [-1.0, 1.0]}\n"
        "boxes:\n  - center_m: [1.4, 0.0, 0.05]\n    size_m: [1.0, 1.2, 0.10]\n"
        "start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}\ngoal: {x_m: 1.5, y_m: 0.0}\n"
    )
    out = tmp_path / "report"
    with pytest.raises(SystemExit) as info:
        main(["run", str(path), "--fast", "--json", "--out", str(out), "--seed", "1"])
    assert info.value.code == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["success"] is True and report["planned_from"] == "scans"
    for key in ("replans", "map_cells_known", "wall_time_s", "stage_times_s", "scans"):
        assert key in report
    assert {"scan", "fuse", "segment", "plan", "execute"} <= set(report["stage_times_s"])
    assert report["plans_verified_on_truth"] == report["plans_made"] >= 1
    assert (out / "report.md").is_file() and (out / "final_plan.png").is_file()
    assert (out / "map_1.png").is_file() and (out / "plan.json").is_file()


def test_run_cli_rejects_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # One in a new process (the one-line error, exit 2), the rest in this one.
    assert_user_error(run_cli("run", str(tmp_path / "missing.yaml")), "missing.yaml")
    nogoal = tmp_path / "nogoal.yaml"
    nogoal.write_text(
        "omnijump_scene: 1\nname: n\nbounds_m: {x: [-1, 1], y: [-1, 1]}\nboxes: []\n"
        "start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}\n"
    )
    stairs = str(SCENES / "staircase.yaml")
    for args, word in (
        (["--seed", "-1"], "--seed"),
        (["--max-replans", "-2"], "--max-replans"),
        (["--pose-noise-m", "nan"], "--pose-noise-m"),
    ):
        with pytest.raises(SystemExit) as info:
            main(["run", stairs, *args])
        assert info.value.code == 2 and word in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["run", str(nogoal)])
    assert info.value.code == 2 and "goal" in capsys.readouterr().err


@pytest.mark.slow
def test_the_staircase_is_reached_by_replanning_kinematically() -> None:
    # About 10 s alone (more under load); the default run has the small step scene's.
    scene = load_scene(SCENES / "staircase.yaml")
    result = run_mission(scene, MissionOptions(execution="kinematic"))
    assert result.success, result.failure_reason
    assert result.replans >= 1  # its top step is not seen from the start
    ok, made = result.truth_verified
    assert made >= 2 and ok >= made - 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_lateral_jump_is_reached_from_scans_kinematically(seed: int) -> None:
    # About 6 s each. The scanned corridor is narrower than the robot is long, and at most
    # crossings J_FA's pole takes off facing back the way the robot came (its mirror's
    # margin well below): the robot cannot turn round to it, and every coarse path was
    # dropped for its walk (seeds 0 and 2 found no plan from the start).
    scene = load_scene(SCENES / "lateral-jump.yaml")
    result = run_mission(scene, MissionOptions(execution="kinematic", seed=seed))
    assert result.success, result.failure_reason


@pytest.mark.slow
def test_a_small_scene_is_reached_in_mujoco_from_scans() -> None:
    result = run_mission(_step_scene(), MissionOptions(execution="sim"))
    assert result.success, result.failure_reason
    assert result.execution is not None and result.execution["jumps_ok"] >= 1


def test_a_pose_error_moves_the_scan_rigidly(robot: Robot) -> None:
    scene = _step_scene()
    scanner = Scanner(scene, robot, DepthCamera(width_px=32, height_px=20))
    true = scanner.scan(scene.start, np.random.default_rng(5)).cloud.points_world_m
    moved = scanner.scan(
        scene.start, np.random.default_rng(5), (0.1, -0.05, 0.0)
    ).cloud.points_world_m
    assert np.allclose(moved[:, :2] - true[:, :2], (0.1, -0.05)) and np.allclose(
        moved[:, 2], true[:, 2]
    )
    turned = scanner.scan(scene.start, np.random.default_rng(5), (0.0, 0.0, 0.1))
    r_true = np.hypot(true[:, 0], true[:, 1])
    r_turned = np.hypot(*turned.cloud.points_world_m[:, :2].T)
    assert np.allclose(r_true, r_turned)  # turned about the robot, at the origin
    with pytest.raises(InvalidInputError, match="footprint_margin_m"):
        scanner.scan(scene.start, np.random.default_rng(5), footprint_margin_m=-1.0)


def _corridor_scanned(robot: Robot) -> tuple[Scene, FusedMap, Terrain, int]:
    """The demo course's corridor (0.44 m between a 0.6 m wall and a 0.2 m platform, the
    robot 3.5 cm from the platform's face) scanned from its start: the scene, the fused map,
    its terrain and the label of the corridor's ground."""
    from omnijump.mission.run import MISSION_SCAN_POSES

    scene = Scene(
        "corridor",
        (Box((1.25, 0.54, 0.10), (3.5, 0.80, 0.20)), Box((1.25, -0.40, 0.30), (3.5, 0.20, 0.60))),
        Pose2(0.0, -0.03, 0.0), Bounds((-1.0, 3.0), (-1.2, 1.6)), Pose2(2.0, 0.54, 0.0),
    )  # fmt: skip
    fusion = MapFusion(scene.bounds.x_m, scene.bounds.y_m)
    scan = Scanner(scene, robot, poses=MISSION_SCAN_POSES).scan(
        scene.start, np.random.default_rng(0), footprint_margin_m=0.1
    )
    fusion.add(scan.cloud)
    fused = fusion.fused()
    terrain = fused.terrain()
    return scene, fused, terrain, label_at(terrain, 0.0, -0.03)


def test_a_corridor_start_beside_a_step_has_ground_up_to_the_face(robot: Robot) -> None:
    # A 0.44 m corridor between a 0.6 m wall and a 0.2 m platform whose face (y = 0.14) lies
    # on a cell border; the robot starts 3.5 cm from the face. The camera's noise puts face
    # points in the ground cell beside it: that cell must still be the ground (its level
    # part), the cell behind the face not, and a walk along the corridor must be planned.
    scene, fused, terrain, ground = _corridor_scanned(robot)
    assert ground >= 0
    hm = fused.heightmap
    for x in np.arange(0.05, 1.0, 0.1):
        assert label_at(terrain, x, 0.13) == ground, x  # the cell before the face
        i, j, _ = hm.cell_index(x, 0.13)
        assert abs(hm.heights_m[i, j]) < 0.01
        assert label_at(terrain, x, 0.15) != ground  # the cell behind it
    task = PlanTask((0.0, -0.03, 0.0), (0.8, -0.05), None, scene.name)
    result = make_plan(terrain, task, JumpSelector(), PlanSettings(seed=0, time_limit_s=20.0))
    assert result.found, result.reason


def _off_edge(terrain: Terrain, k: int, p: tuple[float, float]) -> float:
    """How far ``p`` lies from edge ``k``'s segment."""
    e = terrain.edges[k]
    a, b, q = np.asarray(e.start_world_m), np.asarray(e.end_world_m), np.asarray(p)
    t = float(np.clip((q - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(a + t * (b - a) - q))


def test_a_sampling_gap_one_cell_from_a_face_is_known() -> None:
    # Floor (0 m) with a face's cells (0.5 m) along row 2 and the wall's top behind them
    # never seen; a floor cell two rows off the face is a sampling gap. A 2-cell disc about
    # it reaches the face (its heights disagree): only a 1-cell disc closes it. The top
    # behind the face and a gap at a step stay unknown.
    heights = np.zeros((12, 14))
    observed = np.ones_like(heights, dtype=bool)
    heights[2, :] = 0.5
    observed[:2, :] = False  # the wall's top
    heights[:, 10:] = 0.2  # a step up at column 10
    observed[4, 6] = False  # the gap beside the face
    observed[7, 10] = False  # a gap at the step's foot
    known = observed | _level_gaps(observed, heights, 5, 0.03)
    assert known[4, 6]
    assert not known[:2, :].any() and not known[7, 10]


def test_with_bracketing_the_shadow_behind_a_drop_stays_unknown() -> None:
    # A top (0.30 m, columns 0-9) with its edge along a column, the shadow behind it
    # (columns 10-15, never hit) and the lower surface seen beyond (0.15 m). The closing
    # closes the shadow, and a disc about a shadow cell near the edge holds only the top's
    # cells: without the bracket rule the top grew 5 cells into it. A flat stretch seen in
    # rows of hits 4 cells apart (rows 26-38, 6 rows below) is known between the rows.
    heights = np.full((40, 30), 0.15)
    observed = np.ones_like(heights, dtype=bool)
    heights[:20, :10] = 0.30
    observed[:20, 10:16] = False  # the shadow
    heights[20:, :] = 0.0
    observed[20:, :] = False
    observed[26::4, :] = True  # rows of hits on the flat stretch
    known = observed | _level_gaps(observed, heights, 5, 0.03, bracket=True)
    assert not known[:20, 10:16].any()
    assert known[26:39, :].all()
    # Without the rule (the default: FusionConfig.bracket_gaps) the top grows into it.
    known = observed | _level_gaps(observed, heights, 5, 0.03)
    assert known[:15, 10:16].all() and known[26:39, :].all()


def test_a_corridor_is_known_its_whole_width_far_from_the_robot(robot: Robot) -> None:
    # The demo course's corridor (0.44 m, between a 0.6 m wall and a 0.2 m platform) seen
    # from its start: 1.4 m and more ahead the rows of floor points are sparse and the cells
    # before both faces hold face points; the gaps between them were left unknown, and the
    # corridor was 0.32 m wide there, too narrow to walk or take off side-on (issue 23).
    _, fused, terrain, ground = _corridor_scanned(robot)
    # Across each column of cells from 1.3 to 1.8 m, the longest run of ground (the robot
    # side-on with its 2 cm margins needs 0.31 m).
    xs, ys = np.arange(1.31, 1.8, 0.02), np.arange(-0.29, 0.14, 0.02)
    width = []
    for x in xs:
        run = best = 0
        for y in ys:
            run = run + 1 if label_at(terrain, x, y) == ground else 0
            best = max(best, run)
        width.append(best * fused.heightmap.resolution_m)
    assert min(width) >= 0.36, dict(zip(np.round(xs, 2), np.round(width, 2), strict=True))
    # So a side-on jump onto the platform can take off there.
    platform = label_at(terrain, 1.4, 0.5)
    edges = [
        k for k, e in enumerate(terrain.edges)
        if e.from_surface == ground and e.to_surface == platform
    ]  # fmt: skip
    selector = JumpSelector()
    for x in (1.36, 1.5):
        k = min(edges, key=lambda k: _off_edge(terrain, k, (x, 0.14)))
        crossing = crossing_on_edge(terrain, k, (x, 0.14))
        takeoff = selector.terrain_set(terrain, crossing).takeoff.values
        assert takeoff.max() > 0.0, x
    # The wall's top, above the camera, is never seen: unknown, on no surface.
    for x in (0.5, 1.0, 1.5):
        assert not fused.known_at(x, -0.40) and label_at(terrain, x, -0.40) < 0


def test_a_landing_surfaces_own_noisy_cells_do_not_block_the_sweep() -> None:
    # On a scanned map a surface's cells lie some millimetres off its height; one of the
    # landing surface's cells 1.5 cm high beside the crossing must not shrink J_T's sweep.
    import dataclasses

    from omnijump.robust.terrain_set import crossing_on_edge

    scene = _step_scene()
    terrain = segment(rasterize_scene(scene, 0.02))
    k = next(
        i for i, e in enumerate(terrain.edges) if e.to_surface is not None and e.height_diff_m > 0
    )
    crossing = crossing_on_edge(terrain, k)
    selector = JumpSelector()
    clean = selector.terrain_set(terrain, crossing).sweep.values
    heights = np.array(terrain.heightmap.heights_m)
    x, y = crossing.point_world_m
    i, j, _ = terrain.heightmap.cell_index(x + 0.03 * crossing.frame.normal_world[0], y)
    assert terrain.labels[i, j] == terrain.edges[k].to_surface
    heights[i, j] += 0.015
    noisy = dataclasses.replace(
        terrain, heightmap=dataclasses.replace(terrain.heightmap, heights_m=heights)
    )
    assert np.array_equal(selector.terrain_set(noisy, crossing).sweep.values, clean)


def test_flying_pixels_above_sparse_ground_make_no_bump() -> None:
    # Ground hit every 1.5 cm (a top seen far off), seen from 1.5 m away. A flying pixel
    # 3 cm up alone in a cell the ground rays missed, and three 3.5-4.5 cm up in one cell
    # with ground points (seeds 3 and 5 of the demo course's start scan: a hole in the
    # platform where every landing lay, a post in the corridor): the ground under them is
    # the ground surface. A real block 6 cm across and 5 cm tall, hit by every ray, stays.
    # (Without the outlier filter, which catches them on ground this evenly sampled.)
    g = np.arange(0.0, 1.0, 0.015) + 0.004
    gx, gy = np.meshgrid(g, g)
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    lone = (np.abs(pts[:, 0] - 0.31) < 0.01) & (np.abs(pts[:, 1] - 0.31) < 0.01)
    block = (np.abs(pts[:, 0] - 0.75) < 0.03) & (np.abs(pts[:, 1] - 0.25) < 0.03)
    b = np.arange(0.721, 0.78, 0.01)
    bx, by = np.meshgrid(b, b)
    top = np.column_stack([bx.ravel(), by.ravel() - 0.5, np.full(bx.size, 0.05)])
    flying = np.array(
        [[0.31, 0.31, 0.03], [0.611, 0.605, 0.0337], [0.613, 0.612, 0.0373], [0.615, 0.608, 0.0458]]
    )
    cloud = np.vstack([pts[~lone & ~block], top, flying])
    fusion = MapFusion((-0.2, 1.2), (-0.2, 1.2), FusionConfig(outlier_k=0))
    fusion.add(PointCloud(cloud, viewpoint_world_m=(-1.5, 0.5, 0.4)))
    fused = fusion.fused()
    terrain = fused.terrain()
    ground = label_at(terrain, 0.1, 0.1)
    for x, y in ((0.31, 0.31), (0.61, 0.61)):
        assert fused.known_at(x, y) and label_at(terrain, x, y) == ground
        i, j, _ = fused.heightmap.cell_index(x, y)
        assert abs(float(fused.heightmap.heights_m[int(i), int(j)])) < 0.01
    i, j, _ = fused.heightmap.cell_index(0.75, 0.25)
    assert abs(float(fused.heightmap.heights_m[int(i), int(j)]) - 0.05) < 0.01


@pytest.mark.parametrize(
    ("seed", "where", "surface_at"),
    [(3, (1.29, 0.47), (1.25, 0.6)), (5, (0.29, -0.09), (0.3, 0.0))],
)
def test_the_demo_courses_start_scan_has_no_flying_pixel_bump(
    robot: Robot, seed: int, where: tuple[float, float], surface_at: tuple[float, float]
) -> None:
    # Seed 3: one flying pixel alone in a platform cell, 3 cm up (every landing near it
    # lost); seed 5: three in a corridor cell, 3.5-4.5 cm up, taken for a solid's top (the
    # corridor pinched to 0.22 m in front of the start: no coarse path). Both cells are
    # their surface's.
    scene = load_scene(Path(__file__).resolve().parents[1] / "src/omnijump/data/demo_course.yaml")
    scanner = Scanner(scene, robot, DepthCamera(), MISSION_SCAN_POSES)
    scan = scanner.scan(scene.start, np.random.default_rng(seed), (0.0, 0.0, 0.0), 0.10)
    fusion = MapFusion(scene.bounds.x_m, scene.bounds.y_m)
    fusion.add(scan.cloud)
    terrain = fusion.fused().terrain()
    assert label_at(terrain, *where) == label_at(terrain, *surface_at) >= 0


def test_a_replan_that_finds_nothing_keeps_the_plan_that_still_holds(robot: Robot) -> None:
    """A better viewpoint comes into view at a stop, but no plan reaches it: the robot goes
    on with its plan, which still holds, instead of failing (seen in MuJoCo on the demo
    course from scans: seed 3 gave up in the corridor with a good plan in hand). A plan
    that lost its support is not kept."""
    from omnijump.mission.explore import MapChange
    from omnijump.mission.run import _Mission

    walk = WalkSegment(0, 0.0, ((0.0, 0.0, 0.0), (0.5, 0.0, 0.0)))
    first = Plan("step", walk.waypoints[0], (0.5, 0.0), (walk,))
    rest = Plan("step", walk.waypoints[-1], (0.5, 0.0), (walk,))

    def mission(change: MapChange) -> tuple[_Mission, list[Plan]]:
        m = _Mission(_step_scene(), MissionOptions(execution="kinematic"), robot, print, None)
        followed: list[Plan] = []
        plans = iter([(first, "goal"), None])
        m.scan = lambda where: None  # type: ignore[method-assign]
        m.plan = lambda why: next(plans)  # type: ignore[method-assign]

        def follow(plan: Plan, exploring: bool) -> MapChange | bool:
            followed.append(plan)
            return change if len(followed) == 1 else True

        m.follow = follow  # type: ignore[method-assign]
        return m, followed

    better = ("a viewpoint 1.00 m nearer the goal",)
    m, followed = mission(MapChange(better, kept=rest))
    assert m.run() and followed == [first, rest] and m.failure is None
    m, followed = mission(MapChange(("the plan lost its support: a walk",), kept=None))
    assert not m.run() and followed == [first]


def test_a_robot_whose_footprint_leaves_its_surface_on_the_new_map_shuffles_clear(
    robot: Robot,
) -> None:
    """A scan can move a surface's edge on the map by a cell under a robot that a plan made
    on the map before put down near it: every plan from there fails its first pose. The
    robot shuffles to the nearest pose within reach where its footprint fits, and only
    there; a pose that fits, or one too far over the edge, stays as it is."""
    from omnijump.mission.run import SETTLE_REACH_M, _Mission

    m = _Mission(_step_scene(), MissionOptions(execution="kinematic"), robot, print, None)
    m.terrain = m.truth  # the step's top spans x 0.9..1.9 m
    assert isinstance(m.body, KinematicBody)
    samples, cover = footprint_samples(0.0)
    top = label_at(m.terrain, 1.5, 0.0)
    cmap = walk_map(m.terrain, top, {})

    def clearance(pose: tuple[float, float, float]) -> float:
        return float(cmap.footprint_clearance(np.array([pose]), samples, cover)[0])

    over = (1.9 - ROBOT_FOOTPRINT_HALF_M[0] + 0.01, 0.1, 0.0)  # 1 cm past the far edge
    assert clearance(over) < 0
    m.body._pose = over
    assert m.settle()
    moved = m.body.pose()
    assert 0.0 < math.dist(moved[:2], over[:2]) <= SETTLE_REACH_M and moved[2] == over[2]
    assert clearance(moved) >= 0 and len(m.executed) == 1
    assert m.settle() and m.body.pose() == moved and len(m.executed) == 1  # it fits now
    far = (1.9 - ROBOT_FOOTPRINT_HALF_M[0] + 0.12, 0.1, 0.0)
    m.body._pose = far
    assert m.settle() and m.body.pose() == far and len(m.executed) == 1


def test_a_narrow_viewpoint_at_a_corridors_end_leaves_the_robot_room_to_stand() -> None:
    # A walkway 0.44 m wide (as wide as the robot is long) known up to x = 1.70 m, the goal
    # unseen beyond its end. Far enough from its sides (narrow room) lies a cell 0.17 m
    # from its end, where the footprint, 0.22 m from its centre to its front, does not fit
    # facing along it; the viewpoint is one where it fits at some heading.
    heights = np.zeros((60, 150))
    known = np.zeros_like(heights, dtype=bool)
    known[19:41, :85] = True  # rows 19..40: y 0.38..0.82 m; columns 0..84: x 0..1.70 m
    fused = FusedMap(HeightMap(heights, 0.02, (0.0, 0.0), known), int(known.sum()), 1, 1000)
    terrain = fused.terrain()
    goal = (2.2, 0.6)
    x, y = viewpoints(fused, terrain, goal, 0.32, [(0.2, 0.6)])[0]
    samples, cover = footprint_samples(0.0)
    cmap = walk_map(terrain, label_at(terrain, x, y), {})
    yaws = np.arange(12) * (math.pi / 12)
    poses = np.column_stack([np.full(12, x), np.full(12, y), yaws])
    assert float(np.max(cmap.footprint_clearance(poses, samples, cover))) >= 0.0
    assert x <= 1.70 - ROBOT_FOOTPRINT_HALF_M[0] + 1e-9 and x > 1.6 - 0.3
