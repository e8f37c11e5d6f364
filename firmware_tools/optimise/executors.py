"""Where physics evaluations run: this process, local processes, or a Dask cluster.

The physics check is Python-driven (MuJoCo plus the runtime loop), so it spreads over
processes, not threads. An :class:`Executor` maps a picklable function over jobs and
returns the results in order; the optimiser's physics scorer uses one for the whole
run (a pool is started once, not once per generation).

A Dask cluster (``pip install firmware-tools[cluster]``) is reached by its scheduler's
address, or started here on 127.0.0.1 with ``local``. Tasks whose worker dies are
rescheduled by the scheduler on another worker (Dask's ``allowed_failures``), and an
exception in a task is retried ``retries`` times, so a lost worker costs its tasks a
retry, not the run. Results do not depend on where they ran: each job is a
deterministic physics check of one gait.

Workers never outlive the process that started them, and leave Ctrl-C to it
(:func:`worker_init`: a pool's initializer, and a local cluster's worker preload): they
ignore SIGINT and SIGHUP (a terminal sends those to the whole process group; the parent
stops the pool), and die with their parent, even one killed with SIGKILL (Linux's
``PR_SET_PDEATHSIG``; elsewhere a thread watching the parent's pid).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

from firmware_tools.io.errors import UserError


class Executor(ABC):
    """Maps a function over jobs, results in order."""

    @abstractmethod
    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]: ...

    @abstractmethod
    def describe(self) -> str:
        """Where the work runs, for progress lines: "2 local processes", "cluster ..."."""

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release the pool or the cluster connection."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Serial(Executor):
    """Everything in this process (one worker, or a single job)."""

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]:
        return [fn(j) for j in jobs]

    def describe(self) -> str:
        return "this process"


class LocalProcesses(Executor):
    """A pool of forked processes on this machine, started on first use and kept."""

    def __init__(self, workers: int) -> None:
        self.workers = max(1, workers)
        self._pool: Any = None

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]:
        if self.workers <= 1 or len(jobs) <= 1:
            return [fn(j) for j in jobs]
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(self.workers,
                                             mp_context=multiprocessing.get_context("fork"),
                                             initializer=worker_init, initargs=(os.getpid(),))
        chunk = max(1, len(jobs) // (4 * self.workers))
        return list(self._pool.map(fn, jobs, chunksize=chunk))

    def describe(self) -> str:
        return f"{self.workers} local processes"

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """A Dask distributed cluster: ``address`` of a running scheduler, or ``"local"`` for a
    cluster of ``workers`` processes started here, bound to 127.0.0.1."""

    def __init__(self, address: str, workers: int | None = None, retries: int = 2) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise UserError("--cluster needs Dask distributed: pip install "
                            "'firmware-tools[cluster]' (or run without --cluster)") from None
        self.retries = retries
        self._cluster: Any = None
        self._quiet_close = False
        if address == "local":
            n = workers or default_processes()
            self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                         host="127.0.0.1", dashboard_address=None,
                                         silence_logs=40, preload=[__name__])
            try:
                self.client = Client(self._cluster)
            except BaseException:  # no cluster left running behind a failed start
                self._cluster.close()
                raise
        else:
            try:
                self.client = Client(address, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"--cluster {address}: cannot reach the Dask scheduler ({exc}); "
                                "check the address (tcp://HOST:8786) and that it runs") from None
        self.address = address

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]:
        futures = self.client.map(fn, list(jobs), pure=False, retries=self.retries)
        try:
            return self.client.gather(futures)
        except BaseException:  # an interrupt: no task left running for nothing
            self._quiet_close = True
            with contextlib.suppress(Exception):
                self.client.cancel(futures)
            raise

    def workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def describe(self) -> str:
        where = "local cluster" if self._cluster is not None else f"cluster {self.address}"
        return f"{where}, {self.workers()} workers"

    def close(self) -> None:
        if self._quiet_close:  # the gathers cut short end in the client's loop: unheard
            with contextlib.suppress(Exception):
                self.client.loop.asyncio_loop.set_exception_handler(lambda loop, ctx: None)
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_WATCH_PERIOD = 0.5  # s: the fallback's look at the parent's pid


def die_with_parent(sig: int = signal.SIGKILL) -> bool:
    """Have Linux send ``sig`` to this process when its parent dies (``prctl``
    ``PR_SET_PDEATHSIG``); False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(parent_pid: int, period: float = PARENT_WATCH_PERIOD) -> threading.Thread:
    """A daemon thread that ends this process once its parent ``parent_pid`` is gone (the
    fallback of :func:`die_with_parent`: an orphan is adopted by another process)."""
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(period)
        os._exit(1)

    t = threading.Thread(target=watch, name="watch-parent", daemon=True)
    t.start()
    return t


def worker_init(parent_pid: int) -> None:
    """A worker process's first act: SIGINT and SIGHUP ignored (its parent handles them
    and stops the pool), SIGTERM back to its default (a forked worker inherits its
    parent's handlers; a pool is terminated with it), and death with ``parent_pid``."""
    for name in ("SIGINT", "SIGHUP"):
        if (sig := getattr(signal, name, None)) is not None:
            signal.signal(sig, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if not die_with_parent():
        watch_parent(parent_pid)
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)


def dask_setup(worker: object) -> None:
    """Dask's worker preload hook (``LocalCluster(preload=[this module])``): the local
    cluster's worker processes are this process's children, set up as a pool's."""
    worker_init(os.getppid())


def default_processes() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def make_executor(cluster: str | None, workers: int | None) -> Executor:
    """``--cluster ADDRESS|local`` as an executor; without it, local processes."""
    if cluster:
        return DaskExecutor(cluster, workers)
    n = workers or default_processes()
    return LocalProcesses(n) if n > 1 else Serial()
