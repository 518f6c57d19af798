"""Texture filtering for anti-aliasing: mip-maps (trilinear) and summed-area tables.

A pixel that sees a large patch of texture should show the patch's *average*,
not the one texel under its centre ("Anti-Aliasing for
Textures"). Two classic approximations are provided:

- :class:`MipMap` pre-computes a pyramid of box-averaged copies and blends
  bilinear reads from the two levels whose texel size brackets the pixel
  footprint (Williams 1983, "trilinear" filtering).
- :class:`SummedAreaTable` stores the integral image, so the exact average over
  any axis-aligned box costs four lookups (Crow 1984).

Coordinates follow docs/conventions.md: UV origin bottom-left, v up; texel (r, c) of
an H x W image covers u in [c/W, (c+1)/W] and v in [1-(r+1)/H, 1-r/H]. Footprints
are measured in texels of the full-resolution image (level 0).

References
----------
L. Williams, "Pyramidal parametrics", SIGGRAPH 1983.
F. C. Crow, "Summed-area tables for texture mapping", SIGGRAPH 1984.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ._sampling import _check_address, sample
from ._texture import Texture, as_texture

__all__ = ["MipMap", "SummedAreaTable", "footprint_texels"]


def _check_uv(uv: np.ndarray) -> np.ndarray:
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise InputError(f"uv must have shape (n, 2), got {uv.shape}")
    if not np.isfinite(uv).all():
        raise InputError("uv contains NaN or infinite values: filter out rays that missed before sampling")
    return uv


def _per_point(value: np.ndarray | float, n: int, name: str, width: int = 1) -> np.ndarray:
    """A scalar, a (width,) vector or one row per point, as (n, width) float64."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full((n, width), float(a))
    elif width == 1 and a.shape == (n,):
        a = a[:, None]
    elif width > 1 and a.shape == (width,):
        a = np.broadcast_to(a, (n, width))
    elif a.shape != (n, width):
        expected = f"({n},)" if width == 1 else f"({width},) or ({n}, {width})"
        raise InputError(f"{name} must be a scalar or have shape {expected}, got {a.shape}")
    if not np.isfinite(a).all() or (a < 0).any():
        raise InputError(f"{name} must be finite and non-negative: check the ray differentials")
    return a


