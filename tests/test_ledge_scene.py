"""The ledge-turn scene (issue 21 item 6, the paper's Fig. 4): a ledge 0.36 m deep before a
tall wall, reached only through a corridor 0.44 m wide. The PIA planner finds a jump that
takes off facing the ledge and turns side-on in the air; the sagittal and frontal planners
find no plan. (Planner only: executing it is the landing controller's.)"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from tests.test_cli import run_cli

from omnijump.plan import PlanOptions, PlanSettings, SelectionMethod, plan_scene, terrain_of
from omnijump.plan.plan import JumpSegment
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
    ledge = next(b for b in sc.boxes if 0.1 < b.top_m < 0.3)
    walls = sorted((b for b in sc.boxes if b.top_m >= 0.6), key=lambda b: b.center_m[1])
    assert min(ledge.size_m[:2]) <= LEDGE_DEPTH_M
    # The corridor: between the two walls beside the start's line, at most 0.50 m wide.
    left, right = walls[-1], walls[0]
    gap = (left.center_m[1] - left.size_m[1] / 2) - (right.center_m[1] + right.size_m[1] / 2)
    assert gap == pytest.approx(CORRIDOR_WIDTH_M) and gap <= 0.50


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
    # Take-off from the corridor, 0.44 m wide for a footprint 0.48 x 0.31 m with margins:
    # wholly inside it, turned at most 17.5 deg (0.48 sin(a) + 0.31 cos(a) <= 0.44); the
    # front may reach a little way into the gap before the ledge.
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
