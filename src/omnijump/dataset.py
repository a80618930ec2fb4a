"""The offline jump dataset (paper Section IV-B): uniform samples, optimised, simulated, labelled.

Layout of a dataset directory (see docs/DATASET.md)::

    DIR/manifest.json            what was asked for: samples, seed, ranges, versions, robot hash
    DIR/shards/shard-*.parquet   the rows, append-only; each file complete or absent
    DIR/solutions/<index>.npz    the optimal trajectory of every optimal sample (warm starts)
    DIR/.lock                    held (flock) by the one ``generate`` writing the directory
                                 (`omnijump.jobs.lock_folder`)

Every file is written under a temporary name and renamed into place, so a process killed at
any moment (kill -9 included) leaves only complete files plus ``.tmp-*`` debris, which the next
start removes. A sample's parameters depend only on ``(seed, index)``, so the rows do not
depend on how many workers computed them or in what order, and a restart schedules exactly
the indices that no shard holds. The indices are scheduled lazily, a few tasks per worker in
flight, so a run asks for memory in proportion to its workers, not to its samples; one run
asks for at most `MAX_SAMPLES`. Local workers end with the process that started them.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from omnijump import __version__
from omnijump.errors import InvalidInputError, OmnijumpError, check_count, check_seed
from omnijump.files import (
    TMP_PREFIX,
    atomic_write,
    atomic_write_bytes,
    check_output_path,
    fsync_dir,
)
from omnijump.geometry import FloatArray
from omnijump.jobs import completed, lock_folder, worker_pool
from omnijump.jump import JumpConfig, JumpProblem
from omnijump.jump.params import PARAM_NAMES, PARAM_RANGES, JumpParams
from omnijump.progress import Progress
from omnijump.robot import default_mjcf_path, load_robot
from omnijump.robot.model import mjcf_sha256
from omnijump.sim.jump_sim import simulate_jump

FORMAT = "omnijump_jump_dataset"
FORMAT_VERSION = 1
MANIFEST_NAME = "manifest.json"
SHARD_DIR = "shards"
SOLUTION_DIR = "solutions"
DEFAULT_CHUNK = 8  # samples per task: small enough that a kill loses little work in flight
# The most samples one dataset may ask for: 800 times the paper's 12,000 (years of compute
# at today's rate), and a bound on what the rows, the solutions' names and the done-index
# array may grow to.
MAX_SAMPLES = 10_000_000
IN_FLIGHT_PER_WORKER = 2  # tasks submitted ahead per worker: busy workers, bounded memory
# Iteration cap of the dataset's solves, set from `omnijump bench labels --rows 500 --max-iter
# 500` (docs/DATASET.md): 500 rows of the shipped dataset solved again with the cap at 500.
# Of the 97 rows the old optimiser stopped at its cap of 150, 28 reach an optimum if run on
# (at 57 to 383 iterations) and not one of them lands in simulation; of all the optimal
# solves none that converges after iteration 100 lands either. So a cap of 100 gives the same
# 500 labels as 150 (99.4 % agreement with the shipped labels at both; 60 gives 99.0 %, 40
# 97.0 %) for about a fifth less time per row. Past it a jump is labelled a failure of the
# optimisation (``max_iterations``): too slow to plan online anyway.
DATASET_MAX_ITER = 100
# The source a label depends on: the optimiser, the jump simulator and the robot (package
# re-export files excluded: they hold no behaviour, and later stages extend them).
PIPELINE_FILES = (
    "jump/[!_]*.py",
    "robot/[!_]*.py",
    "robot/assets/*.xml",
    "sim/jump_sim.py",
    "sim/scene.py",
)

Ranges = dict[str, tuple[float, float]]
# One computed sample: its row and, when optimal, the trajectory as .npz bytes.
SampleResult = tuple[dict[str, Any], bytes | None]

# Column order and types of every shard. Timings and the worker vary from run to run; all
# other columns are a function of (seed, index) and the software (see DETERMINISTIC_COLUMNS).
SCHEMA = pa.schema(
    [
        pa.field("index", pa.int64(), nullable=False),
        *(pa.field(name, pa.float64(), nullable=False) for name in PARAM_NAMES),
        pa.field("label", pa.bool_(), nullable=False),  # optimal and landed in simulation
        pa.field("failure_kind", pa.string(), nullable=False),  # none/optimisation/simulation
        pa.field("failure_reason", pa.string(), nullable=False),  # "" when label is true
        pa.field("solve_status", pa.string(), nullable=False),
        pa.field("solve_reason", pa.string(), nullable=False),
        pa.field("iterations", pa.int64(), nullable=False),
        pa.field("solve_time_s", pa.float64(), nullable=False),
        pa.field("simulated", pa.bool_(), nullable=False),  # only optimal plans are simulated
        pa.field("sim_success", pa.bool_(), nullable=False),
        pa.field("landing_error_d_f_m", pa.float64(), nullable=False),  # NaN: not simulated
        pa.field("landing_error_y_m", pa.float64(), nullable=False),
        pa.field("landing_error_psi_f_rad", pa.float64(), nullable=False),
        pa.field("liftoff_vel_error_mps", pa.float64(), nullable=False),
        pa.field("peak_torque_abad_nm", pa.float64(), nullable=False),
        pa.field("peak_torque_hip_nm", pa.float64(), nullable=False),
        pa.field("peak_torque_knee_nm", pa.float64(), nullable=False),
        pa.field("sim_wall_time_s", pa.float64(), nullable=False),
        pa.field("has_solution", pa.bool_(), nullable=False),  # solutions/<index>.npz exists
    ]
)
TIMING_COLUMNS = ("solve_time_s", "sim_wall_time_s")
DETERMINISTIC_COLUMNS = tuple(n for n in SCHEMA.names if n not in TIMING_COLUMNS)


class DatasetError(OmnijumpError):
    """A dataset directory cannot be used as asked (mismatched manifest, busy, unreadable)."""


# ---------------------------------------------------------------------------- sampling


def dataset_config() -> JumpConfig:
    """The jump optimisation settings every dataset sample is solved with."""
    return JumpConfig(max_iter=DATASET_MAX_ITER)


def pipeline_sha256() -> str:
    """Hash of the optimiser, jump simulator and robot sources and the MJCF (PIPELINE_FILES).

    A label is a function of (seed, index) *and this code*: a resumed run must not append
    rows computed by different code to rows computed before.
    """
    root = Path(__file__).parent
    digest = hashlib.sha256()
    for pattern in PIPELINE_FILES:
        for path in sorted(root.glob(pattern)):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def sample_params(seed: int, index: int, ranges: Ranges = PARAM_RANGES) -> JumpParams:
    """Sample ``index`` of the dataset with ``seed``: uniform over ``ranges``.

    Seeded per sample, so sample i is the same whatever the number of samples, the workers
    or the order in which they are computed, and extending a dataset keeps its first rows.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    lo = np.array([ranges[n][0] for n in PARAM_NAMES])
    hi = np.array([ranges[n][1] for n in PARAM_NAMES])
    return JumpParams.from_array(rng.uniform(lo, hi))


