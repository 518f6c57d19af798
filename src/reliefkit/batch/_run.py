"""Running a batch: skip what is current, run the rest, record each job as it ends.

Only this process writes the manifest and ``batch.json`` (both atomically, after
every job, and after every tile of a tiled job), so a batch killed at any moment
leaves a valid manifest naming the jobs (and tiles) that completed, and each
stage's outputs are whole files or absent.

Jobs that read other jobs' outputs (``Job.after``) run in waves: a wave is
every job whose prerequisites have all ended, hashed and checked against the
manifest only then, so a dependent's key covers the bytes its prerequisites
just wrote (an upstream job rerun to the same bytes leaves its dependents
skipped; changed bytes rerun them). Each wave goes through the same executor,
and within a wave the executor runs as before (tiles, then their stitch). A job
whose prerequisite failed or was interrupted does not run: it ends ``failed``,
its error naming the prerequisite.
"""

from __future__ import annotations

import contextlib
import os
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any, Literal

from .._atomic import atomic_write_text, remove_stale_temporaries
from .._progress import ProgressCallback, report
from ..errors import InputError
from ._executors import DaskExecutor, LocalPool, Task, worker_of
from ._jobfile import BatchPlan, Job
from ._lock import batch_lock
from ._manifest import Manifest, collect_outputs, file_digest, job_key, remove_temporaries
from ._ownership import BATCH_JSON, CLAIMS_NAME, Claims, check_ownership
from ._registry import get_job_type
from ._tiled import TiledJobs
from ._tiles import clear_tiles, tile_folder

__all__ = ["JobResult", "BatchResult", "run_batch"]

# "pending" appears only in the batch.json of a batch still running (or killed); "not run": an
# interrupt stopped the batch before the job started
Status = Literal["done", "skipped", "failed", "interrupted", "not run", "pending"]
_STATUSES = ("done", "skipped", "failed", "interrupted", "not run", "pending")
_ADDRESS = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")


@dataclass(frozen=True, kw_only=True)
class JobResult:
    """How one job of a batch ended.

    ``seconds`` is the stage call's wall time in its worker (0 when skipped);
    ``outputs`` are absolute paths; ``error`` is the one-line reason of a failure.
    A tiled job's ``seconds`` add up its tiles' and its stitch's (``stitch_seconds``);
    ``tiles`` holds one dict per tile: ``rows`` [r0, r1), ``status`` (``skipped``
    when a previous run's tile was reused), ``seconds``, ``worker``, ``attempts``,
    ``error``; ``worker`` and ``attempts`` are the stitch's.
    """

    name: str
    type: str
    status: Status
    seconds: float = 0.0
    outputs: tuple[str, ...] = ()
    error: str | None = None
    attempts: int = 0
    worker: str | None = None
    warnings: tuple[str, ...] = ()
    summary: dict[str, Any] | None = None
    tiles: tuple[dict[str, Any], ...] = ()
    stitch_seconds: float | None = None

    def to_dict(self) -> dict[str, Any]:
        data = {
            "name": self.name,
            "type": self.type,
            "status": self.status,
            "seconds": round(self.seconds, 3),
            "outputs": list(self.outputs),
            "error": self.error,
            "attempts": self.attempts,
            "worker": self.worker,
            "warnings": list(self.warnings),
            "summary": self.summary,
        }
        if self.tiles:
            data["tiles"] = [dict(t) for t in self.tiles]
            data["stitch_seconds"] = None if self.stitch_seconds is None else round(self.stitch_seconds, 3)
        return data


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    """Every job's result, in plan order, and the batch's wall time in seconds."""

    output: str
    executor: str
    seconds: float
    results: tuple[JobResult, ...]
    started: str = ""
    notes: tuple[str, ...] = field(default=())

    def count(self, status: Status) -> int:
        return sum(r.status == status for r in self.results)

    @property
    def failed(self) -> tuple[JobResult, ...]:
        """The jobs that did not finish: failed, interrupted, or not run because of an interrupt."""
        return tuple(r for r in self.results if r.status in ("failed", "interrupted", "not run"))

    def to_dict(self) -> dict[str, Any]:
        """The content of ``batch.json``."""
        return {
            "output": self.output,
            "executor": self.executor,
            "started": self.started,
            "seconds": round(self.seconds, 3),
            "counts": {s: self.count(s) for s in _STATUSES},
            "notes": list(self.notes),
            "jobs": [r.to_dict() for r in self.results],
        }


