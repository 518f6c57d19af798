"""The manifest: what each finished job read, and the exact files it wrote.

``manifest.json`` in the batch output folder holds, per job name, the job's key
(a SHA-256 over its type, stage function, options and the *content* hashes of
its input files) and every output file with its size and SHA-256. A job is
current when its key is unchanged and every recorded output still exists with
that size and hash, so a changed input, a missing file or a truncated or edited
output all rerun the job. The manifest is rewritten atomically after each job,
so a killed batch leaves the last complete version.

A tiled job that has not been stitched yet has an entry with its key and its
finished ``tiles`` (rows, path, size, SHA-256) but no ``outputs``: it is not
current, and a re-run reuses exactly the tiles that still verify.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .._atomic import atomic_write_text, is_temporary, remove_stale_temporaries, stale_temporaries_in
from ._jobfile import Job
from ._registry import get_job_type
from ._tiles import TILE_DIR

__all__ = ["Manifest", "job_key", "file_digest"]

MANIFEST_NAME = "manifest.json"
_VERSION = 1
_CHUNK = 1 << 20


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file's content, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            digest.update(chunk)
    return digest.hexdigest()


def job_key(job: Job, *, digests: dict[str, str] | None = None) -> str:
    """The key of a job: SHA-256 over reliefkit's version, type, function, options and input contents.

    Input *paths* are left out (their contents are in), so moving an asset does
    not rerun it; output paths are in, so writing elsewhere does.
    """
    job_type = get_job_type(job.type)
    digests = digests if digests is not None else {}
    from .. import __version__

    content = {
        "reliefkit": __version__,
        "type": job.type,
        "function": job_type.function_name,
        "options": {k: v for k, v in job.to_dict()["args"].items() if k not in job.inputs},
        "inputs": {k: digests.get(p) or file_digest(p) for k, p in sorted(job.inputs.items())},
    }
    return hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()


class Manifest:
    """The manifest of one batch output folder (read on open, written per job).

    Only the batch's own process writes it; workers never touch it.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST_NAME
        self.entries: dict[str, dict[str, Any]] = {}
        self.was_unreadable = False
        self.is_ours = False  # a readable reliefkit manifest (not some other tool's manifest.json)
        if self.path.is_file():
            try:
                data = json.loads(self.path.read_text(encoding="utf-8"))
                if data.get("version") == _VERSION and isinstance(data.get("jobs"), dict):
                    self.entries = data["jobs"]
                    self.is_ours = True
                else:
                    self.was_unreadable = True
            except (OSError, ValueError, AttributeError):
                # written atomically, so this is a hand edit; every job reruns
                self.was_unreadable = True

    def is_current(self, name: str, key: str) -> bool:
        """Whether job ``name`` finished with ``key`` and its outputs are intact."""
        entry = self.entries.get(name)
        if not entry or entry.get("key") != key or not entry.get("outputs"):
            return False
        return all(self._intact(record) for record in entry["outputs"])

    def verified_tiles(self, name: str, key: str) -> dict[tuple[int, int], str]:
        """Tiles of unfinished tiled job ``name`` recorded with ``key`` and still intact: rows to absolute path."""
        entry = self.entries.get(name)
        if not entry or entry.get("key") != key:
            return {}
        tiles = {}
        for record in entry.get("tiles", []):
            if self._intact(record):
                tiles[tuple(record["rows"])] = str(self.folder / record["path"])
        return tiles

    def keep_tiles(self, name: str, key: str, kept: set[tuple[int, int]]) -> None:
        """Job ``name`` is being (re)done in tiles: keep the records of the ``kept`` rows only, and no
        outputs, so it is not current until its stitch is recorded (call `save` after)."""
        records = [r for r in self.entries.get(name, {}).get("tiles", []) if tuple(r["rows"]) in kept]
        self.entries[name] = {"key": key, "tiles": records}

    def record_tile(self, name: str, key: str, rows: tuple[int, int], path: str) -> None:
        """Hash tile file ``path`` (rows ``[r0, r1)``) into job ``name``'s entry; write the manifest."""
        entry = self.entries.setdefault(name, {"key": key, "tiles": []})
        tiles = [r for r in entry.setdefault("tiles", []) if tuple(r["rows"]) != tuple(rows)]
        tiles.append({"rows": list(rows), **self._file_record(path)})
        entry["tiles"] = sorted(tiles, key=lambda r: r["rows"])
        self.save()

    def _file_record(self, path: str) -> dict[str, Any]:
        """File ``path``'s record: its path relative to the output folder, size in bytes and SHA-256 (hex)."""
        return {"path": os.path.relpath(path, self.folder), "size": os.path.getsize(path), "sha256": file_digest(path)}

    def _intact(self, record: dict[str, Any]) -> bool:
        path = self.folder / record["path"]
        try:
            if path.stat().st_size != record["size"]:
                return False
        except OSError:
            return False
        return file_digest(path) == record["sha256"]

    def outputs_of(self, name: str) -> list[str]:
        """Absolute paths of the outputs recorded for job ``name``."""
        entry = self.entries.get(name, {})
        return [str(self.folder / r["path"]) for r in entry.get("outputs", [])]

    def record(self, name: str, key: str, files: list[str], *, seconds: float) -> None:
        """Hash ``files`` and store them as job ``name``'s outputs; write the manifest."""
        self.entries[name] = {
            "key": key,
            "seconds": round(seconds, 3),
            "outputs": [self._file_record(f) for f in sorted(set(files))],
        }
        self.save()

    def not_outputs_of(self, name: str, *others: str) -> set[str]:
        """Absolute paths no output of job ``name`` can be: the batch's own files (manifest.json,
        batch.json, its claims and lock), ``others`` (file names in the output folder) and every
        other job's recorded outputs."""
        from ._ownership import RESERVED_NAMES

        paths = {str(self.path), *(str(self.folder / o) for o in (*RESERVED_NAMES, *others))}
        for other in self.entries:
            if other != name:
                paths.update(self.outputs_of(other))
        return paths

    def forget(self, name: str) -> None:
        """Drop job ``name`` (it is about to be redone); write the manifest."""
        if self.entries.pop(name, None) is not None:
            self.save()

    def save(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"version": _VERSION, "jobs": self.entries}, indent=1, sort_keys=True)
        atomic_write_text(self.path, text + "\n")


