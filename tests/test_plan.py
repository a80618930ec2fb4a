"""Plans: refinement of coarse paths, the JSON file, Plan.verify, and ``omnijump plan``."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.geometry import Box, Pose2
from omnijump.plan import (
    PlanOptions,
    PlanSettings,
    SelectionMethod,
    plan_scene,
    refine,
    selection_method,
    terrain_of,
)
from omnijump.plan.coarse import TerrainIndex
from omnijump.plan.options import PlanTask
from omnijump.plan.plan import (
    JumpSegment,
    Plan,
    WalkSegment,
    walk_is_clear,
    walk_map,
    walk_surfaces,
)
from omnijump.plan.refine import PlanContext, Rejection, _jump_at, _segment, _walk, _walk_to_jump
from omnijump.robust import JumpSelector
from omnijump.robust.physical import FeasibleField
from omnijump.robust.terrain_set import crossing_on_edge
from omnijump.terrain import load_scene
from omnijump.terrain.scene_file import Bounds, Scene
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"
# Searches bounded by work, not by the clock: a test's plan, or its "no plan", is the
# problem's on any machine under any load (the time limit is a backstop only).
BUDGET = {"time_limit_s": 120.0, "coarse_iterations": 20_000}
BUDGET_FLAGS = ("--time-limit-s", "120", "--coarse-iterations", "20000")


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector()


def plan_named(name: str, selector: JumpSelector, **settings):
    sc = load_scene(SCENES / f"{name}.yaml")
    t = terrain_of(sc)
    # The scene's start, goal and goal yaw.
    options = PlanOptions(PlanSettings(**BUDGET | settings))
    return t, plan_scene(sc, options, terrain=t, selector=selector, scene_name=name)


def test_lateral_plan_verifies_and_takes_off_facing_along_the_corridor(selector) -> None:
    t, r = plan_named("lateral-jump", selector, seed=0)
    assert r.found and r.plan is not None
    plan = r.plan
    assert plan.jumps == 1
    check = plan.verify(t, selector)
    assert check.ok, check.problems
    jump = next(s for s in plan.segments if isinstance(s, JumpSegment))
    # Side-on to the platform, facing along the corridor it walked in (world yaw ~0 or ~pi).
    assert abs(math.sin(jump.takeoff[2])) < 0.3
    walk_in = plan.segments[0]
    assert isinstance(walk_in, WalkSegment)
    assert walk_in.waypoints[-1] == pytest.approx(jump.takeoff)
    assert jump.gamma_sigma > 0


def up_only(field: FeasibleField) -> FeasibleField:
    """The field of a classifier of jumps up only: the shipped field's slices from h_obs 0."""
    h = field.axes[0]
    k = round(-h.lo / h.step)
    assert h.lo < 0.0 and abs(h.lo + k * h.step) < 1e-9  # h_obs 0 is a slice of the grid
    axis = dataclasses.replace(h, lo=0.0, n=h.n - k)
    return FeasibleField((axis, *field.axes[1:]), field.sdf_q[k:], field.noise, field.metadata)


def _corridor_jumps(selector, start):
    """The lateral-jump corridor's terrain, a refinement context from ``start``, the jump
    selected at the platform's long edge beside the corridor, and it and its mirror as
    segments."""
    t = terrain_of(load_scene(SCENES / "lateral-jump.yaml"))
    ctx = PlanContext(t, TerrainIndex(t), PlanTask(start, (2.0, 0.6)), PlanSettings(), {})
    k = next(  # the platform's long edge beside the corridor, up
        i
        for i, e in enumerate(t.edges)
        if e.height_diff_m > 0.1
        and abs(e.start_world_m[1] - e.end_world_m[1]) < 1e-6
        and min(e.start_world_m[1], e.end_world_m[1]) < 0.3
    )
    sel = selector.select(t, crossing_on_edge(t, k, (1.2, 0.14)))
    assert sel.params is not None and sel.feasible_set is not None
    margin = sel.feasible_set.margin_of
    jumps = [_segment(sel, p, margin(p)) for p in (sel.params, sel.params.mirrored())]
    return t, ctx, sel, jumps


