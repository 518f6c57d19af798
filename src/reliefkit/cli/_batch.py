"""``relief batch``: run a TOML job file locally or on a Dask cluster."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table
from rich.text import Text

from ..batch import BatchPlan, JobResult, check_plan, get_job_type, load_jobfile, run_batch, tile_count_label
from ..errors import InputError, ProcessingError
from ._progress import console, progress_bar


class BatchInterrupted(ProcessingError):
    """Ctrl-C or SIGTERM stopped the batch (exit 130, as a shell reports SIGINT)."""

    exit_code = 130


_STYLES = {
    "done": "green",
    "skipped": "dim",
    "failed": "bold red",
    "interrupted": "yellow",
    "not run": "yellow",
    "pending": "dim",
}


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Let Ctrl-C (SIGINT) and ``kill`` (SIGTERM) stop a batch, whatever the shell left them as.

    A shell starting a command in the background (``relief batch ... &`` in a script) leaves SIGINT
    ignored, and Python keeps it so: the workers would still be interrupted and the batch go on.
    """

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _print_plan(plan: BatchPlan) -> None:
    tiled = [job for job in plan.jobs if job.tiles]
    chained = any(job.after for job in plan.jobs)
    tasks = len(plan.jobs) + sum(len(job.tiles) for job in tiled)
    title = f"{len(plan.jobs)} job(s) -> {plan.output}"
    if tiled:
        title += f" ({tasks} tasks: {len(tiled)} job(s) in tiles, each stitched after its tiles)"
    table = Table(title=title, show_lines=False)
    columns = (
        ("job", "type", "inputs", "outputs", "options")
        + (("after",) if chained else ())
        + (("tiles",) if tiled else ())
    )
    for column in columns:
        table.add_column(column, overflow="fold")
    for job in plan.jobs:
        key = get_job_type(job.type).key_name  # each key as the job file spells it
        options = {key(k): v for k, v in job.args.items() if k not in job.inputs and k not in job.outputs}
        row = [
            job.name,
            job.type,
            "\n".join(f"{key(k)}={v}" for k, v in job.inputs.items()),
            "\n".join(f"{key(k)}={v}" for k, v in job.outputs.items()),
            json.dumps(options, default=str),
        ]
        if chained:
            row.append("\n".join(job.after))
        if tiled:
            row.append(str(len(job.tiles)) if job.tiles else "")
        table.add_row(*map(Text, row))  # as text: a path or name with [brackets] is not console markup
    console.print(table)
    for job in tiled:  # below the table, where a narrow terminal does not fold the bands
        console.print(f"{job.name}: {tile_count_label(job.tiles)}, then one stitch", highlight=False)
    if chained:  # a job starts once every job it reads from (its 'after') has ended
        for number, names in enumerate(plan.waves(), start=1):
            console.print(f"order {number}: {', '.join(names)}", highlight=False)


def _print_types() -> None:
    """Every job type's keys: inputs, outputs (with their default paths) and options (with their defaults)."""
    from ..batch import describe_job_type, job_types

    for name in job_types():
        table = Table(title=f'type = "{name}"', show_lines=False, title_justify="left")
        for column in ("key", "kind", "meaning"):
            table.add_column(column, overflow="fold")
        for key, kind, meaning in describe_job_type(name):
            table.add_row(Text(key), Text(kind), Text(meaning))
        console.print(table)
    console.print(
        "Every job also takes type, name (a template of {stem} {filename} {dir} {type}) and after "
        "(a list of job names); [defaults] and [defaults.TYPE] tables set keys for many jobs.",
        highlight=False,
        markup=False,  # [defaults] is text, not a console style
    )


