"""Per-image post-processing of baked maps: UV charts, bump from height, edge padding.

Bump (CONVENTIONS.md): (b_u, b_v) = partial derivatives of the height with respect
to u and v, in height units (mesh units) per UV unit. They are finite differences of
the baked height map itself, so the two maps are consistent by construction:
central differences where both neighbours belong to the same UV chart, one-sided
at a chart's border, zero for an isolated texel. Texel (r, c) has u = (c + 0.5) / W
and v = 1 - (r + 0.5) / H, so a step of one column is du = 1 / W and one row *down*
is dv = -1 / H.

Padding copies into each uncovered texel within ``padding`` texels (Euclidean) of
a covered one the value of the nearest covered texel, band by band so that an
8192^2 map needs only a band's distance transform at a time.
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

    def shifted(a, k, fill):
        out = np.full_like(a, fill)
        src = [slice(None)] * a.ndim
        dst = [slice(None)] * a.ndim
        if k > 0:
            src[axis], dst[axis] = slice(k, n), slice(0, n - k)
        else:
            src[axis], dst[axis] = slice(0, n + k), slice(-k, n)
        out[tuple(dst)] = a[tuple(src)]
        return out

    valid = chart >= 0
    ok_next = valid & (shifted(chart, 1, -1) == chart)
    ok_prev = valid & (shifted(chart, -1, -1) == chart)
    h_next = np.where(ok_next, shifted(h, 1, 0.0), h)
    h_prev = np.where(ok_prev, shifted(h, -1, 0.0), h)
    # central where both neighbours are in the chart, one-sided where one is, 0 where none
    span = ok_next.astype(np.float32) + ok_prev.astype(np.float32)
    return np.where(span > 0, (h_next - h_prev) / (np.maximum(span, 1.0) * np.float32(step)), np.float32(0.0))


def height_gradient(height: np.ndarray, chart: np.ndarray, *, band: int = 1024) -> np.ndarray:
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


def pad(images: list[np.ndarray], valid: np.ndarray, padding: int, *, band: int = 512) -> None:
    """Dilate every image in place from its ``valid`` texels by up to ``padding`` texels.

    Parameters
    ----------
    images : list of ndarray of shape (H, W, C)
        Maps sharing one coverage; modified in place.
    valid : ndarray of shape (H, W), bool
        Texels that hold baked values.
    padding : int
        Largest Euclidean distance (texels) filled.
    band : int
        Rows per distance transform (memory bound).
    """
    from scipy.ndimage import distance_transform_edt

    if padding <= 0 or valid.all() or not valid.any():
        return
    h = valid.shape[0]
    for r0 in range(0, h, band):
        r1 = min(h, r0 + band)
        a0, a1 = max(0, r0 - padding), min(h, r1 + padding)
        block = valid[a0:a1]
        if block.all() or not block.any():
            continue
        dist, (ir, ic) = distance_transform_edt(~block, return_indices=True)
        sub = slice(r0 - a0, r1 - a0)
        fill = (dist[sub] > 0) & (dist[sub] <= padding)
        if not fill.any():
            continue
        rr, cc = np.nonzero(fill)
        src_r, src_c = ir[sub][rr, cc] + a0, ic[sub][rr, cc]
        for img in images:
            img[rr + r0, cc] = img[src_r, src_c]
