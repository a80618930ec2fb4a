"""``omnijump bench sim``: the landing figures of issue 21, per jump and over the core jumps."""

import json

import numpy as np
import pytest

from omnijump.bench.sim import bench_sim, format_sim
from omnijump.sim import Perturbation


@pytest.fixture(scope="module")
def results() -> dict:
    # The five references and two core-region draws (core_0 has no valid stance, core_1 is
    # optimal), each once nominal and once with typical noise.
    return bench_sim(samples=2, seed=0, noise=Perturbation.typical(seed=0), progress=False)


def test_summary_keys_are_medians_and_p95_over_the_core_jumps(results: dict) -> None:
    core = [r for r in results["rows"] if r["name"].startswith("core_") and "success" in r]
    assert results["core_optimal"] == len(core) >= 1
    position = [r["rest_position_error_m"] for r in core]
    yaw = [r["rest_yaw_error_rad"] for r in core]
    liftoff = [r["liftoff_velocity_error_frac"] for r in core]
    assert results["rest_position_error_median_m"] == pytest.approx(np.median(position))
    assert results["rest_position_error_p95_m"] == pytest.approx(np.percentile(position, 95))
    assert results["rest_yaw_error_median_rad"] == pytest.approx(np.median(yaw))
    assert results["rest_yaw_error_p95_rad"] == pytest.approx(np.percentile(yaw, 95))
    assert results["liftoff_velocity_error_median_frac"] == pytest.approx(np.median(liftoff))
    assert results["core_success_fraction"] == pytest.approx(np.mean([r["success"] for r in core]))
    noisy = np.mean([r["noisy_success"] for r in core])
    assert results["core_success_fraction_noise"] == pytest.approx(noisy)
    json.dumps(results)


def test_rows_carry_the_landing_figures(results: dict) -> None:
    for row in results["rows"]:
        if "success" not in row:
            continue
        assert row["rest_position_error_m"] >= 0.0 and row["rest_yaw_error_rad"] >= 0.0
        assert row["liftoff_velocity_error_frac"] >= 0.0
        assert row["noisy_rest_position_error_m"] >= 0.0
        # Success implies landing where planned (the judgement's tolerances).
        if row["success"]:
            assert row["rest_position_error_m"] <= 0.08 and row["rest_yaw_error_rad"] <= 0.15
    for ref in results["reference"].values():
        assert ref["rest_position_error_m"] is not None


def test_text_shows_the_landing_figures(results: dict) -> None:
    text = format_sim(results)
    assert "rest pose      position error median" in text
    assert "lift-off velocity error median" in text
    assert "core_1" in text and "forward" in text
