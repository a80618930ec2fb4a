"""Long jobs: the folder lock, bounded lazy scheduling, workers that end with their parent."""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from omnijump.jobs import FolderBusyError, completed, lock_folder, worker_pool


def test_a_second_holder_is_refused_and_the_lock_is_free_after(tmp_path: Path) -> None:
    with (
        lock_folder(tmp_path),
        pytest.raises(FolderBusyError, match="another process"),
        lock_folder(tmp_path),
    ):
        pass
    with lock_folder(tmp_path):  # released at the end of the block
        pass


def _square(x: int) -> int:
    return x * x


def _pid(_: int) -> int:
    time.sleep(0.05)
    return os.getpid()


class _CountingPool:
    """A pool that runs nothing until waited on, counting what is in flight."""

    def __init__(self) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self.inner = ThreadPoolExecutor(max_workers=2)
        self.submitted = 0
        self.most_in_flight = 0
        self.finished = 0

    def submit(self, fn: object, *args: object) -> object:
        self.submitted += 1
        self.most_in_flight = max(self.most_in_flight, self.submitted - self.finished)
        fut = self.inner.submit(fn, *args)  # type: ignore[arg-type]

        def done(_: object) -> None:
            self.finished += 1

        fut.add_done_callback(done)
        return fut


def test_completed_draws_tasks_lazily_with_a_bounded_number_in_flight() -> None:
    pool = _CountingPool()
    drawn = 0

    def endless() -> Iterator[tuple[int]]:
        nonlocal drawn
        for i in itertools.count():
            drawn += 1
            yield (i,)

    results = completed(pool, _square, endless(), 3)  # type: ignore[arg-type]
    first = list(itertools.islice(results, 50))
    assert len(set(first)) == 50 and set(first) <= {i * i for i in range(54)}
    assert pool.most_in_flight <= 3 + 1  # the next is submitted as one is taken out
    assert drawn <= 50 + 4  # an endless job costs nothing up front
    pool.inner.shutdown()


def test_worker_pool_runs_every_task_once_in_worker_processes() -> None:
    with worker_pool(2) as pool:
        got = sorted(completed(pool, _square, ((i,) for i in range(20)), 4))
    assert got == [i * i for i in range(20)]
    with worker_pool(2) as pool:
        pids = set(completed(pool, _pid, ((i,) for i in range(8)), 4))
    assert os.getpid() not in pids


def _kernel_threads(_: int) -> int:
    from omnijump.robust import kernels

    return kernels.threads()


def test_a_workers_kernels_run_on_one_thread() -> None:
    # The workers fill the cores; numba's threads in each would contend for them.
    with worker_pool(2) as pool:
        assert set(completed(pool, _kernel_threads, ((i,) for i in range(4)), 2)) == {1}


def test_an_error_in_the_parent_ends_the_workers() -> None:
    with pytest.raises(KeyboardInterrupt), worker_pool(1) as pool:
        pids = list(completed(pool, _pid, ((i,) for i in range(2)), 1))
        raise KeyboardInterrupt
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
