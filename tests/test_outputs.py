"""Outputs: every path checked before the work (`check_output_path`), every file written
through a temporary renamed when complete (`atomic_write`): a full disk leaves the old file
and one error line naming it."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omnijump.cli.main import main
from omnijump.errors import InvalidInputError, OutputFileError
from omnijump.files import TMP_PREFIX, atomic_write, atomic_write_text, check_output_path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "two-jumps.yaml"
ROWS = ROOT / "src" / "omnijump" / "data" / "jump_dataset_seed0.parquet"
JUMP = ["jump", "--h-obs", "0.2", "--d-i", "0.3", "--psi-i", "0", "--d-f", "0.3", "--psi-f", "0"]


def _run_here(capsys: pytest.CaptureFixture[str], args: list[str]) -> tuple[int, str]:
    with pytest.raises(SystemExit) as info:
        main(args)
    return int(info.value.code or 0), capsys.readouterr().err


# ------------------------------------------------------------------ check_output_path


def test_check_output_path_refuses_what_cannot_be_written(tmp_path: Path) -> None:
    afile = tmp_path / "f.txt"
    afile.write_text("x")
    cases = [
        (afile / "x.json", {}, "f.txt is a file"),
        (afile / "deeper" / "x.json", {}, "f.txt is a file"),
        (tmp_path / "x.txt", {"suffixes": (".json",)}, "ending in .json"),
        (tmp_path / "x.JSON", {"suffixes": (".json",), "any_case": False}, "ending in .json"),
        (tmp_path, {"suffixes": ()}, "this is a folder"),
        (afile, {"folder": True}, "a folder (this is a file)"),
        (Path("/dev/null"), {}, "a regular file"),
        (afile, {"inputs": (str(afile),)}, "a file other than"),
        ("", {}, "a file or folder name"),
        (Path(""), {}, "this is a folder"),
    ]
    for path, kwargs, words in cases:
        with pytest.raises(InvalidInputError, match="out") as info:
            check_output_path(path, "out", **kwargs)  # type: ignore[arg-type]
        assert words in str(info.value), (path, str(info.value))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]  # nothing created


def test_check_output_path_accepts_and_creates_nothing(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper" / "x.PNG"
    assert check_output_path(out, "out", suffixes=(".png",)) == out
    assert not (tmp_path / "new").exists()
    assert check_output_path(tmp_path / "folder", "out", folder=True) == tmp_path / "folder"
    assert check_output_path(tmp_path, "out", folder=True) == tmp_path


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_check_output_path_refuses_a_read_only_folder(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "old.json").write_text("old")
    ro.chmod(0o555)
    try:
        for path, kwargs in (
            (ro / "x.json", {}),
            (ro / "sub" / "x.json", {}),
            (ro, {"folder": True}),
        ):
            with pytest.raises(InvalidInputError, match="writable"):
                check_output_path(path, "out", **kwargs)  # type: ignore[arg-type]
    finally:
        ro.chmod(0o755)
    (ro / "old.json").chmod(0o444)
    with pytest.raises(InvalidInputError, match="read-only"):
        check_output_path(ro / "old.json", "out")


@pytest.mark.skipif(os.access("/proc/sys", os.W_OK), reason="needs a read-only mount")
def test_check_output_path_refuses_a_read_only_mount() -> None:
    with pytest.raises(InvalidInputError, match="writable folder"):
        check_output_path("/proc/sys/x.json", "out")


SEGMENTS = st.sampled_from(["f.txt", "d", "new", "link", "dangling", ".", ".."])


@settings(max_examples=60, deadline=None)
@given(parts=st.lists(SEGMENTS, min_size=1, max_size=4), name=st.sampled_from(["x.json", "f.txt"]))
def test_a_path_the_check_accepts_can_be_written(
    tmp_path_factory: pytest.TempPathFactory, parts: list[str], name: str
) -> None:
    """Whatever the path (files on the way, links, ``..``): the check refuses it with an
    `InvalidInputError`, or an atomic write there succeeds."""
    base = tmp_path_factory.mktemp("paths")
    (base / "f.txt").write_text("old")
    (base / "d").mkdir()
    (base / "link").symlink_to(base / "d")
    (base / "dangling").symlink_to(base / "gone")
    path = base.joinpath(*parts, name)
    try:
        check_output_path(path, "out")
    except InvalidInputError:
        return
    atomic_write_text(path, "new")
    assert path.read_text() == "new"
    assert not list(base.rglob(f"{TMP_PREFIX}*"))


# ------------------------------------------------------------------ atomic_write


def test_a_write_through_a_symlink_keeps_the_link(tmp_path: Path) -> None:
    target = tmp_path / "runs" / "5.json"
    atomic_write_text(target, "old")
    link = tmp_path / "latest.json"
    link.symlink_to(target)
    atomic_write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"


def test_a_failed_write_is_an_output_file_error_naming_the_file(tmp_path: Path) -> None:
    out = atomic_write_text(tmp_path / "a.json", "old")

    def fail(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputFileError, match=r"a\.json: could not write \(No space left") as info:
        atomic_write(out, fail)
    assert isinstance(info.value, OSError) and info.value.errno == 28
    assert out.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    with pytest.raises(OutputFileError, match=r"f\.txt"):
        atomic_write_text(tmp_path / "a.json" / "f.txt", "x")  # a file on the way


# ------------------------------------------------------------------ every writer, before the work

WRITERS = {
    "jump --out": [*JUMP, "--out", "{bad}.npz"],
    "jump --plot": [*JUMP, "--plot", "{bad}.png"],
    "jump --video": [*JUMP, "--simulate", "--video", "{bad}.mp4"],
    "jump --sim-plot": [*JUMP, "--simulate", "--sim-plot", "{bad}.png"],
    "jump select --out": ["jump", "select", str(SCENE), "--edge", "0", "--out", "{bad}.png"],
    "plan --out": ["plan", str(SCENE), "--out", "{bad}.json"],
    "plan --plot": ["plan", str(SCENE), "--out", "{ok}.json", "--plot", "{bad}.png"],
    "execute --video": ["execute", "{ok}.json", "--scene", str(SCENE), "--video", "{bad}.mp4"],
    "execute --record": ["execute", "{ok}.json", "--scene", str(SCENE), "--record", "{bad}.npz"],
    "walk --video": ["walk", "--to", "0.5,0,0", "--video", "{bad}.gif"],
    "terrain show --out": ["terrain", "show", str(SCENE), "--out", "{bad}.png"],
    "terrain map --out": ["terrain", "map", str(SCENE), "--out", "{bad}.npz"],
    "terrain scan --out": ["terrain", "scan", str(SCENE), "--out", "{bad}.ply"],
    "dataset generate --out": ["dataset", "generate", "--samples", "2", "--out", "{bad}"],
    "dataset export --out": ["dataset", "export", "{ok}", "--out", "{bad}.parquet"],
    "classifier train --out": ["classifier", "train", str(ROWS), "--out", "{bad}.npz"],
    "classifier report --out": ["classifier", "report", "--out", "{bad}"],
    "classifier field --out": ["classifier", "field", "--out", "{bad}.npz"],
    "warmstart train --out": ["warmstart", "train", "{ok}", "--out", "{bad}.npz"],
    "demo --out": ["demo", "--out", "{bad}"],
    "bench robustness --out": ["bench", "robustness", "--out", "{bad}"],
    "robot render --out": ["robot", "render", "--out", "{bad}.png"],
}


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_an_output_under_a_regular_file_fails_before_the_work(
    writer: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    afile = tmp_path / "somefile.txt"
    afile.write_text("keep")
    flag = writer.split()[-1]
    args = [
        a.format(bad=afile / "x", ok=tmp_path / "ok") if "{" in a else a for a in WRITERS[writer]
    ]
    t0 = time.perf_counter()
    code, err = _run_here(capsys, args)
    elapsed = time.perf_counter() - t0
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"omnijump: error: {flag}:"), err
    assert "somefile.txt is a file" in lines[0]
    assert elapsed < 5.0, f"{writer} took {elapsed:.1f} s to refuse its output"
    assert afile.read_text() == "keep"


# ------------------------------------------------------------------ a full disk


def _limited(limit_bytes: int) -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))


def _run_limited(args: list[str], cwd: Path, limit_bytes: int) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=env,
        check=False,
        preexec_fn=lambda: _limited(limit_bytes),
    )


@pytest.mark.parametrize(
    "args",
    [
        ["terrain", "scan", str(SCENE), "--out", "out.ply"],
        ["terrain", "scan", str(SCENE), "--out", "out.npy"],
        ["terrain", "show", str(SCENE), "--out", "out.png"],
        [*JUMP, "--out", "out.npz"],
    ],
    ids=["scan-ply", "scan-npy", "show-png", "jump-npz"],
)
def test_a_full_disk_leaves_the_old_file_and_one_error_line(
    args: list[str], tmp_path: Path
) -> None:
    out = tmp_path / args[-1]
    out.write_text("old")
    result = _run_limited(["-m", "omnijump", *args], tmp_path, 4096)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"omnijump: error: {out.name}: could not write (")
    assert "left as it was" in lines[0]
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temporary left


VIDEO_SCRIPT = """
import sys
from pathlib import Path
import numpy as np
from omnijump.errors import OutputFileError
from omnijump.viz.sim_video import write_video
frames = [np.random.default_rng(i).integers(0, 255, (240, 320, 3), dtype=np.uint8)
          for i in range(4)]
