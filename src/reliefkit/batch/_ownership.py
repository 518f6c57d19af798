"""Which files of an output folder the batch wrote, so that it never touches any other.

A batch overwrites or deletes only what it wrote. Before a job first writes, its
output paths are *claimed* in ``.relief-claims.json`` in the batch output folder
(`Claims`): its output files, and its output folders (every file inside a
claimed folder is the job's). Claims are never dropped, so a file the batch
wrote stays recognisable whatever happens afterwards: a Ctrl-C in the middle of
a ``--force`` run, a killed process, a damaged or deleted ``manifest.json``.

Before anything runs (and in ``--dry-run``), `check_ownership` refuses a plan
that would overwrite or write into what the batch did not write:

- a file at an output path that no claim and no manifest record covers;
- an existing output folder, not claimed, holding files no record covers
  (a user's folder: its ``normal.png`` would be overwritten, its ``keep.txt``
  recorded as an output);
- a ``manifest.json`` or ``batch.json`` in the output folder that this batch
  did not write (another tool's files of those names).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from .._atomic import atomic_write_text, is_temporary
from ..errors import InputError
from ._registry import get_job_type

if TYPE_CHECKING:
    from ._jobfile import Job
    from ._manifest import Manifest

__all__ = ["Claims", "CLAIMS_NAME", "LOCK_NAME", "BATCH_JSON", "RESERVED_NAMES", "check_ownership"]

CLAIMS_NAME = ".relief-claims.json"
LOCK_NAME = ".relief-batch.lock"
BATCH_JSON = "batch.json"
MANIFEST_NAME = "manifest.json"
# the batch's own files at the top of its output folder: no job may write them
RESERVED_NAMES = (MANIFEST_NAME, BATCH_JSON, CLAIMS_NAME, LOCK_NAME)
_VERSION = 1
_SHOWN = 5  # paths named in one refusal; the rest are counted


class Claims:
    """The output files and folders the batch of one output folder has claimed, by job.

    Parameters
    ----------
    folder : path-like
        The batch output folder; paths are stored relative to it.

    Notes
    -----
    An unreadable claims file (edited by hand) counts as empty: the manifest's
    records still own what they list.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.path = self.folder / CLAIMS_NAME
        self.jobs: dict[str, dict[str, list[str]]] = {}
        self.found = False
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            data = None
        if isinstance(data, dict) and data.get("version") == _VERSION and isinstance(data.get("jobs"), dict):
            self.jobs = {
                name: {kind: [str(p) for p in entry.get(kind, [])] for kind in ("files", "folders")}
                for name, entry in data["jobs"].items()
                if isinstance(entry, dict)
            }
            self.found = True
        self._index()

    def _index(self) -> None:
        self._files = {str(self.folder / p) for e in self.jobs.values() for p in e.get("files", [])}
        self._folders = {str(self.folder / p) for e in self.jobs.values() for p in e.get("folders", [])}

    def claim(self, jobs: Iterable[Job]) -> None:
        """Claim every output of ``jobs`` (files and folders) and write the claims file."""
        for job in jobs:
            job_type = get_job_type(job.type)
            entry = self.jobs.setdefault(job.name, {"files": [], "folders": []})
            for param, path in job.outputs.items():
                kind = "folders" if job_type.is_folder_output(param) else "files"
                relative = os.path.relpath(path, self.folder)
                if relative not in entry[kind]:
                    entry[kind].append(relative)
        self._index()
        self.folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"version": _VERSION, "jobs": self.jobs}, indent=1, sort_keys=True)
        atomic_write_text(self.path, text + "\n")
        self.found = True

    def owns(self, path: str | os.PathLike) -> bool:
        """Whether ``path`` (absolute) is a claimed file or lies in a claimed folder."""
        path = str(path)
        if path in self._files or path in self._folders:
            return True
        return any(str(parent) in self._folders for parent in Path(path).parents)


def check_ownership(jobs: Sequence[Job], folder: Path, manifest: Manifest, claims: Claims) -> None:
    """Refuse, in one line, a plan that would overwrite or write into what the batch did not write.

    Parameters
    ----------
    jobs : sequence of Job
        The plan's jobs (absolute output paths).
    folder : Path
        The batch output folder.
    manifest, claims : Manifest, Claims
        Of ``folder``: what the batch recorded and claimed.

    Raises
    ------
    InputError
        Naming the job, its key and the files (see the module's notes).
    """
    recorded = {p for name in manifest.entries for p in manifest.outputs_of(name)}

    def ours(path: str) -> bool:
        return path in recorded or claims.owns(path) or is_temporary(os.path.basename(path))

    problems = []
    ours_folder = claims.found or manifest.is_ours
    for name in (MANIFEST_NAME, BATCH_JSON):
        if (folder / name).exists() and not ours_folder and not (name == MANIFEST_NAME and manifest.is_ours):
            problems.append(f"the output folder holds a {name} that relief batch did not write")
    readers = _readers(jobs)
    for job in jobs:
        job_type = get_job_type(job.type)
        for param, path in job.outputs.items():
            target = Path(path)
            key = job_type.key_name(param)  # as job files spell it
            if job_type.is_folder_output(param):
                if target.exists() and not target.is_dir():
                    problems.append(f"job {job.name!r}: key {key!r}: {path} is an existing file, not a folder")
                elif target.is_dir() and not claims.owns(path):
                    foreign = [p for p in _files_under(target) if not ours(p)]
                    if foreign:
                        problems.append(
                            f"job {job.name!r}: key {key!r}: the folder {path} holds files this batch "
                            f"did not write ({_show(foreign, target)})"
                        )
            elif target.is_dir():
                problems.append(f"job {job.name!r}: key {key!r}: {path} is an existing folder, not a file")
            elif target.exists() and not ours(path):
                read = f", and job {readers[path]!r} reads it" if path in readers else ""
                problems.append(f"job {job.name!r}: key {key!r}: {path} exists and this batch did not write it{read}")
    if problems:
        more = f" (and {len(problems) - _SHOWN} more)" if len(problems) > _SHOWN else ""
        raise InputError(
            f"{'; '.join(problems[:_SHOWN])}{more}: relief batch never overwrites or writes into files "
            "it did not write; choose another output (or -o folder), or move those files"
        )


def _readers(jobs: Sequence[Job]) -> dict[str, str]:
    """Input path -> the first job reading it."""
    readers: dict[str, str] = {}
    for job in jobs:
        for path in job.inputs.values():
            readers.setdefault(path, job.name)
    return readers


def _files_under(folder: Path) -> list[str]:
    """Every file below ``folder`` (not following links to folders), sorted."""
    found = []
    for root, dirs, names in os.walk(folder):
        found.extend(os.path.join(root, n) for n in names)
    return sorted(found)


def _show(paths: list[str], folder: Path) -> str:
    names = [os.path.relpath(p, folder) for p in paths[:_SHOWN]]
    return ", ".join(names) + (f" and {len(paths) - _SHOWN} more" if len(paths) > _SHOWN else "")