def run_batch(
    plan: BatchPlan,
    *,
    processes: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    retries: int = 2,
    progress: ProgressCallback | None = None,
    on_result: Callable[[JobResult], None] | None = None,
) -> BatchResult:
    """Run every job of ``plan`` that is not already complete and current, each after its prerequisites.

    Parameters
    ----------
    plan : BatchPlan
        From `load_jobfile` or `plan_jobs`.
    processes : int, optional
        Size of the local process pool (default: every core). Used unless
        ``workers`` or ``scheduler`` is given.
    workers : int, optional
        Start a local Dask cluster of this many single-threaded worker processes.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``) to submit to.
    force : bool
        Rerun every job, current or not.
    retries : int
        How many more times a job is tried after its worker died or it raised
        something other than a `ReliefError` (which is final: bad input fails
        the same way twice).
    progress : callable, optional
        ``progress(finished, total, label)`` after each job (skipped ones, and
        ones not run because a prerequisite failed, included).
    on_result : callable, optional
        Called with each `JobResult` as its job ends (for a log line per job).

    Returns
    -------
    BatchResult
        Also written to ``batch.json`` in the output folder.

    Raises
    ------
    InputError
        Both ``workers`` and ``scheduler``, a negative count, or jobs whose
        ``after`` form a cycle (a plan not made by `plan_jobs`).
    FolderBusy
        Another batch holds the output folder (see `batch_lock`).
    KeyboardInterrupt
        Re-raised after queued jobs were cancelled, running ones interrupted and
        ``batch.json`` written with their status ``interrupted`` (those that had
        started) or ``not run``.
    """
    if workers is not None and scheduler is not None:
        raise InputError("give either workers (a local Dask cluster) or scheduler (a running one), not both")
    if processes is not None and (workers is not None or scheduler is not None):
        # the pool size means nothing to a Dask cluster: refuse rather than silently drop one
        raise InputError(
            "give either processes (a local pool, -j) or a Dask cluster (--workers or --scheduler), not both"
        )
    if scheduler is not None:
        check_scheduler_address(scheduler)
    for name, value, least in (("processes", processes, 1), ("workers", workers, 1), ("retries", retries, 0)):
        if value is not None and value < least:
            raise InputError(f"{name} must be at least {least}, got {value}")
    try:
        plan.waves()
    except ValueError as exc:  # only a plan made by hand: plan_jobs reports cycles as job-file problems
        raise InputError(f"the plan cannot run: {exc}; break the cycle in the jobs' 'after'") from None
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    clock = time.perf_counter()
    output = plan.output
    check_plan(plan)  # before the lock: a refused plan writes nothing, not even the lock file
    with batch_lock(output):
        manifest = check_plan(plan)  # again under the lock: another batch may have ended meanwhile
        Claims(output).claim(plan.jobs)  # before any job writes: what it writes stays recognisably ours
        # left by a batch killed while writing its own files
        remove_stale_temporaries(*(output / n for n in ("manifest.json", BATCH_JSON, CLAIMS_NAME)))
        return _Run(
            plan, manifest, started=started, clock=clock, force=force, progress=progress, on_result=on_result
        ).run(processes=processes, workers=workers, scheduler=scheduler, retries=retries)


