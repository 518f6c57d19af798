"""Checks on output paths, made before any work: never overwrite an input, right kind of path.

docs/conventions.md: inputs are never overwritten, and bad input (an output path that
cannot be used is one) fails with one line before anything is written.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import InputError

__all__ = ["check_output_file", "check_output_folder"]


def _same(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _not_an_input(out: Path, inputs) -> None:
    for src in inputs:
        if src is not None and (_same(out, Path(src)) or Path(out).resolve() == Path(src).resolve()):
            raise InputError(f"output {out} is an input ({src}): choose another output, inputs are never overwritten")


def check_output_file(out: str | os.PathLike, *inputs: str | os.PathLike | None) -> Path:
    """``out`` is usable as an output file: not a folder, not one of ``inputs``.

    Returns
    -------
    Path
    """
    out = Path(out)
    if out.is_dir():
        raise InputError(f"output {out} is a folder: give a file name inside it")
    _not_an_input(out, inputs)
    return out


def check_output_folder(out: str | os.PathLike, *inputs: str | os.PathLike | None) -> Path:
    """``out`` is usable as an output folder (missing, or a folder), and holds no input file's name.

    Returns
    -------
    Path
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"output folder {out} is an existing file: give a folder name (it is created if missing)")
    _not_an_input(out, inputs)
    return out
