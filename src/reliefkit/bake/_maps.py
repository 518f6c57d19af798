"""Per-image post-processing of baked maps: UV charts, bump from height, edge padding.

Bump (CONVENTIONS.md): (b_u, b_v) = partial derivatives of the height with respect
to u and v, in height units (mesh units) per UV unit. They are finite differences of
the baked height map itself, so the two maps are consistent by construction:
central differences where both neighbours belong to the same UV chart, one-sided
at a chart's border, zero for an isolated texel. Texel (r, c) has u = (c + 0.5) / W
and v = 1 - (r + 0.5) / H, so a step of one column is du = 1 / W and one row *down*
is dv = -1 / H.

Padding copies into each uncovered texel within ``padding`` texels (Euclidean) of
a covered one the value of the nearest covered texel, block by block so that an
8192^2 map needs only a block's distance transform at a time, and blocks with
nothing to fill cost nothing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["uv_charts", "height_gradient", "pad"]


def uv_charts(uv_faces: np.ndarray, n_uvs: int) -> np.ndarray:
    """Connected UV chart of each face (faces sharing a texture coordinate), shape (m,), int32."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(uv_faces)
    rows = np.repeat(np.arange(m), 3)
    graph = coo_matrix((np.ones(3 * m, dtype=np.int8), (rows, m + uv_faces.ravel())), shape=(m + n_uvs, m + n_uvs))
    _, labels = connected_components(graph, directed=False)
    return labels[:m].astype(np.int32)


def _axis_derivative(h: np.ndarray, chart: np.ndarray, axis: int, step: float) -> np.ndarray:
    """dh / d(index along axis) / step with chart-aware one-sided fallbacks (float32)."""
    n = h.shape[axis]

    def part(a: int, b: int) -> tuple:
        idx = [slice(None)] * h.ndim
        idx[axis] = slice(a, b)
        return tuple(idx)

    lo, hi = part(0, n - 1), part(1, n)
    # neighbours i and i + 1 in one chart (chart -1 is no chart)
    same = (chart[hi] == chart[lo]) & (chart[lo] >= 0)
    h_next = h.copy()
    h_next[lo] = np.where(same, h[hi], h[lo])
    h_prev = h.copy()
    h_prev[hi] = np.where(same, h[lo], h[hi])
    # central where both neighbours are in the chart, one-sided where one is, 0 where none
    span = np.zeros(h.shape, np.float32)
    span[lo] += same
    span[hi] += same
    h_next -= h_prev
    return np.where(span > 0, h_next / (np.maximum(span, 1.0) * np.float32(step)), np.float32(0.0))


def height_gradient(height: np.ndarray, chart: np.ndarray, *, band: int = 128) -> np.ndarray:
    """Bump map (b_u, b_v) from a height map, shape (H, W, 2), float32.

    Parameters
    ----------
    height : ndarray of shape (H, W)
        Heights, mesh units.
    chart : ndarray of shape (H, W), int
        UV chart of each texel, -1 where nothing was baked.
    band : int
        Rows computed at once (memory bound for large maps).

    Returns
    -------
    ndarray of shape (H, W, 2), float32
        dh/du and dh/dv, mesh units per UV unit; 0 where ``chart`` is -1.
    """
    h, w = height.shape
    out = np.empty((h, w, 2), dtype=np.float32)
    for r0 in range(0, h, band):
        r1 = min(h, r0 + band)
        a0, a1 = max(0, r0 - 1), min(h, r1 + 1)
        hh = height[a0:a1].astype(np.float32)
        cc = chart[a0:a1]
        inner = slice(r0 - a0, r0 - a0 + (r1 - r0))
        out[r0:r1, :, 0] = _axis_derivative(hh, cc, axis=1, step=1.0 / w)[inner]
        # one row down is v - 1/H
        out[r0:r1, :, 1] = _axis_derivative(hh, cc, axis=0, step=-1.0 / h)[inner]
    return out


def pad(images: list[np.ndarray], valid: np.ndarray, padding: int, *, block: int = 64) -> None:
    """Dilate every image in place from its ``valid`` texels by up to ``padding`` texels.

    Parameters
    ----------
    images : list of ndarray of shape (H, W, C)
        Maps sharing one coverage; modified in place.
    valid : ndarray of shape (H, W), bool
        Texels that hold baked values.
    padding : int
        Largest Euclidean distance (texels) filled.
    block : int
        Side of the square blocks (texels) whose distance transforms are computed
        one at a time (memory bound; raised to ``padding`` if smaller).

    Notes
    -----
    A texel within ``padding`` of a valid one has its nearest valid texel inside
    its block widened by ``padding`` on every side, so each block's feature
    transform (scipy's exact Euclidean one, with indices) runs on that window
    only, and blocks with nothing to fill (all valid, or no valid texel in the
    window) are skipped: on a typical atlas most of the map.
    """
    from scipy.ndimage import distance_transform_edt

    if padding <= 0 or valid.all() or not valid.any():
        return
    h, w = valid.shape
    b = max(int(block), int(padding))
    nbr, nbc = -(-h // b), -(-w // b)
    grid = np.zeros((nbr * b, nbc * b), bool)
    grid[:h, :w] = valid
    blocks = grid.reshape(nbr, b, nbc, b)
    has_valid = blocks.any(axis=(1, 3))
    all_valid = blocks.all(axis=(1, 3))
    # the map's own edge texels past (h, w) are not texels: blocks there count as not all valid
    near = np.zeros((nbr + 2, nbc + 2), bool)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            near[dr : dr + nbr, dc : dc + nbc] |= has_valid
    todo = np.argwhere(~all_valid & near[1:-1, 1:-1])
    for bi, bj in todo:
        r0, r1 = bi * b, min(h, (bi + 1) * b)
        c0, c1 = bj * b, min(w, (bj + 1) * b)
        a0, a1 = max(0, r0 - padding), min(h, r1 + padding)
        e0, e1 = max(0, c0 - padding), min(w, c1 + padding)
        window = valid[a0:a1, e0:e1]
        if not window.any():
            continue
        dist, (ir, ic) = distance_transform_edt(~window, return_indices=True)
        sub = (slice(r0 - a0, r1 - a0), slice(c0 - e0, c1 - e0))
        d = dist[sub]
        fill = (d > 0) & (d <= padding)
        if not fill.any():
            continue
        rr, cc = np.nonzero(fill)
        src_r, src_c = ir[sub][rr, cc] + a0, ic[sub][rr, cc] + e0
        for img in images:
            img[rr + r0, cc + c0] = img[src_r, src_c]