def solution_path(out: Path, index: int) -> Path:
    return out / SOLUTION_DIR / f"{index:06d}.npz"


# ---------------------------------------------------------------------------- one sample


def compute_sample(problem: JumpProblem, index: int, params: JumpParams) -> SampleResult:
    """Optimise the jump of row ``index`` cold, simulate it when optimal and label it."""
    traj = problem.solve(params)
    nan = float("nan")
    row: dict[str, Any] = {
        "index": index,
        **params.to_dict(),
        "solve_status": traj.status,
        "solve_reason": traj.info.reason,
        "iterations": int(traj.info.iterations),
        "solve_time_s": float(traj.info.solve_time_s),
        "simulated": False,
        "sim_success": False,
        "landing_error_d_f_m": nan,
        "landing_error_y_m": nan,
        "landing_error_psi_f_rad": nan,
        "liftoff_vel_error_mps": nan,
        "peak_torque_abad_nm": nan,
        "peak_torque_hip_nm": nan,
        "peak_torque_knee_nm": nan,
        "sim_wall_time_s": 0.0,
        "has_solution": False,
    }
    if not traj.optimal:
        reason = f"{traj.status}: {traj.info.reason}" if traj.info.reason else traj.status
        row.update(label=False, failure_kind="optimisation", failure_reason=reason)
        return row, None
    sim = simulate_jump(problem.robot, traj)
    err = sim.landing_pose_error
    peak = np.asarray(sim.peak_torque_nm, dtype=float)
    row.update(
        simulated=True,
        sim_success=bool(sim.success),
        label=bool(sim.success),
        failure_kind="none" if sim.success else "simulation",
        failure_reason="" if sim.success else str(sim.failure_reason),
        landing_error_d_f_m=float(err["d_f_m"]),
        landing_error_y_m=float(err["y_m"]),
        landing_error_psi_f_rad=float(err["psi_f_rad"]),
        liftoff_vel_error_mps=float(
            np.linalg.norm(sim.liftoff_com_vel_mps - sim.planned_liftoff_com_vel_mps)
        ),
        peak_torque_abad_nm=float(peak[0]),
        peak_torque_hip_nm=float(peak[1]),
        peak_torque_knee_nm=float(peak[2]),
        sim_wall_time_s=float(sim.wall_time_s),
        has_solution=True,
    )
    # The trajectory travels back as bytes, not as a file the worker writes: a Dask worker on
    # another machine does not share DIR, and only the process holding the lock writes there.
    with tempfile.TemporaryDirectory() as tmp:
        saved = traj.save(Path(tmp) / "solution.npz")
        blob = saved.read_bytes()
    return row, blob