def collect_outputs(job: Job, summary: Any, *, exclude: Iterable[str] = ()) -> list[str]:
    """The files job ``job`` wrote.

    Parameters
    ----------
    job : Job
        The job that just finished.
    summary : object
        Its stage's summary; existing paths it lists under ``outputs`` count.
    exclude : iterable of str
        Absolute paths that are never this job's: the batch's own files
        (manifest.json, batch.json) and other jobs' recorded outputs.

    Returns
    -------
    list of str
        Its file outputs, the files in its folder outputs (less temporaries of
        interrupted writes) and the summary's, less ``exclude``; sorted.
    """
    job_type = get_job_type(job.type)
    files: set[str] = set()
    for param, path in job.outputs.items():
        if job_type.is_folder_output(param):
            if os.path.isdir(path):
                for root, dirs, names in os.walk(path):
                    dirs[:] = [d for d in dirs if d != TILE_DIR]  # a tiled job's work files, not outputs
                    files.update(os.path.join(root, n) for n in names if not is_temporary(n))
        elif os.path.isfile(path):
            files.add(path)
    listed = summary.get("outputs") if isinstance(summary, dict) else None
    for item in _flatten(listed):
        if isinstance(item, str) and os.path.isfile(item):
            files.add(os.path.abspath(item))
    # a stage's summary or a folder output can name files the job did not write
    return sorted(files - {os.path.abspath(p) for p in exclude})


def remove_temporaries(job: Job) -> list[str]:
    """Delete what interrupted atomic writes of this job left: the stale temporaries (those whose
    writing process is gone) beside each file output and directly in each folder output."""
    job_type = get_job_type(job.type)
    removed = []
    for param, path in job.outputs.items():
        if not job_type.is_folder_output(param):
            removed.extend(str(p) for p in remove_stale_temporaries(path))
            continue
        for child in stale_temporaries_in(path):
            child.unlink(missing_ok=True)
            removed.append(str(child))
    return removed


def _flatten(value: Any):
    if isinstance(value, dict):
        for v in value.values():
            yield from _flatten(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _flatten(v)
    else:
        yield value
