"""``bench robustness`` as a long job: one run per folder, resumes that count each trial once,
and a refused run that leaves nothing behind.

The planner is stubbed here (every method "has no plan", so a trial takes no time): what is
tested is the bookkeeping of the results file, not the robot (tests/test_execute.py runs it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tests.test_cli import assert_user_error, run_cli

import omnijump.bench.robustness as rb
from omnijump.bench.robustness import MAX_TRIALS, RobustnessConfig, bench_robustness
from omnijump.errors import InvalidInputError
from omnijump.jobs import FolderBusyError, lock_folder

COURSE = Path(__file__).parent.parent / "src" / "omnijump" / "data" / "demo_course.yaml"
CFG = RobustnessConfig(("a.yaml", "b.yaml"), trials=4, methods=("pia", "sagittal"))


@pytest.fixture(autouse=True)
def no_planner(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rb.Planner, "scene_name", lambda self, s: f"scene{s}")
    monkeypatch.setattr(rb.Planner, "plan", lambda self, s, m, ps: (None, "stub"))


def _run(out: Path, cfg: RobustnessConfig = CFG, workers: int = 1) -> dict[str, Any]:
    return bench_robustness(cfg, out, workers=workers, progress=False)


def _trials(r: dict[str, Any]) -> dict[str, int]:
    return {m: v["trials"] for m, v in r["per_method"].items()}


def _lines(out: Path) -> list[str]:
    return (out / "results.jsonl").read_text().splitlines()


def test_a_resume_counts_each_trial_once(tmp_path: Path) -> None:
    out = tmp_path / "rb"
    first = _run(out)
    assert _trials(first) == {"pia": 8, "sagittal": 8}  # 2 scenes x 4 trials
    header, *rows = _lines(out)
    # Two runs that both wrote the file, then a kill in mid-line, and a stray line.
    (out / "results.jsonl").write_text(
        "\n".join([header, *rows, *rows, "not json", '{"trial": 1}', rows[0][:17]])
    )
    again = _run(out)
    assert _trials(again) == _trials(first)
    assert again["per_method"] == first["per_method"]
    assert sorted(_lines(out)[1:]) == sorted(rows)  # each trial once, the rest dropped


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    picks=st.lists(st.integers(0, 15), max_size=30),
    junk=st.lists(
        st.text(max_size=40) | st.sampled_from(["{}", "[]", "null", "1e999"]), max_size=5
    ),
    cut=st.integers(0, 200),
)
def test_any_mix_of_kept_duplicate_and_cut_lines_resumes_to_exact_counts(
    tmp_path_factory: pytest.TempPathFactory, picks: list[int], junk: list[str], cut: int
) -> None:
    out = tmp_path_factory.mktemp("rb")
    _run(out)
    header, *rows = _lines(out)
    kept = [rows[i] for i in picks] + junk + ([rows[0][:cut]] if picks else [])
    (out / "results.jsonl").write_text("\n".join([header, *kept]))
    assert _trials(_run(out)) == {"pia": 8, "sagittal": 8}
    assert len(_lines(out)) == 1 + 16


def test_a_second_run_on_a_busy_folder_is_refused_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "rb"
    _run(out)
    before = _lines(out)
    with lock_folder(out), pytest.raises(FolderBusyError, match="another process"):
        _run(out)
    assert _lines(out) == before


def test_workers_give_the_results_of_one_process(tmp_path: Path) -> None:
    one, two = _run(tmp_path / "one"), _run(tmp_path / "two", workers=2)
    assert one["per_method"] == two["per_method"] and one["per_scene"] == two["per_scene"]
    assert len(_lines(tmp_path / "two")) == 1 + 16


def test_a_folder_with_no_trial_yet_takes_other_settings(tmp_path: Path) -> None:
    out = tmp_path / "rb"
    out.mkdir()
    (out / "results.jsonl").write_text(json.dumps({"config": {"trials": 9}}) + "\n")
    assert _trials(_run(out)) == {"pia": 8, "sagittal": 8}
    with pytest.raises(InvalidInputError, match="out"):  # it holds trials now
        _run(out, RobustnessConfig(CFG.scenes, trials=3, methods=CFG.methods))


def test_a_bad_scene_is_refused_before_the_folder_exists(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.undo()  # the real planner loads the scenes
    bad = tmp_path / "bad.yaml"
    bad.write_text("omnijump_scene: 1\nname: [unclosed\n")
    out = tmp_path / "rb"
    args = ("bench", "robustness", "--trials", "1", "--workers", "1", "--out", str(out))
    assert_user_error(run_cli(*args, "--scenes", str(COURSE), str(bad)), "bad.yaml")
    assert not out.exists()
    assert_user_error(run_cli(*args, "--trials", str(MAX_TRIALS + 1)), "--trials")
    assert not out.exists()


def test_friction_and_motor_noise_reach_each_jump_and_keep_the_displacements(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Fast mode: every jump of a trial meets the trial's one draw of friction and motors
    (as the full mode's run does), and the take-off displacements are the ones the same seed
    drew without them (the stream draws friction and motors after the poses)."""
    from types import SimpleNamespace

    from omnijump.sim import draw_perturbation

    class Jump:  # stands for a JumpSegment: the trial only passes it on
        gamma_sigma = 1.0

    calls: list[dict[str, Any]] = []

    class Executor:
        def execute_jump(self, seg: Any, offset: Any, **kw: Any) -> Any:
            calls.append({"offset": offset, **kw})
            return SimpleNamespace(ok=True, failure_reason=None, to_dict=dict)

    plan = SimpleNamespace(jumps=2, segments=[Jump(), Jump()])
    monkeypatch.setattr(rb, "JumpSegment", Jump)
    monkeypatch.setattr(rb, "plan_from_dict", lambda d: plan)
    monkeypatch.setattr(rb, "_executor", lambda path: Executor())
    drawn = {}
    for friction, motor in ((0.0, 0.0), (0.1, 0.05)):
        cfg = RobustnessConfig(("a.yaml",), trials=3, noise_friction_frac=friction,
                               noise_motor_frac=motor)  # fmt: skip
        calls.clear()
        row = rb.run_trial(cfg, 0, "pia", 2, "a", {"stub": True}, "")
        assert row["success"] and row["jumps_ok"] == 2
        draw = draw_perturbation(cfg.perturbation(2), 2, velocity=False)
        assert [c["friction_scale"] for c in calls] == [draw.friction_scale] * 2
        assert all(list(c["motor_scale"]) == list(draw.motor_scale) for c in calls)
        drawn[friction] = calls[:]
    assert [c["offset"] for c in drawn[0.0]] == [c["offset"] for c in drawn[0.1]]
    assert drawn[0.0][0]["friction_scale"] == 1.0 and drawn[0.1][0]["friction_scale"] != 1.0
    assert set(drawn[0.1][0]["motor_scale"]) != {1.0}


