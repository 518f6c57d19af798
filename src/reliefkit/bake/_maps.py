"""Per-image post-processing of baked maps: UV charts, bump from height, edge padding.

Bump (docs/conventions.md): (b_u, b_v) = partial derivatives of the height with respect
to u and v, in height units (mesh units) per UV unit. They are finite differences of
the baked height map itself, so the two maps are consistent by construction:
central differences inside a UV chart, one-sided next to its border, whose own texels
(straddling the seam) take their interior neighbours' derivative rather than being
differenced (see :func:`height_gradient`); zero for an isolated texel. Texel (r, c) has u = (c + 0.5) / W
and v = 1 - (r + 0.5) / H, so a step of one column is du = 1 / W and one row *down*
is dv = -1 / H.

Padding copies into each uncovered texel within ``padding`` texels (Euclidean) of
a covered one the value of a nearest covered texel. The nearest covered texels
are found by compiled kernels (``_map_kernels``, Cython, free of the GIL) in bands
of rows, so an 8192^2 map needs a band's few small arrays at a time and the work is
about one pass over the mask plus a little per filled texel (see :func:`pad`).
"""

from __future__ import annotations

import sys

import numpy as np

from ._map_kernels import copy_texels, height_bump, pad_pairs

__all__ = ["uv_charts", "height_gradient", "pad", "pad_sources", "fill_from"]


