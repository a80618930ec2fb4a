"""``bench executable``: the share of J_T the classifier rejects, counted again another way.

The benchmark reads J_T and J_P off the grids' stored values at the field's grid points; the
tests count the same points through the PIA's own evaluation (`FeasibleActionSet.value`,
compiled interpolation of every part) and the classifier slice's interpolation, and compare.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.bench.executable import (
    MAX_SAMPLES,
    SIGN_TOLERANCE_SIGMA,
    bench_executable,
    draw_jumps,
    format_executable,
    grid_points,
    jump_crossings,
    measure_crossing,
)
from omnijump.errors import InvalidInputError
from omnijump.plan import terrain_of
from omnijump.robust import FeasibleActionSet, JumpSelector
from omnijump.terrain import load_scene

# A platform 0.20 m high, and a wall 0.40 m behind its west side: one crossing in a
# corridor, three in the open.
SCENE = """\
omnijump_scene: 1
name: small-crossing
bounds_m: {x: [-0.5, 2.5], y: [-1.2, 1.2]}
boxes:
  - center_m: [1.0, 0.0, 0.10]
    size_m: [1.0, 0.8, 0.20]
  - center_m: [0.0, 0.0, 0.30]
    size_m: [0.2, 2.4, 0.60]
start: {x_m: 0.3, y_m: 0.0, yaw_rad: 1.5708}
goal: {x_m: 1.0, y_m: 0.0}
"""


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("executable") / "small.yaml"
    path.write_text(SCENE)
    return path


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector()


@pytest.fixture(scope="module")
def result(scene_file: Path) -> dict[str, Any]:
    return bench_executable([scene_file], samples=0, progress=False)


def _independent_counts(fa: FeasibleActionSet) -> dict[str, tuple[int, int]]:
    """J_T, J_P and J_FA cells by interpolating each part (`FeasibleActionSet.parts`) at
    every grid point, slab by slab along d_i: (surely inside, possibly inside). At a grid
    point the interpolation weights may round off 0 and 1, so a value 0 there may come out
    a hair below or above."""
    assert fa.physical is not None
    per_slab = int(np.prod([a.n for a in fa.axes[1:]]))
    totals = {"jt": [0, 0], "jp": [0, 0], "fa": [0, 0]}
    for i in range(fa.axes[0].n):
        x = grid_points(fa.axes, np.arange(i * per_slab, (i + 1) * per_slab))
        parts = fa.parts(x)
        assert np.all(parts.pop("box") >= -SIGN_TOLERANCE_SIGMA)  # the grid spans the box
        jp = parts.pop("physical")
        jt = np.min(np.stack(list(parts.values())), axis=0)
        for key, values in (("jt", jt), ("jp", jp), ("fa", np.minimum(jt, jp))):
            totals[key][0] += int(np.sum(values > SIGN_TOLERANCE_SIGMA))
            totals[key][1] += int(np.sum(values >= -SIGN_TOLERANCE_SIGMA))
    return {k: (v[0], v[1]) for k, v in totals.items()}


def test_the_crossings_are_the_midpoints_of_the_edges_the_planner_could_jump(
    scene_file: Path, selector: JumpSelector
) -> None:
    terrain = terrain_of(load_scene(scene_file))
    crossings = jump_crossings(terrain, selector.h_range_m)
    # The platform's four sides, up onto it and down off it (the shipped classifier judges
    # jumps down); the 0.60 m wall is too tall to jump onto and too deep to jump down from.
    assert len(crossings) == 8
    for c in crossings:
        assert c.at == 0.5
        assert abs(c.h_obs_m) == pytest.approx(0.20, abs=1e-6)
        assert np.sign(terrain.edges[c.edge_index].height_diff_m) == np.sign(c.h_obs_m)
    assert sum(c.h_obs_m > 0 for c in crossings) == 4


def test_shares_equal_an_independent_count_on_the_grid(
    scene_file: Path, selector: JumpSelector, result: dict[str, Any]
) -> None:
    terrain = terrain_of(load_scene(scene_file))
    rows = {c["edge"]: c for c in result["crossings"]}
    assert len(rows) == 8
    for crossing in jump_crossings(terrain, selector.h_range_m):
        row = rows[crossing.edge_index]
        fa = selector.feasible_set(terrain, crossing)
        assert fa is not None
        counts = _independent_counts(fa)
        for key in ("jt", "jp", "fa"):
            surely, possibly = counts[key]
            assert surely <= row[f"{key}_cells"] <= possibly, (key, row, counts)
        # J_T's terms have no ties on this scene: the count is exact. The field's 0.1 sigma
        # steps leave a few % of J_P's points at exactly 0, counted inside (the PIA's >= 0).
        assert counts["jt"][0] == counts["jt"][1]
        assert counts["jp"][1] - counts["jp"][0] <= 0.05 * counts["jp"][1]
        assert counts["fa"][1] - counts["fa"][0] >= row["fa_boundary_cells"] > 0
        assert row["grid_cells"] == int(np.prod([a.n for a in fa.axes]))
        assert row["jt_rejected_cells"] == row["jt_cells"] - row["fa_cells"]
        assert 0.0 <= row["jt_rejected_share"] <= 1.0
        assert row["jt_rejected_share"] == pytest.approx(
            row["jt_rejected_cells"] / row["jt_cells"], abs=1e-5
        )
        assert row["sign_mismatches"] == 0
    # Pooled by volume: every crossing's cells are the same size.
    jt = sum(c["jt_cells"] for c in rows.values())
    rejected = sum(c["jt_rejected_cells"] for c in rows.values())
    assert result["pooled"]["jt_cells"] == jt
    assert result["pooled"]["jt_rejected_share"] == pytest.approx(rejected / jt, abs=1e-5)
    volume = jt * result["grid"]["cell_volume_m2rad2"]
    assert result["pooled"]["jt_volume_m2rad2"] == pytest.approx(volume, rel=1e-6)
    assert result["problems"] == []


def test_the_terrain_centre_verdict_is_the_classifier_field_at_that_jump(
    scene_file: Path, selector: JumpSelector, result: dict[str, Any]
) -> None:
    terrain = terrain_of(load_scene(scene_file))
    rows = {c["edge"]: c for c in result["crossings"]}
    verdicts = []
    for crossing in jump_crossings(terrain, selector.h_range_m):
        sel = selector.select(terrain, crossing, "terrain-centre")
        assert sel.params is not None and sel.feasible_set is not None
        p = sel.params
        x = np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]])
        assert sel.feasible_set.physical is not None
        field_sigma = float(sel.feasible_set.physical(x)[0])
        row = rows[crossing.edge_index]
        assert row["terrain_centre_rejected"] == (field_sigma < 0)
        assert row["terrain_centre_terrain_sigma"] >= 0  # the PIA of J_T lies in J_T
        # In J_T, so outside J_FA exactly when the classifier rejects it.
        assert (sel.gamma_sigma < 0) == row["terrain_centre_rejected"]
        verdicts.append(row["terrain_centre_rejected"])
    assert result["pooled"]["terrain_centre_rejected"] == sum(verdicts)


def test_drawn_jumps_belong_to_their_set(scene_file: Path, selector: JumpSelector) -> None:
    terrain = terrain_of(load_scene(scene_file))
    crossings = jump_crossings(terrain, selector.h_range_m)
    measured = [measure_crossing(selector, terrain, c, "small") for c in crossings]
    sets = [selector.feasible_set(terrain, c) for c in crossings]
    for group, inside_fa in (("rejected", False), ("accepted", True)):
        draws = draw_jumps(measured, group, 25, np.random.default_rng(3), selector.axes)
        assert len(draws) == 25
        assert len({(c, p) for c, p in draws}) == 25  # without replacement
        for c, p in draws:
            fa = sets[c]
            assert fa is not None and p.h_obs_m == fa.h_obs_m
            x = np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]])
            jt_only = FeasibleActionSet(
                fa.axes, fa.h_obs_m, None, fa.terrain, fa.box_lo, fa.box_hi, fa.noise
            )
            assert jt_only.value(x)[0] >= -SIGN_TOLERANCE_SIGMA
            value = fa.value(x)[0]
            assert (value >= 0) == inside_fa or abs(value) <= SIGN_TOLERANCE_SIGMA
    # More asked than there are: all of them, once each.
    few = [measure_crossing(selector, terrain, crossings[0], "small")]
    n = len(few[0].rejected)
    assert len(draw_jumps(few, "rejected", n + 10, np.random.default_rng(0), selector.axes)) == n


def test_the_text_names_every_crossing_and_the_pooled_share(result: dict[str, Any]) -> None:
    text = format_executable(result)
    assert text.count("small-crossing") == 8
    assert f"{result['pooled']['jt_rejected_share'] * 100:.1f} % of J_T's volume" in text
    assert "SELF-CHECK" not in text


def test_bad_input_is_refused_naming_the_field(scene_file: Path) -> None:
    with pytest.raises(InvalidInputError) as e:
        bench_executable([], samples=0, progress=False)
    assert e.value.field == "scenes"
    with pytest.raises(InvalidInputError) as e:
        bench_executable([scene_file.parent / "none.yaml"], samples=0, progress=False)
    assert e.value.field == "scenes"
    for samples in (-1, MAX_SAMPLES + 1, 2.5, True):
        with pytest.raises(InvalidInputError) as e:
            bench_executable([scene_file], samples=samples, progress=False)
        assert e.value.field == "samples"
    with pytest.raises(InvalidInputError) as e:
        bench_executable([scene_file], samples=0, seed=-1, progress=False)
    assert e.value.field == "seed"
    with pytest.raises(InvalidInputError) as e:
        bench_executable([scene_file], 0, 0, scene_file.parent / "none.npz", progress=False)
    assert e.value.field == "field"


def test_cli_refuses_bad_input_with_the_flag(scene_file: Path, tmp_path: Path) -> None:
    base = ("bench", "executable", "--scenes", str(scene_file))
    assert_user_error(run_cli(*base, "--samples", "-1"), "--samples", "-1")
    assert_user_error(run_cli(*base, "--seed", "-3"), "--seed")
    assert_user_error(run_cli(*base, "--field", str(tmp_path / "none.npz")), "--field")
    missing = str(tmp_path / "none.yaml")
    assert_user_error(run_cli("bench", "executable", "--scenes", missing), "--scenes", missing)
    bad = tmp_path / "bad.yaml"
    bad.write_text("omnijump_scene: 1\nboxes: 3\n")
    assert_user_error(run_cli("bench", "executable", "--scenes", str(bad)), "bad.yaml")


def test_cli_prints_the_table_and_one_json_object(scene_file: Path) -> None:
    run = run_cli("bench", "executable", "--scenes", str(scene_file), "--samples", "0", "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert {"scene", "edge", "h_obs_m", "jt_cells", "jt_rejected_share"} <= set(out["crossings"][0])
    assert "terrain_centre_rejected" in out["crossings"][0]
    assert out["sim_check"] is None and out["problems"] == []
    assert "pooled over 8 crossings" in run.stdout


@pytest.mark.slow
def test_the_simulation_check_labels_the_drawn_jumps(scene_file: Path) -> None:
    """Two solves and simulations (the first solve may compile the optimiser: minutes)."""
    r = bench_executable([scene_file], samples=1, seed=0, progress=False)
    sim = r["sim_check"]
    for group in ("rejected", "accepted"):
        s = sim[group]
        assert s["jumps"] == 1 and s["land"] + s["fail"] == 1
        assert s["land"] <= s["optimal"] <= 1
        (row,) = sim["jumps"][group]
        assert row["success"] == (row["failure_kind"] == "none")
        assert row["scene"] == "small-crossing"
    assert r["problems"] == []