def footprint_texels(duv_dx: np.ndarray, duv_dy: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Pixel footprint in level-0 texels from screen-space UV derivatives.

    Parameters
    ----------
    duv_dx, duv_dy : ndarray of shape (n, 2)
        Change of (u, v) per pixel step in x and in y (ray differentials or
        differences of back-projected pixel corners).
    shape : (int, int)
        Texture (height, width) in texels.

    Returns
    -------
    ndarray of shape (n,)
        The OpenGL "rho": the longer of the two footprint axes, in texels.
    """
    h, w = shape
    scale = np.array([w, h], dtype=np.float64)
    ax = np.linalg.norm(np.asarray(duv_dx, dtype=np.float64) * scale, axis=-1)
    ay = np.linalg.norm(np.asarray(duv_dy, dtype=np.float64) * scale, axis=-1)
    return np.maximum(ax, ay)


def _box_halve(a: np.ndarray, axis: int) -> np.ndarray:
    """Halve one axis (size n -> ceil(n/2)) by exact area averaging.

    Coarse texel j covers fine texels [j n / m, (j+1) n / m], m = ceil(n/2): for
    even n that is the 2-texel box; for odd n a box of n/m texels with fractional
    weights at its ends, so every level covers exactly the same UV square and the
    mean of every level equals the mean of the image.
    """
    n = a.shape[axis]
    if n == 1:
        return a
    if n % 2 == 0:
        shape = list(a.shape)
        shape[axis : axis + 1] = [n // 2, 2]
        return a.reshape(shape).mean(axis=axis + 1)
    m = (n + 1) // 2
    moved = np.moveaxis(a, axis, 0).astype(np.float64)
    cum = np.concatenate([np.zeros((1,) + moved.shape[1:]), np.cumsum(moved, axis=0)])
    edges = np.arange(m + 1) * (n / m)
    k = np.minimum(np.floor(edges).astype(np.int64), n - 1)
    frac = (edges - k)[(slice(None),) + (None,) * (moved.ndim - 1)]
    integral = cum[k] + frac * moved[k]  # integral of the piecewise-constant row up to each edge
    out = (integral[1:] - integral[:-1]) * (m / n)
    return np.moveaxis(out.astype(a.dtype), 0, axis)


@dataclass(frozen=True, eq=False)
class MipMap:
    """A mip-map pyramid with trilinear sampling.

    Parameters
    ----------
    texture : Texture or ndarray of shape (H, W[, C])
        Level 0. Any size (not only powers of two).
    address_mode : {'wrap', 'clamp', 'mirror'}, optional
        Addressing used by the bilinear reads at every level.

    Attributes
    ----------
    levels : tuple of Texture
        Level k has shape (H_k, W_k, C): H_{k+1} = ceil(H_k / 2), W_{k+1} = ceil(W_k / 2), down to 1 x 1.

    Notes
    -----
    Each coarser texel is the exact area average of the finer texels it covers
    (a 2 x 2 box for even sizes; see :func:`_box_halve` for odd ones), so the
    pyramid is built without reading outside the image and the addressing mode
    only matters when sampling.
    """

    texture: Texture
    address_mode: str = "wrap"
    levels: tuple[Texture, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        tex = as_texture(self.texture)
        object.__setattr__(self, "texture", tex)
        _check_address(self.address_mode)
        levels = [tex]
        while levels[-1].height > 1 or levels[-1].width > 1:
            coarser = _box_halve(_box_halve(levels[-1].data, 0), 1).astype(np.float32)
            levels.append(Texture(coarser, tex.bit_depth))
        object.__setattr__(self, "levels", tuple(levels))

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    def level_of(self, footprint: np.ndarray | float) -> np.ndarray:
        """Continuous level lambda = log2(footprint), clamped to [0, n_levels - 1].

        A footprint of at most one texel (magnification) reads level 0.
        """
        f = np.asarray(footprint, dtype=np.float64)
        return np.clip(np.log2(np.maximum(f, 1.0)), 0.0, self.n_levels - 1)

    def sample(self, uv: np.ndarray, footprint: np.ndarray | float) -> np.ndarray:
        """Trilinear mip-mapped read.

        Parameters
        ----------
        uv : ndarray of shape (n, 2)
            Texture coordinates (origin bottom-left, v up).
        footprint : float or ndarray of shape (n,)
            Size of each pixel's footprint in level-0 texels (e.g. from
            :func:`footprint_texels`).

        Returns
        -------
        ndarray of shape (n, C), float32
            Bilinear reads of levels floor(lambda) and floor(lambda) + 1, blended
            linearly by the fraction of lambda = log2(footprint).
        """
        uv = _check_uv(uv)
        # level_of's levels are finite and in range: straight to the read, without sample_levels' checks
        lam = self.level_of(_per_point(footprint, len(uv), "footprint")[:, 0])
        return self._read_levels(uv, lam, (False, False))

    def sample_levels(
        self, uv: np.ndarray, lam: np.ndarray, *, clamp_axes: tuple[bool, bool] = (False, False)
    ) -> np.ndarray:
        """Trilinear read at given continuous levels (the second half of :meth:`sample`).

        Parameters
        ----------
        uv : ndarray of shape (n, 2)
            Texture coordinates (origin bottom-left, v up).
        lam : ndarray of shape (n,)
            Continuous level per point, in [0, n_levels - 1] (e.g. from :meth:`level_of`).
        clamp_axes : (bool, bool), optional
            Clip u and/or v to the centres of each level's first and last texels
            before its bilinear read, so that one axis can wrap while the other
            clamps at every level (an equirectangular map's longitude wraps, its
            latitude stops at the poles). Default: neither; ``address_mode`` alone.

        Returns
        -------
        ndarray of shape (n, C), float32
            Bilinear reads of levels floor(lam) and floor(lam) + 1 blended by the
            fraction of lam; ``lam = 0`` gives exactly the bilinear read of level 0.
        """
        uv = _check_uv(uv)
        lam = np.asarray(lam, dtype=np.float64)
        if lam.shape != (len(uv),) or not np.isfinite(lam).all():
            raise InputError(f"lam must be finite with shape ({len(uv)},), got shape {lam.shape}")
        return self._read_levels(uv, np.clip(lam, 0.0, self.n_levels - 1), clamp_axes)

    def _read_levels(self, uv: np.ndarray, lam: np.ndarray, clamp_axes: tuple[bool, bool]) -> np.ndarray:
        """:meth:`sample_levels` on checked ``uv`` and levels already in [0, n_levels - 1]."""
        n = len(uv)
        lo = np.floor(lam).astype(np.int64)
        frac = (lam - lo).astype(np.float32)[:, None]
        hi = np.minimum(lo + 1, self.n_levels - 1)
        out = np.zeros((n, self.texture.channels), dtype=np.float32)
        # one vectorised read per level present (at most ~13 levels), not per point
        for level in np.unique(np.concatenate([lo, hi])):
            weight = np.where(lo == level, 1.0 - frac[:, 0], 0.0) + np.where(hi == level, frac[:, 0], 0.0)
            # when lo == hi (the coarsest level) the two weights add up to one
            rows = np.nonzero(weight > 0)[0]
            if len(rows):
                at = uv[rows]
                if any(clamp_axes):
                    h, w = self.levels[level].shape[:2]
                    half = np.array([0.5 / w, 0.5 / h])
                    at = np.where(clamp_axes, np.clip(at, half, 1.0 - half), at)
                values = sample(self.levels[level], at, filter="bilinear", address_mode=self.address_mode)
                out[rows] += values * weight[rows, None].astype(np.float32)
        return out


def _axis_terms(x: np.ndarray, n: int, mode: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Write the 1D integral of the addressed image up to ``x`` as sum(coef * I(pos)), pos in [0, n].

    wrap: x = k n + r gives k I(n) + I(r). mirror (period 2n, the second half
    reflected): r < n gives 2k I(n) + I(r); r >= n gives (2k + 2) I(n) - I(2n - r).
    Either way two terms, so a 2D corner costs 2 x 2 table reads.
    """
    if mode == "wrap":
        k = np.floor(x / n)
        return [(k, np.full_like(x, n)), (np.ones_like(x), x - k * n)]
    k = np.floor(x / (2 * n))
    r = x - k * 2 * n
    upper = r >= n
    return [
        (np.where(upper, 2 * k + 2, 2 * k), np.full_like(x, n)),
        (np.where(upper, -1.0, 1.0), np.where(upper, 2 * n - r, r)),
    ]


