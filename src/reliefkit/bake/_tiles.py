"""Tiled bakes: bake texel rows in separate tasks (processes, Dask workers), then stitch.

``bake_tile_files`` bakes rows ``[r0, r1)`` of the full map and stores, in one
``.npz``, everything per texel that finishing the maps needs: the sums of the
samples' values, the counts of valid, hit and covered samples, the UV chart and
LOW face of each texel (for the chart-aware bump derivative and padding by adjacent
faces) and what its samples saw (hits at an end of the ray window, normals pointing
into LOW). ``stitch_tiles`` loads the
tiles, checks that they cover every row exactly once and were made with the same
settings and LOW, and finishes the maps exactly as a whole bake does: means,
normal encoding, bump derivatives and padding run on the whole map, across tile
borders. Every per-texel value is independent of how the rows were split
(random numbers are hashed per texel sample, :mod:`._sampling`), so the stitched
files are byte-identical to those of :func:`~reliefkit.bake.bake_files`.

Tile file (``.npz``, uncompressed): ``meta`` (a JSON string: format, rows,
settings, LOW's digest, the bake's facts and timings), ``sum_<map>`` float32,
``n_valid``/``n_hit``/``n_cov`` uint8, ``chart`` and ``face`` int32 and ``flags`` uint8, all flat over the
tile's rows (row-major, ``(r1 - r0) * W`` texels).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_bytes
from .._outputs import check_output_file, check_output_folder
from .._progress import ProgressCallback, report
from ..errors import InputError
from ..mesh import Mesh, load_mesh
from ._accumulate import PER_TEXEL, Accumulation, finish
from ._bake import BakeWarning, _bake_rows, _prepare, padding_layout
from ._files import check_gltf, input_paths, write_outputs
from ._settings import BakeSettings

__all__ = ["bake_tile_files", "stitch_tiles", "tile_rows"]

_FORMAT = "reliefkit.bake.tile"
# 2: the per-texel LOW face (padding by adjacent faces) and flags (window ends, inward normals)
_VERSION = 2


def tile_rows(size: int, n_tiles: int) -> list[tuple[int, int]]:
    """Split ``size`` texel rows into ``n_tiles`` bands of (nearly) equal height.

    Parameters
    ----------
    size : int
        Rows of the map (its height in texels).
    n_tiles : int
        Number of bands, 1 to ``size``.

    Returns
    -------
    list of (int, int)
        Half-open row ranges ``[r0, r1)`` in order, covering ``0 .. size`` once;
        heights differ by at most one row.

    Examples
    --------
    >>> tile_rows(10, 3)
    [(0, 3), (3, 6), (6, 10)]
    """
    size, n_tiles = int(size), int(n_tiles)
    if size < 1:
        raise InputError(f"tile_rows needs at least one row, got size {size}")
    if not 1 <= n_tiles <= size:
        raise InputError(f"n_tiles must be 1 to {size} (the map's rows), got {n_tiles}")
    edges = [i * size // n_tiles for i in range(n_tiles + 1)]
    return [(edges[i], edges[i + 1]) for i in range(n_tiles)]


def _low_digest(low: Mesh) -> str:
    """SHA-256 of what the maps depend on in LOW: positions, faces, UVs."""
    h = hashlib.sha256()
    for a in (low.vertices, low.faces, low.uvs, low.uv_faces):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _check_rows(rows, height: int) -> tuple[int, int]:
    try:
        r0, r1 = (int(r) for r in rows)
    except (TypeError, ValueError):
        raise InputError(f"rows must be (r0, r1), two integers, got {rows!r}") from None
    if not 0 <= r0 < r1 <= height:
        raise InputError(
            f"rows must satisfy 0 <= r0 < r1 <= {height} (the map's height), got ({r0}, {r1}): "
            "use reliefkit.bake.tile_rows(size, n_tiles)"
        )
    return r0, r1


def bake_tile_files(
    high: str | os.PathLike,
    low: str | os.PathLike,
    tile_path: str | os.PathLike,
    *,
    rows: tuple[int, int],
    cage: str | os.PathLike | None = None,
    settings: BakeSettings | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Bake texel rows ``[r0, r1)`` of the full map and write them to one tile file.

    Parameters
    ----------
    high, low : path-like
        Meshes, as for :func:`~reliefkit.bake.bake_files`.
    tile_path : path-like
        The ``.npz`` tile to write (atomically; its folder is created).
    rows : (int, int)
        Half-open range of texel rows of the ``size`` map (row 0 at the top).
    cage : path-like, optional
        A cage mesh with LOW's topology.
    settings : BakeSettings, optional
        As for ``bake_files`` (default ``BakeSettings()``); every tile of one map
        must be baked with the same ones.
    progress : callable, optional
        ``progress(done_rows, tile_rows, label)``.

    Returns
    -------
    dict
        JSON-ready summary: ``rows``, ``tile`` (path), ``rays`` (samples on
        LOW's UVs), ``misses``, ``covered_texels``, ``timings`` (seconds),
        ``settings`` (defaults filled in).

    Raises
    ------
    InputError
        Bad settings or rows, unreadable meshes, LOW without UVs, HIGH out of
        reach (the same checks as a whole bake); nothing is written then.

    Notes
    -----
    The miss-rate check of a whole bake (more than half of the rays missing)
    needs every row, so :func:`stitch_tiles` makes it.
    """
    t0 = time.perf_counter()
    settings = (BakeSettings() if settings is None else settings).for_cage(cage is not None)
    r0, r1 = _check_rows(rows, settings.shape[0])
    check_output_file(tile_path, high, low, cage)  # as bake_files checks its outputs
    high_mesh = load_mesh(high)
    low_mesh = load_mesh(low)
    cage_mesh = load_mesh(cage) if cage is not None else None
    t_load = time.perf_counter() - t0
    ctx = _prepare(high_mesh, low_mesh, settings, cage_mesh, rows=(r0, r1))
    acc = _bake_rows(ctx, (r0, r1), progress)
    acc.info["timings"]["load"] = t_load
    acc.info["timings"]["total"] = time.perf_counter() - t0
    meta = {
        "format": _FORMAT,
        "version": _VERSION,
        "rows": [r0, r1],
        "settings": settings.to_dict(),
        "tangent": ctx.tangent,
        "overlap": acc.overlap,
        "low_digest": _low_digest(low_mesh),
        "inputs": input_paths(high, low, cage),
        "info": acc.info,
    }
    atomic_write_bytes(tile_path, acc.to_npz_bytes(meta))
    rays = int(acc.n_cov.sum(dtype=np.int64))
    return {
        "stage": "bake-tile",
        "tile": str(tile_path),
        "rows": [r0, r1],
        "rays": rays,
        "misses": rays - int(acc.n_hit.sum(dtype=np.int64)),
        "covered_texels": int((acc.n_cov > 0).sum()),
        "timings": acc.info["timings"],
        "settings": settings.to_dict(),
    }


