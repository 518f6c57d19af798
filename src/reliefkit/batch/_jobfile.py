"""Job files: TOML with defaults at the top, one table per job, globs expanding to many.

A job file looks like this (every key but ``type`` is an option of that stage's
``*_files`` function, spelled as its parameter or as the CLI names it: compare's
``bump_from``/``disp_from`` for ``low``/``high``, ``out`` for a folder's ``outdir``;
problems name a key as the job wrote it)::

    output = "out"            # batch output folder, relative to this file

    [defaults]                # for every job whose type takes the option
    padding = 4

    [defaults.bake]           # for bake jobs only
    size = 256
    maps = ["normal", "height"]

    [[jobs]]
    type = "bake"
    name = "{stem}"           # default "{type}-{stem}"
    high = "assets/*_high.obj"   # a glob: one job per matching file
    low = "{dir}/{stem}_low.obj" # fields of the match: {stem} {filename} {dir}

A job of a type that can be tiled (``bake``) may also set ``tiles = 4`` (or
``tile_rows = 1024``, or ``tile_rows = [[0, 1000], [1000, 2048]]``): it then runs
as that many tile tasks, each baking a band of texel rows, and a stitch task
(see ``reliefkit.batch._tiles``); the outputs are the same.

Input paths are relative to the job file's folder, output paths to the output
folder (default ``{name}`` for a folder output, ``{name}/<file>`` for a file).
Every problem is collected, so one pass names all of them before anything runs.

Jobs may feed each other: an input naming another job's output file, or a
file inside another job's output folder, makes the reading job wait for the
writing one (see ``reliefkit.batch._depends``)::

    output = "out"

    [[jobs]]
    type = "displace"
    name = "fine"
    low = "spot.obj"
    height = "brick.png"      # writes out/fine/displaced.ply

    [[jobs]]
    type = "bake"
    name = "bake"
    high = "{output}/fine/displaced.ply"  # the first job's output (also "out/fine/...")
    low = "spot.obj"                  # writes out/bake/normal.png, ...

    [[jobs]]
    type = "render"
    mesh = "spot.obj"
    normal_map = "{output}/bake/normal.png"  # inside the bake job's folder
    after = ["fine"]                    # optional: also wait for these jobs

``{output}`` is the batch output folder, so such inputs still name the right
files when ``relief batch -o DIR`` moves it. Such an input need not exist when
the plan is made (any other missing input is a problem). A glob is matched when the plan is made, against the files that
exist then: it never sees what the batch is about to write (a glob over an
earlier run's outputs sees those, and its jobs still wait for their writers).
``after`` lists job names (after expansion; ``{stem}``, ``{filename}``,
``{dir}`` and ``{name}`` are filled in). A job reading its own output and a
cycle of jobs are problems, named before anything runs. A job runs once every
prerequisite ended ``done`` or ``skipped``; one whose prerequisite failed does
not run and fails saying so.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._documents import check_nesting, nested_too_deeply
from ..errors import InputError
from ._depends import OutputIndex, link_jobs, waves
from ._ownership import RESERVED_NAMES
from ._paths import GlobError, TemplateError, check_inside, check_name, fill_template, glob_files, is_glob
from ._registry import JobType, check_value, describe_type, get_job_type, job_types
from ._tiles import TILE_OPTIONS, plan_tiles

__all__ = ["Job", "BatchPlan", "JobFileError", "load_jobfile", "plan_jobs"]

_TOP_KEYS = ("output", "defaults", "jobs")
_JOB_KEYS = ("type", "name", "after")
_DEFAULT_NAME = "{type}-{stem}"


class JobFileError(InputError):
    """A job file with problems; ``problems`` holds one line per problem."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.problems = list(problems)
        lines = "\n".join(f"  {p}" for p in self.problems)
        super().__init__(f"{source}: {len(self.problems)} problem(s), nothing was run; fix them and re-run:\n{lines}")


