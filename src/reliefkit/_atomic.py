"""Atomic output files: write to a temporary name in the same folder, then rename.

A reader (or a re-run of a batch) therefore sees either the complete old file, the
complete new file, or nothing -- never a truncated one.
"""

from __future__ import annotations

import contextlib
import glob
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "TEMP_MARK", "is_temporary", "temporaries_of"]

# atomic_path names its temporary files ".<stem>.<random>.tmp<suffix>"
TEMP_MARK = ".tmp"


def _temporary_name(path: Path, suffix: str) -> Path:
    """A fresh temporary name beside ``path``: ``.<stem>.<random>.tmp<suffix>``."""
    return path.parent / f".{path.stem}.{secrets.token_hex(4)}{TEMP_MARK}{suffix}"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : path-like
        The final output file. Its folder is created if missing.
    suffix : str, optional
        Suffix of the temporary file (default: that of ``path``, so writers that
        pick a format by extension still work).

    Notes
    -----
    On any exception the temporary file is removed and ``path`` is untouched.
    The name is chosen before the file is created, and the file is created
    inside the ``try``: a Ctrl-C or SIGTERM landing between the two (a batch
    interrupting its workers does exactly that) cannot leave a temporary that
    nothing deletes, as ``tempfile.mkstemp`` followed by ``try`` could. The
    file gets the permissions a plain ``open()`` would (0666 less the umask).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix if suffix is None else suffix
    tmp_path = _temporary_name(path, suffix)
    try:
        while True:
            try:
                os.close(os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
                break
            except FileExistsError:  # another writer's name; draw again
                tmp_path = _temporary_name(path, suffix)
        yield tmp_path
        if not tmp_path.exists() or tmp_path.stat().st_size == 0:
            raise OSError(f"writing {path} produced no data")
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def is_temporary(name: str) -> bool:
    """Whether file name ``name`` is that of an `atomic_path` temporary: hidden, with ``.tmp`` in it."""
    return name.startswith(".") and TEMP_MARK in name


def temporaries_of(path: str | os.PathLike) -> list[Path]:
    """The temporary files that killed `atomic_path` writes of ``path`` left beside it.

    Those of the files beside it that share its stem (``<stem>.preview.obj``, say)
    too: every file ``.<stem>.*.tmp*`` in its folder.
    """
    path = Path(path)
    return [p for p in path.parent.glob(f".{glob.escape(path.stem)}.*{TEMP_MARK}*") if p.is_file()]