# ---------------------------------------------------------------------------- workers

# One JumpProblem per worker process (building one takes seconds; solving reuses it).
_PROBLEM: Any = None
_PROBLEM_MJCF: str | None = None


def _problem(mjcf_path: str | None) -> Any:
    global _PROBLEM, _PROBLEM_MJCF
    if _PROBLEM is None or mjcf_path != _PROBLEM_MJCF:
        _PROBLEM = JumpProblem(load_robot(mjcf_path), config=dataset_config())
        _PROBLEM_MJCF = mjcf_path
    return _PROBLEM


def _init_worker(mjcf_path: str | None) -> None:
    _problem(mjcf_path)


# A task: rows to compute, each its index and parameters (PARAM_NAMES order). The parameters
# travel with the index, so a worker needs no sampler: uniform rows and rows chosen by a
# classifier (`extend`) are computed alike.
Task = list[tuple[int, tuple[float, ...]]]


def run_chunk(mjcf_path: str | None, task: Task) -> list[SampleResult]:
    """Worker-side task (local process or Dask worker): compute a few samples."""
    problem = _problem(mjcf_path)
    return [compute_sample(problem, int(i), JumpParams.from_array(p)) for i, p in task]


# ---------------------------------------------------------------------------- files


def robot_sha256(mjcf_path: Path) -> str:
    return mjcf_sha256(mjcf_path)


def _mjcf(mjcf_path: str | Path | None) -> Path:
    path = default_mjcf_path() if mjcf_path is None else Path(mjcf_path).expanduser().resolve()
    if not path.is_file():
        raise InvalidInputError("mjcf", str(path), "an existing MJCF file")
    return path


def read_manifest(out: Path) -> dict[str, Any] | None:
    path = out / MANIFEST_NAME
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: not a readable dataset manifest ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DatasetError(f"{path}: not an omnijump dataset manifest")
    return data


