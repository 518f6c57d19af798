"""Rasterising LOW's triangles in UV space: which face and barycentrics each texel sample sees.

Texel addressing (CONVENTIONS.md): texel (r, c) of an H x W map has its centre at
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

The work is vectorised over (triangle, candidate texel) pairs: per triangle and
row a *span* of the columns its edges reach there, widened by the reach. Along a
span the barycentrics are affine in the column, so each candidate costs a few
float32 multiply-adds from its span's coefficients, evaluated in cache-sized
chunks. The spans of a band of rows depend on the triangles only, so
:class:`BandRaster` computes them once and serves every jittered sample.
Every texel is resolved from its own candidates only, so any split of the rows
into bands gives the same fragments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Fragments", "Triangles", "BandRaster", "texel_triangles", "rasterize"]

# Tolerance (texels) for "inside": keeps texel centres exactly on a shared edge inside
# both triangles (the tie goes to the lower face index).
_INSIDE_EPS = 1e-9
# Strictly inside by this many texels in both triangles before a texel counts as an
# overlap, so that shared edges of neighbouring triangles are never reported as overlapping.
_OVERLAP_EPS = 1e-3
# Candidates per chunk: the working set (~40 bytes each) stays in the CPU caches.
_CHUNK = 1 << 17
_NO_FACE = np.iinfo(np.int32).max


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


def _segment_distance(px, py, ax, ay, bx, by) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points p to segments ab, and the parameter t in [0, 1] of the nearest point."""
    ex, ey = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    denom = ex * ex + ey * ey
    t = np.clip((wx * ex + wy * ey) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    dx, dy = wx - t * ex, wy - t * ey
    return np.sqrt(dx * dx + dy * dy), t


def _row_spans(tri: np.ndarray, ok: np.ndarray, rows: tuple[int, int], w: int, margin: float):
    """Per (face, row) the columns a sample within ``margin`` texels of the face can lie in.

    The x-extent of a triangle inside the horizontal strip y in [row - margin, row + margin]
    is reached on its edges clipped to the strip; widened by ``margin`` it holds every
    texel whose (jittered) sample can be within reach of the face.

    Returns
    -------
    face, row, col0, col1 : ndarray of shape (s,), int64
        Spans with ``col0 <= col1`` only, in face order.
    """
    r0, r1 = rows
    ys = tri[:, :, 1]
    first = np.maximum(np.ceil(ys.min(axis=1) - margin), r0).astype(np.int64)
    last = np.minimum(np.floor(ys.max(axis=1) + margin), r1 - 1).astype(np.int64)
    n_rows = np.where(ok, np.maximum(last - first + 1, 0), 0)
    face = np.repeat(np.arange(len(tri)), n_rows)
    row = first[face] + np.arange(int(n_rows.sum()), dtype=np.int64) - np.repeat(np.cumsum(n_rows) - n_rows, n_rows)
    y = row.astype(np.float64)
    lo_y, hi_y = y - margin, y + margin
    xmin = np.full(len(face), np.inf)
    xmax = np.full(len(face), -np.inf)
    t = tri[face]
    for i, j in ((0, 1), (1, 2), (2, 0)):
        px, py, qx, qy = t[:, i, 0], t[:, i, 1], t[:, j, 0], t[:, j, 1]
        dy = qy - py
        flat = np.abs(dy) < 1e-12
        safe = np.where(flat, 1.0, dy)
        ta, tb = (lo_y - py) / safe, (hi_y - py) / safe
        t_lo = np.where(flat, 0.0, np.clip(np.minimum(ta, tb), 0.0, 1.0))
        t_hi = np.where(flat, 1.0, np.clip(np.maximum(ta, tb), 0.0, 1.0))
        hit = np.where(flat, np.abs(py - y) <= margin, (np.minimum(ta, tb) <= 1.0) & (np.maximum(ta, tb) >= 0.0))
        xa, xb = px + t_lo * (qx - px), px + t_hi * (qx - px)
        xmin = np.where(hit, np.minimum(xmin, np.minimum(xa, xb)), xmin)
        xmax = np.where(hit, np.maximum(xmax, np.maximum(xa, xb)), xmax)
    has = np.isfinite(xmin)
    c0 = np.maximum(np.ceil(np.where(has, xmin, 0.0) - margin), 0).astype(np.int64)
    c1 = np.minimum(np.floor(np.where(has, xmax, -1.0) + margin), w - 1).astype(np.int64)
    keep = has & (c1 >= c0)
    return face[keep], row[keep], c0[keep], c1[keep]


class BandRaster:
    """The candidate spans of one band of rows, evaluated for any number of samples.

    Parameters
    ----------
    triangles : Triangles
        LOW's UV triangles in texel coordinates.
    shape : (int, int)
        (H, W) of the whole map, texels.
    rows : (int, int)
        Band ``[row0, row1)``.
    jitter : bool
        Samples may be offset from the texel centre (by up to half a texel).
    reach : float
        Conservative distance in texels: samples within it of a face are covered.
    """

    def __init__(self, triangles: Triangles, shape: tuple[int, int], rows: tuple[int, int], *, jitter: bool,
                 reach: float = 0.5) -> None:
        self.t = triangles
        self.shape = shape
        self.rows = rows
        self.reach = float(reach)
        h, w = shape
        r0, _ = rows
        margin = reach + (0.5 if jitter else 0.0)
        face, row, c0, c1 = _row_spans(triangles.tri, triangles.ok, rows, w, margin)
        self.face = face.astype(np.int32)
        self.count = c1 - c0 + 1
        self.start = (row - r0) * w + c0
        # barycentrics at the span's first column, then per column and per row of offset;
        # float64 here, float32 per candidate with small column steps, so ~1e-6 of a texel
        a = triangles.tri[face, 0]
        inv = triangles.inverse[face]
        dx0, dy = c0 - a[:, 0], row - a[:, 1]
        alt = triangles.altitude[face]
        self.coef = np.stack([inv[:, 0] * dx0 + inv[:, 1] * dy, inv[:, 0], inv[:, 1],
                              inv[:, 2] * dx0 + inv[:, 3] * dy, inv[:, 2], inv[:, 3],
                              alt[:, 0], alt[:, 1], alt[:, 2]]).astype(np.float32)
        self.csum = np.cumsum(self.count)

    def _chunks(self):
        s = 0
        n = len(self.count)
        while s < n:
            base = self.csum[s - 1] if s else 0
            e = max(int(np.searchsorted(self.csum, base + _CHUNK, side="right")), s + 1)
            yield s, e
            s = e

    def fragments(self, offsets: np.ndarray | None = None, *, count_overlap: bool = True) -> Fragments:
        """Resolve the band's texels for one sample position per texel.

        Parameters
        ----------
        offsets : ndarray of shape (row1 - row0, W, 2), optional
            Sub-texel offset (dx, dy) of each texel's sample, texels, in [-0.5, 0.5]
            (only with ``jitter``). Default: the texel centre.
        count_overlap : bool
            Count the texels strictly inside several faces (else ``overlap`` is 0).
        """
        h, w = self.shape
        r0, r1 = self.rows
        n_band = (r1 - r0) * w
        off_x = off_y = None
        if offsets is not None:
            off_x = np.ascontiguousarray(offsets[..., 0], dtype=np.float32).ravel()
            off_y = np.ascontiguousarray(offsets[..., 1], dtype=np.float32).ravel()
        owner = np.full(n_band, _NO_FACE, np.int32)
        ins, near, strict = [], [], []
        for s, e in self._chunks():
            cnt = self.count[s:e]
            n = int(cnt.sum())
            j = np.arange(n, dtype=np.int64) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            index = np.repeat(self.start[s:e], cnt) + j
            k = np.repeat(self.coef[:, s:e], cnt, axis=1)
            step = j.astype(np.float32)
            if off_x is not None:
                ox, oy = off_x[index], off_y[index]
                step += ox
                l1 = k[0] + k[1] * step + k[2] * oy
                l2 = k[3] + k[4] * step + k[5] * oy
            else:
                l1 = k[0] + k[1] * step
                l2 = k[3] + k[4] * step
            l0 = 1.0 - l1 - l2
            # a lower bound of the distance to the face (exact off an edge's interior), <= 0 inside
            lower = np.maximum(np.maximum(-l0 * k[6], -l1 * k[7]), -l2 * k[8])
            inside = lower <= _INSIDE_EPS
            face = np.repeat(self.face[s:e], cnt)
            sel = np.flatnonzero(inside)
            ins.append((index[sel], face[sel], l0[sel], l1[sel], l2[sel]))
            np.minimum.at(owner, index[sel], face[sel])
            sel = np.flatnonzero(~inside & (lower <= self.reach))
            near.append((index[sel], face[sel]))
            if count_overlap:
                strict.append(index[lower < -_OVERLAP_EPS])

        # dense per-texel results of the band, compacted in texel order at the end (no sort);
        # barycentrics by component: 1-D scatters and gathers are several times faster than rows
        face_d = np.full(n_band, -1, np.int32)
        bary_d = np.empty((3, n_band), np.float32)
        inside_d = np.zeros(n_band, bool)
        if ins:
            index, face, l0, l1, l2 = (np.concatenate(p) for p in zip(*ins))
            win = np.flatnonzero(owner[index] == face)
            index = index[win]
            face_d[index] = face[win]
            bary_d[0, index], bary_d[1, index], bary_d[2, index] = l0[win], l1[win], l2[win]
            inside_d[index] = True
            index, face = (np.concatenate(p) for p in zip(*near))
            free = owner[index] == _NO_FACE
            self._resolve_near(index[free], face[free], off_x, off_y, face_d, bary_d)
        index = np.flatnonzero(face_d >= 0)
        overlap = 0
        if strict:
            strict_index = np.concatenate(strict)
            overlap = int((np.bincount(strict_index, minlength=n_band) > 1).sum()) if len(strict_index) else 0
        bary = np.empty((len(index), 3), np.float32)
        for j in range(3):
            bary[:, j] = bary_d[j, index]
        return Fragments(index=index, face=face_d[index].astype(np.int64), bary=bary,
                         inside=inside_d[index], overlap=overlap)

    def _resolve_near(self, index, face, off_x, off_y, face_d, bary_d) -> None:
        """Edge-rule texels: the nearest face within reach (ties: lower face), nearest point's barycentrics."""
        if len(index) == 0:
            return
        w = self.shape[1]
        r0 = self.rows[0]
        row, col = np.divmod(index, w)
        qx, qy = col.astype(np.float64), (row + r0).astype(np.float64)
        if off_x is not None:
            qx += off_x[index]
            qy += off_y[index]
        t = self.t.tri[face]
        ax, ay, bx, by, cx, cy = t[:, 0, 0], t[:, 0, 1], t[:, 1, 0], t[:, 1, 1], t[:, 2, 0], t[:, 2, 1]
        d_ab, t_ab = _segment_distance(qx, qy, ax, ay, bx, by)
        d_bc, t_bc = _segment_distance(qx, qy, bx, by, cx, cy)
        d_ca, t_ca = _segment_distance(qx, qy, cx, cy, ax, ay)
        d = np.stack([d_ab, d_bc, d_ca], axis=1)
        edge = np.argmin(d, axis=1)
        dist = d[np.arange(len(face)), edge]
        tt = np.choose(edge, [t_ab, t_bc, t_ca])
        zero = np.zeros_like(tt)
        bary = np.stack([np.choose(edge, [1.0 - tt, zero, tt]), np.choose(edge, [tt, 1.0 - tt, zero]),
                         np.choose(edge, [zero, tt, 1.0 - tt])], axis=1).astype(np.float32)
        ok = np.flatnonzero(dist <= self.reach)
        order = ok[np.lexsort((face[ok], dist[ok], index[ok]))]
        first = np.ones(len(order), dtype=bool)
        first[1:] = index[order[1:]] != index[order[:-1]]
        sel = order[first]
        face_d[index[sel]] = face[sel]
        for j in range(3):
            bary_d[j, index[sel]] = bary[sel, j]


def rasterize(
    tri: np.ndarray,
    shape: tuple[int, int],
    rows: tuple[int, int],
    *,
    offsets: np.ndarray | None = None,
    reach: float = 0.5,
) -> Fragments:
    """Find the covering face and barycentrics of every texel sample in a band of rows.

    Parameters
    ----------
    tri : ndarray of shape (m, 3, 2)
        Triangles in texel coordinates (:func:`texel_triangles`).
    shape : (int, int)
        (H, W) of the whole map, texels.
    rows : (int, int)
        Band ``[row0, row1)`` to rasterise.
    offsets : ndarray of shape (row1 - row0, W, 2), optional
        Sub-texel offset (dx, dy) of each texel's sample, texels, each in
        [-0.5, 0.5]. Default: the texel centre.
    reach : float
        Conservative distance in texels: samples within it of a face are covered.

    Returns
    -------
    Fragments
    """
    band = BandRaster(Triangles(tri), shape, rows, jitter=offsets is not None, reach=reach)
    return band.fragments(offsets)
