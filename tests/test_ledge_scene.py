"""The ledge-turn scene (issue 21 item 6, the paper's Fig. 4): a ledge 0.36 m deep before a
tall wall, reached only along a walkway 0.44 m wide between drops. The PIA planner finds a
jump that takes off facing the ledge and turns side-on in the air; the sagittal and frontal
planners find no plan; the simulated robot does the jump and comes to rest where planned."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from tests.test_cli import run_cli

from omnijump.execute import PlanExecutor
from omnijump.plan import PlanOptions, PlanSettings, SelectionMethod, plan_scene, terrain_of
from omnijump.plan.plan import JumpSegment
from omnijump.robot import load_robot
from omnijump.robust import JumpSelector
from omnijump.terrain import load_scene

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "ledge-turn.yaml"
# Bounded by work, not by the clock (as tests/test_plan.py).
BUDGET = {"time_limit_s": 120.0, "coarse_iterations": 20_000}
LEDGE_DEPTH_M = 0.36
CORRIDOR_WIDTH_M = 0.44


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector()


def plan_with(selector: JumpSelector, **settings):  # type: ignore[no-untyped-def]
    sc = load_scene(SCENE)
    t = terrain_of(sc)
    options = PlanOptions(PlanSettings(**BUDGET | settings))
    return t, plan_scene(sc, options, terrain=t, selector=selector, scene_name="ledge-turn")


def test_the_scene_is_the_issue_s_geometry() -> None:
    sc = load_scene(SCENE)
    walkway, ledge, wall = sorted(sc.boxes, key=lambda b: b.top_m)
    # The start is on the walkway (the corridor), at most 0.50 m wide, with a drop beside
    # it deeper than any jump the classifier covers (nothing to climb back from).
    assert walkway.size_m[1] == pytest.approx(CORRIDOR_WIDTH_M) and walkway.size_m[1] <= 0.50
    assert sc.surface_height_m(sc.start.x_m, sc.start.y_m) == pytest.approx(walkway.top_m)
    assert walkway.top_m - sc.ground_height_m > 0.30
    # The ledge, at most 0.36 m deep, 0.20 m above the walkway, the wall right behind it.
    assert min(ledge.size_m[:2]) <= LEDGE_DEPTH_M
    assert ledge.top_m - walkway.top_m == pytest.approx(0.20)
    assert wall.center_m[0] - wall.size_m[0] / 2 == pytest.approx(
        ledge.center_m[0] + ledge.size_m[0] / 2
    )


def test_only_a_turning_jump_fits(selector: JumpSelector) -> None:
    t, r = plan_with(selector, seed=0)
    assert r.found and r.plan is not None, r.reason
    plan = r.plan
    check = plan.verify(t, selector)
    assert check.ok, check.problems
    jumps = [s for s in plan.segments if isinstance(s, JumpSegment)]
    assert len(jumps) == 1
    p = jumps[0].params
    assert p.h_obs_m == pytest.approx(0.20, abs=0.01)
    # Take-off from the walkway, 0.44 m wide for a footprint 0.48 x 0.31 m with margins:
    # wholly on it, turned at most 17.5 deg (0.48 sin(a) + 0.31 cos(a) <= 0.44).
    assert abs(p.psi_i_rad) < math.radians(20)
    # Rest on the 0.36 m ledge: side-on within 6.2 deg (0.48 sin(e) + 0.31
    # cos(e) <= 0.36 for e off side-on).
    assert abs(abs(p.psi_f_rad) - math.pi / 2) < math.radians(6.5)
    turn = abs(p.psi_f_rad - p.psi_i_rad)  # so the turn in the air is 90 -+ (6 + 20) deg
    assert math.radians(64) < turn < math.radians(116)
    assert jumps[0].gamma_sigma >= 0


@pytest.mark.parametrize("method", [SelectionMethod.SAGITTAL, SelectionMethod.FRONTAL])
def test_sagittal_and_frontal_jumps_find_no_plan(
    selector: JumpSelector, method: SelectionMethod
) -> None:
    _, r = plan_with(selector, method=method, max_attempts=6)
    assert not r.found
    assert "J_FA" in r.reason


def test_plan_cli_on_the_ledge(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    flags = ("--time-limit-s", "120", "--coarse-iterations", "20000", "--json")
    result = run_cli("plan", str(SCENE), "--out", str(out), *flags)
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert last["found"] is True and out.exists()
    sagittal = run_cli("plan", str(SCENE), "--jumps", "sagittal", "--out", str(out), *flags)
    assert json.loads(sagittal.stdout.strip().splitlines()[-1])["found"] is False


def test_the_turning_jump_lands_where_planned(selector: JumpSelector) -> None:
    """The planned jump, done by the simulated robot standing at its take-off (the fast mode
    of `omnijump bench robustness`): it lands and comes to rest within the p95 targets of
    issue 21 (8 cm, 0.15 rad) of the plan's rest, side-on on the ledge."""
    sc = load_scene(SCENE)
    _, r = plan_with(selector, seed=0)
    assert r.plan is not None
    jump = next(s for s in r.plan.segments if isinstance(s, JumpSegment))
    executor = PlanExecutor(load_robot(), sc)
    report = executor.execute_jump(jump, (0.0, 0.0, 0.0))
    assert report.ok, report.failure_reason
    assert report.landing is not None
    assert report.landing.rest_position_error_m <= 0.08
    assert report.landing.rest_yaw_error_rad <= 0.15
    ledge = sorted(sc.boxes, key=lambda b: b.top_m)[1]
    assert report.landing.com_world_m[2] > ledge.top_m + 0.15


@pytest.mark.slow
def test_the_whole_plan_executes_to_the_goal(selector: JumpSelector) -> None:
    """Walk along the walkway, square up, re-optimise, jump, walk to the goal."""
    sc = load_scene(SCENE)
    _, r = plan_with(selector, seed=0)
    assert r.plan is not None
    result = PlanExecutor(load_robot(), sc).execute(r.plan)
    assert result.success, result.failure_reason
