"""Tiled jobs: one large map baked as row bands in separate tasks, then stitched.

A job type that can be tiled (`Tiling`; the built-in ``bake``) accepts two more
job-file options:

``tiles = N``
    Split the map's rows into ``N`` bands with the stage's own ``split``
    (``reliefkit.bake.tile_rows``).
``tile_rows = R`` or ``tile_rows = [[r0, r1], ...]``
    Bands of ``R`` rows each (the last one shorter), or the bands themselves:
    half-open texel row ranges ``[r0, r1)``, in order, covering every row.

With more than one band, the job runs as one *tile task* per band (the
stage's ``tile`` function, writing one file each in the hidden folder
``<output folder>/.tiles``) and one *stitch task* that runs once every tile
is done and writes the job's real outputs. The job stays one unit to the
manifest and the reports: its outputs are the stitched files, and its tiles
are kept in its manifest entry (size and SHA-256, like outputs) only until the
stitch succeeds, so a re-run of an unfinished job redoes only the tiles that
are missing or damaged. Tile counts do not enter the job's key: a tiled and an
untiled bake of a job give the same bytes (the stage's guarantee).
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ._call import settings_class

__all__ = [
    "Tiling",
    "TILE_DIR",
    "TILE_OPTIONS",
    "plan_tiles",
    "tile_folder",
    "tile_file",
    "tile_args",
    "stitch_args",
    "clear_tiles",
    "tile_count_label",
]

#: The hidden folder, inside a tiled job's output folder, that holds its tile files.
TILE_DIR = ".tiles"

#: The job-file options of a tiled job type and their annotations.
TILE_OPTIONS: dict[str, Any] = {"tiles": int, "tile_rows": int | list[tuple[int, int]]}


@dataclass(frozen=True, kw_only=True)
class Tiling:
    """How a job type splits into tile tasks and a stitch task.

    Parameters
    ----------
    split : callable
        ``split(rows, n_tiles) -> list of (r0, r1)``: ``n_tiles`` half-open row
        ranges covering ``range(rows)``, in order.
    tile : callable
        ``tile(*inputs, tile_path, *, rows=(r0, r1), **options) -> dict``: works
        out rows ``[r0, r1)`` and writes them, atomically, to ``tile_path``.
    stitch : callable
        ``stitch(tile_paths, *paths, **options) -> dict``: from every tile file
        (in row order) writes the job's outputs, as the untiled stage would.
    size : str
        The option holding the map size in texels: ``N`` or ``(rows, columns)``.
    size_default : int or tuple of int
        Its value when a job does not set it.
    tile_suffix : str
        Suffix of the tile files.

    Notes
    -----
    The tile and stitch functions get every option of the job that they name
    as a parameter or that is a field of their ``settings`` dataclass (folded
    into ``settings=`` by `reliefkit.batch._call.call_stage`), or every option
    at all if they take ``**options``; path parameters (inputs and outputs of
    the job type) only when they name them.
    """

    split: Callable[[int, int], Sequence[tuple[int, int]]]
    tile: Callable[..., Mapping[str, Any]]
    stitch: Callable[..., Mapping[str, Any]]
    size: str = "size"
    size_default: int | tuple[int, int] = 1024
    tile_suffix: str = ".npz"


def plan_tiles(tiling: Tiling, values: Mapping[str, Any]) -> tuple[tuple[int, int], ...]:
    """The row bands of a job from its ``tiles`` / ``tile_rows`` options.

    Parameters
    ----------
    tiling : Tiling
    values : mapping
        The job's checked options (``tiles``, ``tile_rows`` and the size option among them).

    Returns
    -------
    tuple of (int, int)
        Half-open texel row ranges; empty when the job is not split (one band).

    Raises
    ------
    InputError
        Both options, a count below 1 or above the row count, or bands that
        leave out, repeat or reorder rows; the message names the key.
    """
    tiles, rows_option = values.get("tiles"), values.get("tile_rows")
    if tiles is not None and rows_option is not None:
        raise InputError("keys 'tiles' and 'tile_rows' both split the map: keep one")
    if tiles is None and rows_option is None:
        return ()
    size = values.get(tiling.size, tiling.size_default)
    height = int(size[0] if isinstance(size, (list, tuple)) else size)
    if tiles is not None:
        if tiles < 1 or tiles > height:
            raise InputError(f"key 'tiles': expected 1 to {height} (the map's rows), got {tiles}")
        bands = [tuple(int(r) for r in band) for band in tiling.split(height, tiles)]
    elif isinstance(rows_option, int):
        if rows_option < 1:
            raise InputError(f"key 'tile_rows': expected at least 1 row per tile, got {rows_option}")
        bands = [(r0, min(r0 + rows_option, height)) for r0 in range(0, height, rows_option)]
    else:
        bands = [tuple(band) for band in rows_option]
        starts = [0] + [r1 for _, r1 in bands[:-1]]
        if not bands or any(r0 != s or r1 <= r0 for (r0, r1), s in zip(bands, starts)) or bands[-1][1] != height:
            raise InputError(
                f"key 'tile_rows': the bands {[list(b) for b in bands]} must run in order from row 0 to {height} "
                "(the map's rows) without gaps or overlaps, e.g. [[0, 512], [512, 1024]]"
            )
    return tuple(bands) if len(bands) > 1 else ()


def tile_folder(outputs: Mapping[str, str], folder_param: str) -> Path:
    """The hidden folder of a tiled job's tile files."""
    return Path(outputs[folder_param]) / TILE_DIR