def _check_manifest(old: dict[str, Any], new: dict[str, Any], out: Path) -> None:
    """Refuse to mix rows of different experiments in one directory."""
    for key in (
        "format_version",
        "seed",
        "param_ranges",
        "robot_mjcf_sha256",
        "omnijump_version",
        "optimiser",
        "pipeline_sha256",
    ):
        if old.get(key) != new[key]:
            raise DatasetError(
                f"{out} holds a dataset with {key}={old.get(key)!r}, this run asks for "
                f"{new[key]!r}; use another directory or the same settings"
            )
    if batches(old) and int(new["samples"]) > int(old["samples"]):
        raise DatasetError(
            f"{out} holds rows chosen after its {old['samples']} uniform samples (batches); "
            "its uniform part cannot grow: generate a new directory"
        )
    if int(old["samples"]) > int(new["samples"]):
        raise DatasetError(
            f"{out} holds a dataset of {old['samples']} samples; asking for {new['samples']} "
            "would shrink it (asking for more extends it)"
        )


def read_rows(out: str | Path) -> pa.Table:
    """All rows of a dataset directory, one per index (duplicates dropped), by index."""
    shard_dir = Path(out) / SHARD_DIR
    tables = [SCHEMA.empty_table()]
    for shard in sorted(shard_dir.glob("shard-*.parquet")) if shard_dir.is_dir() else []:
        try:
            tables.append(pq.read_table(shard, schema=SCHEMA))
        except (OSError, pa.ArrowException) as exc:
            raise DatasetError(f"{shard}: unreadable shard ({exc}); move it away") from None
    table = pa.concat_tables(tables).sort_by("index")
    # Duplicates cannot arise from one run; after a crash between a compaction's write and
    # its deletes they can. Keep the first row of each index.
    _, first = np.unique(table["index"].to_numpy(), return_index=True)
    return table.take(pa.array(first, type=pa.int64()))


def _write_shard(out: Path, name: str, rows: Sequence[dict[str, Any]]) -> None:
    table = pa.Table.from_pylist(list(rows), schema=SCHEMA)
    atomic_write(out / SHARD_DIR / name, lambda tmp: pq.write_table(table, tmp))


# ---------------------------------------------------------------------------- generate


@dataclass(frozen=True)
class GenerateResult:
    out: Path
    samples: int
    done_before: int  # rows found at start (resumed)
    computed: int  # rows computed by this run
    wall_time_s: float
    compute_time_s: float  # sum over samples of solve + simulation time in the workers
    feasible: int  # label true, whole dataset
    optimal: int
    workers: int
    backend: str  # "processes" or "dask"

    @property
    def samples_per_s(self) -> float:
        return self.computed / self.wall_time_s if self.wall_time_s > 0 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {
            "out": str(self.out),
            "samples": self.samples,
            "done_before": self.done_before,
            "computed": self.computed,
            "wall_time_s": self.wall_time_s,
            "compute_time_s": self.compute_time_s,
            "samples_per_s": self.samples_per_s,
            "feasible": self.feasible,
            "feasible_fraction": self.feasible / self.samples if self.samples else float("nan"),
            "optimal": self.optimal,
            "workers": self.workers,
            "backend": self.backend,
        }


def prepare(
    out: str | Path,
    samples: int,
    seed: int,
    ranges: Ranges = PARAM_RANGES,
    mjcf_path: str | Path | None = None,
) -> dict[str, Any]:
    """Create or check ``out`` and its manifest; return the manifest (written atomically)."""
    return _write_manifest(Path(out), _manifest(out, samples, seed, ranges, mjcf_path))


