"""The command line as a user runs it: exit codes, JSON last lines, files, clear errors."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import imageio
import numpy as np
import pytest
from PIL import Image

from omnijump.execute.record import RunRecord
from omnijump.jump import REFERENCE_JUMPS
from omnijump.plan import Plan
from omnijump.robot.model import default_mjcf_path


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, "-m", "omnijump", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=env,
        check=False,
    )


def assert_user_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in result.stderr


def test_robot_info_json_reports_published_numbers() -> None:
    result = run_cli("robot", "info", "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout.strip().splitlines()[-1])
    assert info["total_mass_kg"] == pytest.approx(8.9, rel=0.01)
    assert info["thigh_length_m"] == pytest.approx(0.209)
    assert info["shank_length_m"] == pytest.approx(0.195)
    assert info["abad_offset_m"] == pytest.approx(0.062)
    assert info["torque_limit_nm"] == [17.0, 17.0, 26.0]
    assert Path(info["mjcf_path"]).is_absolute()
    assert Path(info["mjcf_path"]) == default_mjcf_path()


def test_robot_info_text() -> None:
    result = run_cli("robot", "info")
    assert result.returncode == 0, result.stderr
    assert "total mass          8.912 kg" in result.stdout
    assert "17.0 / 17.0 / 26.0 N m" in result.stdout


def test_robot_render_writes_a_picture_of_the_robot(tmp_path: Path) -> None:
    out = tmp_path / "stand.png"
    result = run_cli(
        "robot", "render", "--pose", "stand", "--out", str(out), "--width", "320", "--height", "240"
    )
    assert result.returncode == 0, result.stderr
    image = np.asarray(Image.open(out).convert("RGB"), dtype=float)
    assert image.shape == (240, 320, 3)
    # The dark robot sits in the middle of a light floor and sky: the centre is darker.
    centre = image[80:160, 110:210].mean()
    assert centre < image.mean() - 10


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("robot", "render", "--pose", "sit"), ("pose", "stand", "fold")),
        (("robot", "render", "--out", "x.jpg"), ("out", ".png")),
        (("robot", "render", "--width", "5"), ("width",)),
        (("robot", "render", "--width", "wide"), ("--width", "invalid int")),
        (("robot", "info", "--mjcf", "/nonexistent/robot.xml"), ("not found",)),
        (("robot", "info", "--bogus"), ("unrecognized arguments",)),
        (("fly",), ("invalid choice",)),
        ((), ("COMMAND",)),
    ],
)
def test_user_errors_are_clear(
    args: tuple[str, ...], words: tuple[str, ...], tmp_path: Path
) -> None:
    assert_user_error(run_cli(*args, cwd=tmp_path), *words)


def test_malformed_mjcf_is_a_user_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><bad")
    assert_user_error(run_cli("robot", "info", "--mjcf", str(bad)), "could not load")


def test_the_kernels_compile_on_a_thread_of_their_own() -> None:
    # The demo and the mission start it while the jump optimisation builds.
    # In a process of its own: this one's earlier tests may have compiled the kernels.
    check = """
from omnijump.plan import kernels as plan_kernels
from omnijump.robust import kernels as robust_kernels

thread = plan_kernels.compile_beside()
thread.join(timeout=600)
assert not thread.is_alive()
# Every kernel compiled (or loaded) for the types the library passes: a failure on the
# thread would leave them bare.
for name in robust_kernels._TWO_FORMS:
    for form in ("serial", "parallel"):
        kernel = getattr(robust_kernels, f"_{name}_{form}")
        # A form written in Python around a compiled loop: the loops it calls.
        called = [getattr(robust_kernels, n, None) for n in kernel.__code__.co_names]
        compiled = [k for k in called if hasattr(k, "signatures")]
        if not hasattr(kernel, "signatures"):
            assert compiled, (name, form)
        for k in [kernel] if hasattr(kernel, "signatures") else compiled:
            assert k.signatures, (name, form)
assert robust_kernels.polish.signatures and robust_kernels.squared_edt.signatures
for k in (robust_kernels.enclosed_any, robust_kernels._terrain_pyramid,
          robust_kernels._footprint_clear, robust_kernels.children, robust_kernels.prune_and_halve,
          plan_kernels.walk_steps, plan_kernels.label_boxes, plan_kernels.point_valid,
          plan_kernels.room_of_surface):
    assert k.signatures, k
