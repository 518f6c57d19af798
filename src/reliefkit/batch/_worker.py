"""What runs inside a worker process (local pool or Dask worker): one stage call.

A stage's own `ReliefError` (bad mesh, missing file) is the job's answer and
comes back as a failed outcome, since running it again would fail the same
way. Anything else (out of memory, a crash in a library) is raised, so the
executor retries the job, bounded, before reporting it failed.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
import warnings
from collections.abc import Callable, Mapping
from typing import Any

from ..errors import ReliefError
from ._call import call_stage

__all__ = ["execute_job", "execute_after", "run_in_pool", "init_pool_worker"]

_PARENT_POLL_S = 0.5
# a pool process's link to its batch: set once by init_pool_worker (per process, never changed)
_POOL: dict[str, Any] = {}


def execute_job(func: Callable[..., Mapping[str, Any]], args: dict[str, Any]) -> dict[str, Any]:
    """Call ``func(**args)`` and describe how it went.

    Returns
    -------
    dict
        ``status`` ("done" or "failed"), ``seconds`` (wall time of the call),
        ``summary`` (the stage's JSON-serialisable summary, on success),
        ``error`` (its one-line message, on failure), ``warnings`` (messages
        the stage warned with, kept for the report instead of printed by the
        worker), ``pid`` and ``host``.

    Notes
    -----
    Warnings are recorded with `warnings.catch_warnings`, which is process-wide:
    a Dask worker running several jobs in threads may mix their warnings.
    """
    start = time.perf_counter()
    outcome: dict[str, Any] = {"pid": os.getpid(), "host": os.uname().nodename}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            summary = call_stage(func, args)
        except ReliefError as exc:
            outcome.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        else:
            outcome.update(status="done", summary=_jsonable(summary))
    outcome["warnings"] = list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
    outcome["seconds"] = time.perf_counter() - start
    return outcome


def execute_after(
    func: Callable[..., Mapping[str, Any]], args: dict[str, Any], names: list[str], *outcomes: dict[str, Any]
) -> dict[str, Any]:
    """`execute_job`, once the tasks ``names`` (whose ``outcomes`` Dask passes in) succeeded.

    A Dask task that depends on others gets their results as arguments; a
    dependency that *failed* (its own bad-input answer) still returned, so this
    checks, and does not run ``func`` after a failed tile.
    """
    failed = [n for n, o in zip(names, outcomes) if o.get("status") != "done"]
    if failed:
        return {
            "status": "failed",
            "error": f"not run: {', '.join(failed)} failed",
            "seconds": 0.0,
            "blocked": True,
            "pid": os.getpid(),
            "host": os.uname().nodename,
        }
    return execute_job(func, args)


def init_pool_worker(parent_pid: int, stop: Any = None, started: Any = None) -> None:
    """Initializer of local pool processes.

    Ctrl-C reaches every process of the terminal's group: an idle worker
    ignores it (the batch process decides), a busy one is interrupted so its
    atomic writes clean up (see `run_in_pool`). A worker whose batch process
    was killed exits instead of finishing jobs nobody will record.

    Parameters
    ----------
    parent_pid : int
        The batch process.
    stop : multiprocessing.Event, optional
        Set by the batch on interrupt: a job taken after it is not started.
    started : multiprocessing.SimpleQueue, optional
        Where each job's task id goes as it starts, so an interrupted batch
        can tell interrupted jobs from ones never started.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the batch starts its workers with SIGINT blocked (a Ctrl-C during their imports would print a
    # traceback); ignored now, a pending one is dropped and later ones reach the job (run_in_pool)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    _POOL.update(stop=stop, started=started)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="reliefkit-parent-watch", daemon=True).start()


def run_in_pool(task_id: str, func: Callable[..., Mapping[str, Any]], args: dict[str, Any]) -> dict[str, Any]:
    """`execute_job` in a local pool process, interruptible by Ctrl-C while it runs; not started
    at all once the batch was interrupted."""
    stop, started = _POOL.get("stop"), _POOL.get("started")
    if stop is not None and stop.is_set():
        return {"status": "not run", "error": "not run: the batch was interrupted", "seconds": 0.0, "pid": os.getpid()}
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if started is not None:
            started.put(task_id)
        return execute_job(func, args)
    except KeyboardInterrupt:
        return {"status": "interrupted", "error": "interrupted", "seconds": 0.0, "pid": os.getpid()}
    finally:
        signal.signal(signal.SIGINT, previous)


def _jsonable(value: Any) -> Any:
    """A JSON-serialisable copy (paths and numpy scalars become strings/numbers)."""

    def default(obj: Any) -> Any:
        if hasattr(obj, "tolist"):
            return obj.tolist()
        return str(obj)

    return json.loads(json.dumps(value, default=default))
