"""Dependencies between the jobs of a batch: who reads whose outputs, and in which order they run.

A job *depends on* (has as a *prerequisite*) another job when

- one of its input files is the other job's output file, or lies inside the
  other job's output folder (``out/bake-spot/normal.png`` inside a bake job's
  ``outdir = "bake-spot"``), or
- it names the other job in its ``after`` key.

A job runs only once every prerequisite ended ``done`` or ``skipped``; its
manifest key is computed from its inputs' content at that moment, after its
prerequisites wrote them (see `run_batch`). A job reading its own output and a
cycle of jobs (``a`` reads ``b``'s output and ``b`` reads ``a``'s) are problems
of the job file, found at plan time, naming the jobs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ._registry import get_job_type

if TYPE_CHECKING:  # _jobfile imports this module
    from ._jobfile import Job

__all__ = ["OutputIndex", "link_jobs", "waves"]


class OutputIndex:
    """Which job writes a path: by its file outputs, or by a folder output holding it.

    Parameters
    ----------
    jobs : sequence of Job
        Jobs with absolute, resolved output paths (as `plan_jobs` makes them).
    """

    def __init__(self, jobs: Sequence[Job]) -> None:
        self._files: dict[str, tuple[str, str]] = {}
        self._folders: dict[str, tuple[str, str]] = {}
        for job in jobs:
            job_type = get_job_type(job.type)
            for param, path in job.outputs.items():
                table = self._folders if job_type.is_folder_output(param) else self._files
                table.setdefault(path, (job.name, param))

    def writers(self, path: str) -> list[tuple[str, str, str]]:
        """The jobs that write ``path`` (absolute): ``(job name, output parameter, output path)`` each,
        the job whose file output it is first, then those whose output folders hold it, innermost first."""
        found = []
        if path in self._files:
            found.append((*self._files[path], path))
        for parent in Path(path).parents:
            folder = str(parent)
            if folder in self._folders:
                found.append((*self._folders[folder], folder))
        return found


def link_jobs(jobs: Sequence[Job], problems: list[str], *, index: OutputIndex | None = None) -> tuple[Job, ...]:
    """Give every job its prerequisites (``after``): the jobs whose outputs it reads and those it named.

    Parameters
    ----------
    jobs : sequence of Job
        The planned jobs; a job's ``after`` holds the names its job-file
        ``after`` key gave (templates filled).
    problems : list of str
        Where each problem goes, one line each: a job reading its own output,
        an ``after`` naming no job of the file, a cycle.
    index : OutputIndex, optional
        Of ``jobs`` (built here if not given).

    Returns
    -------
    tuple of Job
        ``jobs`` in the same order, each with ``after`` = every prerequisite,
        in plan order.
    """
    index = index or OutputIndex(jobs)
    order = {job.name: i for i, job in enumerate(jobs)}
    linked = []
    for job in jobs:
        needs: set[str] = set()
        for name in job.after:
            if name == job.name:
                problems.append(f"job {job.name!r}: key 'after': a job cannot wait for itself; remove {name!r}")
            elif name not in order:
                problems.append(
                    f"job {job.name!r}: key 'after': no job is named {name!r}; name a job of this "
                    "file (relief batch --dry-run lists them)"
                )
            else:
                needs.add(name)
        name_of = get_job_type(job.type).key_name  # a key as job files spell it
        for key, path in job.inputs.items():
            for writer, param, written in index.writers(path):
                if writer != job.name:
                    needs.add(writer)
                elif written == path:  # outputs never overwrite inputs (docs/conventions.md)
                    problems.append(
                        f"job {job.name!r}: key {name_of(param)!r}: the output {path} is its own input, and inputs "
                        "are never overwritten; write the output elsewhere"
                    )
                else:
                    problems.append(
                        f"job {job.name!r}: key {name_of(key)!r}: the input {path} is inside its own output "
                        f"folder {written} (key {name_of(param)!r}), and a job cannot read what it writes; "
                        "read it in another job"
                    )
        linked.append(dataclasses.replace(job, after=tuple(sorted(needs, key=order.__getitem__))))
    problems.extend(_cycles(linked))
    return tuple(linked)


def waves(jobs: Sequence[Job]) -> list[list[str]]:
    """The jobs in rounds: the first round needs nothing, each later one only jobs of rounds before it.

    Prerequisites that are not among ``jobs`` are taken as finished. A batch
    need not run in exactly these rounds (a job starts once its own
    prerequisites ended); this is the order `relief batch --dry-run` prints.

    Returns
    -------
    list of list of str
        Job names, each round in plan order.

    Raises
    ------
    ValueError
        ``jobs`` have a cycle (`plan_jobs` never returns such a plan).
    """
    names = {job.name for job in jobs}
    level: dict[str, int] = {}
    remaining = list(jobs)
    while remaining:
        ready = [j for j in remaining if all(p in level or p not in names for p in j.after)]
        if not ready:
            raise ValueError(f"jobs {[j.name for j in remaining]} wait for each other in a cycle")
        for job in ready:
            level[job.name] = 1 + max((level[p] for p in job.after if p in level), default=-1)
        remaining = [j for j in remaining if j.name not in level]
    rounds: list[list[str]] = [[] for _ in range(1 + max(level.values(), default=-1))]
    for job in jobs:
        rounds[level[job.name]].append(job.name)
    return rounds


def _cycles(jobs: Sequence[Job]) -> list[str]:
    """One problem line per cycle of prerequisites, naming its jobs in order (``a -> b -> a``)."""
    after = {job.name: [p for p in job.after if p != job.name] for job in jobs}
    # peel off every job whose prerequisites can all finish (Kahn); what is left waits on a cycle
    left = set(after)
    changed = True
    while changed:
        changed = False
        for name in [n for n in after if n in left]:
            if not any(p in left for p in after[name]):
                left.discard(name)
                changed = True
    problems, reported = [], set()
    for start in [job.name for job in jobs if job.name in left]:
        # every job left has a prerequisite left: following them must come back to a job seen on the way
        path, seen, node = [], {}, start
        while node not in seen and node not in reported:
            seen[node] = len(path)
            path.append(node)
            node = next(p for p in after[node] if p in left)
        if node in reported:  # it only waits on a cycle reported already
            continue
        cycle = path[seen[node] :]
        reported.update(cycle)
        chain = " -> ".join(repr(n) for n in [*cycle, cycle[0]])
        problems.append(
            f"jobs {chain} form a cycle (each reads the next one's output or waits for it in 'after'), "
            "so none of them can run; remove one of those inputs or 'after' entries"
        )
    return problems
