"""Where jobs run: a local process pool, or a Dask cluster (local or remote).

Both take ``(job, func, args)`` tasks and yield ``(job, outcome)`` as jobs
finish, in completion order; an outcome is what `execute_job` returns, or a
failed one made here when a job ran out of retries.

Local pool: `concurrent.futures.ProcessPoolExecutor` in the ``spawn`` context
(Open3D's thread pools and ``fork`` do not mix). A worker process that dies
breaks the pool: the pool is rebuilt and the jobs it held are resubmitted,
each at most ``retries`` more times.

Dask: ``client.submit(..., retries=retries, pure=False)``. A worker that dies
mid-job has its job rescheduled on another worker by the scheduler (up to
``distributed.scheduler.allowed-failures`` times, then `KilledWorker`: set to
``retries`` on a cluster started here, the scheduler's own setting, default 3,
on a running one); exceptions other than reliefkit's own are retried
``retries`` times.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..errors import InputError
from ._jobfile import Job
from ._worker import execute_job, init_pool_worker, run_in_pool

__all__ = ["LocalPool", "DaskExecutor", "Task"]

Task = tuple[Job, Callable[..., Any], dict[str, Any]]


def _failed(error: str, attempts: int) -> dict[str, Any]:
    return {"status": "failed", "error": error, "seconds": 0.0, "attempts": attempts}


class LocalPool:
    """Run jobs in ``processes`` local worker processes (default: every core)."""

    def __init__(self, *, processes: int | None = None, retries: int = 2) -> None:
        self.processes = processes or os.cpu_count() or 1
        self.retries = retries
        self._pool: ProcessPoolExecutor | None = None

    @property
    def description(self) -> str:
        return f"local pool of {self.processes} process(es)"

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.processes,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=init_pool_worker,
            initargs=(os.getpid(),),
        )

    def run(self, tasks: list[Task]) -> Iterator[tuple[Job, dict[str, Any]]]:
        queue = deque(tasks)
        running: dict[Any, Task] = {}
        attempts: Counter[str] = Counter()
        while queue or running:
            if queue and self._pool is None:
                self._pool = self._new_pool()
            while queue:
                task = queue.popleft()
                running[self._pool.submit(run_in_pool, task[1], task[2])] = task
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                task = running.pop(future)
                job = task[0]
                try:
                    outcome = future.result()
                except BrokenProcessPool:
                    broken = True
                    error = "its worker process died (killed, or out of memory)"
                except Exception as exc:  # noqa: BLE001 - a crash inside the stage; retried
                    error = f"{type(exc).__name__}: {exc}"
                else:
                    outcome["attempts"] = attempts[job.name] + 1
                    yield job, outcome
                    continue
                attempts[job.name] += 1
                if attempts[job.name] <= self.retries:
                    queue.append(task)
                else:
                    yield job, _failed(f"{error} ({attempts[job.name]} attempts)", attempts[job.name])
            if broken and self._pool is not None:
                # every job the broken pool held fails with it; they are requeued above
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def interrupt(self) -> None:
        """Stop: cancel queued jobs, interrupt running ones (their writes clean up)."""
        if self._pool is None:
            return
        processes = dict(getattr(self._pool, "_processes", None) or {})
        for pid in processes:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGINT)
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """Run jobs on a Dask cluster: the one at ``scheduler``, or ``workers`` local processes.

    The stage functions travel by reference, so every worker needs reliefkit
    installed, and the paths in the jobs must be valid on the workers (a shared
    file system for a remote cluster).
    """

    def __init__(self, *, scheduler: str | None = None, workers: int | None = None, retries: int = 2) -> None:
        import dask
        from distributed import Client, LocalCluster

        self.retries = retries
        self._cluster = None
        if scheduler is not None:
            try:
                self._client = Client(scheduler, timeout="10s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); check --scheduler tcp://HOST:PORT") from None
            self.description = f"Dask scheduler {scheduler}"
        else:
            n = workers or os.cpu_count() or 1
            # our scheduler: a job whose worker dies is tried again at most `retries` times;
            # no dashboard, and its HTTP server on a free port rather than 8787 (often taken)
            with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
                self._cluster = LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                    scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
                )
            self._client = Client(self._cluster, set_as_default=False)
            self.description = f"local Dask cluster of {n} worker(s)"
        self._futures: list[Any] = []

    def run(self, tasks: list[Task]) -> Iterator[tuple[Job, dict[str, Any]]]:
        from distributed import as_completed

        by_key = {}
        for job, func, args in tasks:
            future = self._client.submit(
                execute_job, func, args, key=f"relief-{job.name}-{uuid.uuid4().hex[:8]}", pure=False, retries=self.retries
            )
            by_key[future.key] = job
            self._futures.append(future)
        for future in as_completed(self._futures, loop=self._client.loop):
            job = by_key[future.key]
            try:
                outcome = future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker or a crash, after the retries
                name = type(exc).__name__
                reason = "its worker died every time it ran it" if name == "KilledWorker" else f"{name}: {exc}"
                outcome = _failed(reason, self.retries + 1)
            else:
                outcome.setdefault("attempts", 1)
            future.release()
            yield job, outcome
        self._futures = []

    def interrupt(self) -> None:
        """Cancel what has not finished; running tasks finish on their workers (atomically)."""
        with contextlib.suppress(Exception):
            self._client.cancel(self._futures, force=True)
        self.close()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
            self._cluster = None
