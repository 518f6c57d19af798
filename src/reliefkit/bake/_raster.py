"""Rasterising LOW's triangles in UV space: which face and barycentrics each texel sample sees.

Texel addressing (docs/conventions.md): texel (r, c) of an H x W map has its centre at
u = (c + 0.5) / W, v = 1 - (r + 0.5) / H, i.e. at the integer point (x, y) = (c, r)
of the continuous texel coordinates x = u W - 0.5, y = (1 - v) H - 0.5 that this
module works in. A sample is the texel centre plus an optional sub-texel offset
(stratified jitter), in texels.

Conservative edges: a sample inside no triangle but within ``reach`` texels of one
(0.5 by default) is still covered by the nearest triangle, at the nearest point of
that triangle (clamped barycentrics: extrapolating the plane past a skinny UV
triangle's edge could leave the surface by far), so the texels straddling an
island's border carry real values rather than padding.
Overlaps (several triangles contain the sample) resolve to the lowest face index
and are counted, so overlapping UVs can be reported with their area.

The loop is compiled (:func:`._kernels.raster_rows`, no GIL): faces in ascending
order, each over the texels of its bounding box widened by the reach, the
barycentrics from the face's inverse edge matrix in float64; a texel keeps the
first face that contains it (the lowest index) or else the nearest face within
reach. Every texel is resolved from its own candidates only, so any split of the
rows into bands gives the same fragments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels

__all__ = ["Fragments", "Triangles", "texel_triangles", "rasterize"]

# Tolerance (texels) for "inside": keeps texel centres exactly on a shared edge inside
# both triangles (the tie goes to the lower face index).
_INSIDE_EPS = 1e-9
# Strictly inside by this many texels in both triangles before a texel counts as an
# overlap, so that shared edges of neighbouring triangles are never reported as overlapping.
_OVERLAP_EPS = 1e-3
# Conservative edge distance (texels) of a bake: the texels straddling an island's border are covered.
_REACH = 0.5


@dataclass(frozen=True, kw_only=True)
class Fragments:
    """The resolved sample of each covered texel of one band of rows.

    Attributes
    ----------
    index : ndarray of shape (k,), int64
        Flat index ``(row - row0) * W + col`` of the texel inside the band, ascending.
    face : ndarray of shape (k,), int64
        LOW face that covers it.
    bary : ndarray of shape (k, 3), float32
        Barycentrics of the sample in that face (corner order of ``faces``); for
        conservative edge texels, of the nearest point of the face.
    inside : ndarray of shape (k,), bool
        The sample lies inside the face (False: covered only by the edge rule).
    overlap : int
        Texels of the band strictly inside two or more faces.
    """

    index: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    inside: np.ndarray
    overlap: int


def texel_triangles(corner_uvs: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """UV triangles in continuous texel coordinates (x = column, y = row), shape (m, 3, 2)."""
    h, w = shape
    uv = np.asarray(corner_uvs, dtype=np.float64)
    return np.stack([uv[..., 0] * w - 0.5, (1.0 - uv[..., 1]) * h - 0.5], axis=-1)


class Triangles:
    """Per-face constants of the UV triangles in texel coordinates (computed once per bake).

    Parameters
    ----------
    tri : ndarray of shape (m, 3, 2)
        From :func:`texel_triangles`.
    """

    def __init__(self, tri: np.ndarray) -> None:
        tri = np.asarray(tri, dtype=np.float64)
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        e1, e2 = b - a, c - a
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        self.ok = np.abs(det) > 1e-12
        inv_det = np.where(self.ok, 1.0 / np.where(self.ok, det, 1.0), 0.0)
        self.tri = tri
        # (l1, l2) = inverse @ (p - a), rows (d l1/dx, d l1/dy), (d l2/dx, d l2/dy)
        self.inverse = np.stack([e2[:, 1], -e2[:, 0], -e1[:, 1], e1[:, 0]], axis=1) * inv_det[:, None]
        # -l_j * altitude_j is the signed distance (texels) outside the edge opposite corner j
        length = np.stack([np.hypot(*(c - b).T), np.hypot(*(a - c).T), np.hypot(*(b - a).T)], axis=1)
        self.altitude = np.abs(det)[:, None] / np.where(length > 0, length, 1.0)

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(tri, inverse, altitude, ok)`` as the raster kernel takes them (contiguous)."""
        return (
            np.ascontiguousarray(self.tri),
            np.ascontiguousarray(self.inverse),
            np.ascontiguousarray(self.altitude),
            np.ascontiguousarray(self.ok),
        )


def rasterize(
    tri: np.ndarray | Triangles,
    shape: tuple[int, int],
    rows: tuple[int, int],
    *,
    offsets: np.ndarray | None = None,
    reach: float = _REACH,
    count_overlap: bool = True,
) -> Fragments:
    """Find the covering face and barycentrics of every texel sample in a band of rows.

    Parameters
    ----------
    tri : ndarray of shape (m, 3, 2), or Triangles
        Triangles in texel coordinates (:func:`texel_triangles`), or their
        constants computed once for many bands.
    shape : (int, int)
        (H, W) of the whole map, texels.
    rows : (int, int)
        Band ``[row0, row1)`` to rasterise.
    offsets : ndarray of shape (row1 - row0, W, 2), optional
        Sub-texel offset (dx, dy) of each texel's sample, texels, each in
        [-0.5, 0.5]. Default: the texel centre.
    reach : float
        Conservative distance in texels: samples within it of a face are covered.
    count_overlap : bool
        Count the texels strictly inside several faces (else ``overlap`` is 0).

    Returns
    -------
    Fragments
    """
    triangles = tri if isinstance(tri, Triangles) else Triangles(tri)
    index, face, bary, inside, overlap = _kernels.raster_rows(
        *triangles.arrays, rows, shape[1], offsets, reach, _INSIDE_EPS, _OVERLAP_EPS, count_overlap
    )
    return Fragments(index=index, face=face, bary=bary, inside=inside, overlap=int(overlap))