@dataclass(frozen=True, kw_only=True)
class Job:
    """One call of a stage function, with every path resolved.

    Parameters
    ----------
    name : str
        Unique within the batch; names the job in the manifest and reports.
    type : str
        The job type (``"bake"``, ``"displace"``, ...).
    args : dict
        Keyword arguments of the stage function; paths are absolute strings.
    inputs : dict of str to str
        Input parameters and the files they name (hashed into the job key).
    outputs : dict of str to str
        Output parameters and the file or folder each names.
    tiles : tuple of (int, int)
        For a job split into tiles (``tiles`` / ``tile_rows`` in the job file):
        the half-open texel row range of each tile task, in order; empty for a
        job run as one task. Not among ``args`` (nor in the job's key).
    after : tuple of str
        Its prerequisites: the names of the jobs that must end ``done`` or
        ``skipped`` before it runs (those whose outputs it reads, and those its
        ``after`` key names), in plan order. Not in the job's key: its inputs'
        content is.
    """

    name: str
    type: str
    args: dict[str, Any]
    inputs: dict[str, str]
    outputs: dict[str, str]
    tiles: tuple[tuple[int, int], ...] = ()
    after: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (tuples become lists)."""
        data = {
            "name": self.name,
            "type": self.type,
            "args": {k: list(v) if isinstance(v, tuple) else v for k, v in self.args.items()},
            "inputs": dict(self.inputs),
            "outputs": dict(self.outputs),
        }
        if self.tiles:
            data["tiles"] = [list(t) for t in self.tiles]
        if self.after:
            data["after"] = list(self.after)
        return data


@dataclass(frozen=True, kw_only=True)
class BatchPlan:
    """The expanded jobs of a job file and the folder their results go to."""

    output: Path
    jobs: tuple[Job, ...]
    source: str = "<jobs>"

    def waves(self) -> list[list[str]]:
        """The job names in rounds, each needing only jobs of the rounds before it (see `waves`)."""
        return waves(self.jobs)

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "output": str(self.output),
            "jobs": [j.to_dict() for j in self.jobs],
            "waves": self.waves(),
        }


def load_jobfile(path: str | os.PathLike, *, output: str | os.PathLike | None = None) -> BatchPlan:
    """Read and expand a TOML job file.

    Parameters
    ----------
    path : path-like
        The job file. Relative input paths are relative to its folder.
    output : path-like, optional
        Batch output folder, overriding the file's ``output`` key (default
        ``<file stem>-out`` beside the file).

    Returns
    -------
    BatchPlan

    Raises
    ------
    JobFileError
        Unreadable TOML, unknown keys, wrong types, missing inputs (that no
        job writes), globs that match nothing, duplicate names or outputs, a job
        reading its own output, cycles of jobs: every problem, one line each.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"job file not found: {path} (check the path)")
    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise JobFileError(str(path), [f"not valid TOML: {exc}"]) from None
    except RecursionError:  # a file built to be deep: tomllib recurses per nested table or list
        raise JobFileError(str(path), [str(nested_too_deeply(f"job file {path}"))]) from None
    try:
        check_nesting(spec, f"job file {path}")
    except InputError as exc:
        raise JobFileError(str(path), [str(exc)]) from None
    base = path.resolve().parent
    if output is not None and Path(output).exists() and not Path(output).is_dir():
        # the caller's choice, not the file's: one line, not a list of job-file problems
        raise InputError(f"the output folder {output} is an existing file; choose a folder (relief batch -o DIR)")
    if output is None:
        out = spec.get("output", f"{path.stem}-out")
        output = base / out if isinstance(out, str) else base / f"{path.stem}-out"
    return plan_jobs(spec, base=base, output=Path(output).resolve(), source=str(path))