def test_a_take_off_facing_back_down_a_corridor_gives_way_to_one_the_robot_walks_to(
    selector,
) -> None:
    """The robot cannot turn round in the corridor: where the jump selected at a crossing
    takes off facing the way it came (on a scanned lateral-jump map J_FA's pole did, its
    mirror well inside the margin's tolerance below it), the refinement takes a jump of J_FA
    whose take-off the robot can walk to, and keeps one it can walk to as it is."""
    start = (0.0, -0.08, 0.0)  # on the corridor's centre line, facing along it
    t, ctx, sel, jumps = _corridor_jumps(selector, start)
    margin = sel.feasible_set.margin_of
    back = next(j for j in jumps if math.cos(j.takeoff[2]) < 0)
    ahead = next(j for j in jumps if math.cos(j.takeoff[2]) > 0)
    assert back.gamma_sigma > 0 and ahead.gamma_sigma > 0
    cmap = walk_map(t, 0, {})
    walk_xy = [start[:2]]
    for chosen in (back, ahead):
        walk, jump = _walk_to_jump(ctx, selector, (chosen, sel), walk_xy, 0.0, 0.0)
        assert walk_is_clear(cmap, walk.waypoints)
        assert walk.waypoints[-1] == pytest.approx(jump.takeoff, abs=1e-9)
        assert math.cos(jump.takeoff[2]) > 0.95 and margin(jump.params) > 0
        assert jump.gamma_sigma == pytest.approx(margin(jump.params))
    # The walk to the one facing back does not fit: the robot would turn round at its end.
    assert not walk_is_clear(
        cmap, _walk(ctx, [*walk_xy, back.takeoff[:2]], 0.0, back.takeoff[2]).waypoints
    )
    kept = _walk_to_jump(ctx, selector, (ahead, sel), walk_xy, 0.0, 0.0)[1]
    assert kept == ahead


def test_a_walk_that_cannot_pass_the_coarse_paths_last_vertex_goes_straight_to_the_take_off(
    selector,
) -> None:
    """The coarse path's last vertex before a jump lies near the edge, often past the
    take-off. Where the robot's footprint cannot pass it (here a vertex against the
    corridor's wall, where the coarse disc fits and the robot at no yaw does), the walk goes
    from the vertex before it straight to the take-off, and the jump is kept."""
    start = (0.0, -0.03, 0.0)
    t, ctx, sel, jumps = _corridor_jumps(selector, start)
    ahead = next(j for j in jumps if math.cos(j.takeoff[2]) > 0)
    cmap = walk_map(t, 0, {})
    wall_side = (ahead.takeoff[0] + 0.3, -0.25)  # the wall's face is at y = -0.30
    walk_xy = [start[:2], wall_side]
    through = _walk(ctx, [*walk_xy, ahead.takeoff[:2]], 0.0, ahead.takeoff[2])
    assert not walk_is_clear(cmap, through.waypoints)
    walk, jump = _walk_to_jump(ctx, selector, (ahead, sel), walk_xy, 0.0, 0.0)
    assert jump == ahead
    assert walk_is_clear(cmap, walk.waypoints)
    assert walk.waypoints[-1] == pytest.approx(ahead.takeoff, abs=1e-9)
    assert all(math.dist(w[:2], wall_side) > 0.1 for w in walk.waypoints)


def test_a_drop_is_jumped_down_and_without_jumps_down_has_no_plan_and_says_why(
    selector,
) -> None:
    """From the lateral scene's platform down to the ground every way is a 0.20 m drop. The
    shipped classifier judges jumps down (dataset v2, h_obs -0.30..0.30 m): the plan jumps
    down. A classifier of jumps up only proposes no jump down, and the reason says so (not
    a search that times out on refused jumps)."""
    assert selector.h_range_m[0] < 0.0
    sc = load_scene(SCENES / "lateral-jump.yaml")
    down = dataclasses.replace(sc, start=Pose2(2.0, 0.6, 0.0), goal=Pose2(0.0, -0.03, 0.0))
    options = PlanOptions(PlanSettings(**BUDGET | {"seed": 0}))
    t = terrain_of(sc)
    r = plan_scene(down, options, terrain=t, selector=selector)
    assert r.found and r.plan is not None, r.reason
    (jump,) = [s for s in r.plan.segments if isinstance(s, JumpSegment)]
    assert jump.params.h_obs_m < -0.15 and jump.gamma_sigma > 0
    assert r.plan.verify(t, selector).ok
    up = JumpSelector(up_only(selector.field))
    options = PlanOptions(PlanSettings(**BUDGET | {"coarse_iterations": 2000}))
    r = plan_scene(down, options, terrain=t, selector=up)
    assert not r.found
    assert r.reason.startswith("unreachable") and "drops deeper than a walk step" in r.reason