assert plan_kernels.segment_samples.signatures
"""
    done = subprocess.run(
        [sys.executable, "-c", check], capture_output=True, text=True, timeout=900, check=False
    )
    assert done.returncode == 0, done.stderr[-2000:]


def test_demo_writes_its_report(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    result = run_cli("demo", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert (out / "stand.png").is_file()
    report = json.loads((out / "report.json").read_text())
    assert report["symbolic_check"]["max_error"] < 1e-8
    assert report["rotational_jump"]["status"] == "optimal"
    assert (out / "rotational_jump.png").is_file() and (out / "rotational_jump.npz").is_file()
    assert report["rotational_jump"]["sim_success"] is True
    with Image.open(out / "rotational_jump.gif") as gif:
        assert gif.n_frames > 20
    assert (out / "rotational_jump_tracking.png").is_file()
    assert (out / "feasible_set_slices.png").is_file()
    assert isinstance(report["classifier"]["feasible"], bool)
    assert report["warm_start"]["status"] == "optimal"
    assert "report:" in result.stdout.splitlines()[-1]
    assert (out / "report.md").is_file()
    # The embedded course, run from the robot's own scans only: it replans as the map grows
    # and reaches the goal, both jumps landed; every plan also holds on the scene's ground
    # truth, which the planner never saw.
    mission = report["course_mission"]
    assert mission["planned_from"] == "scans" and mission["success"] is True
    assert mission["replans"] >= 1 and mission["scans"] >= 2
    assert mission["plans_verified_on_truth"] == mission["plans_made"] >= 2
    assert (out / "map_1.png").is_file() and (out / "final_plan.png").is_file()
    run = report["course_run"]
    assert run["success"] is True, run["failure_reason"]
    assert run["jumps_ok"] == run["jumps"] == 2
    assert Plan.load(out / "plan.json").jumps == 2  # what the robot did
    # For comparison, on the scene's own map: a plan with a lateral and a rotational jump,
    # verified, drawn; with sagittal jumps only there is no plan.
    course = report["course_map_plan"]
    assert course["found"] and course["jumps"] == 2 and course["verified"]
    assert course["sagittal_found"] is False
    assert (out / "map_plan.json").is_file() and (out / "map_plan.png").is_file()
    assert (out / "course_jump_1_slices.png").is_file()
    assert (out / "run.mp4").stat().st_size > 10_000
    assert imageio.get_reader(out / "run.mp4").get_meta_data()["size"] == (1280, 720)
    text = (out / "report.md").read_text()
    assert "reached the goal" in text and "run.mp4" in text and "Timing" in text
    # The run's file, and the command that opens it in the 3-D viewer.
    assert RunRecord.load(out / "run.npz").success
    assert f"`omnijump view {out.resolve()}`" in text


def test_demo_refuses_a_file_as_folder(tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.write_text("")
    assert_user_error(run_cli("demo", "--out", str(target)), "--out", "folder")


def test_bench_kinematics_reports_every_function() -> None:
    result = run_cli("bench", "kinematics", "--repeats", "10", "--json")
    assert result.returncode == 0, result.stderr
    results = json.loads(result.stdout.strip().splitlines()[-1])
    for layout in ("quaternion", "euler"):
        r = results["layouts"][layout]
        assert set(r["eval_us"]) == set(r["instructions"])
        assert all(v > 0 for v in r["eval_us"].values())
    assert results["machine"]["cores"] >= 1


def test_bench_to_rejects_a_bad_configuration() -> None:
    assert_user_error(
        run_cli("bench", "to", "--samples", "0", "--n-takeoff", "2"), "--n-takeoff", "3 to 100"
    )


def test_bench_rejects_too_few_repeats() -> None:
    assert_user_error(run_cli("bench", "kinematics", "--repeats", "2"), "--repeats")


@pytest.mark.parametrize(
    "args",
    [
        ("bench", "jfc", "--batch", "10000000000000"),
        ("bench", "to", "--samples", "10000000000000"),
        ("bench", "sim", "--samples", "10000000000000"),
        ("bench", "planner", "--scenes", "10000000000000"),
        ("bench", "pia", "--trials", "10000000000000"),
        ("bench", "kinematics", "--repeats", "10000000000000"),
        ("bench", "terrain", "--repeats", "10000000000000"),
    ],
)
def test_one_number_cannot_ask_for_unbounded_work(args: tuple[str, ...]) -> None:
    """A count with a few zeros too many is refused at once (it grew memory, or ran on)."""
    t0 = time.perf_counter()
    result = run_cli(*args)
    assert_user_error(result, args[2], "an integer from")
    assert time.perf_counter() - t0 < 30


def test_jump_command_solves_saves_and_plots(tmp_path: Path) -> None:
    out, plot = tmp_path / "rot.npz", tmp_path / "rot.png"
    result = run_cli(
        "jump",
        "--h-obs",
        "0.22",
        "--d-i",
        "0.30",
        "--psi-i",
        "0",
        "--d-f",
        "0.20",
        "--psi-f",
        "-1.48",
        "--out",
        str(out),
        "--plot",
        str(plot),
        "--json",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["status"] == "optimal"
    assert summary["solve_time_s"] > 0 and summary["iterations"] > 0
    assert 0.1 < summary["flight_time_s"] < 0.8
    assert summary["check"]["agreement"] < 1e-6
    assert out.is_file() and plot.is_file()
    assert Image.open(plot).size[0] > 500


def test_jump_command_reports_an_impossible_jump() -> None:
    result = run_cli(
        "jump",
        "--h-obs",
        "1.0",
        "--d-i",
        "0.3",
        "--psi-i",
        "0",
        "--d-f",
        "0.25",
        "--psi-f",
        "0",
        "--json",
    )
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert json.loads(result.stdout.strip().splitlines()[-1])["status"] != "optimal"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--d-i", "-0.3"), ("--d-i", "positive")),
        (("--out", "x.json"), ("--out", ".npz")),
        (("--plot", "x.pdf"), ("--plot", ".png")),
        (("--h-obs", "nan"), ("--h-obs", "finite")),
        (("--h-obs", "1e308"), ("--h-obs", "[-2, 2] m", "documented")),
        (("--d-f", "0"), ("--d-f", "positive")),
        (("--psi-i", "7"), ("--psi-i", "rad")),
        (("--psi-f", "inf"), ("--psi-f", "finite")),
        (("--mu", "1e308"), ("--mu", "friction")),
    ],
)
def test_jump_command_input_errors(args: tuple[str, ...], words: tuple[str, ...]) -> None:
    base = {"--h-obs": "0.2", "--d-i": "0.3", "--psi-i": "0", "--d-f": "0.25", "--psi-f": "0"}
    extra = dict(zip(args[::2], args[1::2], strict=True))
    argv = [x for k, v in {**base, **extra}.items() for x in (k, v)]
    assert_user_error(run_cli("jump", *argv), *words)


def test_bench_to_reports_the_reference_jumps() -> None:
    result = run_cli("bench", "to", "--samples", "0", "--json")
    assert result.returncode == 0, result.stderr
    r = json.loads(result.stdout.strip().splitlines()[-1])
    assert set(r["reference"]) == set(REFERENCE_JUMPS)  # the nine jumps down too
    for key in ("solve_time_median_s", "solve_time_p95_s", "optimal_fraction", "samples"):
        assert key in r
    assert r["samples"] == 0


def test_bench_to_compares_solvers_on_the_same_jumps() -> None:
    result = run_cli(
        "bench", "to", "--samples", "0", "--solver", "ipopt,fatrop", "--reoptimise", "--json"
    )
    assert result.returncode == 0, result.stderr
    r = json.loads(result.stdout.strip().splitlines()[-1])
    assert r["solver"] == "ipopt" and set(r["solvers"]) == {"ipopt", "fatrop"}
    for name, f in r["solvers"].items():
        assert f["optimal_fraction"] == 1.0, name
        assert 0 < f["evaluation_ms_per_iteration"] < f["ms_per_iteration"]
        assert f["solver_ms_per_iteration"] > 0
    assert r["solvers"]["fatrop"]["search_direction_ms_per_iteration"] > 0
    assert r["solvers"]["ipopt"]["search_direction_ms_per_iteration"] is None
    assert r["cost_agreement"]["fatrop"]["over_1e-4"] == 0
    assert r["reoptimise_optimal_fraction"] > 0 and r["reoptimise_time_median_s"] > 0
    assert "fatrop against ipopt" in result.stdout and "take-off re-optimisation" in result.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--solver", "knitro"), ("--solver", "ipopt")),
        (("--solver", "ipopt,ipopt"), ("--solver", "distinct")),
    ],
)
def test_bench_to_refuses_bad_solvers(args: tuple[str, ...], words: tuple[str, ...]) -> None:
    assert_user_error(run_cli("bench", "to", "--samples", "0", *args), *words)


def test_bench_labels_recomputes_shipped_rows() -> None:
    result = run_cli(
        "bench", "labels", "--rows", "3", "--seed", "5", "--max-iter", "200", "--workers", "1",
        "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    r = json.loads(result.stdout.strip().splitlines()[-1])
    assert r["rows"] == 3 and r["dataset_cap"] <= 200
    assert 0.0 <= r["agreement"] <= 1.0
    assert set(r["caps"]) == {"40", "60", "80", "100", "120", "150", "200"}
    assert sum(r["status_now"].values()) == 3


def test_bench_labels_refuses_a_cap_below_the_datasets() -> None:
    assert_user_error(run_cli("bench", "labels", "--rows", "3", "--max-iter", "10"), "--max-iter")


def test_jump_command_solves_with_fatrop() -> None:
    args = ("--h-obs", "0.10", "--d-i", "0.25", "--psi-i", "0", "--d-f", "0.20", "--psi-f", "0")
    result = run_cli("jump", *args, "--solver", "fatrop", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["status"] == "optimal" and summary["solver"] == "fatrop"
    assert summary["check"]["dynamics"] < 1e-6


def test_jump_command_simulates_with_noise_video_and_plot(tmp_path: Path) -> None:
    video, plot = tmp_path / "jump.gif", tmp_path / "track.png"
    result = run_cli(
        *("jump", "--h-obs", "0.10", "--d-i", "0.25", "--psi-i", "0", "--d-f", "0.20"),
        *("--psi-f", "0", "--simulate", "--noise-pos-m", "0.03", "--noise-yaw-rad", "0.087"),
        *("--seed", "1", "--video", str(video), "--video-size", "240x160"),
        *("--sim-plot", str(plot), "--json"),
    )
    assert result.returncode in (0, 1), result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert isinstance(summary["sim_success"], bool)
    assert (summary["failure_reason"] is None) == summary["sim_success"]
    assert result.returncode == (0 if summary["sim_success"] else 1)
    assert summary["sim_noise"]["pos_x_m"][0] != 0.0
    assert len(summary["sim_peak_torque_nm"]) == 12
    assert video.stat().st_size > 1000 and plot.stat().st_size > 1000
    with Image.open(video) as gif:
        assert gif.size == (240, 160)


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--simulate", "--noise-pos-m", "-1"), ("--noise-pos-m", ">= 0")),
        (("--simulate", "--noise-motor", "0.5"), ("--noise-motor", "0.3")),
        (("--simulate", "--seed", "-2", "--noise-yaw-rad", "0.1"), ("--seed",)),
        (("--simulate", "--video", "x.avi"), ("--video", ".gif or .mp4")),
        (("--video", "x.gif"), ("--video", "--simulate")),
        (("--simulate", "--sim-plot", "x.svg"), ("--sim-plot", ".png")),
    ],
)
def test_jump_simulation_flag_errors(args: tuple[str, ...], words: tuple[str, ...]) -> None:
    base = ("--h-obs", "0.2", "--d-i", "0.3", "--psi-i", "0", "--d-f", "0.25", "--psi-f", "0")
    assert_user_error(run_cli("jump", *base, *args), *words)


def test_bench_sim_rejects_a_bad_noise_spec() -> None:
    assert_user_error(run_cli("bench", "sim", "--noise", "wobble=1"), "--noise", "FIELD=SIGMA")
    assert_user_error(run_cli("bench", "sim", "--noise", "yaw_rad=x"), "--noise", "number")


def test_output_into_a_closed_pipe_is_no_traceback() -> None:
    """``omnijump robot info | head -1``: the reader leaves early; no traceback."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    shell = f"{sys.executable} -m omnijump robot info | head -1"
    result = subprocess.run(
        ["bash", "-c", shell], capture_output=True, text=True, env=env, timeout=120, check=False
    )
    assert "Traceback" not in result.stderr
    assert result.stdout.startswith("Mini Cheetah")


