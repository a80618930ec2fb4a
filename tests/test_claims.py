"""The paper's claims at a small scale, in the default run (issue 24).

Every example scene plans as it is built to (a plan, or none where no plan can exist), every
plan's jumps land when each is done from its planned take-off (the benchmark's fast mode),
and a seeded robustness run of the PIA under take-off noise succeeds: so a regression in
landing or selection fails CI here instead of waiting for the next benchmark.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from omnijump.bench.robustness import RobustnessConfig, bench_robustness
from omnijump.execute import PlanExecutor
from omnijump.plan import JumpSegment, PlanOptions, PlanSettings, plan_scene, terrain_of
from omnijump.robot import Robot, load_robot
from omnijump.robust import JumpSelector
from omnijump.terrain import load_scene

SCENES = Path(__file__).resolve().parents[1] / "scenes"
COURSE = Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))
EXAMPLES = [*sorted(SCENES.glob("*.yaml")), COURSE]
# Built to have no plan: the goal is out of every jump's reach.
NO_PLAN = {"unreachable-goal"}
# Built to need jumps down: planned only with a classifier that judges them.
NEEDS_JUMPS_DOWN = {"up-and-down"}
# Bounded by work, not by the clock (the time limit is a backstop only).
BUDGET = {"time_limit_s": 120.0, "coarse_iterations": 20_000}


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector()


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot()


def test_every_example_scene_is_covered() -> None:
    names = {p.stem for p in EXAMPLES}
    assert len(EXAMPLES) >= 9 and names >= NO_PLAN | NEEDS_JUMPS_DOWN


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_each_example_plans_as_built_and_its_jumps_land(
    path: Path, selector: JumpSelector, robot: Robot
) -> None:
    scene = load_scene(path)
    terrain = terrain_of(scene)
    options = PlanOptions(PlanSettings(seed=0, **BUDGET))
    result = plan_scene(scene, options, terrain=terrain, selector=selector)
    judges_drops = selector.h_range_m[0] < 0.0
    if path.stem in NO_PLAN or (path.stem in NEEDS_JUMPS_DOWN and not judges_drops):
        assert not result.found and result.reason, result.reason
        return
    assert result.found and result.plan is not None, result.reason
    plan = result.plan
    check = plan.verify(terrain, selector)
    assert check.ok, check.problems
    jumps = [s for s in plan.segments if isinstance(s, JumpSegment)]
    assert jumps and all(j.gamma_sigma > 0 for j in jumps)
    executor = PlanExecutor(robot, scene)
    for k, seg in enumerate(jumps):
        report = executor.execute_jump(seg, (0.0, 0.0, 0.0), index=k)
        assert report.ok, f"jump {k} of {path.stem}: {report.failure_reason}"


def test_pia_jumps_survive_take_off_noise(tmp_path: Path) -> None:
    """The robust selection's claim, seeded: PIA jumps land from displaced take-offs (3 cm,
    5 deg) on the scenes built to need a sideways and a turning jump. The benchmark's
    target is 95 %; 9 of 10 here (a 1-in-10 miss is what 95 % allows at this size)."""
    scenes = (str(SCENES / "lateral-jump.yaml"), str(SCENES / "ledge-turn.yaml"))
    cfg = RobustnessConfig(scenes=scenes, trials=5, seed=0, mode="fast", methods=("pia",))
    r = bench_robustness(cfg, tmp_path / "rb", workers=1, progress=False)
    pia = r["per_method"]["pia"]
    assert pia["trials"] == 10
    assert pia["successes"] >= 9, r["per_scene"]