def _manifest(
    out: str | Path, samples: int, seed: int, ranges: Ranges, mjcf_path: str | Path | None
) -> dict[str, Any]:
    """The manifest of a run asking for this, every input checked; creates nothing."""
    check_count("samples", samples, 1, MAX_SAMPLES)
    check_seed(seed)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError("out", str(out), "a directory (this is a file)")
    if set(ranges) != set(PARAM_NAMES) or any(
        not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi) for lo, hi in ranges.values()
    ):
        raise InvalidInputError("ranges", ranges, f"finite (lo, hi) for each of {PARAM_NAMES}")
    mjcf = _mjcf(mjcf_path)
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    manifest: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "samples": samples,
        "seed": seed,
        "param_ranges": {n: [float(ranges[n][0]), float(ranges[n][1])] for n in PARAM_NAMES},
        "sampling": "numpy default_rng(SeedSequence([seed, index])).uniform(lo, hi)",
        "omnijump_version": __version__,
        "optimiser": {"solver": dataset_config().solver, "max_iter": dataset_config().max_iter},
        "pipeline_sha256": pipeline_sha256(),
        "robot_mjcf": str(mjcf),
        "robot_mjcf_sha256": robot_sha256(mjcf),
        "columns": {f.name: str(f.type) for f in SCHEMA},
        "solutions": f"{SOLUTION_DIR}/<index:06d>.npz (JumpTrajectory.save) when has_solution",
        "created_utc": now,
    }
    return manifest


def _write_manifest(out: Path, manifest: dict[str, Any]) -> dict[str, Any]:
    """Check ``manifest`` against the one ``out`` holds, then create ``out`` and write it."""
    old = read_manifest(out) if out.is_dir() else None
    if old is not None:
        _check_manifest(old, manifest, out)
        manifest["created_utc"] = old.get("created_utc", manifest["created_utc"])
        if batches(old):
            manifest["batches"] = batches(old)
    for sub in (SHARD_DIR, SOLUTION_DIR):
        (out / sub).mkdir(parents=True, exist_ok=True)
    if old != manifest:
        _save_manifest(out, manifest)
    return manifest


def _save_manifest(out: Path, manifest: dict[str, Any]) -> None:
    atomic_write_bytes(out / MANIFEST_NAME, (json.dumps(manifest, indent=2) + "\n").encode())


def _remove_debris(out: Path) -> None:
    """Temporary files of a killed run: never renamed, so never part of the dataset."""
    for sub in (out, out / SHARD_DIR, out / SOLUTION_DIR):
        for tmp in sub.glob(f"{TMP_PREFIX}*"):
            tmp.unlink(missing_ok=True)


def _missing_chunks(done: np.ndarray, start: int, stop: int, size: int) -> Iterator[list[int]]:
    """The indices of ``range(start, stop)`` not in ``done`` (sorted), ``size`` at a time."""
    block = max(size, 4096)
    chunk: list[int] = []
    for first in range(start, stop, block):
        idx = np.arange(first, min(first + block, stop), dtype=np.int64)
        pos = np.searchsorted(done, idx)
        present = np.zeros(len(idx), dtype=bool)
        inside = pos < len(done)
        present[inside] = done[pos[inside]] == idx[inside]
        for i in idx[~present].tolist():
            chunk.append(i)
            if len(chunk) == size:
                yield chunk
                chunk = []
    if chunk:
        yield chunk


@dataclass(frozen=True)
class _Workers:
    """Where and how rows are computed (what `generate` and `extend` share)."""

    workers: int | None
    scheduler: str | None
    scheduler_timeout_s: float
    chunk: int | None
    progress: bool

    def check(self) -> None:
        if self.workers is not None:
            check_count("workers", self.workers, 1)
        if self.chunk is not None:
            check_count("chunk", self.chunk, 1)


@dataclass(frozen=True)
class _Computed:
    done_before: int
    computed: int
    compute_s: float
    workers: int
    backend: str
    table: pa.Table  # every row of the directory after the run, compacted