class _Run:
    """One run of a plan under its folder's lock: settle, dispatch and record each wave, report each job."""

    def __init__(
        self,
        plan: BatchPlan,
        manifest: Manifest,
        *,
        started: str,
        clock: float,
        force: bool,
        progress: ProgressCallback | None,
        on_result: Callable[[JobResult], None] | None,
    ) -> None:
        self.plan, self.manifest, self.started, self.clock, self.force = plan, manifest, started, clock, force
        self.progress, self.on_result = progress, on_result
        self.notes = ["manifest.json was unreadable; every job was rerun"] if manifest.was_unreadable else []
        self.results: dict[str, JobResult] = {}
        self.keys: dict[str, str] = {}
        self.digests: dict[str, str] = {}
        self.description = "none (every job was current)"

    def finish(self, result: JobResult) -> None:
        self.results[result.name] = result
        report(self.progress, len(self.results), len(self.plan.jobs), result.name)
        if self.on_result is not None:
            self.on_result(result)

    def snapshot(self, started: set[str] | None = None) -> BatchResult:
        """Every job's result so far; the others ``pending``, or after an interrupt ``interrupted`` if
        they had ``started`` and ``not run`` otherwise."""

        def unfinished(job: Job) -> JobResult:
            if started is None:
                return JobResult(name=job.name, type=job.type, status="pending")
            if job.name in started:
                return JobResult(
                    name=job.name, type=job.type, status="interrupted", error="interrupted before it finished"
                )
            return JobResult(name=job.name, type=job.type, status="not run", error="not run: the batch was interrupted")

        ordered = tuple(self.results.get(j.name) or unfinished(j) for j in self.plan.jobs)
        return BatchResult(
            output=str(self.plan.output),
            executor=self.description,
            seconds=time.perf_counter() - self.clock,
            results=ordered,
            started=self.started,
            notes=tuple(self.notes),
        )

    def write_report(self, started: set[str] | None = None) -> BatchResult:
        batch = self.snapshot(started)
        atomic_write_text(self.plan.output / BATCH_JSON, _dumps(batch.to_dict()))
        return batch

    def run(self, *, processes: int | None, workers: int | None, scheduler: str | None, retries: int) -> BatchResult:
        plan, manifest, keys = self.plan, self.manifest, self.keys
        begun = time.time()
        by_name = {job.name: job for job in plan.jobs}
        pending = [by_name[name] for names in plan.waves() for name in names]  # dependency order
        to_run: list[Job] = []  # every job handed to the executor, over all waves
        executor: LocalPool | DaskExecutor | None = None
        tiled = TiledJobs(manifest)
        try:
            # in waves: a job is hashed, and skipped or run, once its prerequisites ended, so its key
            # covers what they wrote; one executor serves every wave
            while wave := _settle_ready(
                pending, set(by_name), self.results, keys, self.digests, manifest, force=self.force, finish=self.finish
            ):
                if executor is None:
                    # connect first: an unreachable scheduler must leave the manifest as it was
                    if scheduler is not None or workers is not None:
                        executor = DaskExecutor(scheduler=scheduler, workers=workers, retries=retries)
                    else:
                        executor = LocalPool(processes=processes, retries=retries)
                    self.description = executor.description
                to_run.extend(wave)
                tasks: list[Task] = []
                for job in wave:
                    remove_temporaries(job)
                    if job.tiles:  # keeps the tiles that verify; drops the outputs
                        tasks.extend(tiled.tasks(job, keys[job.name], force=self.force))
                    else:
                        manifest.entries.pop(job.name, None)
                        _clear_tiles_of(job)  # of an earlier, tiled and unfinished, run of it
                        tasks.append(Task(id=job.name, job=job, func=get_job_type(job.type).func, args=job.args))
                # an entry with outputs means "these are whole and current": not while being redone
                manifest.save()
                for task, outcome in executor.run(tasks):
                    job = task.job
                    if task.part is not None:
                        outcome = tiled.report(task, outcome)
                        if outcome is None:  # more tiles to come; this one is in the manifest
                            continue
                    result = _record(job, outcome, keys[job.name], manifest)
                    if job.tiles and result.status == "done":  # its stitched outputs are recorded
                        _clear_tiles_of(job)
                    self.finish(result)
                    self.write_report()
        except KeyboardInterrupt:
            started_tasks = executor.interrupt() if executor is not None else set()
            started = {t.split("@", 1)[0] for t in started_tasks}  # a tiled job's tasks are NAME@tileI
            # a task a worker began between the executor's last look and the cancel may have written its outputs
            started |= _wrote_since(to_run, begun)
            for job in to_run:  # their workers were stopped: what they were writing is left behind
                remove_temporaries(job)
            _adopt_recorded(to_run, keys, manifest, self.results)
            self.write_report(started)
            raise
        finally:
            if executor is not None:
                executor.close()
        return self.write_report()


