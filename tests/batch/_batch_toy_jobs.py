"""A small job type for the batch framework tests (registered only by the tests).

It reads a text file and writes it back transformed, atomically, like a stage.
It lives in its own module so that spawned pool processes can import it by name.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import Literal

from reliefkit._atomic import atomic_write_text
from reliefkit.errors import InputError


def toy_files(
    src: str | os.PathLike,
    out: str | os.PathLike,
    *,
    mode: Literal["copy", "upper"] = "copy",
    repeat: int = 1,
    scale: float = 1.0,
    tags: tuple[str, ...] = (),
    sleep: float = 0.0,
    fail: bool = False,
    crash_once: str | None = None,
    warn: str | None = None,
    progress=None,
) -> dict:
    """Write ``src``'s text (``mode``-transformed, ``repeat`` times) to ``out``.

    ``fail`` raises `InputError` (a bad-input failure); ``crash_once`` names a
    marker file: if it is missing, the process creates it and dies at once,
    as a worker killed by the OOM killer would. ``warn`` warns with that message.
    """
    if fail:
        raise InputError(f"toy job asked to fail on {src}")
    if crash_once is not None and not os.path.exists(crash_once):
        Path(crash_once).write_text("crashed\n")
        os._exit(3)
    time.sleep(sleep)
    if warn is not None:
        warnings.warn(warn, UserWarning, stacklevel=1)
    text = Path(src).read_text()
    text = text.upper() if mode == "upper" else text
    body = "".join([text] * repeat) + f"scale={scale} tags={','.join(tags)}\n"
    atomic_write_text(out, body)
    return {"outputs": [str(out)], "chars": len(body)}


# --- a tiled toy: one line per "texel row", baked in bands and stitched ---------------------------


def _row_lines(text: str, rows: range) -> list[str]:
    return [f"{r}: {text} {r * r}\n" for r in rows]


def toy_rows_files(
    src: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    size: int = 12,
    sleep: float = 0.0,
    block: str | None = None,
    crash_once: str | None = None,
    progress=None,
) -> dict:
    """The untiled toy: ``outdir/rows.txt``, one line per row of a ``size``-row map of ``src``'s text."""
    text = Path(src).read_text().strip()
    out = Path(outdir) / "rows.txt"
    atomic_write_text(out, "".join(_row_lines(text, range(size))))
    return {"outputs": [str(out)], "rows": size}


def toy_tile_rows(size: int, n_tiles: int) -> list[tuple[int, int]]:
    """``n_tiles`` bands of as equal a height as can be (as ``numpy.array_split``)."""
    import numpy as np

    bounds = np.linspace(0, size, n_tiles + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def toy_tile_files(
    src: str | os.PathLike,
    tile_path: str | os.PathLike,
    *,
    rows: tuple[int, int],
    size: int = 12,
    sleep: float = 0.0,
    block: str | None = None,
    crash_once: str | None = None,
) -> dict:
    """Rows ``[r0, r1)`` of the toy map into ``tile_path`` (.npz, atomic).

    ``block`` names a file: while it exists, the tile holding row 0 fails with
    `InputError`. ``crash_once`` names a marker: the tile holding row 0 kills
    its process once, creating the marker.
    """
    import numpy as np

    from reliefkit._atomic import atomic_path

    if block is not None and rows[0] == 0 and os.path.exists(block):
        raise InputError(f"toy tile of rows {rows[0]}-{rows[1]} is blocked by {block}")
    if crash_once is not None and rows[0] == 0 and not os.path.exists(crash_once):
        Path(crash_once).write_text("crashed\n")
        os._exit(3)
    time.sleep(sleep)
    text = Path(src).read_text().strip()
    with atomic_path(tile_path) as tmp:
        np.savez(tmp, rows=np.array(rows), lines=np.array(_row_lines(text, range(*rows))))
    return {"rows": list(rows), "pid": os.getpid()}


def toy_stitch_files(tile_paths: list[str], outdir: str | os.PathLike, **options) -> dict:
    """``outdir/rows.txt`` from the tiles, byte-identical to `toy_rows_files`; checks the bands join up."""
    import numpy as np

    lines, expected = [], 0
    for path in tile_paths:
        with np.load(path) as tile:
            r0, r1 = (int(r) for r in tile["rows"])
            if r0 != expected:
                raise InputError(f"tile {path} starts at row {r0}, expected {expected}")
            lines.extend(str(line) for line in tile["lines"])
            expected = r1
    out = Path(outdir) / "rows.txt"
    atomic_write_text(out, "".join(lines))
    return {"outputs": [str(out)], "rows": expected, "tiles": len(tile_paths)}


def register_toy_rows():
    """Register the tiled ``toy-rows`` job type: `toy_rows_files`, in bands of `toy_tile_rows`, stitched."""
    from reliefkit.batch import Tiling, register_job

    tiling = Tiling(split=toy_tile_rows, tile=toy_tile_files, stitch=toy_stitch_files, size="size", size_default=12)
    return register_job("toy-rows", toy_rows_files, outputs={"outdir": "{name}"}, tiling=tiling)