def generate(
    out: str | Path,
    samples: int,
    seed: int = 0,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout_s: float = 10.0,
    ranges: Ranges = PARAM_RANGES,
    mjcf_path: str | Path | None = None,
    chunk: int | None = None,
    progress: bool = True,
) -> GenerateResult:
    """Compute every sample of ``range(samples)`` that ``out`` lacks; resumable (module doc)."""
    started = time.perf_counter()
    how = _Workers(workers, scheduler, scheduler_timeout_s, chunk, progress)
    how.check()
    out = check_output_path(out, "out", folder=True)
    # Every input is checked before anything is created; the manifest is written only under
    # the lock, so a refused second run leaves the directory as the running one has it.
    manifest = _manifest(out, samples, seed, ranges, mjcf_path)
    out.mkdir(parents=True, exist_ok=True)
    with lock_folder(out):
        _write_manifest(out, manifest)
        _remove_debris(out)

        def params_of(i: int) -> tuple[float, ...]:
            return tuple(sample_params(seed, i, ranges).to_array().tolist())

        done = _compute_range(out, manifest["robot_mjcf"], 0, samples, params_of, how)
    table = done.table.filter(pc.less(done.table["index"], samples))
    return _result(out, table, samples, done, time.perf_counter() - started)


def _result(
    out: Path, table: pa.Table, samples: int, done: _Computed, wall_s: float
) -> GenerateResult:
    if len(table) != samples:  # pragma: no cover - a bug, not a user error
        raise RuntimeError(f"{out}: {len(table)} rows after the run, expected {samples}")
    return GenerateResult(
        out=out,
        samples=samples,
        done_before=done.done_before,
        computed=done.computed,
        wall_time_s=wall_s,
        compute_time_s=done.compute_s,
        feasible=int(np.sum(table["label"].to_numpy())),
        optimal=int(np.sum(table["has_solution"].to_numpy())),
        workers=done.workers,
        backend=done.backend,
    )


def _compute_range(
    out: Path,
    mjcf: str,
    start: int,
    stop: int,
    params_of: Callable[[int], tuple[float, ...]],
    how: _Workers,
) -> _Computed:
    """Compute the rows of ``range(start, stop)`` that ``out`` lacks, then compact the shards.

    Called under the folder's lock. Rows are committed a task at a time (solutions, then the
    shard that names them), so a kill loses only the tasks in flight.
    """
    found = read_rows(out)["index"].to_numpy()  # sorted, unique
    found = found[(found >= start) & (found < stop)]
    n_missing = stop - start - len(found)
    n_workers = how.workers if how.workers is not None else (os.cpu_count() or 1)
    size = how.chunk or max(1, min(DEFAULT_CHUNK, math.ceil(n_missing / (4 * n_workers))))
    n_tasks = math.ceil(n_missing / size)
    tasks: Iterator[Task] = (
        [(i, params_of(i)) for i in c] for c in _missing_chunks(found, start, stop, size)
    )
    n_found = len(found)
    bar = Progress(stop - start, "samples", how.progress, initial=n_found)
    run_id = uuid.uuid4().hex[:12]
    computed = 0
    compute_s = 0.0

    def commit(results: list[SampleResult], counter: int) -> None:
        nonlocal computed, compute_s
        # Solutions first, then the shard that says they exist: a kill in between leaves
        # a solution file that the rerun overwrites, never a row without its solution.
        for row, blob in results:
            if blob is not None:
                atomic_write_bytes(solution_path(out, int(row["index"])), blob)
        _write_shard(out, f"shard-{run_id}-{counter:06d}.parquet", [r for r, _ in results])
        computed += len(results)
        compute_s += sum(r["solve_time_s"] + r["sim_wall_time_s"] for r, _ in results)
        bar.step(n_found + computed)

    bar.step(n_found)
    backend = "dask" if how.scheduler is not None else "processes"
    if n_tasks and how.scheduler is None:
        # Built here first, so that the jump optimisation's compiled functions are in the
        # cache before the workers start (else each would compile them).
        _problem(mjcf)
        _run_local(tasks, min(n_workers, n_tasks), mjcf, commit)
    elif n_tasks:
        n_workers = _run_dask(tasks, how.scheduler or "", how.scheduler_timeout_s, mjcf, commit)
    bar.close()
    table = read_rows(out)
    _compact(out, table, run_id)
    return _Computed(n_found, computed, compute_s, n_workers, backend, table)


# ---------------------------------------------------------------------------- chosen rows