def test_the_up_and_down_course_is_planned_with_its_jumps_down(selector) -> None:
    """Two jumps up (0.15 m each) and two down, planned and verified."""
    t, r = plan_named("up-and-down", selector, seed=0)
    assert r.found and r.plan is not None, r.reason
    jumps = [s for s in r.plan.segments if isinstance(s, JumpSegment)]
    rises = sorted(round(j.params.h_obs_m, 2) for j in jumps)
    assert rises == [-0.15, -0.15, 0.15, 0.15]
    assert r.plan.verify(t, selector).ok


def test_plan_cli_plans_with_the_field_it_is_given(tmp_path: Path, selector) -> None:
    """``--field``: the classifier's field to plan with. The shipped one plans the way down
    the up-and-down course; one of jumps up only finds none and says why; a file that is no
    field is a clear error."""
    scene = str(SCENES / "up-and-down.yaml")
    out = tmp_path / "plan.json"
    found = run_cli("plan", scene, "--out", str(out), "--json", *BUDGET_FLAGS)
    assert found.returncode == 0, found.stderr
    assert json.loads(found.stdout.strip().splitlines()[-1])["jumps"] == 4
    field = up_only(selector.field).save(tmp_path / "up.npz")
    none = run_cli("plan", scene, "--out", str(out), "--json", "--field", str(field), *BUDGET_FLAGS)
    assert none.returncode == 3, none.stderr
    assert (
        "drops deeper than a walk step"
        in json.loads(none.stdout.strip().splitlines()[-1])["reason"]
    )
    bogus = tmp_path / "field.npz"
    bogus.write_bytes(b"not a field")
    assert_user_error(run_cli("plan", scene, "--out", str(out), "--field", str(bogus)), "field")


def test_sagittal_jumps_cannot_reach_the_lateral_or_rotational_goal(selector) -> None:
    # Bounded by attempts and iterations, not by time: after some twenty forbidden
    # crossings the sagittal planner finds a 5.5 m detour on the lateral scene, and a time
    # limit decided whether it got there by the machine's load. The omnidirectional planner
    # needs one attempt.
    for name in ("lateral-jump", "rotational-jump"):
        _, r = plan_named(name, selector, method=SelectionMethod.SAGITTAL, max_attempts=6)
        assert not r.found and r.reason.startswith("unreachable: every crossing tried")
        assert "J_FA" in r.reason and r.attempts == 6


def test_plan_file_round_trips_and_tampering_is_caught(selector, tmp_path: Path) -> None:
    t, r = plan_named("rotational-jump", selector, seed=1)
    assert r.plan is not None
    path = r.plan.save(tmp_path / "plan.json")
    back = Plan.load(path)
    saved = json.loads(path.read_text())
    # A jump's poses are derived again from the rounded frame and parameters: equal to the
    # file's to its rounding; everything else is read back as written.
    again = back.to_dict()
    for a, b in zip(again.pop("segments"), saved.pop("segments"), strict=True):
        for pose in ("takeoff", "landing") if a["type"] == "jump" else ():
            assert a.pop(pose) == pytest.approx(b.pop(pose), abs=5e-5)
        assert a == b
    assert again == saved
    assert back.verify(t, selector).ok
    data = json.loads(path.read_text())
    k = next(i for i, s in enumerate(data["segments"]) if s["type"] == "jump")
    data["segments"][k]["params"]["d_f_m"] += 0.1  # the landing no longer matches
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(InputFileError, match=rf"segments\[{k}\]\.landing"):
        Plan.load(bad)
    data = json.loads(path.read_text())
    for pose in ("takeoff", "landing"):  # the whole jump moved off its edge
        data["segments"][k][pose][0] += 0.05
        data["segments"][k][pose][1] += 0.05
    bad.write_text(json.dumps(data))
    assert "segment" in " ".join(Plan.load(bad).verify(t).problems)
    assert not Plan.load(bad).verify(t).ok
    data = json.loads(path.read_text())
    data["segments"][0]["waypoints"][-1][1] += 1.0  # walks off its surface
    bad.write_text(json.dumps(data))
    assert not Plan.load(bad).verify(t).ok
    bad.write_text('{"omnijump_plan": 2}')
    with pytest.raises(InputFileError, match="omnijump_plan"):
        Plan.load(bad)


