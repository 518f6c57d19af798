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

The work is vectorised over (triangle, candidate texel) pairs -- per triangle and row,
the columns its edges span there, widened by the reach -- in batches of a few
million pairs, for one band of rows at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Fragments", "texel_triangles", "rasterize"]

# Tolerance (texels) for "inside": keeps texel centres exactly on a shared edge inside
# both triangles (the tie goes to the lower face index).
_INSIDE_EPS = 1e-9
# Strictly inside by this many texels in both triangles before a texel counts as an
# overlap, so that shared edges of neighbouring triangles are never reported as overlapping.
_OVERLAP_EPS = 1e-3


@dataclass(frozen=True, kw_only=True)
class Fragments:
    """The resolved sample of each covered texel of one band of rows.

    Attributes
    ----------
    index : ndarray of shape (k,), int64
        Flat index ``(row - row0) * W + col`` of the texel inside the band.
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
        Spans with ``col0 <= col1`` only.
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


def rasterize(
    tri: np.ndarray,
    shape: tuple[int, int],
    rows: tuple[int, int],
    *,
    offsets: np.ndarray | None = None,
    reach: float = 0.5,
    batch: int = 2_000_000,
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
    batch : int
        (face, texel) candidate pairs processed at once (memory ~100 bytes each).

    Returns
    -------
    Fragments
    """
    h, w = shape
    r0, r1 = rows
    tri = np.asarray(tri, dtype=np.float64)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-12
    inv_det = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    # per face: corner a, the inverse of [e1 e2] ((l1, l2) = inv @ (p - a)), and the three
    # altitudes, so that -l_j * altitude_j is the signed distance (texels) outside edge j
    length = np.stack([np.hypot(*(c - b).T), np.hypot(*(a - c).T), np.hypot(*(b - a).T)], axis=1)
    altitude = np.abs(det)[:, None] / np.where(length > 0, length, 1.0)
    coef = np.concatenate([a, np.stack([e2[:, 1], -e2[:, 0], -e1[:, 1], e1[:, 0]], 1) * inv_det[:, None],
                           altitude], axis=1)

    coef32 = coef.astype(np.float32)
    margin = reach + (0.5 if offsets is not None else 0.0)
    f_span, row_span, x0, x1 = _row_spans(tri, ok, (r0, r1), w, margin)
    counts = x1 - x0 + 1
    n_band = (r1 - r0) * w
    flat_offsets = offsets.reshape(-1, 2).astype(np.float32) if offsets is not None else None

    keep_index, keep_face, keep_bary, keep_dist, strict_index = [], [], [], [], []
    csum = np.cumsum(counts)
    start = 0
    while start < len(counts):
        base = csum[start - 1] if start else 0
        stop = max(int(np.searchsorted(csum, base + batch, side="right")), start + 1)
        cnt = counts[start:stop]
        f = np.repeat(f_span[start:stop], cnt)
        row = np.repeat(row_span[start:stop], cnt)
        col = np.repeat(x0[start:stop], cnt) + (np.arange(int(cnt.sum()), dtype=np.int64)
                                                 - np.repeat(np.cumsum(cnt) - cnt, cnt))
        index = (row - r0) * w + col
        # float32 per candidate (2x less memory traffic); coordinates relative to corner a
        # keep ~1e-3 texel even at 16384 texels, far below what a texel can show
        cf = coef32[f]
        dx = col.astype(np.float32) - cf[:, 0]
        dy = row.astype(np.float32) - cf[:, 1]
        if flat_offsets is not None:
            off = flat_offsets[index]
            dx += off[:, 0]
            dy += off[:, 1]
        l1 = cf[:, 2] * dx + cf[:, 3] * dy
        l2 = cf[:, 4] * dx + cf[:, 5] * dy
        l0 = 1.0 - l1 - l2
        # a lower bound of the distance to the face (exact off an edge's interior), <= 0 inside
        lower = np.maximum(np.maximum(-l0 * cf[:, 6], -l1 * cf[:, 7]), -l2 * cf[:, 8])
        inside = lower <= _INSIDE_EPS
        near = np.flatnonzero(~inside & (lower <= reach))
        dist = np.zeros(len(near))
        if len(near):
            fo = f[near]
            qx, qy = dx[near] + a[fo, 0], dy[near] + a[fo, 1]
            d_ab, t_ab = _segment_distance(qx, qy, a[fo, 0], a[fo, 1], b[fo, 0], b[fo, 1])
            d_bc, t_bc = _segment_distance(qx, qy, b[fo, 0], b[fo, 1], c[fo, 0], c[fo, 1])
            d_ca, t_ca = _segment_distance(qx, qy, c[fo, 0], c[fo, 1], a[fo, 0], a[fo, 1])
            d = np.stack([d_ab, d_bc, d_ca], axis=1)
            edge = np.argmin(d, axis=1)
            dist = d[np.arange(len(fo)), edge]
            # barycentrics of the nearest point on the nearest edge (clamped, on the face)
            t = np.choose(edge, [t_ab, t_bc, t_ca])
            zero = np.zeros_like(t)
            l0[near] = np.choose(edge, [1.0 - t, zero, t])
            l1[near] = np.choose(edge, [t, 1.0 - t, zero])
            l2[near] = np.choose(edge, [zero, t, 1.0 - t])
            near = near[dist <= reach]
            dist = dist[dist <= reach]
        sel = np.concatenate([np.flatnonzero(inside), near])
        keep_index.append(index[sel])
        keep_face.append(f[sel])
        keep_bary.append(np.stack([l0[sel], l1[sel], l2[sel]], axis=1))
        keep_dist.append(np.concatenate([np.zeros(len(sel) - len(near)), dist]))
        strict_index.append(index[lower < -_OVERLAP_EPS])
        start = stop

    if not keep_index:
        empty = np.zeros(0, dtype=np.int64)
        return Fragments(index=empty, face=empty, bary=np.zeros((0, 3)), inside=np.zeros(0, bool), overlap=0)
    index = np.concatenate(keep_index)
    face = np.concatenate(keep_face)
    bary = np.concatenate(keep_bary)
    dist = np.concatenate(keep_dist)
    count = np.bincount(index, minlength=n_band)
    single = count[index] == 1
    # texels seen by several faces: nearest first (0 inside), then the lower face (stable sort)
    multi = np.flatnonzero(~single)
    order = multi[np.lexsort((face[multi], dist[multi], index[multi]))]
    first = np.ones(len(order), dtype=bool)
    first[1:] = index[order[1:]] != index[order[:-1]]
    sel = np.concatenate([np.flatnonzero(single), order[first]])
    sel = sel[np.argsort(index[sel], kind="stable")]
    strict = np.concatenate(strict_index)
    overlap = int((np.bincount(strict, minlength=n_band) > 1).sum()) if len(strict) else 0
    return Fragments(index=index[sel], face=face[sel], bary=bary[sel], inside=dist[sel] == 0, overlap=overlap)
