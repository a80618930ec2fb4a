"""Single jumps of ``bench robustness`` against their planned J_FA margin: which jumps count,
which bin they fall in, the intervals, the trend, and the summary of a folder from its file.

Trial lines are written by hand in the shape `run_trial` writes them, so no plan or
simulation runs (tests/test_execute.py runs the real thing).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import omnijump.bench.robustness as rb
from omnijump.bench.margin import (
    MARGIN_EDGES_SIGMA,
    JumpOutcome,
    attempted_jumps,
    by_margin,
    format_margin,
    plot_margin,
    wilson_interval,
)
from omnijump.bench.robustness import (
    RobustnessConfig,
    bench_robustness,
    format_robustness,
    summarise,
    summarise_folder,
)
from omnijump.cli.main import main
from omnijump.errors import InvalidInputError

CFG = RobustnessConfig(("a.yaml",), trials=8, methods=("pia", "random-feasible"))


def _row(
    method: str, trial: int, gammas: list[float] | None, oks: list[bool] | None
) -> dict[str, Any]:
    """A trial line as `run_trial` writes it: ``oks`` are the jumps it attempted, in order
    (None: the method had no plan)."""
    row: dict[str, Any] = {"scene": "a", "scene_index": 0, "method": method, "trial": trial}
    if oks is None or gammas is None:
        return row | {"success": False, "failure_reason": "no plan: stub", "jumps": 0,
                      "jumps_ok": 0, "wall_time_s": 0.0}  # fmt: skip
    success = all(oks) and len(oks) == len(gammas)
    return row | {
        "success": success,
        "failure_reason": None if success else "jump 1: the robot fell",
        "jumps": len(gammas),
        "jumps_ok": sum(oks),
        "gamma_sigma": gammas,
        "details": [{"index": k, "ok": ok, "failure_reason": None} for k, ok in enumerate(oks)],
        "wall_time_s": 0.1,
    }


def _bin(m: dict[str, Any], label: str) -> dict[str, Any]:
    (b,) = [b for b in m["bins"] if b["label"] == label]
    return b


def test_jumps_after_a_failed_one_were_not_attempted_and_do_not_count() -> None:
    rows = [
        _row("pia", 0, [0.3, 1.2], [True, False]),  # both tried, the second fell
        _row("pia", 1, [-0.2, 2.5, 3.4], [False]),  # fast mode stopped at the first
        _row("pia", 2, None, None),  # no plan: no jump tried
    ]
    m = by_margin(rows)
    assert (m["jumps"], m["landed"], m["jumps_without_margin"]) == (3, 1, 0)
    got = {b["label"]: (b["landed"], b["jumps"]) for b in m["bins"] if not b["empty"]}
    assert got == {"<0": (0, 1), "0-0.5": (1, 1), "1-1.5": (0, 1)}
    assert _bin(m, "2-3")["empty"] and _bin(m, ">=3")["empty"]  # never attempted
    assert m["unit"] == "attempted jump" and m["margin_field"] == "gamma_sigma"


def test_a_full_mode_walk_failure_leaves_the_later_jump_unattempted() -> None:
    # Full mode: jump 1 landed, then the walk to jump 2 fell, so only jump 1 has a report.
    row = _row("pia", 0, [0.7, 0.7], [True]) | {"failure_reason": "walk 3: the robot fell"}
    assert attempted_jumps(row) == ([JumpOutcome(0.7, True)], 0)


def test_bin_edges_are_closed_below_and_empty_bins_say_so() -> None:
    gammas = [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, -1e-4]
    rows = [_row("random-feasible", t, [g], [True]) for t, g in enumerate(gammas)]
    m = by_margin(rows)
    assert [b["jumps"] for b in m["bins"]] == [1, 1, 1, 1, 1, 1, 1]
    assert m["edges_sigma"] == list(MARGIN_EDGES_SIGMA)
    assert [b["label"] for b in m["bins"]] == ["<0", "0-0.5", "0.5-1", "1-1.5", "1.5-2",
                                               "2-3", ">=3"]  # fmt: skip
    assert m["bins"][0]["lo_sigma"] is None and m["bins"][-1]["hi_sigma"] is None
    none = by_margin([])
    assert all(b["empty"] and b["rate"] is None and b["ci95"] is None for b in none["bins"])
    assert none["trend"]["kendall_tau_b"] is None and none["trend"]["note"]
    json.dumps(none, allow_nan=False)  # plain JSON: no infinity, no NaN
    with pytest.raises(InvalidInputError, match="edges"):
        by_margin([], edges=(1.0, 0.5))


def test_rates_and_wilson_intervals_per_bin() -> None:
    # 0-0.5: 3 of 10 landed; 1-1.5: 19 of 20.
    rows = [_row("pia", t, [0.25], [t < 3]) for t in range(10)]
    rows += [_row("pia", 10 + t, [1.25], [t != 0]) for t in range(20)]
    m = by_margin(rows)
    low, high = _bin(m, "0-0.5"), _bin(m, "1-1.5")
    assert (low["landed"], low["jumps"], low["rate"]) == (3, 10, 0.3)
    assert (high["landed"], high["jumps"], high["rate"]) == (19, 20, 0.95)
    assert low["ci95"] == pytest.approx(wilson_interval(3, 10), abs=1e-4)
    assert high["ci95"] == pytest.approx(wilson_interval(19, 20), abs=1e-4)
    assert low["ci95"][0] < 0.3 < low["ci95"][1]
    t = m["trend"]
    assert t["rates_non_decreasing"] and t["non_decreasing_within_ci"]
    assert t["significant_drops"] == []
    assert t["kendall_tau_b"] > 0 and t["p_value"] < 0.01


def test_the_trend_reports_a_fall_that_the_intervals_show() -> None:
    rows = [_row("pia", t, [0.25], [True]) for t in range(30)]
    rows += [_row("pia", 30 + t, [2.5], [False]) for t in range(30)]
    t = by_margin(rows)["trend"]
    assert t["kendall_tau_b"] == pytest.approx(-1.0)  # margin and outcome perfectly opposed
    assert t["p_value"] > 0.99  # one-sided: no sign of success rising
    assert t["rates_non_decreasing"] is False and t["non_decreasing_within_ci"] is False
    assert t["significant_drops"] == [["0-0.5", "2-3"]]
    # A small dip inside the intervals is not a fall the data show.
    rows = [_row("pia", t, [0.25], [t != 0]) for t in range(10)]
    rows += [_row("pia", 10 + t, [2.5], [t > 1]) for t in range(10)]
    t = by_margin(rows)["trend"]
    assert t["rates_non_decreasing"] is False and t["non_decreasing_within_ci"] is True
    assert by_margin(rows[:10])["trend"]["rates_non_decreasing"] is None  # one bin: no order


def test_tau_b_agrees_with_a_count_by_hand() -> None:
    margins, landed = [0.2, 0.2, 0.8, 1.7, 1.7, 2.4], [False, True, False, True, True, True]
    rows = [
        _row("pia", t, [g], [ok]) for t, (g, ok) in enumerate(zip(margins, landed, strict=True))
    ]
    x, y = np.array(margins), np.array(landed, dtype=float)
    sx, sy = np.sign(x[:, None] - x[None, :]), np.sign(y[:, None] - y[None, :])
    concordant = float(np.sum(np.triu(sx * sy, 1)))
    n0 = len(x) * (len(x) - 1) / 2
    ties_x, ties_y = float(np.sum(np.triu(sx == 0, 1))), float(np.sum(np.triu(sy == 0, 1)))
    tau_b = concordant / math.sqrt((n0 - ties_x) * (n0 - ties_y))
    assert by_margin(rows)["trend"]["kendall_tau_b"] == pytest.approx(tau_b, abs=1e-4)


def test_malformed_reports_and_missing_margins_are_counted_apart() -> None:
    row = _row("pia", 0, [0.7, 0.9], [True, False])
    row["details"] += [{"index": 0, "ok": False}, "junk", {"index": True, "ok": True}]
    row["gamma_sigma"] = [0.7, None]  # jump 2's margin unreadable
    outcomes, unusable = attempted_jumps(row)
    assert outcomes == [JumpOutcome(0.7, True)] and unusable == 4
    no_margins = _row("pia", 1, [0.7], [True])
    del no_margins["gamma_sigma"]
    m = by_margin([row, no_margins])
    assert (m["jumps"], m["jumps_without_margin"]) == (1, 5)
    assert "5 without a margin" in format_margin(m)[0]


def test_the_text_names_the_margin_and_marks_empty_bins() -> None:
    rows = [_row("pia", t, [1.25], [t > 0]) for t in range(4)]
    rows += [_row("pia", 4 + t, [-0.3], [False]) for t in range(4)]
    text = format_robustness(summarise(CFG, rows))
    assert "single jumps by margin (gamma_sigma" in text and "8 attempted, 3 landed" in text
    assert "   3/4  " in text and "   0/4  " in text
    assert text.count("empty") == 5
    assert "Kendall tau-b +" in text
    old = summarise(CFG, rows)
    del old["by_margin"]  # a summary saved before the table existed still formats
    assert "by margin" not in format_robustness(old)


def test_the_plot_is_written_with_and_without_jumps(tmp_path: Path) -> None:
    rows = [_row("pia", t, [0.25 + 0.5 * t], [t % 3 > 0]) for t in range(8)]
    for name, m in (("some.png", by_margin(rows)), ("none.png", by_margin([]))):
        path = plot_margin(m, tmp_path / name)
        assert path == (tmp_path / name).resolve()
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------- a folder's summary
def _folder(tmp_path: Path, rows: list[dict[str, Any]], cfg: RobustnessConfig = CFG) -> Path:
    out = tmp_path / "rb"
    out.mkdir()
    lines = [json.dumps({"config": json.loads(json.dumps(asdict(cfg))), "extra": 1})]
    (out / "results.jsonl").write_text("\n".join(lines + [json.dumps(r) for r in rows]) + "\n")
    return out


ROWS = [
    _row("pia", 0, [0.3, 1.2], [True, False]),
    _row("pia", 1, [0.3, 1.2], [True, True]),
    _row("random-feasible", 0, [0.05], [False]),
    _row("random-feasible", 1, None, None),
]


def test_a_folder_summarises_from_its_file_alone(tmp_path: Path) -> None:
    out = _folder(tmp_path, ROWS)
    with (out / "results.jsonl").open("a") as f:
        f.write(json.dumps(ROWS[0]) + "\n" + '{"trial": 1}\n' + json.dumps(ROWS[1])[:20])
    r = summarise_folder(out)
    assert r == summarise(CFG, ROWS)  # duplicate, foreign and cut lines dropped
    assert r["by_margin"]["jumps"] == 5 and r["by_margin"]["landed"] == 3


def test_a_folder_gives_the_summary_of_the_run_that_wrote_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(rb.Planner, "scene_name", lambda self, s: f"scene{s}")
    monkeypatch.setattr(rb.Planner, "plan", lambda self, s, m, ps: (None, "stub"))
    cfg = RobustnessConfig(("a.yaml", "b.yaml"), trials=3, methods=("pia", "frontal"))
    run = bench_robustness(cfg, tmp_path / "rb", workers=1, progress=False)
    again = summarise_folder(tmp_path / "rb")
    assert again == {k: v for k, v in run.items() if k not in ("wall_time_s", "machine")}
    assert again["by_margin"]["jumps"] == 0  # no plan: no jump attempted


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (None, "a folder holding a results.jsonl"),
        ("", "first line holds a run's settings"),
        ("not json\n", "first line holds a run's settings"),
        ('{"config": {"trials": 3}}\n', "first line holds a run's settings"),
        ('{"config": {"scenes": ["a"], "trials": 0}}\n', "first line holds a run's settings"),
        (json.dumps({"config": json.loads(json.dumps(asdict(CFG)))}) + "\n", "at least one"),
    ],
)
def test_a_folder_without_trials_is_refused(tmp_path: Path, content: str | None, why: str) -> None:
    out = tmp_path / "rb"
    out.mkdir()
    if content is not None:
        (out / "results.jsonl").write_text(content)
    with pytest.raises(InvalidInputError, match="out") as exc:
        summarise_folder(out)
    assert why in str(exc.value)
    with pytest.raises(InvalidInputError, match="out"):
        summarise_folder(tmp_path / "missing")


def test_the_cli_summarises_a_folder_without_running_a_trial(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def no_trial(*args: Any) -> None:
        raise AssertionError("a trial ran")

    monkeypatch.setattr(rb, "run_trial", no_trial)
    monkeypatch.setattr(rb.Planner, "plan", no_trial)
    out = _folder(tmp_path, ROWS)
    before = (out / "results.jsonl").read_text()
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "robustness", "--out", str(out), "--summarise-only", "--trials", "3",
              "--json"])  # fmt: skip
    assert exit_.value.code == 0
    printed = capsys.readouterr().out
    r = json.loads(printed.strip().splitlines()[-1])
    assert r["by_margin"] == summarise(CFG, ROWS)["by_margin"]  # the folder's 8 trials
    assert r["trials"] == 8 and "single jumps by margin" in printed
    for name in ("margin.png", "robustness.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert (out / "results.jsonl").read_text() == before
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "robustness", "--out", str(empty), "--summarise-only"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("omnijump: error: --out: expected a folder holding a results.jsonl")
    assert not (empty / "margin.png").exists()


# ---------------------------------------------------------------------- what the margin is
def test_every_method_records_the_j_fa_signed_distance_of_its_jump() -> None:
    """The table pools methods on ``gamma_sigma``: for each it must be J_FA's signed distance
    at the chosen jump (the least of all parts, the classifier's included), not the margin
    of whatever set the method searched (J_T for terrain-centre, a restricted box)."""
    from omnijump.robust import JumpSelector, crossing_on_edge
    from omnijump.robust.select import SELECTION_METHODS
    from omnijump.terrain.heightmap import rasterize_scene
    from omnijump.terrain.scene_file import load_scene
    from omnijump.terrain.segment import segment

    scene = Path(__file__).resolve().parents[1] / "scenes" / "lateral-jump.yaml"
    terrain = segment(rasterize_scene(load_scene(scene)))
    edge = next(
        k for k, e in enumerate(terrain.edges)
        if e.to_surface is not None and e.height_diff_m > 0 and e.normal_world[1] > 0.99
    )  # fmt: skip
    selector = JumpSelector()
    crossing = crossing_on_edge(terrain, edge, (1.1, 0.14))
    fa = selector.feasible_set(terrain, crossing)
    assert fa is not None
    found = {}
    for method in SELECTION_METHODS:
        s = selector.select(terrain, crossing, method, seed=3)
        if s.params is None:
            assert s.gamma_sigma == -math.inf
            continue
        p = s.params
        parts = fa.parts(np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]]))
        assert {"physical", "takeoff", "landing", "sweep", "flight", "box"} <= set(parts)
        assert s.gamma_sigma == pytest.approx(min(float(v[0]) for v in parts.values()), abs=1e-9)
        found[method] = s.gamma_sigma
    assert set(found) >= {"pia", "random-feasible", "terrain-centre", "frontal"}
    # The PIA is the point of J_FA furthest inside: no method's jump has a larger margin
    # (within the search's proven tolerance), the centre of J_T included.
    assert found["pia"] > 0
    for method, gamma in found.items():
        assert gamma <= found["pia"] + selector.tolerance_sigma + 1e-9, method