def _wrote_since(jobs: Sequence[Job], since: float) -> set[str]:
    """The jobs with an output file (:func:`collect_outputs`: in its folder outputs too) modified since ``since``."""

    def fresh(path: str) -> bool:
        with contextlib.suppress(OSError):
            return os.stat(path).st_mtime >= since
        return False

    return {job.name for job in jobs if any(fresh(p) for p in collect_outputs(job, None))}


def check_scheduler_address(address: str) -> None:
    """Raise `InputError` unless ``address`` has the form ``tcp://HOST:PORT`` (PORT 1 to 65535).

    Checked before connecting: Dask takes a malformed address for a host name,
    fails deep inside its comm layer and leaves a client that hangs on close.
    """
    match = _ADDRESS.fullmatch(address)
    if match is None or not 0 < int(match["port"]) < 65536:
        raise InputError(
            f"scheduler address {address!r} is not of the form tcp://HOST:PORT "
            "(e.g. tcp://127.0.0.1:8786); give the address the Dask scheduler prints"
        )


def check_plan(plan: BatchPlan) -> Manifest:
    """The checks a plan gets before anything runs that need its output folder; returns its manifest (read only).

    What `run_batch` refuses here, ``relief batch --dry-run`` refuses too: an
    output folder that is a file, and any output over a file, or into a
    folder, that this batch did not write (`check_ownership`), which covers
    an output over a user's file that another job reads.
    """
    if plan.output.exists() and not plan.output.is_dir():
        raise InputError(f"the batch output folder {plan.output} is an existing file; choose a folder")
    manifest = Manifest(plan.output)
    check_ownership(plan.jobs, plan.output, manifest, Claims(plan.output))
    return manifest


def _settle_ready(
    pending: list[Job],
    planned: set[str],
    results: dict[str, JobResult],
    keys: dict[str, str],
    digests: dict[str, str],
    manifest: Manifest,
    *,
    force: bool,
    finish: Callable[[JobResult], None],
) -> list[Job]:
    """Take from ``pending`` every job whose prerequisites have all ended; return those to run now.

    A ready job whose prerequisite did not end ``done`` or ``skipped`` fails
    without running; the others get their key from their inputs' content as it
    is now, and are skipped if the manifest holds them current. ``pending`` is
    in dependency order, so a job skipped (or failed) here makes its dependents
    later in the list ready in the same pass. The jobs returned need none of
    each other; their dependents stay in ``pending`` for the next call.
    Prerequisites not in ``planned`` (the plan's job names) count as ended.
    """
    wave: list[Job] = []
    waiting: list[Job] = []
    for job in pending:
        prerequisites = [p for p in job.after if p in planned]
        if not all(p in results for p in prerequisites):
            waiting.append(job)
            continue
        unfinished = [p for p in prerequisites if results[p].status not in ("done", "skipped")]
        if unfinished:
            reasons = ", ".join(f"{p!r} {results[p].status}" for p in unfinished)
            finish(JobResult(name=job.name, type=job.type, status="failed", error=f"not run: prerequisite {reasons}"))
            continue
        try:
            for path in job.inputs.values():
                if path not in digests:  # read once its writer (if any) has ended
                    digests[path] = file_digest(path)
        except OSError as exc:  # gone or unreadable since the plan was made, or a prerequisite did not write it
            why = f" (not written by {' or '.join(repr(p) for p in prerequisites)})" if prerequisites else ""
            finish(JobResult(name=job.name, type=job.type, status="failed", error=f"cannot read input: {exc}{why}"))
            continue
        keys[job.name] = job_key(job, digests=digests)
        if not force and manifest.is_current(job.name, keys[job.name]):
            _clear_tiles_of(job)
            finish(
                JobResult(name=job.name, type=job.type, status="skipped", outputs=tuple(manifest.outputs_of(job.name)))
            )
        else:
            wave.append(job)
    pending[:] = waiting
    return wave


