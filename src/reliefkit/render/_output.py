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

from .._atomic import atomic_path, atomic_write_text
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

    views = ["image.png", "image.exr", "coverage.png", "object_id.png", "depth.exr", "geometric_normal.png",
             "shading_normal.png"]
    return ([f"{name}.npy" for name in RenderResult.BUFFERS] + views
            + [f"shadow_{li}.png" for li in range(n_lights)] + ["aovs.json"])


def save_image(image: np.ndarray, path: str | os.PathLike, *, exposure: float = 1.0) -> Path:
    """Write a linear radiance image: PNG/TIFF tone-mapped to sRGB, EXR/NPY linear."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(f"cannot write a render as {suffix or 'no suffix'!r} ({path}): use one of {', '.join(IMAGE_SUFFIXES)}")
    img = np.asarray(image, dtype=np.float32)
    if suffix in (".exr", ".npy"):
        return save_texture(img * np.float32(exposure), path)
    return save_texture(to_display(img, exposure=exposure), path, bit_depth=8)


def _npy(folder: Path, name: str, a: np.ndarray) -> str:
    with atomic_path(folder / f"{name}.npy") as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, a)
    return f"{name}.npy"


def _normal_view(n: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(n), (n + 1.0) / 2.0, 0.0).astype(np.float32)


def save_aovs(result, folder: str | os.PathLike, *, exposure: float = 1.0) -> dict:
    """Write all buffers of ``result`` into ``folder``; returns the ``aovs.json`` content."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files: dict[str, dict] = {}
    for name in result.BUFFERS:
        a = getattr(result, name)
        if name == "image":
            # the same linear image as the main output (and image.exr/image.png), exposure included
            a = (np.asarray(a, dtype=np.float32) * np.float32(exposure)).astype(a.dtype)
        files[name] = {"file": _npy(folder, name, a), "shape": list(a.shape), "dtype": str(a.dtype)}
    views = {
        "image_png": save_image(result.image, folder / "image.png", exposure=exposure).name,
        "image_exr": save_image(result.image, folder / "image.exr", exposure=exposure).name,
        "coverage": save_texture(result.coverage.astype(np.float32), folder / "coverage.png", bit_depth=8).name,
        "object_id": save_texture((result.object_id + 2).astype(np.float32) / 255.0, folder / "object_id.png",
                                  bit_depth=8).name,
        "depth": save_texture(np.where(np.isfinite(result.depth), result.depth, 0.0), folder / "depth.exr").name,
        "geometric_normal": save_texture(_normal_view(result.geometric_normal), folder / "geometric_normal.png",
                                         bit_depth=8).name,
        "shading_normal": save_texture(_normal_view(result.shading_normal), folder / "shading_normal.png",
                                       bit_depth=8).name,
    }
    for li in range(result.shadow.shape[2]):
        views[f"shadow_{li}"] = save_texture(result.shadow[:, :, li].astype(np.float32), folder / f"shadow_{li}.png",
                                             bit_depth=8).name
    index = {"buffers": files, "views": views, "exposure": float(exposure), "info": result.info}
    atomic_write_text(folder / "aovs.json", json.dumps(index, indent=2))
    return index
