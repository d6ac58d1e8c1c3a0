"""Where independent tasks run: in this process, in local worker processes, or on Dask.

A :class:`Runner` maps a picklable module-level function over argument tuples and returns the
results in order. :func:`runner` picks one from ``jobs`` and ``scheduler`` (``legid.pooled``
and ``legid.fleet`` map their per-log work through it): ``jobs=1`` runs serially here, more
jobs in a ``concurrent.futures`` process pool, and a ``scheduler`` address on a Dask
distributed cluster (``"local"`` starts a ``LocalCluster`` of ``jobs`` worker processes on
this machine). Workers read the logs themselves: the paths must be readable where the workers
run (``docs/fleet.md``).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol, TypeVar

from legid.errors import OptionError

T = TypeVar("T")


class Runner(Protocol):
    """Maps a function over argument tuples (results in the order of ``items``)."""

    def map(self, fn: Callable[..., T], items: Sequence[tuple[Any, ...]]) -> list[T]: ...

    def close(self) -> None: ...


class SerialRunner:
    """Runs every task in this process, one after the other."""

    def map(self, fn: Callable[..., T], items: Sequence[tuple[Any, ...]]) -> list[T]:
        return [fn(*args) for args in items]

    def close(self) -> None:
        pass


class ProcessRunner:
    """Runs tasks in a pool of ``jobs`` worker processes on this machine (spawned: no state
    of this process leaks into them)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs
        self._pool: ProcessPoolExecutor | None = None
        self._context = multiprocessing.get_context("spawn")

    def map(self, fn: Callable[..., T], items: Sequence[tuple[Any, ...]]) -> list[T]:
        if len(items) <= 1:
            return [fn(*args) for args in items]
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.jobs, mp_context=self._context)
        futures = [self._pool.submit(fn, *args) for args in items]
        return [f.result() for f in futures]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


class DaskRunner:
    """Runs tasks on a Dask distributed cluster (``address``), or on a ``LocalCluster`` of
    ``jobs`` single-threaded worker processes started here (``address="local"``)."""

    def __init__(self, address: str, jobs: int) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as err:
            raise OptionError(
                "`scheduler` needs Dask's distributed scheduler: pip install "
                "'legid[dask]' (or dask[distributed])", option="scheduler", value=address,
            ) from err
        self._cluster = None
        try:
            if address == "local":
                self._cluster = LocalCluster(  # type: ignore[no-untyped-call]
                    n_workers=jobs, threads_per_worker=1, processes=True,
                    dashboard_address=":0")  # any free port: clusters may share a host
                self._client = Client(self._cluster)  # type: ignore[no-untyped-call]
            else:
                self._client = Client(address, timeout=30)  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError) as err:
            if self._cluster is not None:
                self._cluster.close()
            raise OptionError(f"cannot reach the Dask scheduler {address!r} ({err}): give a "
                              "running scheduler's address (tcp://host:8786) or 'local'",
                              option="scheduler", value=address) from err

    def map(self, fn: Callable[..., T], items: Sequence[tuple[Any, ...]]) -> list[T]:
        futures = [self._client.submit(fn, *args, pure=False) for args in items]
        return list(self._client.gather(futures))  # type: ignore[no-untyped-call]

    def close(self) -> None:
        self._client.close()  # type: ignore[no-untyped-call]
        if self._cluster is not None:
            self._cluster.close()


def can_fork() -> bool:
    """Whether work can go to forked workers (Linux: fork is safe there)."""
    return "fork" in multiprocessing.get_all_start_methods() and os.uname().sysname == "Linux"


def worker_signals() -> None:
    """In a forked worker: Ctrl-C is the parent's (it stops the workers), SIGTERM ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def default_jobs() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def runner(jobs: int | None = None, scheduler: str | None = None, *, tasks: int) -> Runner:
    """The runner for ``tasks`` independent tasks: Dask with a ``scheduler``, else up to
    ``jobs`` local processes (default :func:`default_jobs`), serial for one job or task.

    Raises:
        OptionError: ``jobs`` < 1, or the scheduler is unusable.
    """
    if jobs is not None and jobs < 1:
        raise OptionError(f"`jobs` must be a number of processes ≥ 1, got {jobs}",
                          option="jobs", value=jobs)
    n = jobs or default_jobs()
    if scheduler is not None:
        return DaskRunner(scheduler, n)
    if n == 1 or tasks <= 1:
        return SerialRunner()
    return ProcessRunner(min(n, tasks))


__all__ = ["DaskRunner", "ProcessRunner", "Runner", "SerialRunner", "can_fork", "default_jobs",
           "runner", "worker_signals"]