def _adopt_recorded(jobs: list[Job], keys: dict[str, str], manifest: Manifest, results: dict[str, JobResult]) -> None:
    """After an interrupt, report as done the jobs the manifest recorded but the batch had not reported yet.

    The interrupt (Ctrl-C, SIGTERM) can land anywhere, also between hashing a
    job's outputs into the manifest and adding its result, or in the middle of
    writing the manifest. An entry with outputs under this run's key was
    recorded in this run (jobs to redo lose theirs before anything runs), so
    its outputs are whole: batch.json must say ``done`` and the manifest on
    disk must hold it, or the two would disagree about the job.
    """
    for job in jobs:
        entry = manifest.entries.get(job.name) or {}
        if job.name not in results and entry.get("outputs") and entry.get("key") == keys.get(job.name):
            results[job.name] = JobResult(
                name=job.name,
                type=job.type,
                status="done",
                outputs=tuple(manifest.outputs_of(job.name)),
                seconds=float(entry.get("seconds", 0.0)),
            )
    manifest.save()


def _clear_tiles_of(job: Job) -> None:
    """Delete the tile folder of a job of a tiled type: once its stitch is recorded, and when it runs
    whole or is current (a batch killed between recording the stitch and deleting the tiles left it)."""
    job_type = get_job_type(job.type)
    if job_type.tiling is not None:
        clear_tiles(tile_folder(job.outputs, job_type.tile_folder_param))


def _record(job: Job, outcome: dict[str, Any], key: str, manifest: Manifest) -> JobResult:
    stitch = outcome.get("stitch_seconds")
    common = dict(
        name=job.name,
        type=job.type,
        seconds=float(outcome.get("seconds", 0.0)),
        attempts=int(outcome.get("attempts", 1)),
        worker=worker_of(outcome),
        warnings=tuple(outcome.get("warnings", ())),
        tiles=tuple(outcome.get("tiles", ())),
        stitch_seconds=None if stitch is None else float(stitch),
    )
    # a worker killed mid-write (then retried elsewhere) left its temporary file: nothing writes there now
    remove_temporaries(job)
    if outcome.get("status") != "done":
        status = outcome.get("status") if outcome.get("status") in ("interrupted", "not run") else "failed"
        return JobResult(status=status, error=str(outcome.get("error", "unknown error")), **common)
    summary = outcome.get("summary")
    files = collect_outputs(job, summary, exclude=manifest.not_outputs_of(job.name))
    if not files:
        where = ", ".join(job.outputs.values())
        return JobResult(
            status="failed", error=f"the stage returned but wrote no output file in {where}", summary=summary, **common
        )
    manifest.record(job.name, key, files, seconds=common["seconds"])
    return JobResult(
        status="done", outputs=tuple(files), summary=summary if isinstance(summary, dict) else None, **common
    )


def _dumps(data: dict[str, Any]) -> str:
    import json

    return json.dumps(data, indent=1) + "\n"
