"""Run independent jobs serially, on a local process pool, or on a Dask cluster.

Used by the Monte-Carlo and sweep functions. Jobs must be picklable top-level callables with
picklable arguments; results come back in input order. A tqdm progress bar (stderr) is shown
when tqdm is installed and ``progress`` is true, on a terminal or in a notebook (see
:mod:`gfimu._progress`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

from gfimu._arrays import as_bool, as_int, shown
from gfimu._core import GfimuError
from gfimu._progress import bar as progress_bar
from gfimu._progress import wanted

T = TypeVar("T")
R = TypeVar("R")

#: Accepted values of ``executor``.
EXECUTORS = ("serial", "process", "dask")


def _progress(total: int, desc: str, enabled: bool) -> Any:
    return progress_bar(total, desc, wanted(enabled))


def check_executor(executor: str) -> str:
    """Validate an ``executor`` argument."""
    if not isinstance(executor, str) or executor not in EXECUTORS:
        raise GfimuError(f"executor must be one of {', '.join(EXECUTORS)}, got {shown(executor)}")
    return executor


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    *,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    desc: str = "",
) -> list[R]:
    """``[fn(x) for x in items]``, possibly in parallel.

    Parameters
    ----------
    fn : callable
        A picklable top-level function.
    items : iterable
        Its arguments.
    executor : {"process", "serial", "dask"}
        A local process pool (default), the calling process, or a Dask cluster.
    workers : int, optional
        Pool size (default: the number of CPUs; for a Dask ``LocalCluster``, its worker count).
    address : str, optional
        Scheduler address of an existing Dask cluster; a ``LocalCluster`` is started (and
        closed) when not given.
    progress : bool
        Show a progress bar when tqdm is available (on a terminal or in a notebook).
    desc : str
        Progress-bar label.
    """
    check_executor(executor)
    jobs: Sequence[T] = list(items)
    if workers is not None:
        workers = as_int(workers, "workers", minimum=1)
    bar = _progress(len(jobs), desc, as_bool(progress, "progress"))
    try:
        if executor == "serial" or len(jobs) <= 1:
            out = []
            for job in jobs:
                out.append(fn(job))
                if bar is not None:
                    bar.update(1)
            return out
        if executor == "process":
            return _process_map(fn, jobs, workers, bar)
        return _dask_map(fn, jobs, workers, address, bar)
    finally:
        if bar is not None:
            bar.close()


def _process_map(fn: Callable[[T], R], jobs: Sequence[T], workers: int | None, bar: Any) -> list[R]:
    n = min(workers or os.cpu_count() or 1, len(jobs))
    results: list[Any] = [None] * len(jobs)
    # "spawn": safe with threads in the parent and identical on every platform.
    pool = ProcessPoolExecutor(
        max_workers=n, mp_context=multiprocessing.get_context("spawn"), initializer=_ignore_ctrl_c
    )
    try:
        with _workers_ignore_ctrl_c():
            futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            if bar is not None:
                bar.update(1)
    except BaseException:
        # Ctrl-C or a failed job: do not wait for the jobs still running (they could take
        # minutes); stop the workers and re-raise at once.
        _terminate(pool)
        raise
    pool.shutdown(wait=True)
    return results


@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """While the pool starts its workers (the first submissions spawn them): SIGINT ignored,
    which a spawned process inherits, so that a Ctrl-C while a worker is still starting up
    does not print its traceback. Only the main thread can change it; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _ignore_ctrl_c() -> None:
    """In a worker process: Ctrl-C (SIGINT, sent to the whole process group by a terminal) is
    the parent's to handle; it ends the workers itself, without their tracebacks."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs and end the worker processes of ``pool`` without waiting for the
    jobs; then let the pool's management thread finish, so that it has closed its wake-up pipe
    before the interpreter's exit writes to it (a race in ``concurrent.futures`` that otherwise
    prints an ``OSError`` traceback at exit) and is not left for the exit to wait on.

    A worker ended while sending its result leaves part of a message in the result pipe, which
    the management thread would wait on for ever: this process holds the pipe's writing end
    too. Once the workers are gone that end is closed: the read then fails, and the thread
    ends with the pool broken, as it is meant to be."""
    # What shutdown() lets go of, taken first.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=1.0)
    if writer is not None:
        with contextlib.suppress(OSError):
            writer.close()
    if manager is not None:
        manager.join(timeout=1.0)


def _dask_map(
    fn: Callable[[T], R], jobs: Sequence[T], workers: int | None, address: str | None, bar: Any
) -> list[R]:
    try:
        from dask.distributed import Client, LocalCluster
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise GfimuError("executor='dask' needs dask[distributed]: pip install 'gfimu[dask]'") from None
    cluster = None
    if address is None:
        cluster = LocalCluster(
            n_workers=workers or 2, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        futures = client.map(fn, jobs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[Any] = [None] * len(jobs)
        for fut in dask_completed(futures):
            results[index[fut.key]] = fut.result()
            if bar is not None:
                bar.update(1)
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