def uv_charts(uv_faces: np.ndarray, n_uvs: int) -> np.ndarray:
    """Connected UV chart of each face (faces sharing a texture coordinate), shape (m,), int32."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(uv_faces)
    rows = np.repeat(np.arange(m), 3)
    graph = coo_matrix((np.ones(3 * m, dtype=np.int8), (rows, m + uv_faces.ravel())), shape=(m + n_uvs, m + n_uvs))
    _, labels = connected_components(graph, directed=False)
    return labels[:m].astype(np.int32)


def height_gradient(height: np.ndarray, chart: np.ndarray, *, band: int = 128) -> np.ndarray:
    """Bump map (b_u, b_v) from a height map, shape (H, W, 2), float32.

    Parameters
    ----------
    height : ndarray of shape (H, W)
        Heights, mesh units.
    chart : ndarray of shape (H, W), int
        UV chart of each texel, -1 where nothing was baked.
    band : int
        Unused; accepted for compatibility (the kernel needs no working memory beyond one
        byte per texel).

    Returns
    -------
    ndarray of shape (H, W, 2), float32
        dh/du and dh/dv, mesh units per UV unit; 0 where ``chart`` is -1.

    Notes
    -----
    Differences stay inside a chart and leave out its border texels (those with a neighbour
    in another chart or none): their samples lie on or next to the UV seam, where HIGH holds
    what both sides of the seam make of it (a displaced mesh the mean of both sides' heights),
    so differencing them against the chart's inside gave spikes along every seam (the demo's
    bump range was +-23 at 1024^2, its 99.9th percentile 9). A border texel takes the
    derivative of its interior neighbours instead (:func:`._map_kernels.height_bump` has the
    rules).
    """
    del band
    h, w = height.shape
    out = np.empty((h, w, 2), dtype=np.float32)
    height_bump(
        np.ascontiguousarray(height, dtype=np.float32),
        np.ascontiguousarray(chart, dtype=np.int32),
        out,
        1.0 / w,
        -1.0 / h,
    )
    return out


def _row_words(valid: np.ndarray) -> np.ndarray:
    """``valid`` (H, W) as (H, ceil(W / 8)) uint64 words, 8 texels each (padding bytes False).

    A view when the rows are whole, aligned words (W % 8 == 0: every power-of-two map), else a
    padded copy (H * ceil(W / 8) * 8 bytes).
    """
    h, w = valid.shape
    if w % 8 == 0 and valid.dtype == np.bool_ and valid.flags.c_contiguous and valid.ctypes.data % 8 == 0:
        words = valid.view(np.uint64)
    else:
        mask = np.zeros((h, -(-w // 8) * 8), np.bool_)
        mask[:, :w] = valid
        words = mask.view(np.uint64)
    # the kernels read texel c of a word as its byte c % 8 counted from the least significant one
    return words if sys.byteorder == "little" else words.byteswap()


def pad_sources(valid: np.ndarray, padding: int) -> tuple[np.ndarray, np.ndarray]:
    """Texels that padding fills and a nearest valid texel of each, as flat indices.

    Parameters
    ----------
    valid : ndarray of shape (H, W), bool
        Texels that hold baked values.
    padding : int
        Largest Euclidean distance (texels, between texel centres) filled.

    Returns
    -------
    dst, src : ndarray of shape (n,), int64
        Row-major indices ``r * W + c``: ``dst`` every invalid texel whose distance to the
        nearest valid texel is at most ``padding`` (in row-major order), ``src`` a valid texel
        at that distance (one of them on ties).
    """
    h, w = valid.shape
    p = min(int(padding), h + w)  # no distance in the map exceeds h + w: keeps the buffers small
    if p <= 0 or h == 0 or w == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    # bands of >= 4 p rows keep the halo rows computed twice (2 p per band) a small share
    return pad_pairs(_row_words(np.asarray(valid, dtype=np.bool_)), w, p, min(h, max(64, 4 * p)))


def fill_from(images: list[np.ndarray], dst: np.ndarray, src: np.ndarray) -> None:
    """Copy, in every image, texel ``src[i]`` onto texel ``dst[i]`` (flat row-major indices).

    float32 C-contiguous images (the bake's) are copied by a kernel, others by numpy indexing.
    """
    if not len(dst):
        return
    for img in images:
        h, w = img.shape[:2]
        if img.dtype == np.float32 and img.flags.c_contiguous:
            copy_texels(img.reshape(h * w, -1), dst, src)
        else:
            dr, dc = np.divmod(dst, w)
            sr, sc = np.divmod(src, w)
            img[dr, dc] = img[sr, sc]


def pad(images: list[np.ndarray], valid: np.ndarray, padding: int, *, block: int = 64) -> None:
    """Dilate every image in place from its ``valid`` texels by up to ``padding`` texels.

    Parameters
    ----------
    images : list of ndarray of shape (H, W, C) or (H, W)
        Maps sharing one coverage; modified in place.
    valid : ndarray of shape (H, W), bool
        Texels that hold baked values.
    padding : int
        Largest Euclidean distance (texels, between texel centres) filled.
    block : int
        Unused; accepted for compatibility (padding once worked block by block). The kernels
        work in bands of rows instead, with a band's working memory (~4 bytes per texel of
        a band of max(64, 4 ``padding``) rows plus the halo).

    Notes
    -----
    Every invalid texel whose Euclidean distance to the nearest valid texel is at most
    ``padding`` takes the value of a valid texel at that distance (one of them on ties);
    valid texels and farther ones are untouched. The sources are found once for all images
    (:func:`pad_sources`: exact, about one pass over the mask plus ~2 d look-ups per texel
    filled at distance d), then copied image by image (:func:`fill_from`). Measured on
    spot's 2048^2 coverage, padding 8, normal + height: ~11 ms, against ~100 ms for the
    former per-block scipy feature transforms; scanning all 2 p + 1 rows branch-free, or
    column spans vectorised, were slower than the early exit. The work per filled texel
    grows with its distance, so padding 256 costs ~0.7 s there (the former code ~1.6 s).
    """
    del block
    for img in images:
        if img.shape[:2] != valid.shape:
            raise ValueError(f"image of shape {img.shape} does not match the mask's {valid.shape}")
    if int(padding) <= 0 or not images:
        return
    dst, src = pad_sources(valid, padding)
    fill_from(images, dst, src)