def test_runs_without_friction_and_motor_noise_keep_their_folders(tmp_path: Path) -> None:
    """A folder of a run made before friction and motor noise existed (its header names
    neither) resumes and summarises as before; a run that draws them is another run."""
    out = tmp_path / "rb"
    first = _run(out)
    header = json.loads(_lines(out)[0])["config"]
    assert "noise_friction_frac" not in header and "noise_motor_frac" not in header
    assert "friction_frac" not in first["noise"]
    assert rb.summarise_folder(out)["per_method"] == first["per_method"]
    noisy = RobustnessConfig(CFG.scenes, trials=CFG.trials, methods=CFG.methods,
                             noise_friction_frac=0.1, noise_motor_frac=0.05)  # fmt: skip
    with pytest.raises(InvalidInputError, match="out"):
        _run(out, noisy)
    r = _run(tmp_path / "noisy", noisy)
    assert r["noise"]["friction_frac"] == 0.1 and r["noise"]["motor_frac"] == 0.05
    assert "friction 10 % / motors 5 %" in rb.format_robustness(r)
    assert rb.summarise_folder(tmp_path / "noisy")["noise"] == r["noise"]


def test_friction_and_motor_noise_out_of_range_name_their_flags(tmp_path: Path) -> None:
    out = tmp_path / "rb"
    base = ("bench", "robustness", "--trials", "1", "--workers", "1", "--out", str(out))
    for flag in ("--noise-friction-frac", "--noise-motor-frac"):
        for bad in ("0.5", "-0.1", "nan"):
            assert_user_error(run_cli(*base, "--scenes", str(COURSE), flag, bad), flag)
    assert not out.exists()


def test_a_summary_of_a_run_still_going_lists_each_scene_once() -> None:
    """Trials are run scene by scene, method by method: midway, a scene has trials of some
    methods only, and its others are listed under the same (the scene file's) name."""
    cfg = RobustnessConfig(("x/first-file.yaml", "x/second.yaml"), trials=2,
                           methods=("pia", "frontal"))  # fmt: skip
    row = {"scene": "first scene", "scene_index": 0, "method": "pia", "success": True,
           "failure_reason": None}  # fmt: skip
    r = rb.summarise(cfg, [row | {"trial": 0}, row | {"trial": 1}])
    assert list(r["per_scene"]) == ["first scene", "second"]
    assert r["per_scene"]["first scene"]["frontal"]["trials"] == 0
    assert r["per_scene"]["first scene"]["pia"]["successes"] == 2
