"""Long jobs: one writer per output folder, workers that die with their parent, bounded work.

* `lock_folder(folder)`: an exclusive ``flock`` on ``folder/.lock`` for the whole run; a
  second run on the same folder is refused at once (`FolderBusyError`), and the kernel
  drops the lock when its holder dies, kill -9 included, so a resumed run is never refused
  by a dead one.
* `worker_pool(workers, initializer, initargs)`: a spawn-context process pool whose workers
  end when the process that started them ends, however it ends (Linux: the kernel's parent
  death signal; elsewhere a thread watching the parent id). Without this a kill -9 of the
  parent left its workers computing on and then blocked for ever on a full pipe.
* `completed(pool, fn, tasks, limit)`: results as tasks finish, with at most ``limit``
  tasks submitted at a time, drawn lazily from an iterator: the size of a job costs no
  memory up front. Inside `worker_pool`, an error or Ctrl-C drops what is queued and
  ends the workers.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import itertools
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, TypeVar

from omnijump.errors import OmnijumpError

LOCK_NAME = ".lock"
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
T = TypeVar("T")


class FolderBusyError(OmnijumpError):
    """Another live process holds the output folder's lock."""


@contextlib.contextmanager
def lock_folder(folder: Path) -> Iterator[None]:
    """Hold ``folder/.lock`` (the folder must exist) for the ``with`` block, or refuse."""
    with open(folder / LOCK_NAME, "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FolderBusyError(
                f"{folder} is being written by another process (it holds {folder / LOCK_NAME}); "
                "wait for it to end or use another folder"
            ) from None
        yield


# ---------------------------------------------------------------------- workers
def die_with_parent(parent_pid: int) -> None:
    """End this process when ``parent_pid`` (the process that started it) ends."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:  # pragma: no cover
            _watch_parent(parent_pid)
    else:  # pragma: no cover - other systems
        _watch_parent(parent_pid)
    # The parent may have died before the signal was asked for: then it never comes.
    if os.getppid() != parent_pid:
        os._exit(1)


def _watch_parent(parent_pid: int) -> None:  # pragma: no cover - where prctl is missing
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="omnijump-parent-watch", daemon=True).start()


def _init_worker(
    parent_pid: int, initializer: Callable[..., object] | None, initargs: tuple[Any, ...]
) -> None:
    die_with_parent(parent_pid)
    # Ctrl-C reaches the whole foreground group: the parent handles it (and ends the
    # workers); a worker would print a traceback for it instead.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _one_thread_each()
    if initializer is not None:
        initializer(*initargs)


def _one_thread_each() -> None:
    """One thread for the compiled kernels of a worker (`omnijump.robust.kernels`): the
    pool's workers fill the cores already, and each one's threads on top would contend for
    them. Before numba's import by the environment variable; after it (the initializer's
    module may have imported it) by numba's own call."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    numba = sys.modules.get("numba")
    if numba is not None:
        numba.set_num_threads(1)


@contextlib.contextmanager
def worker_pool(
    workers: int,
    initializer: Callable[..., object] | None = None,
    initargs: tuple[Any, ...] = (),
) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` spawned processes that end with this one (module doc).

    Leaving the block normally waits for the workers; leaving it by an error or Ctrl-C
    drops the queued tasks and ends the workers at once (their work is lost, and a
    resumable job computes it again).
    """
    # spawn, not fork: the parent may have threads running (pyarrow's), and the workers
    # build their own CasADi problems and MuJoCo models anyway.
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_worker,
        initargs=(os.getpid(), initializer, initargs),
    )
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Drop the queued tasks and end the workers now (an error or Ctrl-C in the parent)."""
    processes = list(getattr(pool, "_processes", None) or {})
    pool.shutdown(wait=False, cancel_futures=True)
    for pid in processes:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def completed(
    pool: ProcessPoolExecutor, fn: Callable[..., T], tasks: Iterable[tuple[Any, ...]], limit: int
) -> Iterator[T]:
    """``fn(*task)`` for every task, as they finish, at most ``limit`` in flight at once."""
    todo = iter(tasks)
    pending: set[Future[T]] = {pool.submit(fn, *t) for t in itertools.islice(todo, limit)}
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in done:
            pending.update(pool.submit(fn, *t) for t in itertools.islice(todo, 1))
            yield fut.result()
