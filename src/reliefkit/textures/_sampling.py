"""Sampling textures at texture coordinates: nearest, bilinear, bicubic; wrap, clamp, mirror.

Addressing follows docs/conventions.md: texel (r, c) of an H x W image has its centre
at u = (c + 0.5) / W, v = 1 - (r + 0.5) / H, so the continuous texel coordinates
of (u, v) are x = u W - 0.5 (columns) and y = (1 - v) H - 0.5 (rows). Bilinear
and bicubic interpolate between texel centres.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._choices import ADDRESS_MODES, FILTERS
from ..errors import InputError, check_choice
from ._texture import Texture, as_texture
from ._transform import TextureTransform

__all__ = ["sample", "address", "uv_to_texel", "texel_centers", "FILTERS", "ADDRESS_MODES"]

Filter = Literal["nearest", "bilinear", "bicubic"]
Address = Literal["wrap", "clamp", "mirror"]


def _check_address(mode: str) -> None:
    """Raise :class:`InputError` unless ``mode`` is one of :data:`ADDRESS_MODES`."""
    check_choice("address mode", mode, ADDRESS_MODES)


def address(index: np.ndarray, size: int, mode: str) -> np.ndarray:
    """Map integer texel indices outside [0, size) back inside.

    ``wrap`` repeats the image, ``clamp`` repeats the edge texel, ``mirror``
    reflects with period 2 * size, each edge texel appearing twice in a row
    (index -1 -> 0, size -> size - 1), as OpenGL's GL_MIRRORED_REPEAT.
    """
    _check_address(mode)
    if mode == "wrap":
        return np.mod(index, size)
    if mode == "clamp":
        return np.clip(index, 0, size - 1)
    m = np.mod(index, 2 * size)  # mirror, the one mode left
    return np.where(m < size, m, 2 * size - 1 - m)


def uv_to_texel(uv: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Continuous texel coordinates (x = column, y = row) of UVs, texel centres at integers."""
    h, w = shape
    uv = np.asarray(uv, dtype=np.float64)
    return uv[..., 0] * w - 0.5, (1.0 - uv[..., 1]) * h - 0.5


def texel_centers(height: int, width: int) -> np.ndarray:
    """UV of every texel centre, shape (height, width, 2), row 0 at the top (v near 1)."""
    u = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu, vv], axis=-1)


def _cubic_weights(t: np.ndarray) -> np.ndarray:
    """Keys cubic convolution (a = -0.5, Catmull-Rom) weights for taps -1, 0, 1, 2."""
    a = -0.5
    t2, t3 = t * t, t * t * t
    w0 = a * (t3 - 2 * t2 + t)
    w1 = (a + 2) * t3 - (a + 3) * t2 + 1
    w2 = -(a + 2) * t3 + (2 * a + 3) * t2 - a * t
    w3 = -a * (t3 - t2)
    return np.stack([w0, w1, w2, w3], axis=-1)


def sample(
    texture: "Texture | np.ndarray",
    uv: np.ndarray,
    *,
    filter: Filter = "bilinear",
    address_mode: Address = "wrap",
    transform: TextureTransform | None = None,
) -> np.ndarray:
    """Sample a texture at surface coordinates.

    Parameters
    ----------
    texture : Texture or ndarray of shape (H, W[, C])
    uv : ndarray of shape (..., 2)
        Surface coordinates (u, v); origin bottom-left, v up.
    filter : {'nearest', 'bilinear', 'bicubic'}
        Reconstruction filter. Bicubic is Catmull-Rom (it may overshoot [0, 1]
        slightly at sharp edges, as in every image editor).
    address_mode : {'wrap', 'clamp', 'mirror'}
        What lies outside [0, 1]^2.
    transform : TextureTransform, optional
        The texture-object transformation M_T; the texture is read at
        (s, t) = M_T^-1 (u, v). Default: identity.

    Returns
    -------
    ndarray of shape (..., C), float32

    Raises
    ------
    InputError
        Unknown filter or address mode, ``uv`` not of shape (..., 2), or
        non-finite ``uv``.
    """
    tex = as_texture(texture)
    check_choice("filter", filter, FILTERS)
    _check_address(address_mode)
    uv = np.asarray(uv, dtype=np.float64)
    if uv.shape[-1] != 2:
        raise InputError(f"uv must have shape (..., 2), got {uv.shape}")
    lead = uv.shape[:-1]
    uv = uv.reshape(-1, 2)
    if not np.isfinite(uv).all():
        # NaN would become an arbitrary texel index (and a numpy cast warning), not an error
        raise InputError("uv contains NaN or infinite values: drop missed rays or unmapped points before sampling")
    if transform is not None and not transform.is_identity():
        uv = transform.to_texture(uv)
    data = tex.data
    h, w, c = data.shape
    x, y = uv_to_texel(uv, (h, w))
    if filter == "nearest":
        xi = address(np.floor(x + 0.5).astype(np.int64), w, address_mode)
        yi = address(np.floor(y + 0.5).astype(np.int64), h, address_mode)
        out = data[yi, xi]
    elif filter == "bilinear":
        x0 = np.floor(x)
        y0 = np.floor(y)
        fx = (x - x0).astype(np.float32)[:, None]
        fy = (y - y0).astype(np.float32)[:, None]
        x0 = x0.astype(np.int64)
        y0 = y0.astype(np.int64)
        xa, xb = address(x0, w, address_mode), address(x0 + 1, w, address_mode)
        ya, yb = address(y0, h, address_mode), address(y0 + 1, h, address_mode)
        top = data[ya, xa] * (1 - fx) + data[ya, xb] * fx
        bottom = data[yb, xa] * (1 - fx) + data[yb, xb] * fx
        out = top * (1 - fy) + bottom * fy
    else:
        x0 = np.floor(x)
        y0 = np.floor(y)
        wx = _cubic_weights(x - x0).astype(np.float32)
        wy = _cubic_weights(y - y0).astype(np.float32)
        x0 = x0.astype(np.int64)
        y0 = y0.astype(np.int64)
        out = np.zeros((len(x), c), dtype=np.float32)
        cols = [address(x0 + k, w, address_mode) for k in range(-1, 3)]
        for j, dy in enumerate(range(-1, 3)):
            row = address(y0 + dy, h, address_mode)
            acc = np.zeros((len(x), c), dtype=np.float32)
            for i in range(4):
                acc += data[row, cols[i]] * wx[:, i : i + 1]
            out += acc * wy[:, j : j + 1]
    return out.astype(np.float32, copy=False).reshape(*lead, c)
