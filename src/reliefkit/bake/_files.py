"""``bake_files``: read HIGH and LOW, bake, write the maps and ``bake.json`` (CLI and batch).

Outputs (docs/conventions.md, "Outputs"), never sRGB-tagged, all linear data:

- ``normal.png``: 16-bit RGB, ``rgb = (n + 1) / 2`` (tangent or object space, green per ``y``).
- ``height.exr``: float32 signed distance from LOW to HIGH, mesh units; or
  ``height.png``: 16-bit, ``h = scale * (value - midlevel)`` with ``midlevel`` 0.5 and
  ``scale`` recorded, so ``relief displace --scale SCALE`` on LOW reproduces HIGH.
- ``bump.png``: 16-bit RGB, ``(b_u, b_v) = (rgb[:2] - 0.5) * 2 * bump_scale``
  (mesh units per UV unit), blue 0.5.
- ``ao.png``: 16-bit grey, unoccluded fraction. ``position.exr`` / ``curvature.exr``: float.
- ``coverage.png``: 8-bit grey, fraction of each texel's samples whose ray hit HIGH.
- ``bake.json``: :meth:`BakeResult.summary` (``stage``, ``settings``, ``stats``: ranges,
  miss rate, ...; ``timings``) with ``inputs`` (absolute paths), ``outputs`` and
  ``encodings``; with a cage ``settings.front`` and ``stats.front`` are null (not used)
  and ``stats.cage`` holds the cage's distances from LOW (``front_min/max/mean``).

A height range below :data:`FLAT_FRACTION` of LOW's bounding-box diagonal is float
noise (e.g. a self-bake): ``height.png`` is then written flat at mid-level 0.5 and
``bump.png`` flat too when its slopes change the height by less than that per texel,
with ``"flat": true`` and the true ``"range"`` in their encodings.

Nothing is written unless the whole bake succeeded: every file (the maps,
``bake.json`` and the ``.glb``) goes to a temporary name first and all are renamed
together at the end (``reliefkit._atomic.atomic_paths``), so an interrupted or
failed bake leaves the previous bake's files as they were.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from .._atomic import AtomicGroup, atomic_paths, check_writable
from .._outputs import check_output_file, check_output_folder
from .._progress import ProgressCallback
from ..errors import InputError
from ..mesh import load_mesh, vertex_normals
from ..textures import save_texture
from ._bake import _corner_tangents, bake
from ._result import BakeResult
from ._settings import BakeSettings

__all__ = ["bake_files", "write_maps", "write_outputs", "check_gltf", "input_paths"]

#: A height range below this fraction of LOW's bounding-box diagonal is float noise (a self-bake's
#: hits land 1e-7 off), not relief: stretched to the full 16 bits it would look like real detail.
FLAT_FRACTION = 1e-6


def _encode(result: BakeResult) -> tuple[dict[str, tuple], dict]:
    """(file name, data, bit depth, metadata, colour encoder) per output, and the encodings for bake.json."""
    s = result.settings
    out: dict[str, tuple] = {}
    enc: dict[str, dict] = {}
    # heights below `flat` (mesh units) are noise; results of older tiles lack the diagonal: no floor
    flat = FLAT_FRACTION * float(result.stats.get("low", {}).get("diagonal", 0.0))
    for name, data in result.maps.items():
        meta = {"reliefkit:map": name}
        if name == "normal":
            meta.update({"reliefkit:normal_space": s.normal_space, "reliefkit:y": s.y})
            out[name] = ("normal.png", data, 16, meta, None)
            enc[name] = {"file": "normal.png", "space": s.normal_space, "y": s.y, "decode": "n = 2 * rgb - 1"}
        elif name == "height" and s.height_format == "png":
            amp = max(-float(data.min()), float(data.max()), 1e-12)
            is_flat = amp < flat
            # a flat map is all mid-level (h = 0 whatever the scale); the scale stays > 0 for decoders
            scale = 2.0 * max(amp, flat)
            meta.update({"reliefkit:scale": repr(scale), "reliefkit:midlevel": "0.5"})
            out[name] = ("height.png", data, 16, meta, _flat_colour(1) if is_flat else _height_colour(scale))
            enc[name] = {
                "file": "height.png",
                "scale": scale,
                "midlevel": 0.5,
                "units": "mesh units",
                "decode": "h = scale * (value - midlevel)",
                "flat": is_flat,
                "range": [float(data.min()), float(data.max())],
            }
        elif name == "height":
            meta.update({"reliefkit:units": "mesh units"})
            out[name] = ("height.exr", data, 32, meta, None)
            enc[name] = {
                "file": "height.exr",
                "scale": 1.0,
                "midlevel": 0.0,
                "units": "mesh units",
                "decode": "h = value",
            }
        elif name == "bump":
            bscale = max(-float(data.min()), float(data.max()), 1e-12)
            # the same floor per texel: a slope whose height change across one texel is below `flat`
            # is the height map's noise, differentiated
            bflat = flat * max(s.shape)
            is_flat = bscale < bflat
            bscale = max(bscale, bflat)
            meta.update({"reliefkit:bump_scale": repr(bscale)})
            out[name] = ("bump.png", data, 16, meta, _flat_colour(3) if is_flat else _bump_colour(bscale))
            enc[name] = {
                "file": "bump.png",
                "bump_scale": bscale,
                "units": "mesh units per UV unit",
                "decode": "(b_u, b_v) = (rgb[:2] - 0.5) * 2 * bump_scale",
                "flat": is_flat,
                "range": [float(data.min()), float(data.max())],
            }
        elif name == "ao":
            out[name] = ("ao.png", data, 16, meta, None)
            enc[name] = {"file": "ao.png", "decode": "unoccluded fraction = value"}
        else:  # position, curvature: float data
            out[name] = (f"{name}.exr", data, 32, meta, None)
            enc[name] = {"file": f"{name}.exr", "units": "mesh units" if name == "position" else "1 / mesh units"}
    out["coverage"] = ("coverage.png", result.coverage[..., None], 8, {"reliefkit:map": "coverage"}, None)
    enc["coverage"] = {"file": "coverage.png", "decode": "fraction of samples that hit HIGH = value"}
    return out, enc


def _quantise(data: np.ndarray, bits: int, encode=None, *, rows: int = 512) -> np.ndarray:
    """Round ``encode(data)`` (floats in [0, 1]) to 8/16-bit integers, a band of rows at a time.

    ``encode`` maps a band of ``data`` to its colour values (default: as is); a
    band at a time, so no full-size float temporaries are made.
    """
    scale = np.float32((1 << bits) - 1)
    out = None
    for r0 in range(0, data.shape[0], rows):
        band = data[r0 : r0 + rows]
        band = np.clip(band if encode is None else encode(band), 0.0, 1.0)
        band *= scale
        if out is None:
            out = np.empty((data.shape[0],) + band.shape[1:], dtype=np.uint8 if bits == 8 else np.uint16)
        out[r0 : r0 + rows] = np.rint(band, out=band)
    return out[..., 0] if out.shape[2] == 1 else out


def _write_png(data: np.ndarray, path: Path, bits: int, metadata: dict, encode=None) -> None:
    """8/16-bit PNG, never colour-tagged, with tEXt metadata (as :func:`reliefkit.textures.save_texture`).

    Quantised here band by band because an 8192^2 RGB map is 800 MB as float32
    and save_texture's whole-image quantisation would need three such copies.
    """
    import imagecodecs

    from ..textures import png_add_text

    # zlib level 1 with run-length strategy and the SUB filter (OpenCV's fast settings): measured 6x
    # faster than level 6 on 16-bit baked maps, and no larger, since their low bits are noise
    png = imagecodecs.png_encode(_quantise(data, bits, encode), level=1, strategy=3, filter=16)
    path.write_bytes(png_add_text(png, metadata) if metadata else png)


def _bump_colour(bscale: float):
    def encode(band: np.ndarray) -> np.ndarray:
        rgb = np.full(band.shape[:2] + (3,), 0.5, np.float32)
        rgb[..., :2] += band / np.float32(2.0 * bscale)
        return rgb

    return encode


def _flat_colour(channels: int):
    """Encoder of a flat map: mid-level 0.5 everywhere (no slope, no height), whatever the noise."""

    def encode(band: np.ndarray) -> np.ndarray:
        return np.full(band.shape[:2] + (channels,), 0.5, np.float32)

    return encode


def _height_colour(scale: float):
    def encode(band: np.ndarray) -> np.ndarray:
        return 0.5 + band / np.float32(scale)

    return encode


def write_maps(
    result: BakeResult, outdir: str | os.PathLike, *, extra: dict | None = None, group: AtomicGroup | None = None
) -> dict:
    """Write a :class:`BakeResult` to ``outdir`` (all files or none) and return the bake.json content.

    Parameters
    ----------
    result : BakeResult
    outdir : path-like
        Folder of the maps and ``bake.json`` (created).
    extra : dict, optional
        More keys of bake.json (``inputs``).
    group : AtomicGroup, optional
        Write the maps into this set of outputs (`reliefkit._atomic.atomic_paths`),
        renamed with the rest of it, and leave ``bake.json`` to the caller; by
        default the maps and ``bake.json`` are a set of their own.

    Returns
    -------
    dict
        ``result.summary()`` with ``outputs`` and ``encodings`` (and ``extra``).
    """
    if group is None:
        with atomic_paths() as own:
            summary = write_maps(result, outdir, extra=extra, group=own)
            own.write_text(Path(outdir) / "bake.json", _json(summary))
        return summary
    outdir = Path(outdir)
    files, encodings = _encode(result)
    own = result.summary()
    summary = {
        "stage": own.pop("stage"),
        "settings": own.pop("settings"),  # front is None with a cage: stats["cage"] has the distances used
        **(extra or {}),
        "outputs": {name: str(outdir / f[0]) for name, f in files.items()} | {"json": str(outdir / "bake.json")},
        "encodings": encodings,
        **own,  # stats, timings
    }
    for fname, data, bits, meta, encode in files.values():
        tmp = group.path(outdir / fname)
        if fname.endswith(".png"):
            _write_png(data, tmp, bits, meta, encode)
        else:
            save_texture(data, tmp, bit_depth=bits, metadata=meta)
    return summary


def _json(summary: dict) -> str:
    return json.dumps(summary, indent=2, default=float)


def bake_files(
    high: str | os.PathLike,
    low: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    cage: str | os.PathLike | None = None,
    gltf: str | os.PathLike | None = None,
    settings: BakeSettings | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Bake HIGH onto LOW from files and write the maps to ``outdir``.

    Parameters
    ----------
    high, low : path-like
        Meshes (OBJ, PLY, GLB, ...); LOW needs UVs.
    outdir : path-like
        Folder for ``normal.png``, ``height.exr`` ... and ``bake.json`` (created).
    cage : path-like, optional
        A cage mesh with LOW's topology (rays start on it; ``settings.front`` must be None).
    gltf : path-like, optional
        Also write LOW with the baked normal map and its tangents as ``.glb``
        (needs ``normal`` in tangent space).
    settings : BakeSettings, optional
        Every option of :func:`reliefkit.bake.bake` (default ``BakeSettings()``).
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    dict
        The content of ``bake.json``: ``stage``, ``settings`` (defaults filled
        in), ``inputs``, ``outputs``, ``encodings``, ``stats``, ``timings``
        (seconds, with ``load``, ``write`` and ``total``).

    Raises
    ------
    InputError
        Unreadable meshes, bad settings, a front with a cage, LOW without UVs,
        HIGH out of reach; nothing is written then.
    """
    t0 = time.perf_counter()
    settings = (BakeSettings() if settings is None else settings).for_cage(cage is not None)
    check_gltf(settings, gltf)
    check_output_folder(outdir, high, low, cage)
    check_writable(Path(outdir) / "bake.json")  # a read-only folder is refused now, not after the bake
    if gltf is not None:
        check_output_file(gltf, high, low, cage)
        check_writable(gltf)
    high_mesh = load_mesh(high)
    low_mesh = load_mesh(low)
    cage_mesh = load_mesh(cage) if cage is not None else None
    t_load = time.perf_counter() - t0
    result = bake(high_mesh, low_mesh, settings=settings, cage=cage_mesh, progress=progress)
    extra = {"inputs": input_paths(high, low, cage)}
    return write_outputs(
        result, low_mesh, outdir, gltf=gltf, extra=extra, t_load=t_load, total=time.perf_counter() - t0
    )