def params_sha256(params: FloatArray) -> str:
    """Hash of a batch's parameter rows: what identifies the batch when a run resumes it."""
    return hashlib.sha256(np.ascontiguousarray(params, dtype="<f8").tobytes()).hexdigest()


def batches(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The manifest's batches of chosen rows, in index order (none for a uniform dataset)."""
    return list(manifest.get("batches", []))


def row_kinds(manifest: dict[str, Any], index: np.ndarray) -> np.ndarray:
    """Per row index: ``"uniform"`` or the ``kind`` of the batch that holds it."""
    kinds = np.full(len(index), "uniform", dtype=object)
    for batch in batches(manifest):
        first = int(batch["first_index"])
        inside = (index >= first) & (index < first + int(batch["samples"]))
        kinds[inside] = str(batch.get("kind", "chosen"))
    return kinds


def extend(
    out: str | Path,
    params: FloatArray,
    about: dict[str, Any],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout_s: float = 10.0,
    mjcf_path: str | Path | None = None,
    chunk: int | None = None,
    progress: bool = True,
) -> GenerateResult:
    """Add rows of the given parameters (n, 5) after every row of ``out``; resumable.

    The rows form a batch of the manifest (``batches``: first index, count, ``params_sha256``
    and ``about``, which says how they were chosen). Calling again with the same parameters
    resumes that batch; other parameters start a new batch after the last. The parameters
    must lie in the dataset's ranges; the code, robot and settings must be the dataset's.
    """
    started = time.perf_counter()
    how = _Workers(workers, scheduler, scheduler_timeout_s, chunk, progress)
    how.check()
    out = Path(out)
    x = _check_batch_params(out, params)
    sha = params_sha256(x)
    with lock_folder(out):
        manifest = read_manifest(out) or {}
        ranges = {n: (float(lo), float(hi)) for n, (lo, hi) in manifest["param_ranges"].items()}
        # The robot is the one this run resolves (its hash checked to be the dataset's): the
        # manifest's path only records where it was when the dataset began, another checkout.
        current = _manifest(out, manifest["samples"], manifest["seed"], ranges, mjcf_path)
        _check_manifest(manifest, current, out)
        _remove_debris(out)
        known = [b for b in batches(manifest) if b["params_sha256"] == sha]
        if known:
            first = int(known[0]["first_index"])
        else:
            first = int(manifest["samples"]) + sum(int(b["samples"]) for b in batches(manifest))
            batch = {"first_index": first, "samples": len(x), "params_sha256": sha, **about}
            batch["created_utc"] = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
            manifest["batches"] = [*batches(manifest), batch]
            _save_manifest(out, manifest)

        def params_of(i: int) -> tuple[float, ...]:
            return tuple(x[i - first].tolist())

        done = _compute_range(out, current["robot_mjcf"], first, first + len(x), params_of, how)
    index = done.table["index"].to_numpy()
    table = done.table.filter(pa.array((index >= first) & (index < first + len(x))))
    return _result(out, table, len(x), done, time.perf_counter() - started)


def _check_batch_params(out: Path, params: FloatArray) -> np.ndarray:
    """A batch's parameters: (n, 5) finite rows inside the dataset's ranges, n >= 1."""
    manifest = read_manifest(out) if out.is_dir() else None
    if manifest is None:
        raise InvalidInputError("DIR", str(out), "a dataset directory (with manifest.json)")
    x = np.asarray(params, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(PARAM_NAMES) or len(x) == 0:
        raise InvalidInputError(
            "params", x.shape, f"an array of shape (n >= 1, {len(PARAM_NAMES)})"
        )
    check_count("samples", len(x), 1, MAX_SAMPLES)
    lo = np.array([manifest["param_ranges"][n][0] for n in PARAM_NAMES])
    hi = np.array([manifest["param_ranges"][n][1] for n in PARAM_NAMES])
    bad = ~(np.isfinite(x).all(axis=1) & (x >= lo).all(axis=1) & (x <= hi).all(axis=1))
    if bad.any():
        k = int(np.argmax(bad))
        raise InvalidInputError(
            f"params[{k}]", x[k].tolist(), f"finite values inside the dataset's ranges {out}"
        )
    return x


def _compact(out: Path, table: pa.Table, run_id: str) -> None:
    """Many small shards become one: write the merged shard, then delete the old ones.

    A kill between the two steps leaves duplicates, which ``read_rows`` drops.
    """
    shards = sorted((out / SHARD_DIR).glob("shard-*.parquet"))
    if len(shards) <= 1:
        return
    atomic_write(
        out / SHARD_DIR / f"shard-{run_id}-compact.parquet", lambda tmp: pq.write_table(table, tmp)
    )
    for shard in shards:
        shard.unlink()
    fsync_dir(out / SHARD_DIR)


def _run_local(
    tasks: Iterator[Task],
    workers: int,
    mjcf: str,
    commit: Callable[[list[SampleResult], int], None],
) -> None:
    """Workers that end with this process (kill -9 included), a few tasks each in flight."""
    jobs = ((mjcf, t) for t in tasks)
    with worker_pool(workers, _init_worker, (mjcf,)) as pool:
        results = completed(pool, run_chunk, jobs, IN_FLIGHT_PER_WORKER * workers)
        for counter, result in enumerate(results):
            commit(result, counter)


def _run_dask(
    tasks: Iterator[Task],
    address: str,
    timeout_s: float,
    mjcf: str,
    commit: Callable[[list[SampleResult], int], None],
) -> int:
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(address, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError) as exc:
        raise DatasetError(
            f"could not reach the Dask scheduler at {address!r} within {timeout_s:g} s ({exc})"
        ) from None
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))

        # pure=False: the same chunk submitted twice (a rerun) must be computed, not cached.
        def submit(t: Task) -> Any:
            return client.submit(run_chunk, mjcf, t, pure=False)

        # A few tasks per worker in flight, the next submitted as one finishes.
        first = [submit(t) for t in itertools.islice(tasks, IN_FLIGHT_PER_WORKER * n_workers)]
        running = dask_completed(first)
        try:
            for counter, fut in enumerate(running):
                for t in itertools.islice(tasks, 1):
                    running.add(submit(t))
                commit(fut.result(), counter)
        except BaseException:
            client.cancel(list(running.futures))
            raise
    finally:
        client.close()
    return n_workers