def batch_command(
    jobfile: Annotated[
        Optional[Path],
        typer.Argument(
            help="TOML job file: a 'defaults' table and a 'jobs' array of tables (see reliefkit.batch).",
            exists=True,
            dir_okay=False,
        ),
    ] = None,
    list_types: Annotated[
        bool,
        typer.Option(
            "--list-types", help="List every job type's keys (inputs, outputs, options with their defaults) and exit."
        ),
    ] = False,
    output: Annotated[
        Optional[Path],
        typer.Option(
            "-o", "--output", help="Output folder (default: the file's 'output' key, else <stem>-out beside it)."
        ),
    ] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the expanded jobs and exit.")] = False,
    processes: Annotated[
        Optional[int], typer.Option("--processes", "-j", help="Local pool size (default: every core).")
    ] = None,
    workers: Annotated[
        Optional[int], typer.Option("--workers", help="Start a local Dask cluster of N worker processes.")
    ] = None,
    scheduler: Annotated[
        Optional[str], typer.Option("--scheduler", help="Submit to a running Dask scheduler, tcp://HOST:PORT.")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Redo every job, even complete and current ones.")] = False,
    retries: Annotated[int, typer.Option("--retries", help="Retries of a job whose worker died or crashed.")] = 2,
) -> None:
    """Run many displace / bake / render / compare jobs; re-runs skip what is done.

    Each job's keys are the options of its stage (as in the library's *_files
    functions); a glob in an input expands to one job per file. A job whose input
    is another job's output (or a file in its output folder) runs after that job,
    in the order --dry-run prints. The output folder
    gets manifest.json (what is complete) and batch.json (every job's status,
    outputs, timings and error).

    Safety: every output stays inside the output folder (paths outside it, absolute
    ones and names with folders in them are refused before anything runs); a job
    never overwrites or writes into a file or folder the batch did not write itself
    (claimed in .relief-claims.json before it first writes), nor a manifest.json or
    batch.json of another tool; templates fill only {stem} {filename} {dir} {type}
    (and {name} {output} in paths), plainly; globs do not follow links to folders
    and stop after 200,000 entries or 10,000 matches; one batch at a time per output
    folder (.relief-batch.lock names the holder). Ctrl-C stops every job at once:
    finished jobs stay recorded, running ones are "interrupted", queued ones
    "not run", and a re-run (or --force) continues.
    """
    if list_types:
        _print_types()
        return
    if jobfile is None:
        raise InputError("give a job file (relief batch JOBS.toml), or --list-types to see what a job may say")
    plan = load_jobfile(jobfile, output=output)
    if dry_run:
        check_plan(plan)  # what the run would refuse before starting, the dry run refuses too
        _print_plan(plan)
        return

    def line(result: JobResult) -> None:
        detail = f"{result.seconds:.2f} s" if result.status == "done" else (result.error or "")
        if result.tiles:
            ran = [t for t in result.tiles if t["status"] == "done"]
            workers = len({t["worker"] for t in ran})
            detail += f" ({len(ran)} of {len(result.tiles)} tiles baked on {workers} worker(s), then stitched)"
        if result.warnings:
            detail += f" ({len(result.warnings)} warning(s), see batch.json)"
        style = _STYLES[result.status]
        console.print(f"[{style}]{result.status:>11}[/] {result.name}  {detail}", highlight=False)

    try:
        with _terminate_as_interrupt(), progress_bar(f"batch ({len(plan.jobs)} jobs)") as bar:
            batch = run_batch(
                plan,
                processes=processes,
                workers=workers,
                scheduler=scheduler,
                force=force,
                retries=retries,
                progress=bar,
                on_result=line,
            )
    except KeyboardInterrupt:
        # typer turns a bare KeyboardInterrupt into a return value the entry point drops
        raise BatchInterrupted(
            f"batch interrupted: finished jobs are recorded in {plan.output / 'manifest.json'}, "
            "no partial output was kept; re-run the same command to continue"
        ) from None
    table = Table()
    for column in ("status", "jobs", "job seconds"):
        table.add_column(column, justify="right")
    for status in ("done", "skipped", "failed", "interrupted", "not run"):
        rows = [r for r in batch.results if r.status == status]
        if rows or status in ("done", "skipped", "failed"):
            table.add_row(status, str(len(rows)), f"{sum(r.seconds for r in rows):.1f}")
    console.print(table)
    console.print(f"{batch.executor}: {batch.seconds:.1f} s wall; report {plan.output / 'batch.json'}", highlight=False)
    for note in batch.notes:
        console.print(f"note: {note}", highlight=False)
    if batch.failed:
        for result in batch.failed:
            print(f"relief: job {result.name} ({result.type}) {result.status}: {result.error}", file=sys.stderr)
        names = ", ".join(r.name for r in batch.failed)
        raise ProcessingError(
            f"{len(batch.failed)} of {len(batch.results)} job(s) did not finish ({names}); fix them and re-run: finished jobs are skipped"
        )


def register(app: typer.Typer) -> None:
    app.command("batch")(batch_command)