def input_paths(high, low, cage=None) -> dict:
    """bake.json's ``inputs``: absolute paths (a relative one would mean nothing from another folder)."""
    return {
        "high": os.path.abspath(high),
        "low": os.path.abspath(low),
        "cage": os.path.abspath(cage) if cage is not None else None,
    }


def check_gltf(settings: BakeSettings, gltf) -> None:
    """Raise InputError before any work if ``gltf`` cannot be written with these settings."""
    if gltf is None:
        return
    if "normal" not in settings.maps or settings.normal_space != "tangent":
        raise InputError(
            "--gltf needs a tangent-space normal map: add normal to --maps and keep --normal-space tangent"
        )
    if Path(gltf).suffix.lower() != ".glb":
        raise InputError(f"--gltf writes a binary glTF: give a .glb path, got {gltf}")


def write_outputs(result: BakeResult, low, outdir, *, gltf, extra: dict, t_load: float, total: float) -> dict:
    """Write the maps, the optional .glb and bake.json as one set (all or none); return bake.json's content.

    ``t_load`` and ``total`` (seconds: reading the inputs, and everything before
    writing) go to ``timings`` with the writing's own ``write``; ``total`` then
    includes it.
    """
    t1 = time.perf_counter()
    with atomic_paths() as group:
        if gltf is not None:
            from ._gltf import export_gltf

            normal = result.maps["normal"]
            if result.settings.y == "directx":
                normal = normal.copy()
                normal[..., 1] = 1.0 - normal[..., 1]
            frames = _corner_tangents(low, vertex_normals(low.vertices, low.faces))
            export_gltf(low, normal, frames, group.path(gltf))
        summary = write_maps(result, outdir, extra=extra, group=group)
        # bake.json last, so that it holds the time the other files took (its own write is not in it)
        write = time.perf_counter() - t1
        summary["timings"].update(load=t_load, write=write, total=total + write)
        if gltf is not None:
            summary["outputs"]["gltf"] = str(gltf)
        group.write_text(Path(outdir) / "bake.json", _json(summary))
    return summary