try:
    write_video(frames, Path(sys.argv[1]), 15)
except OutputFileError as exc:
    print(exc)
    sys.exit(2)
"""


@pytest.mark.parametrize("name", ["old.mp4", "old.gif"])
def test_a_full_disk_never_leaves_a_cut_video(name: str, tmp_path: Path) -> None:
    """The mp4 encoder is a child process (killed by SIGXFSZ, or failing on ENOSPC): its
    exit status is checked, so the old video survives instead of a cut one."""
    out = tmp_path / name
    out.write_text("old")
    result = _run_limited(["-c", VIDEO_SCRIPT, str(out)], tmp_path, 20_000)
    assert result.returncode == 2, result.stderr
    assert f"{name}: could not write" in result.stdout
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_the_mp4_writer_writes_every_frame(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    from omnijump.viz.sim_video import write_video

    frames = [np.full((100, 130, 3), 6 * i, dtype=np.uint8) for i in range(12)]
    out = tmp_path / "v.mp4"
    write_video(frames, out, 15)
    reader = imageio.get_reader(out)
    assert reader.count_frames() == 12
    assert reader.get_data(0).shape == (104, 136, 3)  # padded to blocks of 8, as imageio did


def test_a_name_near_the_longest_allowed_is_written(tmp_path: Path) -> None:
    """The temporary's name is shortened, not longer than the name allowed."""
    out = tmp_path / ("a" * 246 + ".npz")
    atomic_write_text(out, "new")
    assert out.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_two_outputs_of_one_command_on_one_file_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png = str(tmp_path / "a.png")
    code, err = _run_here(capsys, [*JUMP, "--simulate", "--plot", png, "--sim-plot", png])
    assert code == 2 and err.startswith("omnijump: error: --sim-plot: expected a file other than")


def test_an_output_that_is_its_input_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from omnijump.learn.modelfile import shipped_path

    model = tmp_path / "jfc.npz"
    model.write_bytes(shipped_path("jfc").read_bytes())
    code, err = _run_here(
        capsys, ["classifier", "field", "--model", str(model), "--out", str(model)]
    )
    assert code == 2 and "--out: expected a file other than" in err
    assert model.read_bytes() == shipped_path("jfc").read_bytes()


def test_a_dotdot_out_of_a_folder_that_does_not_exist_is_refused(tmp_path: Path) -> None:
    """Found by the fuzz test above: ``d/f.txt/../f.txt`` passed the check, then the write
    made the folder ``d/f.txt`` to climb out of it and could not rename onto it."""
    (tmp_path / "d").mkdir()
    with pytest.raises(InvalidInputError, match="climbs out of a folder"):
        check_output_path(tmp_path / "d" / "f.txt" / ".." / "f.txt", "out")
    assert check_output_path(tmp_path / "d" / ".." / "x.json", "out")
