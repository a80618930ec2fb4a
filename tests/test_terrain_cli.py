"""``omnijump terrain ...`` and ``bench terrain`` as a user runs them.

Two cases run the real command in a new process (the JSON last line, a bad file's one-line
error); the rest call the same ``main`` in this process, since each new process spends
seconds importing scikit-learn, shapely and matplotlib.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from tests.test_cli import assert_user_error, run_cli

from omnijump.cli.main import main

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _run_here(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(list(args))
    captured = capsys.readouterr()
    return int(info.value.code or 0), captured.out, captured.err


def test_segment_json_follows_the_issue_schema() -> None:
    result = run_cli(
        "terrain", "segment", str(SCENES / "two-jumps.yaml"), "--json", "--fit-sigmoids"
    )
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    heights = sorted(round(s["height_m"], 3) for s in out["surfaces"])
    assert heights == [0.0, 0.25, 0.5]
    for s in out["surfaces"]:
        assert {"id", "height_m", "area_m2", "polygon"} <= set(s)
        assert all(len(v) == 2 for v in s["polygon"]) and len(s["polygon"]) >= 4
    ids = {s["id"] for s in out["surfaces"]}
    assert out["edges"]
    for e in out["edges"]:
        assert {"from_surface", "to_surface", "height_diff_m", "endpoints"} <= set(e)
        assert e["from_surface"] in ids and (e["to_surface"] is None or e["to_surface"] in ids)
        assert np.shape(e["endpoints"]) == (2, 2)
        if e["jumpable"]:
            assert e["sigmoid"]["a_m"] == pytest.approx(e["height_diff_m"], abs=0.01)
    assert out["check"]["ok"] is True
    assert "surface  1" in result.stdout


def test_show_writes_a_picture(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "terrain.png"
    code, stdout, _ = _run_here(
        capsys, "terrain", "show", str(SCENES / "rotational-jump.yaml"), "--out", str(out)
    )
    assert code == 0 and "wrote" in stdout
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape[1] > 800 and image.std() > 20


def test_scan_then_segment_the_cloud_and_its_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cloud = tmp_path / "cloud.ply"
    code, stdout, _ = _run_here(
        capsys,
        "terrain",
        "scan",
        str(SCENES / "rotated-platform.yaml"),
        "--out",
        str(cloud),
        "--json",
    )
    assert code == 0
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["points"] > 100_000 and cloud.is_file()
    hmap = tmp_path / "map.npz"
    code, stdout, _ = _run_here(capsys, "terrain", "map", str(cloud), "--out", str(hmap))
    assert code == 0 and "line_of_sight" in stdout
    code, stdout, _ = _run_here(capsys, "terrain", "segment", str(hmap), "--json")
    assert code == 0
    out = json.loads(stdout.strip().splitlines()[-1])
    heights = sorted(s["height_m"] for s in out["surfaces"])
    assert heights[0] == pytest.approx(0.0, abs=0.01) and heights[-1] == pytest.approx(
        0.18, abs=0.01
    )
    assert any(
        e["jumpable"] and e["height_diff_m"] == pytest.approx(0.18, abs=0.015) for e in out["edges"]
    )


def test_bench_terrain_reports_time_and_accuracy(capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, _ = _run_here(capsys, "bench", "terrain", "--repeats", "3", "--json")
    assert code == 0
    r = json.loads(stdout.strip().splitlines()[-1])
    assert r["cells"] == 90000 and r["segment_median_s"] > 0
    assert r["accuracy"]["min_iou"] >= 0.95 and r["accuracy"]["check_ok"]
    assert r["machine"]["cores"] >= 1


def _bad_scene(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    ("make_args", "words"),
    [
        (lambda d: ("terrain", "segment", str(d / "missing.yaml")), ("missing.yaml", "not found")),
        (lambda d: ("terrain", "segment", str(d / "map.tif")), ("map.tif", ".npz")),
        (
            lambda d: (
                "terrain",
                "segment",
                _bad_scene(d, "omnijump_scene: 1\nboxes: []\nstart: {x_m: 0}\n"),
            ),
            ("start.y_m", "required"),
        ),
        (
            lambda d: ("terrain", "segment", _bad_scene(d, "omnijump_scene: 7\n")),
            ("omnijump_scene", "version"),
        ),
        (
            lambda d: ("terrain", "segment", str(SCENES / "staircase.yaml"), "--resolution", "0"),
            ("--resolution",),
        ),
        (
            lambda d: ("terrain", "show", str(SCENES / "staircase.yaml"), "--out", "x.jpg"),
            ("--out", ".png"),
        ),
        (
            lambda d: ("terrain", "scan", str(SCENES / "staircase.yaml"), "--out", "x.xyz"),
            ("--out", ".ply"),
        ),
        (
            lambda d: ("terrain", "map", str(SCENES / "staircase.yaml"), "--out", "x.npy"),
            ("--out", ".npz"),
        ),
        (lambda d: ("bench", "terrain", "--repeats", "1"), ("--repeats",)),
    ],
)
def test_terrain_user_errors_are_clear(  # type: ignore[no-untyped-def]
    make_args,
    words: tuple[str, ...],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = _run_here(capsys, *make_args(tmp_path))
    assert code == 2
    assert err.startswith("omnijump: error: ") and len(err.strip().splitlines()) == 1
    for word in words:
        assert word in err


def test_a_bad_scene_file_is_one_line_from_the_real_command(tmp_path: Path) -> None:
    bad = _bad_scene(
        tmp_path,
        "omnijump_scene: 1\nboxes: [{center_m: [0, 0], size_m: [1, 1, 1]}]\n"
        "start: {x_m: 0, y_m: 0}\n",
    )
    assert_user_error(run_cli("terrain", "segment", bad), "boxes[0].center_m", "3 numbers")
