"""Writing renders: the display image, linear EXR, and the AOV folder.

PNG images are for display: linear radiance times ``exposure``, clipped to
[0, 1] and sRGB-encoded, 8 bits. EXR images hold the linear radiance (float32).

The AOV folder holds every buffer of a :class:`RenderResult` exactly, as
``NAME.npy``, plus views for people: ``image.png``/``image.exr``,
``coverage.png``, ``object_id.png`` (ids + 2 as gray levels), ``depth.exr``
(misses written as 0), ``geometric_normal.png`` and ``shading_normal.png``
((n + 1) / 2, misses black), ``shadow_L.png`` per light, and ``aovs.json``
listing the files, shapes and dtypes.

The AOV image is the main output's image: ``image.npy``, ``image.exr`` and
``image.png`` all hold the linear radiance times ``exposure`` (the PNG then
display-encoded), as the main ``.exr``/``.npy``/``.png`` do, so that every copy
of the image is one linear image. Other buffers are unscaled.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .._atomic import AtomicGroup, atomic_paths
from ..errors import InputError
from ..textures import save_texture
from ._color import to_display

__all__ = ["save_image", "save_aovs", "aov_files", "IMAGE_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".exr", ".tif", ".tiff", ".npy")


def aov_files(n_lights: int) -> list[str]:
    """Names of every file :func:`save_aovs` writes for a render with ``n_lights`` lights.

    The callers check each of them against the inputs before rendering, so
    that an AOV folder holding an input named like a buffer (``image.png``)
    is refused instead of overwritten.
    """
    from ._render import RenderResult

    views = [
        "image.png",
        "image.exr",
        "coverage.png",
        "object_id.png",
        "depth.exr",
        "geometric_normal.png",
        "shading_normal.png",
    ]
    return (
        [f"{name}.npy" for name in RenderResult.BUFFERS]
        + views
        + [f"shadow_{li}.png" for li in range(n_lights)]
        + ["aovs.json"]
    )


def save_image(image: np.ndarray, path: str | os.PathLike, *, exposure: float = 1.0) -> Path:
    """Write a linear radiance image: PNG/TIFF tone-mapped to sRGB, EXR/NPY linear."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(
            f"cannot write a render as {suffix or 'no suffix'!r} ({path}): use one of {', '.join(IMAGE_SUFFIXES)}"
        )
    img = np.asarray(image, dtype=np.float32)
    if suffix in (".exr", ".npy"):
        return save_texture(img * np.float32(exposure), path)
    return save_texture(to_display(img, exposure=exposure), path, bit_depth=8)


def _npy(group: AtomicGroup, folder: Path, name: str, a: np.ndarray) -> str:
    with open(group.path(folder / f"{name}.npy"), "wb") as fh:
        np.save(fh, a)
    return f"{name}.npy"


def _normal_view(n: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(n), (n + 1.0) / 2.0, 0.0).astype(np.float32)


def save_aovs(result, folder: str | os.PathLike, *, exposure: float = 1.0, group: AtomicGroup | None = None) -> dict:
    """Write all buffers of ``result`` into ``folder``; returns the ``aovs.json`` content.

    Parameters
    ----------
    result : RenderResult
    folder : path-like
        Created if missing.
    exposure : float
        Scale of the image buffers (as the main image).
    group : AtomicGroup, optional
        The set of outputs these files join (`reliefkit._atomic.atomic_paths`),
        renamed with the rest of it (``render_files`` adds the image and its
        summary); by default the folder's files are a set of their own: all of
        them or none are replaced.
    """
    if group is None:
        with atomic_paths() as own:
            return save_aovs(result, folder, exposure=exposure, group=own)
    folder = Path(folder)
    files: dict[str, dict] = {}
    for name in result.BUFFERS:
        a = getattr(result, name)
        if name == "image":
            # the same linear image as the main output (and image.exr/image.png), exposure included
            a = (np.asarray(a, dtype=np.float32) * np.float32(exposure)).astype(a.dtype)
        files[name] = {"file": _npy(group, folder, name, a), "shape": list(a.shape), "dtype": str(a.dtype)}
    # (name in aovs.json, file, data, bit depth): 8-bit views for people, float EXR for depth
    textures = [
        ("coverage", "coverage.png", result.coverage.astype(np.float32), 8),
        ("object_id", "object_id.png", (result.object_id + 2).astype(np.float32) / 255.0, 8),
        ("depth", "depth.exr", np.where(np.isfinite(result.depth), result.depth, 0.0), None),
        ("geometric_normal", "geometric_normal.png", _normal_view(result.geometric_normal), 8),
        ("shading_normal", "shading_normal.png", _normal_view(result.shading_normal), 8),
    ] + [
        (f"shadow_{li}", f"shadow_{li}.png", result.shadow[:, :, li].astype(np.float32), 8)
        for li in range(result.shadow.shape[2])
    ]
    views = {}
    for key, fname in (("image_png", "image.png"), ("image_exr", "image.exr")):
        save_image(result.image, group.path(folder / fname), exposure=exposure)
        views[key] = fname
    for key, fname, data, bits in textures:
        save_texture(data, group.path(folder / fname), bit_depth=bits)
        views[key] = fname
    index = {"buffers": files, "views": views, "exposure": float(exposure), "info": result.info}
    group.write_text(folder / "aovs.json", json.dumps(index, indent=2))
    return index