def tile_file(folder: Path, rows: tuple[int, int], tiling: Tiling) -> str:
    """Where the tile of rows ``[r0, r1)`` goes (named by its rows, so other bands never match)."""
    return str(folder / f"tile-{rows[0]}-{rows[1]}{tiling.tile_suffix}")


def _call_args(func: Callable, args: Mapping[str, Any], paths: set[str]) -> dict[str, Any]:
    params = inspect.signature(func).parameters
    takes_any = any(p.kind is p.VAR_KEYWORD for p in params.values())
    # a function taking settings=Settings() gets the job's flat settings fields too (`call_stage` folds them)
    cls = settings_class(func)
    fields = {f.name for f in dataclasses.fields(cls) if f.init} if cls is not None else set()
    return {k: v for k, v in args.items() if k in params or k in fields or (takes_any and k not in paths)}


def tile_args(
    tiling: Tiling, args: Mapping[str, Any], paths: set[str], rows: tuple[int, int], path: str
) -> dict[str, Any]:
    """Keyword arguments of the tile task of ``rows`` (``paths``: the job type's path parameters)."""
    return {**_call_args(tiling.tile, args, paths), "tile_path": path, "rows": tuple(rows)}


def stitch_args(tiling: Tiling, args: Mapping[str, Any], paths: set[str], tile_paths: list[str]) -> dict[str, Any]:
    """Keyword arguments of the stitch task of a job whose tiles are ``tile_paths`` (row order)."""
    return {**_call_args(tiling.stitch, args, paths), "tile_paths": list(tile_paths)}


def clear_tiles(folder: Path, *, keep: set[str] = frozenset()) -> None:
    """Delete tile files (and temporaries of interrupted tile writes) other than ``keep``; the folder if empty."""
    if not folder.is_dir():
        return
    for child in folder.iterdir():
        if str(child) in keep:
            continue
        if child.is_dir():
            shutil.rmtree(child, ignore_errors=True)
        else:
            child.unlink(missing_ok=True)
    if not keep:
        try:
            os.rmdir(folder)
        except OSError:  # a file appeared meanwhile; left for the next run to clear
            pass


def tile_count_label(bands: Sequence[tuple[int, int]]) -> str:
    """``"4 tiles: rows 0-256, 256-512, ..."`` for plans and logs."""
    shown = ", ".join(f"{r0}-{r1}" for r0, r1 in bands[:6]) + (", ..." if len(bands) > 6 else "")
    return f"{len(bands)} tiles: rows {shown}"