def export_rows(out: str | Path, dest: str | Path) -> tuple[Path, int]:
    """Write all rows of dataset ``out`` to one Parquet file, the manifest in its metadata.

    What the package ships (rows only: the solutions stay in DIR). The metadata keeps
    the manifest's fields as JSON strings, so the file says how its rows were made.
    """
    src = Path(out)
    target = check_output_path(dest, "out", suffixes=(".parquet",), any_case=False)
    if Path(os.path.realpath(target)).parent == Path(os.path.realpath(src / SHARD_DIR)):
        # A file there would be read back as one more shard: every row twice.
        raise InvalidInputError("out", str(target), f"a file outside {src / SHARD_DIR}")
    manifest = read_manifest(src) if src.is_dir() else None
    if manifest is None:
        raise InvalidInputError("DIR", str(src), "a dataset directory (with manifest.json)")
    table = read_rows(src)
    meta = {k: json.dumps(v) for k, v in manifest.items() if k not in ("robot_mjcf", "columns")}
    meta["rows"] = str(len(table))
    table = table.replace_schema_metadata({k.encode(): v.encode() for k, v in meta.items()})
    atomic_write(target, lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    return target, len(table)


def format_result(result: GenerateResult) -> str:
    s = result.to_dict()
    return (
        f"dataset: {s['samples']} samples in {s['out']} ({s['done_before']} found, "
        f"{s['computed']} computed in {s['wall_time_s']:.1f} s, {s['samples_per_s']:.2f}/s, "
        f"{s['workers']} {s['backend']} workers); feasible {s['feasible']} "
        f"({100 * s['feasible_fraction']:.1f} %), optimal {s['optimal']}"
    )