def plan_jobs(
    spec: Mapping[str, Any], *, base: str | os.PathLike, output: str | os.PathLike, source: str = "<jobs>"
) -> BatchPlan:
    """Expand a parsed job file (a dict as TOML gives it) into jobs.

    Parameters
    ----------
    spec : mapping
        Keys ``defaults`` (table), ``jobs`` (list of tables), ``output`` (ignored
        here: ``output`` is the folder).
    base : path-like
        Folder relative input paths start from.
    output : path-like
        Batch output folder; relative output paths start from it.
    source : str
        Name of the job file in messages.

    Returns
    -------
    BatchPlan
    """
    base, output = Path(base), Path(output).resolve()
    problems: list[str] = []
    for key in spec:
        if key not in _TOP_KEYS:
            problems.append(
                f"top level: unknown key {key!r} (a job file has {', '.join(_TOP_KEYS)}; job options go in [defaults] or [[jobs]])"
            )
    if "output" in spec and not isinstance(spec["output"], str):
        problems.append(f"top level: key 'output': expected a path (string), got {_show(spec['output'])}")
    defaults, typed_defaults = _split_defaults(spec.get("defaults", {}), problems)
    entries = spec.get("jobs", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        problems.append("top level: key 'jobs' must be an array of tables ([[jobs]] sections)")
        entries = []
    if not entries and not problems:
        problems.append("top level: no jobs; add [[jobs]] sections with a 'type' and its inputs")

    used_defaults: set[str] = set()
    jobs: list[Job] = []
    missing: list[tuple[str, str, str]] = []  # (label, key, path) of inputs not on disk yet
    for index, entry in enumerate(entries, start=1):
        jobs.extend(_expand(entry, index, defaults, typed_defaults, used_defaults, base, output, problems, missing))
    for key in sorted(set(defaults) - used_defaults):
        problems.append(f"defaults: unknown key {key!r}: no job type in this file takes it")
    # a [defaults.TYPE] table is checked by its jobs; one with no job of its type must not pass unread
    kinds = {e.get("type") for e in entries}
    for kind in sorted(set(typed_defaults) - kinds):
        _check_typed_defaults(kind, typed_defaults[kind], problems)
    if output.exists() and not output.is_dir():
        problems.append(
            f"top level: the output folder {output} is an existing file; choose a folder (relief batch -o DIR)"
        )

    seen_names: dict[str, int] = {}
    seen_outputs: dict[str, str] = {}
    for job in jobs:
        seen_names[job.name] = seen_names.get(job.name, 0) + 1
        if seen_names[job.name] == 2:
            problems.append(
                f"job {job.name!r}: key 'name': two jobs have this name; set 'name' (e.g. \"{{stem}}-{job.type}\") so each is unique"
            )
        for value in job.outputs.values():
            if value in seen_outputs and seen_outputs[value] != job.name:
                problems.append(
                    f"job {job.name!r}: its output {value} is also job {seen_outputs[value]!r}'s; give one of them another output"
                )
            seen_outputs[value] = job.name
    problems.extend(_folder_clashes(jobs, output))
    # an input another job writes is a dependency, and need not exist yet; any other must
    outputs_index = OutputIndex(jobs)
    for label, key, path in missing:
        if not outputs_index.writers(path):
            problems.append(
                f"{label}: key {key!r}: file not found: {path} (check the path, or name another job's output)"
            )
    if not any(seen > 1 for seen in seen_names.values()):  # names must be unique to link jobs by them
        jobs = list(link_jobs(jobs, problems, index=outputs_index))
    if problems:
        # a bad [defaults.TYPE] key is found once per job of that type: say it once
        raise JobFileError(source, list(dict.fromkeys(problems)))
    return BatchPlan(output=output, jobs=tuple(jobs), source=source)


def _check_typed_defaults(kind: str, table: dict[str, Any], problems: list[str]) -> None:
    """Check the keys and value types of ``[defaults.KIND]`` against job type ``kind``'s options."""
    try:
        job_type = get_job_type(kind)
    except InputError as exc:
        problems.append(f"defaults.{kind}: {exc}")
        return
    alias = job_type.aliases
    takes = ", ".join(job_type.keys)
    for key, value in table.items():
        param = alias.get(key, key)
        if param not in job_type.options:
            problems.append(f"defaults.{kind}: unknown key {key!r} ({kind} takes {takes})")
        elif not check_value(value, job_type.options[param])[0]:
            problems.append(
                f"defaults.{kind} key {key!r}: expected {describe_type(job_type.options[param])}, got {_show(value)}"
            )


def _folder_clashes(jobs: list[Job], output: Path) -> list[str]:
    """Problems of folder outputs that would claim files their job does not write.

    Every file in a job's output folder counts as its output (see
    `collect_outputs`), so that folder must not be the batch folder (which
    holds manifest.json, batch.json and every job's outputs), contain it, or
    overlap another job's output (equal it, hold it or lie inside it).
    """
    problems: list[str] = []
    reported: set[frozenset[str]] = set()
    outputs = [(job, param, Path(path)) for job in jobs for param, path in job.outputs.items()]
    for job in jobs:
        job_type = get_job_type(job.type)
        for param, path in job.outputs.items():
            if not job_type.is_folder_output(param):
                continue
            folder = Path(path)
            if folder == output or folder in output.parents:
                problems.append(
                    f"job {job.name!r}: key {job_type.key_name(param)!r}: the output folder {folder} is or holds the batch "
                    f"output folder {output}, so it would claim every job's files; use a subfolder "
                    f'(the default is "{{name}}")'
                )
                continue
            for other, other_param, other_path in outputs:
                # the same path twice is the duplicate-output problem, named already; a pair of
                # nested folders is named once
                if other is job or other_path == folder or frozenset((job.name, other.name)) in reported:
                    continue
                if folder in other_path.parents or other_path in folder.parents:
                    reported.add(frozenset((job.name, other.name)))
                    problems.append(
                        f"job {job.name!r}: key {job_type.key_name(param)!r}: the output folder {folder} overlaps "
                        f"job {other.name!r}'s output {other_path} (key "
                        f"{get_job_type(other.type).key_name(other_param)!r}); give each job "
                        "its own folder"
                    )
    return problems


def _split_defaults(defaults: Any, problems: list[str]) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    if not isinstance(defaults, dict):
        problems.append("top level: key 'defaults' must be a table ([defaults])")
        return {}, {}
    known = set(job_types())
    common = {k: v for k, v in defaults.items() if not (k in known and isinstance(v, dict))}
    typed = {k: v for k, v in defaults.items() if k in known and isinstance(v, dict)}
    return common, typed


def _expand(
    entry: dict[str, Any],
    index: int,
    defaults: dict[str, Any],
    typed_defaults: dict[str, dict[str, Any]],
    used_defaults: set[str],
    base: Path,
    output: Path,
    problems: list[str],
    missing: list[tuple[str, str, str]],
) -> list[Job]:
    label = f"job {index}" + (f" ({entry['name']!r})" if isinstance(entry.get("name"), str) else "")
    kind = entry.get("type")
    if not isinstance(kind, str):
        problems.append(f"{label}: key 'type' is missing or not a string: use one of {', '.join(job_types())}")
        return []
    try:
        job_type = get_job_type(kind)
    except InputError as exc:
        problems.append(f"{label}: key 'type': {exc}")
        return []
    if not isinstance(entry.get("name", ""), str):
        problems.append(f"{label}: key 'name': expected a string, got {_show(entry['name'])}")
        return []
    before = len(problems)

    # options and where each came from, so a message can name the key's source
    takes = ", ".join(job_type.keys)
    alias = job_type.aliases
    values: dict[str, tuple[Any, str]] = {}
    for key, value in defaults.items():
        if alias.get(key, key) in job_type.options:
            values[alias.get(key, key)] = (value, f"defaults key {key!r}")
            used_defaults.add(key)
    for key, value in typed_defaults.get(kind, {}).items():
        if alias.get(key, key) not in job_type.options:
            problems.append(f"defaults.{kind}: unknown key {key!r} ({kind} takes {takes})")
        values[alias.get(key, key)] = (value, f"defaults.{kind} key {key!r}")
    given: dict[str, str] = {}
    for key, value in entry.items():
        if key in _JOB_KEYS:
            continue
        param = alias.get(key, key)
        if param not in job_type.options:
            problems.append(f"{label}: unknown key {key!r} ({kind} takes {takes})")
            continue
        if param in given:
            problems.append(f"{label}: keys {given[param]!r} and {key!r} are the same option; keep one")
        given[param] = key
        values[param] = (value, f"key {key!r}")
    needs = ", ".join(sorted(job_type.key_name(p) for p in job_type.required))  # named as the CLI does
    for key in sorted(job_type.required - set(values)):
        problems.append(f"{label}: missing key {job_type.key_name(key)!r} ({kind} needs {needs})")

    checked: dict[str, Any] = {}
    for key, (value, where) in values.items():
        if key not in job_type.options:
            continue
        ok, converted = check_value(value, job_type.options[key])
        if key in job_type.length_options and isinstance(value, str) and not _is_length_text(value):
            ok = False  # a length's text is a number or N%: any other word is a typo, named as a number's would be
        if not ok:
            expected = "a number" if key in job_type.length_options else describe_type(job_type.options[key])
            more = "; a length may also be N% of the bounding-box diagonal" if key in job_type.length_options else ""
            problems.append(f"{label}: {where}: expected {expected}, got {_show(value)}{more}")
        checked[key] = converted
    if len(problems) == before:
        try:
            job_type.check(checked)
        except InputError as exc:
            problems.append(f"{label}: {exc}")
    tiles: tuple[tuple[int, int], ...] = ()
    if job_type.tiling is not None and len(problems) == before:
        try:
            tiles = plan_tiles(job_type.tiling, checked)
        except InputError as exc:
            problems.append(f"{label}: {exc}")
    if len(problems) > before:
        return []
    for key in TILE_OPTIONS:  # the batch's options, not the stage's
        checked.pop(key, None)
    after = entry.get("after", [])
    if not isinstance(after, list) or not all(isinstance(a, str) for a in after):
        problems.append(f"{label}: key 'after': expected a list of job names (strings), got {_show(after)}")
        return []
    return _instantiate(
        job_type, label, entry.get("name"), checked, base, output, problems, missing, tiles, after, spelled=given
    )


def _instantiate(
    job_type: JobType,
    label: str,
    name_template: str | None,
    values: dict[str, Any],
    base: Path,
    output: Path,
    problems: list[str],
    missing: list[tuple[str, str, str]],
    tiles: tuple[tuple[int, int], ...] = (),
    after: list[str] | None = None,
    spelled: dict[str, str] | None = None,
) -> list[Job]:
    spelled = spelled or {}

    def spelt(param: str) -> str:
        """A parameter as its job's file wrote it, else as job files spell it (the CLI's name)."""
        return spelled.get(param) or job_type.key_name(param)

    globbed = [k for k in job_type.inputs if isinstance(values.get(k), str) and is_glob(values[k])]
    if len(globbed) > 1:
        problems.append(
            f"{label}: keys {[spelt(k) for k in globbed]} are all globs; glob one input and name the others with {{stem}}, {{dir}} or {{filename}}"
        )
        return []
    if globbed:
        key = globbed[0]
        try:
            matches = glob_files(values[key], base)
        except GlobError as exc:
            problems.append(f"{label}: key {spelt(key)!r}: {exc}")
            return []
        if not matches:
            problems.append(
                f"{label}: key {spelt(key)!r}: the glob {values[key]!r} matches no file under {base}; check the pattern"
            )
            return []
    else:
        first = next((k for k in job_type.inputs if isinstance(values.get(k), str)), None)
        matches = [str(base / values[first])] if first else [""]

    jobs = []
    for match in matches:
        fields = {
            "stem": Path(match).stem,
            "filename": Path(match).name,
            "dir": str(Path(match).parent),
            "type": job_type.name,
        }
        name = _fill(name_template or _DEFAULT_NAME, fields, label, "name", problems)
        if name is None:
            return jobs
        why = check_name(name)
        if why is not None:
            problems.append(f"{label}: key 'name': the job name {name!r} cannot be used: {why}")
            return jobs
        fields["name"] = name
        fields["output"] = str(output)  # so an input can name another job's output wherever -o puts it
        args = dict(values)
        inputs: dict[str, str] = {}
        outputs: dict[str, str] = {}
        for key in job_type.inputs:
            if not isinstance(args.get(key), str):
                continue
            path = match if key in globbed else _fill(args[key], fields, label, spelt(key), problems)
            if path is None:
                return jobs
            path = str((base / path).resolve())
            if not os.path.isfile(path):  # a problem unless another job writes it (plan_jobs checks)
                missing.append((label, spelt(key), path))
            args[key] = inputs[key] = path
        for key, path in list(inputs.items()):
            if not os.path.isfile(path):  # written by another job: what it names is known only then
                continue
            try:
                named = job_type.references_of(key, path)
            except InputError as exc:
                problems.append(f"{label}: key {spelt(key)!r}: {exc}")
                return jobs
            for where, ref in named.items():  # hashed and linked like the input itself
                if not os.path.isfile(ref):
                    missing.append((label, f"{spelt(key)}: {where}", ref))
                inputs[f"{key}: {where}"] = ref
        for key, default in job_type.outputs.items():
            template = args.get(key, default)
            if template is None:  # an optional output the job does not ask for
                continue
            if not isinstance(template, str):
                problems.append(f"{label}: key {spelt(key)!r}: expected a path (string), got {_show(template)}")
                continue
            path = _fill(template, fields, label, spelt(key), problems)
            if path is None:
                return jobs
            resolved = (output / path).resolve()  # through symbolic links: where the bytes would land
            why = check_inside(resolved, output)
            if why is None and not job_type.is_folder_output(key) and resolved == output:
                why = f"{resolved} is the batch output folder itself; name a file inside it"
            if why is None and resolved.parent == output and resolved.name in RESERVED_NAMES:
                why = f"{resolved.name} in the batch output folder is the batch's own file; choose another name"
            if why is not None:
                problems.append(f"{label}: key {spelt(key)!r}: {why}")
                return jobs
            args[key] = outputs[key] = str(resolved)
        for key, path in job_type.companions(args).items():
            outputs[key] = path  # written beside an output (a preview, a sidecar): checked as outputs are
        waits = []
        for template in after or ():
            filled = _fill(template, fields, label, "after", problems)
            if filled is None:
                return jobs
            waits.append(filled)
        jobs.append(
            Job(
                name=name,
                type=job_type.name,
                args=args,
                inputs=inputs,
                outputs=outputs,
                tiles=tiles,
                after=tuple(dict.fromkeys(waits)),
            )
        )
    return jobs


def _fill(template: str, fields: dict[str, str], label: str, key: str, problems: list[str]) -> str | None:
    try:
        return fill_template(template, fields)
    except TemplateError as exc:
        problems.append(f"{label}: key {key!r}: bad template {template!r}: {exc}")
        return None


def _is_length_text(text: str) -> bool:
    """Whether ``text`` reads as a length: a number, ``N%``, or a word its rule allows (``auto``)."""
    t = text.strip().rstrip("%").lstrip("-")
    try:
        float(t)
        return True
    except ValueError:
        return text.strip() == "auto"


def _show(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"