def _read_tile(path) -> tuple[dict, np.lib.npyio.NpzFile]:
    try:
        data = np.load(path, allow_pickle=False)
        meta = json.loads(str(data["meta"]))
    except FileNotFoundError:
        raise InputError(f"tile {path} not found: bake it with bake_tile_files") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise InputError(
            f"{path} is not a readable bake tile ({type(exc).__name__}): bake it again with bake_tile_files"
        ) from None
    if meta.get("format") != _FORMAT or meta.get("version") != _VERSION:
        raise InputError(
            f"{path} is not a reliefkit bake tile of version {_VERSION}: bake it again with bake_tile_files"
        )
    return meta, data


def _check_cover(metas: list[dict], paths: list, height: int) -> list[int]:
    """Tile order by first row; InputError naming the first gap or overlap."""
    order = sorted(range(len(metas)), key=lambda i: tuple(metas[i]["rows"]))
    row = 0
    prev = None
    for i in order:
        r0, r1 = metas[i]["rows"]
        if r0 > row:
            raise InputError(
                f"rows [{row}, {r0}) of the {height}-row map are in no tile: bake them with "
                f"bake_tile_files(..., rows=({row}, {r0}))"
            )
        if r0 < row:
            raise InputError(
                f"rows [{r0}, {min(row, r1)}) are in two tiles, {paths[prev]} and {paths[i]}: "
                "give each row in exactly one tile"
            )
        row, prev = r1, i
    if row != height:
        raise InputError(
            f"rows [{row}, {height}) of the {height}-row map are in no tile: bake them with "
            f"bake_tile_files(..., rows=({row}, {height}))"
        )
    return order


def _tile_settings(meta: dict) -> BakeSettings:
    """The settings a tile was baked with (``front`` None with a cage, as :meth:`BakeSettings.for_cage` gives)."""
    settings = BakeSettings.from_dict(meta["settings"])
    if meta["inputs"].get("cage") is not None and settings.front is not None:
        # tiles of earlier versions recorded the unused default front of a bake with a cage
        settings = dataclasses.replace(settings, front=None)
    return settings


