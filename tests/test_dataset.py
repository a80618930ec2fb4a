"""The offline dataset: deterministic samples, resumable shards, manifest checks, Dask, CLI.

Samples come from the core region (``--region core``): over the whole space many jumps are
infeasible and the optimiser runs to its iteration cap (seconds) on each, too slow for a unit test.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.dataset import (
    DATASET_MAX_ITER,
    DETERMINISTIC_COLUMNS,
    MAX_SAMPLES,
    SCHEMA,
    DatasetError,
    generate,
    prepare,
    read_rows,
    sample_params,
    solution_path,
)
from omnijump.errors import InvalidInputError
from omnijump.jobs import FolderBusyError, lock_folder
from omnijump.jump import CORE_REGION, PARAM_NAMES, PARAM_RANGES, JumpTrajectory

N = 3


def _same_rows(a: pa.Table, b: pa.Table, columns: tuple[str, ...] = DETERMINISTIC_COLUMNS) -> None:
    assert a["index"].to_pylist() == b["index"].to_pylist()
    for name in columns:
        x, y = a[name].to_numpy(), b[name].to_numpy()
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)  # NaN == NaN here
        else:
            assert x.tolist() == y.tolist(), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "ds"
    result = generate(out, N, 0, workers=1, ranges=CORE_REGION, progress=False)
    assert result.computed == N and result.done_before == 0
    return out


def test_sample_depends_on_seed_and_index_only() -> None:
    a = sample_params(0, 7)
    assert a == sample_params(0, 7)
    assert a != sample_params(0, 8) and a != sample_params(1, 7)
    values = np.array([sample_params(3, i).to_array() for i in range(400)])
    lo = np.array([PARAM_RANGES[n][0] for n in PARAM_NAMES])
    hi = np.array([PARAM_RANGES[n][1] for n in PARAM_NAMES])
    assert np.all(values >= lo) and np.all(values <= hi)
    # The whole documented space is covered, not the core region: spread near the bounds.
    assert np.all(values.min(axis=0) < lo + 0.05 * (hi - lo))
    assert np.all(values.max(axis=0) > hi - 0.05 * (hi - lo))


def test_parquet_columns_dtypes_manifest_and_solutions(reference: Path) -> None:
    shards = sorted((reference / "shards").glob("*.parquet"))
    assert len(shards) == 1  # compacted at the end of a complete run
    table = pq.read_table(shards[0])
    assert table.schema.equals(SCHEMA, check_metadata=False)
    assert table["index"].to_pylist() == list(range(N))
    for row in table.to_pylist():
        params = sample_params(0, row["index"], CORE_REGION)
        assert [row[n] for n in PARAM_NAMES] == params.to_array().tolist()
        assert row["label"] == (row["solve_status"] == "optimal" and row["sim_success"])
        assert row["failure_kind"] in {"none", "optimisation", "simulation"}
        assert (row["failure_reason"] == "") == row["label"]
        assert row["has_solution"] == (row["solve_status"] == "optimal")
        if row["has_solution"]:
            traj = JumpTrajectory.load(solution_path(reference, row["index"]))
            assert traj.optimal and traj.params == params
            assert row["simulated"] and np.isfinite(row["peak_torque_knee_nm"])
        else:
            assert not solution_path(reference, row["index"]).exists()
    manifest = json.loads((reference / "manifest.json").read_text())
    assert manifest["samples"] == N and manifest["seed"] == 0
    assert manifest["param_ranges"] == {n: list(CORE_REGION[n]) for n in PARAM_NAMES}
    assert len(manifest["robot_mjcf_sha256"]) == 64
    assert not list(reference.rglob(".tmp-*"))


def test_rows_do_not_depend_on_the_number_of_workers(reference: Path, tmp_path: Path) -> None:
    result = generate(tmp_path / "ds", N, 0, workers=2, chunk=1, ranges=CORE_REGION, progress=False)
    assert result.workers == 2
    _same_rows(read_rows(reference), read_rows(tmp_path / "ds"))


def test_dask_local_cluster_gives_the_same_rows(reference: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        result = generate(
            tmp_path / "ds",
            2,
            0,
            scheduler=cluster.scheduler_address,
            ranges=CORE_REGION,
            progress=False,
        )
    assert result.backend == "dask" and result.computed == 2
    _same_rows(read_rows(reference).slice(0, 2), read_rows(tmp_path / "ds"))


def test_resume_after_kill_9_loses_and_duplicates_nothing(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "omnijump", "dataset", "generate", "--samples", str(N)]
    cmd += ["--out", str(out), "--workers", "1", "--region", "core", "--no-progress"]
    # Own session: kill -9 reaches the command and its worker process, nothing else.
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "shards").glob("shard-*.parquet")):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = read_rows(out)
    assert 1 <= len(before) < N
    # Debris of a write cut short: a truncated temporary shard and solution.
    (out / "shards" / ".tmp-dead-shard-x.parquet").write_bytes(b"PAR1trunc")
    (out / "solutions" / ".tmp-dead-000009.npz").write_bytes(b"PK")
    result = generate(out, N, 0, workers=1, ranges=CORE_REGION, progress=False)
    assert result.done_before == len(before) and result.computed == N - len(before)
    after = read_rows(out)
    assert after["index"].to_pylist() == list(range(N))
    _same_rows(after, read_rows(reference))
    # Rows finished before the kill are kept as they were, timings included.
    _same_rows(after.slice(0, len(before)), before, tuple(SCHEMA.names))
    assert not list(out.rglob(".tmp-*"))
    # A rerun of the complete dataset computes nothing.
    again = generate(out, N, 0, workers=1, ranges=CORE_REGION, progress=False)
    assert again.computed == 0 and len(read_rows(out)) == N


def test_duplicate_rows_are_dropped(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    (out / "shards").mkdir(parents=True)
    table = read_rows(reference)
    pq.write_table(table, out / "shards" / "shard-a-000000.parquet")
    pq.write_table(table.slice(1, 1), out / "shards" / "shard-b-000000.parquet")
    _same_rows(read_rows(out), table)


def test_manifest_extends_but_refuses_other_settings(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    prepare(out, 3, 0, CORE_REGION)
    assert prepare(out, 5, 0, CORE_REGION)["samples"] == 5  # a larger --samples extends
    with pytest.raises(DatasetError, match="shrink"):
        prepare(out, 2, 0, CORE_REGION)
    with pytest.raises(DatasetError, match="seed"):
        prepare(out, 5, 1, CORE_REGION)
    with pytest.raises(DatasetError, match="param_ranges"):
        prepare(out, 5, 0, PARAM_RANGES)
    with pytest.raises(InvalidInputError, match="samples"):
        prepare(tmp_path / "other", 0, 0)


def test_cli_refuses_a_mismatched_manifest(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    prepare(out, 3, 0, CORE_REGION)
    base = ("dataset", "generate", "--samples", "3", "--out", str(out))
    assert_user_error(
        run_cli(*base, "--seed", "1", "--region", "core"), "seed=0", "another directory"
    )
    assert_user_error(run_cli(*base, "--region", "full"), "param_ranges")


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (("--samples", "0"), ("--samples", ">= 1")),
        (("--samples", "many"), ("--samples", "invalid int")),
        (("--samples", "2", "--workers", "0"), ("--workers",)),
        (("--samples", "2", "--seed", "-1"), ("--seed",)),
        (
            ("--samples", "2", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "2"),
            ("Dask scheduler", "tcp://127.0.0.1:9"),
        ),
    ],
)
def test_cli_errors_exit_2_without_traceback(
    tmp_path: Path, extra: tuple[str, ...], words: tuple[str, ...]
) -> None:
    result = run_cli("dataset", "generate", "--out", str(tmp_path / "ds"), *extra)
    assert_user_error(result, *words)


def test_cli_refuses_a_file_as_out(tmp_path: Path) -> None:
    path = tmp_path / "file"
    path.write_text("x")
    assert_user_error(
        run_cli("dataset", "generate", "--samples", "1", "--out", str(path)), "--out", "file"
    )


def test_manifest_refuses_rows_of_other_code(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    manifest = prepare(out, 3, 0, CORE_REGION)
    assert manifest["optimiser"] == {"solver": "ipopt", "max_iter": DATASET_MAX_ITER}
    assert len(manifest["pipeline_sha256"]) == 64
    path = out / "manifest.json"
    changed = {**manifest, "pipeline_sha256": "0" * 64}
    path.write_text(json.dumps(changed))
    with pytest.raises(DatasetError, match="pipeline_sha256"):
        prepare(out, 3, 0, CORE_REGION)


def test_export_writes_the_rows_and_the_manifest(reference: Path, tmp_path: Path) -> None:
    from omnijump.dataset import export_rows
    from omnijump.learn.jfc import load_labelled

    path, rows = export_rows(reference, tmp_path / "rows.parquet")
    assert rows == N
    _same_rows(pq.read_table(path), read_rows(reference))
    x, y, info = load_labelled(path)
    assert x.shape == (N, 5) and y.shape == (N,)
    assert info["seed"] == 0 and info["rows"] == N
    assert (
        info["pipeline_sha256"]
        == json.loads((reference / "manifest.json").read_text())["pipeline_sha256"]
    )
    assert_user_error(
        run_cli("dataset", "export", str(reference), "--out", str(tmp_path / "r.csv")), ".parquet"
    )
    assert_user_error(
        run_cli("dataset", "export", str(tmp_path), "--out", str(tmp_path / "r.parquet")),
        "dataset directory",
    )


def test_samples_beyond_the_maximum_are_refused_before_anything_exists(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    result = run_cli("dataset", "generate", "--samples", "10000000000000", "--out", str(out))
    assert_user_error(result, "--samples", f"{MAX_SAMPLES:,}")
    assert not out.exists()
    with pytest.raises(InvalidInputError, match="samples"):
        prepare(out, MAX_SAMPLES + 1, 0)


def test_the_largest_run_is_scheduled_lazily(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """MAX_SAMPLES costs no memory up front: tasks are drawn as the workers take them."""
    import tracemalloc

    import omnijump.dataset as dataset

    taken: list[list[int]] = []

    def run_local(tasks: Any, workers: int, *_: Any) -> None:
        taken.extend(itertools.islice(tasks, 3))
        raise KeyboardInterrupt  # Ctrl-C after three tasks

    monkeypatch.setattr(dataset, "_run_local", run_local)
    tracemalloc.start()
    started = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        generate(tmp_path / "ds", MAX_SAMPLES, 0, workers=2, progress=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert [[i for i, _ in t] for t in taken] == [list(range(k * 8, k * 8 + 8)) for k in range(3)]
    assert taken[0][1][1] == tuple(sample_params(0, 1).to_array().tolist())
    assert peak < 20e6 and time.perf_counter() - started < 20
    assert not list((tmp_path / "ds" / "shards").iterdir())


def _copy(reference: Path, tmp_path: Path) -> Path:
    import shutil

    out = tmp_path / "ds"
    shutil.copytree(reference, out)
    return out


def test_extend_adds_a_batch_after_the_rows_and_resumes_it(reference: Path, tmp_path: Path) -> None:
    from omnijump.dataset import batches, extend, read_manifest, row_kinds

    out = _copy(reference, tmp_path)
    # The dataset began in another checkout: its robot's path is gone, the robot is the same.
    manifest_path = out / "manifest.json"
    moved = json.loads(manifest_path.read_text())
    moved["robot_mjcf"] = str(tmp_path / "elsewhere" / "mini_cheetah.xml")
    manifest_path.write_text(json.dumps(moved))
    params = np.array([sample_params(5, i, CORE_REGION).to_array() for i in range(2)])
    about = {"kind": "boundary", "note": "test"}
    first = extend(out, params, about, workers=1, progress=False)
    assert (first.samples, first.computed, first.done_before) == (2, 2, 0)
    table = read_rows(out)
    assert table["index"].to_pylist() == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(
        np.column_stack([table[n].to_numpy() for n in PARAM_NAMES])[N:], params
    )
    manifest = read_manifest(out)
    assert manifest is not None
    (batch,) = batches(manifest)
    assert batch["first_index"] == N and batch["samples"] == 2 and batch["kind"] == "boundary"
    kinds = row_kinds(manifest, table["index"].to_numpy()).tolist()
    assert kinds == ["uniform"] * N + ["boundary"] * 2
    # The same parameters again: the batch resumes (nothing to compute), no second batch.
    again = extend(out, params, about, workers=1, progress=False)
    assert (again.computed, again.done_before) == (0, 2)
    assert len(batches(read_manifest(out) or {})) == 1
    _same_rows(read_rows(out), table)
    # The uniform rows are untouched, the batch survives a uniform rerun, which cannot grow.
    generate(out, N, 0, workers=1, ranges=CORE_REGION, progress=False)
    assert len(batches(read_manifest(out) or {})) == 1
    with pytest.raises(DatasetError, match="cannot grow"):
        generate(out, N + 1, 0, workers=1, ranges=CORE_REGION, progress=False)


def test_extend_refuses_parameters_outside_the_ranges_and_a_non_dataset(
    reference: Path, tmp_path: Path
) -> None:
    from omnijump.dataset import extend

    out = _copy(reference, tmp_path)
    outside = np.array([[0.29, 0.3, 0.0, 0.3, 0.0]])  # h_obs beyond the core region
    with pytest.raises(InvalidInputError, match=r"params\[0\]"):
        extend(out, outside, {}, workers=1, progress=False)
    with pytest.raises(InvalidInputError, match="shape"):
        extend(out, np.zeros((2, 4)), {}, workers=1, progress=False)
    with pytest.raises(InvalidInputError, match="DIR"):
        extend(tmp_path / "none", np.zeros((1, 5)), {}, workers=1, progress=False)
    assert len(read_rows(out)) == N


def test_cli_boundary_rows_are_a_resumable_batch_the_classifier_can_leave_out(
    reference: Path, tmp_path: Path
) -> None:
    from omnijump.dataset import batches, export_rows, read_manifest
    from omnijump.learn.boundary import file_sha256
    from omnijump.learn.jfc import load_labelled, uniform_mask
    from omnijump.learn.modelfile import shipped_path

    out = _copy(reference, tmp_path)
    cmd = ("dataset", "boundary", str(out), "--model", str(shipped_path("jfc")), "--samples")
    first = run_cli(*cmd, "2", "--candidates", "8", "--workers", "1", "--no-progress", "--json")
    assert first.returncode == 0, first.stderr
    assert "boundary round 0: 2 rows" in first.stdout
    assert json.loads(first.stdout.strip().splitlines()[-1])["computed"] == 2
    again = run_cli(*cmd, "2", "--candidates", "8", "--workers", "1", "--no-progress", "--json")
    assert json.loads(again.stdout.strip().splitlines()[-1])["computed"] == 0
    (batch,) = batches(read_manifest(out) or {})
    assert batch["kind"] == "boundary" and batch["candidates_per_row"] == 8
    assert batch["model_sha256"] == file_sha256(shipped_path("jfc"))
    # Uniform rows alone, from the directory and from its exported rows file.
    rows_file, _ = export_rows(out, tmp_path / "rows.parquet")
    for source in (out, rows_file):
        assert load_labelled(source)[0].shape == (N + 2, 5)
        x, _, info = load_labelled(source, "uniform")
        assert x.shape == (N, 5) and info["row_set"] == "uniform"
        mask = uniform_mask(source)  # the same rows, as a mask of all of them
        np.testing.assert_array_equal(load_labelled(source)[0][mask], x)
        assert mask.sum() == N and len(mask) == N + 2
    assert_user_error(run_cli(*cmd, "0"), "samples")
    assert_user_error(
        run_cli(
            "dataset", "boundary", str(out), "--model", str(tmp_path / "no.npz"), "--samples", "1"
        ),
        "--model",
    )


def test_a_second_run_on_a_busy_directory_changes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    prepare(out, 3, 0, CORE_REGION)
    before = (out / "manifest.json").read_text()
    with lock_folder(out):  # another generate writing it
        with pytest.raises(FolderBusyError, match="another process"):
            generate(out, 5, 0, workers=1, ranges=CORE_REGION, progress=False)
        busy = run_cli(
            "dataset", "generate", "--samples", "5", "--out", str(out), "--region", "core"
        )
        assert_user_error(busy, "being written by another process")
    assert (out / "manifest.json").read_text() == before  # not extended by the refused run


def _session(sid: int) -> list[int]:
    """Live processes of session ``sid`` (zombies, already dead, left out)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":
                pids.append(int(entry.name))
    return pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_generate_ends_its_workers(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "omnijump", "dataset", "generate", "--samples", "6"]
    cmd += ["--out", str(out), "--workers", "2", "--region", "core", "--no-progress"]
    # Own session: every process it starts (workers, resource tracker) is found by its id.
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        # Workers started and computing: a first shard written, more tasks in flight.
        while not list((out / "shards").glob("shard-*.parquet")):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        assert len(_session(proc.pid)) >= 3  # the command, its workers, the resource tracker
    finally:
        proc.kill()  # the command only, not its group
        proc.wait()
    deadline = time.monotonic() + 10
    while _session(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _session(proc.pid)
    for pid in left:  # do not leave them running if the test fails
        os.kill(pid, signal.SIGKILL)
    assert not left