@dataclass(frozen=True, eq=False)
class SummedAreaTable:
    """Integral image for exact box averages in four lookups.

    Parameters
    ----------
    texture : Texture or ndarray of shape (H, W[, C])
    address_mode : {'wrap', 'clamp', 'mirror'}, optional
        ``wrap``: boxes crossing the border continue on the opposite side (and
        may be larger than the image). ``mirror``: they continue into the
        reflected image (GL_MIRRORED_REPEAT). ``clamp``: boxes are clipped to
        the image and averaged over the part inside it.

    Attributes
    ----------
    table : ndarray of shape (H + 1, W + 1, C), float64
        ``table[r, c]`` is the sum of the texels above row r and left of column c.

    Notes
    -----
    Inside a texel the integral of the piecewise-constant image is bilinear in
    the position, so bilinear interpolation of the table at a box corner gives
    the exact integral up to that corner even for fractional boxes; a box is
    then the usual four-corner difference. Wrap uses the periodic extension of
    the integral, per axis I(x) = floor(x/W) I(W) + I(x mod W) (and its mirrored
    analogue, see :func:`_axis_terms`): the same sum as splitting the box at
    every border it crosses, without the split and for boxes of any size.
    """

    texture: Texture
    address_mode: str = "wrap"
    table: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        tex = as_texture(self.texture)
        object.__setattr__(self, "texture", tex)
        _check_address(self.address_mode)
        h, w, c = tex.shape
        table = np.zeros((h + 1, w + 1, c), dtype=np.float64)
        inner = table[1:, 1:]
        inner[...] = tex.data
        # in place, rows first: ~6x faster than a float32 -> float64 cumsum down the columns
        np.cumsum(inner, axis=1, out=inner)
        np.cumsum(inner, axis=0, out=inner)
        object.__setattr__(self, "table", table)

    def _integral(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Integral over [0, x] x [0, y] (texel units, x columns, y rows down), 0 <= x <= W, 0 <= y <= H."""
        h, w = self.table.shape[0] - 1, self.table.shape[1] - 1
        x0 = np.clip(np.floor(x).astype(np.int64), 0, w - 1)
        y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 1)
        fx = (x - x0)[:, None]
        fy = (y - y0)[:, None]
        # flat 1D takes are several times faster than 2D fancy indexing
        flat = self.table.reshape(-1, self.table.shape[2])
        i00 = y0 * (w + 1) + x0
        i10 = i00 + (w + 1)
        top = np.take(flat, i00, axis=0) * (1 - fx) + np.take(flat, i00 + 1, axis=0) * fx
        bottom = np.take(flat, i10, axis=0) * (1 - fx) + np.take(flat, i10 + 1, axis=0) * fx
        return top * (1 - fy) + bottom * fy

    def _addressed(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Integral up to (x, y) of the wrapped or mirrored image, any x and y."""
        h, w = self.table.shape[0] - 1, self.table.shape[1] - 1
        total = np.zeros((len(x), self.table.shape[2]))
        for cx, px in _axis_terms(x, w, self.address_mode):
            for cy, py in _axis_terms(y, h, self.address_mode):
                coef = cx * cy
                # whole-tile terms vanish for corners inside the first tile, i.e. most of them
                rows = np.nonzero(coef)[0]
                if len(rows) == len(x):
                    total += coef[:, None] * self._integral(px, py)
                elif len(rows):
                    total[rows] += coef[rows, None] * self._integral(px[rows], py[rows])
        return total

    def box(self, uv: np.ndarray, half_extent_uv: np.ndarray | float) -> np.ndarray:
        """Average over the axis-aligned UV box centred at ``uv``.

        Parameters
        ----------
        uv : ndarray of shape (n, 2)
            Box centres (origin bottom-left, v up).
        half_extent_uv : float or ndarray of shape (2,) or (n, 2)
            Half width (in u) and half height (in v) of each box, UV units.

        Returns
        -------
        ndarray of shape (n, C), float32
            Area-weighted mean of the texels under each box. A box of zero area
            (or, with clamp, one entirely outside the image) returns the texel
            under its centre (the limit of the average).
        """
        uv = _check_uv(uv)
        n = len(uv)
        half = _per_point(half_extent_uv, n, "half_extent_uv", width=2)
        h, w = self.texture.height, self.texture.width
        # texel-space box; y grows downwards (row 0 at the top)
        x0, x1 = (uv[:, 0] - half[:, 0]) * w, (uv[:, 0] + half[:, 0]) * w
        y0, y1 = (1.0 - uv[:, 1] - half[:, 1]) * h, (1.0 - uv[:, 1] + half[:, 1]) * h
        if self.address_mode == "clamp":
            x0, x1 = np.clip(x0, 0, w), np.clip(x1, 0, w)
            y0, y1 = np.clip(y0, 0, h), np.clip(y1, 0, h)
            corner = self._integral
        else:
            corner = self._addressed
        area = ((x1 - x0) * (y1 - y0))[:, None]
        total = corner(x1, y1) - corner(x0, y1) - corner(x1, y0) + corner(x0, y0)
        tiny = area[:, 0] <= 1e-9
        out = total / np.where(tiny[:, None], 1.0, area)
        if tiny.any():
            out[tiny] = sample(self.texture, uv[tiny], filter="nearest", address_mode=self.address_mode)
        return out.astype(np.float32)