def stitch_tiles(
    tile_paths: list,
    low: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    gltf: str | os.PathLike | None = None,
    settings: BakeSettings | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Finish the maps from tiles and write them as :func:`~reliefkit.bake.bake_files` does.

    Parameters
    ----------
    tile_paths : list of path-like
        Tiles from :func:`bake_tile_files`, in any order, covering every row of
        the map exactly once.
    low : path-like
        The LOW the tiles were baked on (checked by content).
    outdir : path-like
        Folder for the maps and ``bake.json`` (same names as ``bake_files``).
    gltf : path-like, optional
        Also write LOW with the baked normal map as ``.glb``.
    settings : BakeSettings, optional
        None: the tiles' own. Given, they must equal the tiles' (a mismatch is
        an error rather than silently another bake).
    progress : callable, optional
        ``progress(done_tiles, n_tiles, label)``.

    Returns
    -------
    dict
        The content of ``bake.json``, as from ``bake_files``.

    Raises
    ------
    InputError
        No tiles, unreadable tiles, rows left out or repeated (the message
        names them), tiles of different settings or of another LOW, settings
        that contradict the tiles; nothing is written then.
    ProcessingError
        More than half of the map's rays missed HIGH.
    """
    t0 = time.perf_counter()
    paths = [Path(p) for p in tile_paths]
    if not paths:
        raise InputError("stitch_tiles needs at least one tile: bake them with bake_tile_files")
    tiles = [_read_tile(p) for p in paths]
    metas = [m for m, _ in tiles]
    first = metas[0]
    for path, meta in zip(paths[1:], metas[1:]):
        diff = sorted(k for k in first["settings"] if meta["settings"].get(k) != first["settings"][k])
        if diff:
            raise InputError(
                f"tile {path} was baked with other settings than {paths[0]} ({', '.join(diff)}): "
                "bake every tile of a map with the same options"
            )
        if meta["inputs"]["high"] != first["inputs"]["high"] or meta["info"]["high"] != first["info"]["high"]:
            raise InputError(f"tile {path} was baked from another HIGH than {paths[0]}: bake every tile from one HIGH")
    tiles_settings = _tile_settings(first)
    if settings is not None:
        baked = tiles_settings.to_dict()
        asked = settings.for_cage(first["inputs"].get("cage") is not None).to_dict()
        diff = sorted(k for k, v in asked.items() if v != baked[k])
        if diff:
            raise InputError(
                f"options {', '.join(diff)} differ from those the tiles were baked with "
                f"({', '.join(f'{k}={baked[k]!r}' for k in diff)}): "
                "stitch with the tiles' options or bake the tiles again"
            )
    settings = tiles_settings
    check_gltf(settings, gltf)
    check_output_folder(outdir, low, *paths)
    if gltf is not None:
        check_output_file(gltf, low, *paths)
    h, w = settings.shape
    order = _check_cover(metas, paths, h)
    low_mesh = load_mesh(low)
    digest = _low_digest(low_mesh)
    for path, meta in zip(paths, metas):
        if meta["low_digest"] != digest:
            raise InputError(
                f"tile {path} was baked on another LOW than {low}: stitch with the LOW the "
                "tiles were baked on, or bake them again"
            )
    t_load = time.perf_counter() - t0

    acc = Accumulation.zeros(settings, (0, h))
    timings: dict[str, float] = {}
    for done, i in enumerate(order):
        meta, data = tiles[i]
        r0, r1 = meta["rows"]
        sl = slice(r0 * w, r1 * w)
        try:
            for name, total in acc.sums.items():
                total[sl] = data[f"sum_{name}"]
            for name in PER_TEXEL:
                getattr(acc, name)[sl] = data[name]
        except (KeyError, ValueError, OSError, zipfile.BadZipFile) as exc:
            raise InputError(
                f"tile {paths[i]} is damaged or incomplete ({type(exc).__name__}: {exc}): "
                "bake it again with bake_tile_files"
            ) from None
        data.close()
        acc.overlap += int(meta["overlap"])
        for key, value in meta["info"]["timings"].items():
            timings[key] = timings.get(key, 0.0) + float(value)
        report(progress, done + 1, len(order), "stitching")
    # the texels each tile found (rows are disjoint), as a whole bake's one list
    early = sorted(i for meta in metas for i in meta["info"].get("early_hits", ()))
    acc.info = first["info"] | {"timings": timings, "early_hits": early}
    t_stitch = time.perf_counter()
    tangent = bool(first["tangent"])
    result = finish(acc, settings=settings, tangent=tangent, layout=padding_layout(low_mesh, settings, tangent=tangent))
    for msg in result.stats["warnings"]:
        warnings.warn(msg, BakeWarning, stacklevel=2)
    # the tiles' phases summed (their totals too), and the stitch (reading the tiles and LOW included)
    stitch = time.perf_counter() - t_stitch + t_load
    total = timings.get("total", 0.0) + stitch
    result = dataclasses.replace(result, timings={**result.timings, "stitch": stitch, "total": total})
    extra = {"inputs": {"high": first["inputs"]["high"], "low": os.path.abspath(low), "cage": first["inputs"]["cage"]}}
    return write_outputs(
        result, low_mesh, outdir, gltf=gltf, extra=extra, t_load=timings.get("load", 0.0) + t_load, total=total
    )
