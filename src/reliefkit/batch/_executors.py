"""Where jobs run: a local process pool, or a Dask cluster (local or remote).

Both take `Task` objects and yield ``(task, outcome)`` as tasks finish, in
completion order; an outcome is what `execute_job` returns, or a failed one
made here when a task ran out of retries. A task is one stage call: a whole
job, or one tile or the stitch of a tiled job. A task runs only after the
tasks it names in ``after`` succeeded; if one of them failed, it does not run
and fails naming it.

Local pool: `concurrent.futures.ProcessPoolExecutor` in the ``spawn`` context
(Open3D's thread pools and ``fork`` do not mix). A worker process that dies
breaks the pool: the pool is rebuilt and the jobs it held are resubmitted,
each at most ``retries`` more times.

Dask: ``client.submit(..., retries=retries, pure=False)``, a stitch task
with its tiles' futures among the arguments, so the scheduler runs it once they
are done, wherever it likes, and any worker may run any tile. A worker that dies
mid-job has its job rescheduled on another worker by the scheduler (up to
``distributed.scheduler.allowed-failures`` times, then `KilledWorker`: set to
``retries`` on a cluster started here, the scheduler's own setting, default 3,
on a running one); exceptions other than reliefkit's own are retried
``retries`` times.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import threading
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from ..errors import InputError
from ._jobfile import Job
from ._worker import execute_after, execute_job, init_pool_worker, run_in_pool

__all__ = ["LocalPool", "DaskExecutor", "Task", "worker_of"]


@dataclass(frozen=True, kw_only=True)
class Task:
    """One stage call of a batch.

    Parameters
    ----------
    id : str
        Unique in the batch: the job's name for a whole job,
        ``<name>@tile<i>`` / ``<name>@stitch`` for the parts of a tiled one.
    job : Job
        The job it belongs to.
    func : callable
        The stage function (module-level, so it travels by reference).
    args : dict
        Its keyword arguments.
    after : tuple of str
        Ids of the tasks that must succeed before this one runs.
    part : str or None
        ``"tile"`` or ``"stitch"`` for the parts of a tiled job; None for a whole job.
    rows : tuple of int or None
        A tile's texel rows ``[r0, r1)``.
    """

    id: str
    job: Job
    func: Callable[..., Any] = field(repr=False)
    args: dict[str, Any] = field(repr=False)
    after: tuple[str, ...] = ()
    part: str | None = None
    rows: tuple[int, int] | None = None


def worker_of(outcome: dict[str, Any]) -> str | None:
    """``host:pid`` of the process that produced ``outcome`` (``?:pid`` without a host), None if none ran it."""
    if "pid" not in outcome:
        return None
    return f"{outcome.get('host', '?')}:{outcome['pid']}"


def _failed(error: str, attempts: int) -> dict[str, Any]:
    return {"status": "failed", "error": error, "seconds": 0.0, "attempts": attempts}


def _blocked(failed: list[str]) -> dict[str, Any]:
    return {**_failed(f"not run: {', '.join(failed)} failed", 0), "blocked": True}


# after an interrupt, how long busy workers get to end their jobs (and remove their temporaries)
# before they are killed: a stage deep in a C call (a BVH build) only sees SIGINT when it returns
_INTERRUPT_GRACE_S = 1.0


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread while child processes are started from it.

    A child inherits the blocked mask through fork and exec, so a Ctrl-C that reaches the
    terminal's whole process group while a worker is still importing cannot print its
    KeyboardInterrupt traceback; the worker unblocks once it ignores SIGINT itself
    (`init_pool_worker`). Here the signal stays pending, and arrives when the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # multiprocessing starts its resource tracker on the first process it spawns, and around that *unblocks*
    # SIGINT and SIGTERM in the spawning thread (rather than restoring its mask): started now, it cannot
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    signals = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class LocalPool:
    """Run jobs in ``processes`` local worker processes (default: every core)."""

    def __init__(self, *, processes: int | None = None, retries: int = 2) -> None:
        self.processes = processes or os.cpu_count() or 1
        self.retries = retries
        self._pool: ProcessPoolExecutor | None = None
        self._context = multiprocessing.get_context("spawn")
        # set on interrupt: a job a worker takes after it does not start (the pool's call queue
        # holds a few tasks that cancelling cannot reach)
        self._stop = self._context.Event()
        self._started = self._context.SimpleQueue()  # task ids, as workers start them
        self._started_ids: set[str] = set()

    @property
    def description(self) -> str:
        return f"local pool of {self.processes} process(es)"

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.processes,
            mp_context=self._context,
            initializer=init_pool_worker,
            initargs=(os.getpid(), self._stop, self._started),
        )

    def _submit(self, task: Task):
        with _sigint_blocked():  # the pool starts its processes on submit
            return self._pool.submit(run_in_pool, task.id, task.func, task.args)

    def run(self, tasks: list[Task]) -> Iterator[tuple[Task, dict[str, Any]]]:
        waiting = [t for t in tasks if t.after]
        queue = deque(t for t in tasks if not t.after)
        running: dict[Any, Task] = {}
        attempts: Counter[str] = Counter()
        ids = {t.id for t in tasks}
        # task id -> final status; a dependency that is not a task of this run never ends
        ended: dict[str, str] = {d: "missing" for t in waiting for d in t.after if d not in ids}
        while queue or running or waiting:
            for task in list(waiting):
                failed = [d for d in task.after if ended.get(d, "done") != "done"]
                if failed:
                    waiting.remove(task)
                    ended[task.id] = "failed"
                    yield task, _blocked(failed)
                elif all(d in ended for d in task.after):
                    waiting.remove(task)
                    queue.append(task)
            if not queue and not running:
                continue  # what still waits was unblocked or failed just above
            if queue and self._pool is None:
                self._pool = self._new_pool()
            while queue:
                task = queue.popleft()
                running[self._submit(task)] = task
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                task = running.pop(future)
                try:
                    outcome = future.result()
                except BrokenProcessPool:
                    broken = True
                    error = "its worker process died (killed, or out of memory)"
                except Exception as exc:  # noqa: BLE001 - a crash inside the stage; retried
                    error = f"{type(exc).__name__}: {exc}"
                else:
                    outcome["attempts"] = attempts[task.id] + 1
                    ended[task.id] = outcome.get("status", "failed")
                    yield task, outcome
                    continue
                attempts[task.id] += 1
                if attempts[task.id] <= self.retries:
                    queue.append(task)
                else:
                    ended[task.id] = "failed"
                    yield task, _failed(f"{error} ({attempts[task.id]} attempts)", attempts[task.id])
            if broken and self._pool is not None:
                # every job the broken pool held fails with it; they are requeued above
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def interrupt(self) -> set[str]:
        """Stop now: no queued job starts, running ones are interrupted (their writes clean up), and
        workers still busy after a short grace are killed. Returns the ids of the tasks that started."""
        self._stop.set()
        if self._pool is not None:
            processes = dict(getattr(self._pool, "_processes", None) or {})
            for pid in processes:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGINT)
            deadline = time.monotonic() + _INTERRUPT_GRACE_S
            while time.monotonic() < deadline and self._busy():
                time.sleep(0.02)
            if self._busy():  # a job still in a C call: kill; the batch removes its temporaries after
                for process in processes.values():
                    with contextlib.suppress(ProcessLookupError, AttributeError):
                        process.kill()
            self.close()
        while not self._started.empty():
            self._started_ids.add(self._started.get())
        return set(self._started_ids)

    def _busy(self) -> list[Any]:
        """The pool's futures still running (handed to a worker and not finished)."""
        pending = getattr(self._pool, "_pending_work_items", None) or {}
        return [item.future for item in list(pending.values()) if item.future.running()]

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
        # importing distributed starts a thread that later starts the cluster's own (and they their
        # processes): under the block, so that all of them inherit it (see below)
        with _sigint_blocked():
            import dask
            from distributed import Client, LocalCluster

        self.retries = retries
        self._cluster = None
        if scheduler is not None:
            try:
                self._client = Client(scheduler, timeout="10s", set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:  # unreachable, refused, or a bad address
                raise InputError(
                    f"cannot reach the Dask scheduler at {scheduler} ({exc}); check --scheduler tcp://HOST:PORT"
                ) from None
            self.description = f"Dask scheduler {scheduler}"
        else:
            n = workers or os.cpu_count() or 1
            # our scheduler: a job whose worker dies is tried again at most `retries` times;
            # no dashboard, and its HTTP server on a free port rather than 8787 (often taken)
            # the cluster's threads and processes start with SIGINT blocked (see _sigint_blocked), so a
            # Ctrl-C reaches only this process, which stops the cluster, not every worker with a traceback
            with dask.config.set({"distributed.scheduler.allowed-failures": retries}), _sigint_blocked():
                self._cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
                    # its log lines (a worker restarted, a comm closed on shutdown) say nothing a job's
                    # outcome does not, and would break the one-line-per-event output
                    silence_logs=logging.CRITICAL,
                )
                self._client = Client(self._cluster, set_as_default=False)
            self.description = f"local Dask cluster of {n} worker(s)"
        self._futures: list[Any] = []
        self._ids: dict[str, str] = {}  # future key -> task id

    def run(self, tasks: list[Task]) -> Iterator[tuple[Task, dict[str, Any]]]:
        from distributed import as_completed

        by_key: dict[str, Task] = {}
        by_id: dict[str, Any] = {}
        for task in tasks:  # a task's dependencies come before it (tiles, then their stitch)
            key = f"relief-{task.id}-{uuid.uuid4().hex[:8]}"
            if task.after:
                deps = [by_id[d] for d in task.after]
                future = self._client.submit(
                    execute_after,
                    task.func,
                    task.args,
                    list(task.after),
                    *deps,
                    key=key,
                    pure=False,
                    retries=self.retries,
                )
            else:
                future = self._client.submit(
                    execute_job, task.func, task.args, key=key, pure=False, retries=self.retries
                )
            by_key[future.key] = task
            by_id[task.id] = future
            self._ids[future.key] = task.id
            self._futures.append(future)
        failed_ids: set[str] = set()
        dependents = Counter(d for task in tasks for d in task.after)
        for future in as_completed(self._futures, loop=self._client.loop):
            task = by_key[future.key]
            try:
                outcome = future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker or a crash, after the retries
                lost = [d for d in task.after if d in failed_ids or by_id[d].status == "error"]
                if lost:  # a dependency erred: this task never ran
                    outcome = _blocked(lost)
                else:
                    name = type(exc).__name__
                    reason = "its worker died every time it ran it" if name == "KilledWorker" else f"{name}: {exc}"
                    outcome = _failed(reason, self.retries + 1)
                failed_ids.add(task.id)
            else:
                outcome.setdefault("attempts", 1)
            # the cluster keeps a result while a future holds it: let go of each once no task needs it
            for key in [task.id, *task.after]:
                if key != task.id:
                    dependents[key] -= 1
                if dependents[key] == 0 and by_id[key].done():
                    by_id[key].release()
            yield task, outcome
        self._futures = []

    def interrupt(self) -> set[str]:
        """Cancel what has not finished; running tasks finish on their workers (atomically).
        Returns the ids of the tasks that had started (those the scheduler had given a worker)."""
        started: set[str] = set()
        busy: list[int] = []
        with contextlib.suppress(Exception):
            # "processing" on the scheduler includes tasks queued on a worker: ask the workers what runs
            running = self._client.run(_executing, wait=True, on_error="ignore")
            states = self._client.run_on_scheduler(_task_states, [f.key for f in self._futures])
            for info in running.values():
                if isinstance(info, dict) and info["executing"]:
                    started |= {self._ids[k] for k in info["executing"] if k in self._ids}
                    busy.append(info["pid"])
            started |= {self._ids[k] for k, state in states.items() if state in ("memory", "erred")}
        with contextlib.suppress(Exception):
            self._client.cancel(self._futures, force=True)
        if self._cluster is not None:
            # a task runs in a worker thread, which nothing interrupts: a busy worker of our own cluster
            # would hold up its close for seconds; the batch removes what its killed job was writing
            for pid in busy:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        self.close()
        return started

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
            self._cluster = None


def _task_states(keys: list[str], dask_scheduler=None) -> dict[str, str]:
    """On the scheduler: the state of each of ``keys`` it knows (``processing``, ``queued``, ...)."""
    tasks = dask_scheduler.tasks
    return {k: tasks[k].state for k in keys if k in tasks}


def _executing(dask_worker=None) -> dict[str, Any]:
    """On a worker: its process id and the keys it is running now (not those waiting in its queue)."""
    return {"pid": os.getpid(), "executing": [ts.key for ts in dask_worker.state.executing]}