def test_bench_sim_reports_the_reference_jumps() -> None:
    result = run_cli("bench", "sim", "--samples", "0", "--json")
    assert result.returncode == 0, result.stderr
    r = json.loads(result.stdout.strip().splitlines()[-1])
    assert set(r["reference"]) == set(REFERENCE_JUMPS)  # the nine jumps down too
    assert r["reference"]["forward"]["success"] is True
    assert r["down"] == {"jumps": 9, "optimal": 9, "land": 9}
    assert r["sim_time_median_s"] > 0 and r["solve_time_median_s"] > 0
    assert "jump simulation" in result.stdout and "jumps down" in result.stdout


def test_jump_command_simulates() -> None:
    result = run_cli(
        "jump",
        "--h-obs",
        "0.10",
        "--d-i",
        "0.25",
        "--psi-i",
        "0",
        "--d-f",
        "0.20",
        "--psi-f",
        "0",
        "--simulate",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["sim_success"] is True and summary["failure_reason"] is None
    assert len(summary["peak_torque_nm"]) == 3 and len(summary["sim_peak_torque_nm"]) == 12


SCENE = str(Path(__file__).resolve().parents[1] / "src/omnijump/data/demo_course.yaml")
ROWS = str(Path(__file__).resolve().parents[1] / "src/omnijump/data/jump_dataset_seed0.parquet")
JUMP = ("--h-obs", "0.2", "--d-i", "0.3", "--psi-i", "0", "--d-f", "0.25", "--psi-f", "0")


@pytest.mark.parametrize(
    ("args", "seed"),
    [
        (("plan", SCENE, "--out", "p.json"), "-1"),  # once silently "unseeded"
        (("plan", SCENE, "--out", "p.json"), "4294967296"),
        (("jump", "select", SCENE, "--edge", "1"), "-1"),
        (("jump", *JUMP, "--simulate", "--noise-yaw-rad", "0.1"), "-2"),
        (("terrain", "scan", SCENE, "--out", "s.ply"), "-1"),
        (("bench", "planner", "--scenes", "1"), "-1"),
        (("bench", "pia", "--trials", "1"), "-1"),
        (("bench", "to", "--samples", "1"), "-1"),
        (("bench", "sim", "--samples", "1"), "-1"),
        (("bench", "dataset", "--samples", "1"), "-1"),
        (("bench", "robustness", "--trials", "1", "--out", "rb"), "-1"),
        (("classifier", "train", ROWS, "--out", "m.npz"), "-1"),
        (("warmstart", "train", ".", "--out", "w.npz"), "-1"),
        (("dataset", "generate", "--out", "ds", "--samples", "1"), "-1"),
        (("execute", "p.json", "--scene", SCENE), "-1"),
    ],
)
def test_every_seed_flag_refuses_a_bad_seed(
    args: tuple[str, ...], seed: str, tmp_path: Path
) -> None:
    result = run_cli(*args, "--seed", seed, cwd=tmp_path)
    assert_user_error(result, "--seed", "non-negative integer below 2**32", seed)
    assert len(result.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # refused before any work or output


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("bench", "to", "--samples", "0", "--n-takeoff", "100000"), ("--n-takeoff", "3 to 100")),
        (("bench", "to", "--samples", "0", "--torque-fraction", "nan"), ("--torque-fraction",)),
        (("warmstart", "train", ".", "--out", "w.npz", "--hidden", "nan"), ("--hidden", "4096")),
        (("warmstart", "train", ".", "--out", "w.npz", "--hidden", "1e12"), ("--hidden",)),
        (("warmstart", "train", ".", "--out", "w.npz", "--components", "0"), ("--components",)),
    ],
)
def test_numbers_beyond_sense_are_refused_before_the_work(
    args: tuple[str, ...], words: tuple[str, ...], tmp_path: Path
) -> None:
    result = run_cli(*args, cwd=tmp_path)
    assert_user_error(result, *words)
    assert len(result.stderr.strip().splitlines()) == 1