def test_plan_file_without_surface_heights_loads_them_from_its_walks(
    selector, tmp_path: Path
) -> None:
    """Plan files written before the jump frame carried its heights load with the same frame."""
    t, r = plan_named("lateral-jump", selector, seed=0)
    assert r.plan is not None
    data = r.plan.to_dict()
    for s in data["segments"]:
        s.pop("heights_m", None)
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    back = Plan.load(old)
    assert back.verify(t, selector).ok
    before = [s for s in r.plan.segments if isinstance(s, JumpSegment)]
    after = [s for s in back.segments if isinstance(s, JumpSegment)]
    for a, b in zip(before, after, strict=True):
        assert (b.frame.takeoff_height_m, b.frame.landing_height_m) == pytest.approx(
            (a.frame.takeoff_height_m, a.frame.landing_height_m), abs=1e-5
        )
        assert b.frame.origin_world_m == pytest.approx(a.frame.origin_world_m, abs=1e-4)
        assert b.takeoff == pytest.approx(a.takeoff, abs=1e-4)


def test_plan_cli(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    png = tmp_path / "plan.png"
    scene = str(SCENES / "lateral-jump.yaml")
    result = run_cli("plan", scene, "--out", str(out), "--plot", str(png), "--json", *BUDGET_FLAGS)
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert {"found", "planning_time_s", "jumps", "path_length_m", "attempts"} <= set(last)
    assert last["found"] and last["jumps"] == 1
    assert json.loads(out.read_text())["omnijump_plan"] == 1
    assert png.stat().st_size > 10_000
    unreachable = str(SCENES / "unreachable-goal.yaml")
    none = run_cli("plan", unreachable, "--out", str(out), "--json", *BUDGET_FLAGS)
    assert none.returncode == 3, none.stderr
    assert "too high" in json.loads(none.stdout.strip().splitlines()[-1])["reason"]
    # Six attempts, far from the ~20 after which a sagittal detour exists: bounded by work,
    # this was a race with a 0.3 s limit (a loaded machine's planner found the detour).
    sag = run_cli(
        "plan", scene, "--jumps", "sagittal", "--max-attempts", "6", "--json", *BUDGET_FLAGS,
        "--out", str(out),
    )  # fmt: skip
    assert sag.returncode == 3, sag.stderr
    sag_result = json.loads(sag.stdout.strip().splitlines()[-1])
    assert "J_FA" in sag_result["reason"] and sag_result["attempts"] == 6


@pytest.mark.parametrize(
    ("extra", "word"),
    [
        (["--out", "p.txt"], "--out"),
        (["--out", "p.json", "--plot", "p.jpg"], "--plot"),
        (["--out", "p.json", "--start", "1,2"], "--start"),
        (["--out", "p.json", "--goal", "a,b"], "--goal"),
        (["--out", "p.json", "--time-limit-s", "0"], "--time-limit-s"),
        (["--out", "p.json", "--max-attempts", "0"], "--max-attempts"),
        (["--out", "p.json", "--coarse-iterations", "0"], "--coarse-iterations"),
        (["--out", "p.json", "--deep-margin-sigma", "nan"], "--deep-margin-sigma"),
        (["--out", "p.json", "--start", "1.5,-0.4,0"], "start"),  # inside the wall
        (["--out", "p.json", "--goal", "100,0"], "goal: expected a point on the map"),
        (["--out", "p.json", "--start=-50,0,0"], "start: expected a point on the map"),
    ],
)
def test_plan_cli_user_errors(extra: list[str], word: str, tmp_path: Path) -> None:
    scene = str(SCENES / "lateral-jump.yaml")
    assert_user_error(run_cli("plan", scene, *extra), word)


def test_bench_planner_json() -> None:
    result = run_cli("bench", "planner", "--scenes", "2", "--seed", "0", "--json")
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert {"planning_time_median_s", "planning_time_p95_s", "success_rate", "scenes"} <= set(last)
    assert last["scenes"] == 2
    assert last["verified"] == last["found"]
    assert_user_error(run_cli("bench", "planner", "--scenes", "0"), "--scenes")


def test_jump_directions_and_selection_fold_into_one_method() -> None:
    assert selection_method("omni", "random-feasible") is SelectionMethod.RANDOM_FEASIBLE
    assert selection_method("sagittal", "pia") is SelectionMethod.SAGITTAL
    assert PlanSettings(method="frontal").method is SelectionMethod.FRONTAL  # type: ignore[arg-type]
    for bad in (
        lambda: selection_method("diagonal"),
        lambda: PlanSettings(method="best"),  # type: ignore[arg-type]
        lambda: PlanSettings(time_limit_s=0.0),
        lambda: PlanSettings(coarse_iterations=0),
        lambda: PlanSettings(coarse_iterations=True),  # type: ignore[arg-type]
        lambda: PlanSettings(coarse_iterations=1.5),  # type: ignore[arg-type]
        lambda: PlanOptions().task(None),  # a terrain without a start of its own
    ):
        with pytest.raises(InvalidInputError):
            bad()


LEDGE = """omnijump_scene: 1
name: ledge
bounds_m: {x: [-1.5, 1.5], y: [-1.0, 3.0]}
boxes:   # walls either side of a 0.40 m slot: wider than the robot, narrower than it is long
  - {center_m: [-0.7, 1.75, 0.3], size_m: [1.0, 2.5, 0.6]}
  - {center_m: [0.7, 1.75, 0.3], size_m: [1.0, 2.5, 0.6]}
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 1.5708}
goal: {x_m: 0.0, y_m: 2.0%s}
"""


def test_a_goal_without_a_yaw_takes_any_heading_that_fits(selector) -> None:
    """A goal with no yaw was taken as yaw 0 and refused in a slot the robot fits along."""
    from omnijump.errors import SceneFileError
    from omnijump.terrain import parse_scene

    with pytest.raises(SceneFileError, match=r"goal: .*inside boxes\[0\]"):
        parse_scene(LEDGE % ", yaw_rad: 0.0")  # facing across the slot: it does not fit
    with pytest.raises(SceneFileError, match="at every heading"):
        parse_scene(LEDGE.replace("-0.7, 1.75", "-0.6, 1.75") % "")  # a 0.20 m slot
    scene = parse_scene(LEDGE % "")
    assert scene.goal_yaw_free
    t = terrain_of(scene)
    r = plan_scene(scene, PlanOptions(PlanSettings(**BUDGET)), terrain=t, selector=selector)
    assert r.found and r.plan is not None, r.reason
    assert abs(math.sin(r.plan.segments[-1].waypoints[-1][2])) > 0.95  # along the slot
    assert r.plan.verify(t, selector).ok
    # In the slot, a last leg whose heading does not fit: the planner turns to one that does
    # (it gave up before: "no coarse path left the robot room to walk it").
    options = PlanOptions(
        PlanSettings(**BUDGET | {"max_attempts": 3}), start=(0.0, 1.0, 1.5708), goal_xy=(0.03, 1.1)
    )
    r = plan_scene(scene, options, terrain=t, selector=selector)
    assert r.found and r.plan is not None, r.reason
    assert r.plan.verify(t, selector).ok
    assert abs(math.sin(r.plan.segments[-1].waypoints[-1][2])) > 0.95


def test_no_plan_removes_an_older_plan_at_out(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    out.write_text('{"omnijump_plan": 1}')
    none = run_cli("plan", str(SCENES / "unreachable-goal.yaml"), "--out", str(out))
    assert none.returncode == 3, none.stderr
    assert not out.exists()
    assert f"removed the older {out}" in none.stdout


def test_a_shallow_pole_moves_the_crossing_towards_the_edges_middle(selector) -> None:
    # two-jumps' second edge (onto the 0.60 m wide top) is 0.60 m long: the coarse path
    # crosses it off its middle, where little of J_FA is left beside the narrow landing.
    _, first = plan_named("two-jumps", selector, seed=0, deep_margin_sigma=0.0)
    _, deep = plan_named("two-jumps", selector, seed=0)
    assert first.plan is not None and deep.plan is not None
    a = [s for s in first.plan.segments if isinstance(s, JumpSegment)]
    b = [s for s in deep.plan.segments if isinstance(s, JumpSegment)]
    assert len(a) == len(b) == 2
    assert a[1].gamma_sigma < PlanSettings().deep_margin_sigma  # the paper's crossing: shallow
    for s in b:  # every jump is now at least as deep as asked, the second much deeper
        assert s.gamma_sigma >= PlanSettings().deep_margin_sigma
    mid_y = 0.5 * (b[1].edge[0][1] + b[1].edge[1][1])
    assert abs(b[1].frame.origin_world_m[1] - mid_y) < abs(a[1].frame.origin_world_m[1] - mid_y)
    with pytest.raises(InvalidInputError, match="deep_margin_sigma"):
        PlanSettings(deep_margin_sigma=-1.0)


BLOCKED_END = """
omnijump_scene: 1
name: blocked-end
bounds_m: {x: [-1.0, 3.0], y: [-1.0, 3.5]}
ground_height_m: 0.0
boxes:
  - center_m: [1.6, 1.25, 0.10]     # a platform, top 0.20 m, its edge x = 1.0, y 0 .. 2.5
    size_m: [1.2, 2.5, 0.20]
  - center_m: [1.45, 0.6, 0.40]     # a wall on it 0.2 m behind the edge, y 0 .. 1.2
    size_m: [0.5, 1.2, 0.80]
start: {x_m: 0.0, y_m: 0.3, yaw_rad: 0.0}
goal: {x_m: 1.7, y_m: 2.0}
"""


def _blocked_end() -> tuple[Terrain, int, PlanTask]:
    """BLOCKED_END's terrain, the index of its platform's long edge (x = 1.0 m) and a task
    from before the wall to the goal beyond it."""
    from omnijump.terrain import parse_scene

    t = terrain_of(parse_scene(BLOCKED_END))
    k = next(
        i for i, e in enumerate(t.edges)
        if e.to_surface is not None and e.start_world_m[0] == pytest.approx(1.0, abs=0.02)
        and abs(e.end_world_m[1] - e.start_world_m[1]) > 2.0
    )  # fmt: skip
    return t, k, PlanTask((0.0, 0.3, 0.0), (1.7, 2.0), None, "blocked-end")


def test_an_empty_crossing_reads_the_rest_of_its_edge(selector) -> None:
    # Crossed at y = 0.3, in front of the wall: no room to land there nor at the two points
    # towards the edge's middle (y 1.25). Beyond the wall's end the edge has room.
    t, k, task = _blocked_end()
    ctx = PlanContext(t, TerrainIndex(t), task, PlanSettings(), {}, scan_edges=True)
    found = _jump_at(ctx, selector, (k, (1.0, 0.3)), 0.0, False)
    assert not isinstance(found, Rejection), found.reason
    seg, _ = found
    assert seg.frame.origin_world_m[1] > 1.2 + 0.1  # past the wall's end
    assert seg.gamma_sigma >= PlanSettings().deep_margin_sigma
    # Without the rest of the edge (the search's first pass), the crossing is given up.
    first_pass = dataclasses.replace(ctx, scan_edges=False)
    assert isinstance(_jump_at(first_pass, selector, (k, (1.0, 0.3)), 0.0, False), Rejection)
    # The three points tried first; the scan leaves them out and starts next to the crossing.
    points = refine._slides(t, k, (1.0, 0.3))
    scan = refine._edge_scan(t, k, points)
    assert len(scan) <= refine.EDGE_SCAN_MAX_POINTS
    assert all(min(math.dist(q, p) for p in points) > 0.05 for q in scan)
    d = [math.dist(q, points[0]) for q in scan]
    assert d == sorted(d)


def test_a_shallow_crossing_reads_the_rest_of_its_edge_when_asked(selector) -> None:
    # Crossed at y = 1.53, just past the wall's end: a jump there lies about 1 sigma deep
    # in J_FA and the two points towards the edge's middle (y 1.25) have none. With
    # ``read_shallow_edges`` (missions on maps from scans) the rest of the edge is read and
    # a jump more than 2 sigma deep kept; without it, the shallow one.
    t, k, task = _blocked_end()
    deep = PlanSettings().deep_margin_sigma
    plain = PlanContext(t, TerrainIndex(t), task, PlanSettings(), {})
    found = _jump_at(plain, selector, (k, (1.0, 1.53)), 0.0, False)
    assert not isinstance(found, Rejection), found.reason
    assert 0.0 < found[0].gamma_sigma < deep
    reading = dataclasses.replace(plain, settings=PlanSettings(read_shallow_edges=True))
    found = _jump_at(reading, selector, (k, (1.0, 1.53)), 0.0, False)
    assert not isinstance(found, Rejection), found.reason
    assert found[0].gamma_sigma >= deep and found[0].frame.origin_world_m[1] > 1.55


def test_a_seeded_plan_is_the_same_whatever_ran_before(selector) -> None:
    _, first = plan_named("two-jumps", selector, seed=3)
    for name in ("lateral-jump", "staircase"):  # other plans between, other seeds
        plan_named(name, selector, seed=7)
    _, again = plan_named("two-jumps", selector, seed=3)
    assert first.plan is not None and again.plan is not None
    strip = ("stats",)
    a = {k: v for k, v in first.plan.to_dict().items() if k not in strip}
    b = {k: v for k, v in again.plan.to_dict().items() if k not in strip}
    assert a == b and first.attempts == again.attempts


def test_an_iteration_budget_says_no_plan_by_its_reason(selector) -> None:
    _, r = plan_named("lateral-jump", selector, coarse_iterations=1)
    assert not r.found and r.reason.startswith("time-out: no coarse path within 1 RRT-Connect")


def big_scene() -> Scene:
    """30 m x 30 m at 2 cm (2.25 million cells) with some thirty surfaces."""
    rng = np.random.default_rng(1)
    boxes: list[Box] = []
    while len(boxes) < 40:
        h = float(rng.uniform(0.05, 0.6))
        box = Box(
            (float(rng.uniform(-13, 13)), float(rng.uniform(-13, 13)), h / 2),
            (float(rng.uniform(0.3, 3)), float(rng.uniform(0.3, 3)), h),
            float(rng.uniform(-3, 3)),
        )
        try:
            scene = Scene(
                "big", (*boxes, box), Pose2(-14.5, -14.5, 0.0), Bounds((-15, 15), (-15, 15)),
                Pose2(14.5, 14.5, 0.0),
            )  # fmt: skip
        except InvalidInputError:
            continue
        boxes.append(box)
    return scene


def test_the_time_limit_covers_the_whole_search_on_a_large_map(selector) -> None:
    """The limit was overrun to 8-20 s on such maps: every surface's clearance was computed
    over the whole map before the first attempt. Now the maps are windows around their
    surfaces, prepared against the limit, and no step starts after it."""
    scene = big_scene()
    terrain = terrain_of(scene)
    assert len(terrain.surfaces) >= 20 and terrain.heightmap.shape[0] >= 1500
    for limit in (0.05, 1.0):
        t0 = time.perf_counter()
        r = plan_scene(
            scene, PlanOptions(PlanSettings(time_limit_s=limit)), terrain=terrain, selector=selector
        )
        wall = time.perf_counter() - t0
        assert wall < limit + 1.0, (limit, wall, r.reason)
        if not r.found:
            assert r.reason.startswith("time-out"), r.reason


def test_walk_poses_are_each_legs_linspace_steps() -> None:
    """`interpolate_walk` builds every leg in one compiled loop; its poses are each leg's own
    ``np.linspace`` fractions, to the bit: 2 cm and 0.05 rad steps, the yaw turning the
    shorter way, turns in place included."""
    import itertools

    from omnijump.geometry import wrap_angle_rad
    from omnijump.plan.plan import VERIFY_STEP_M, VERIFY_STEP_RAD, interpolate_walk

    def by_leg(waypoints: tuple[tuple[float, float, float], ...]) -> np.ndarray:
        out = [np.array(waypoints[0])]
        for a, b in itertools.pairwise(waypoints):
            dyaw = wrap_angle_rad(b[2] - a[2])
            steps = max(math.dist(a[:2], b[:2]) / VERIFY_STEP_M, abs(dyaw) / VERIFY_STEP_RAD)
            t = np.linspace(0, 1, max(1, math.ceil(steps)) + 1)[1:]
            out.append(
                np.column_stack(
                    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * dyaw]
                )
            )
        return np.vstack(out)

    rng = np.random.default_rng(3)
    for trial in range(400):
        pts = rng.uniform(-3, 3, (int(rng.integers(1, 7)), 3)) * rng.choice([0.001, 0.3, 2.0])
        if trial % 4 == 0:
            pts[:, :2] = pts[0, :2]  # turning in place
        walk = tuple((float(x), float(y), float(z)) for x, y, z in pts)
        got = interpolate_walk(walk)
        assert got.shape == by_leg(walk).shape and np.array_equal(got, by_leg(walk))
    assert np.array_equal(interpolate_walk(((1.0, 2.0, 0.5),)), [[1.0, 2.0, 0.5]])


def test_a_plans_index_computes_the_same_cells_clearance_once(monkeypatch) -> None:
    """The ground's surface window and its walk map are often the same cells: through the
    plan's index the walk map takes the surface's values (one transform, not two), and its
    map is the one `walk_map` makes on its own."""
    from omnijump.robust import kernels as robust_kernels

    t = terrain_of(load_scene(SCENES / "lateral-jump.yaml"))
    ground = int(np.argmin([s.height_m for s in t.surfaces]))
    alone = walk_map(t, ground, {})
    index = TerrainIndex(t)
    made = []
    transform = robust_kernels.clearance_values

    def counted(allowed, res):
        made.append(allowed.shape)
        return transform(allowed, res)

    monkeypatch.setattr(robust_kernels, "clearance_values", counted)
    surface = index.map(ground)
    shared = walk_map(t, ground, {}, index)
    same_cells = np.array_equal(
        t.labels[surface.rows, surface.cols] == ground,
        np.isin(t.labels, walk_surfaces(t, ground))[
            shared.row0 : shared.row0 + shared.values_m.shape[0],
            shared.col0 : shared.col0 + shared.values_m.shape[1],
        ],
    )
    assert same_cells  # the case this test is about
    assert len(made) == 1 and shared.values_m is surface.values_m
    assert np.array_equal(shared.values_m, alone.values_m)
    assert (shared.x0_m, shared.y0_m, shared.col0, shared.row0) == (
        alone.x0_m, alone.y0_m, alone.col0, alone.row0,
    )  # fmt: skip
    with pytest.raises(ValueError, match="another terrain"):
        walk_map(terrain_of(load_scene(SCENES / "lateral-jump.yaml")), ground, {}, index)


def test_the_indexs_boxes_room_and_walk_maps_are_the_numpy_forms() -> None:
    """`TerrainIndex.boxes` against `scipy.ndimage.find_objects`, its room against the
    numpy form of the verdicts, and every surface's walk map through the index (its window
    from the surfaces' boxes) against `walk_map` on its own, on a course of several levels
    and on random labels."""
    from scipy import ndimage

    from omnijump.plan import kernels as plan_kernels

    t = terrain_of(load_scene(SCENES / "staircase.yaml"))
    assert len(t.surfaces) >= 3
    index = TerrainIndex(t)
    for sid, box in enumerate(index.boxes()):
        found = ndimage.find_objects(np.where(t.labels >= 0, t.labels + 1, 0), len(t.surfaces))
        r, c = found[sid]
        assert tuple(box) == (r.start, r.stop, c.start, c.stop)
        alone = walk_map(t, sid, {})
        shared = walk_map(t, sid, {}, index)
        assert np.array_equal(shared.values_m, alone.values_m)
        assert (shared.col0, shared.row0) == (alone.col0, alone.row0)
    radius = 0.12
    slack = 0.5 * math.sqrt(2.0) * index.res
    want = np.zeros(t.labels.shape, dtype=np.int8)
    for sid in range(len(t.surfaces)):
        cm = index.map(sid)
        m = t.labels[cm.rows, cm.cols] == sid
        c = cm.values_m[m]
        part = want[cm.rows, cm.cols]
        part[m] = np.where(c >= radius + slack, 1, np.where(c < radius - slack, 0, 2))
    assert np.array_equal(index.room(radius), want)
    assert set(np.unique(want)) == {0, 1, 2}
    rng = np.random.default_rng(4)
    for _ in range(50):
        labels = rng.integers(-3, 6, (int(rng.integers(1, 40)), int(rng.integers(1, 40))))
        boxes = plan_kernels.label_boxes(labels, 6)
        for sid, got in enumerate(ndimage.find_objects(np.where(labels >= 0, labels + 1, 0), 6)):
            if got is None:
                assert boxes[sid, 0] == -1
            else:
                assert tuple(boxes[sid]) == (got[0].start, got[0].stop, got[1].start, got[1].stop)
