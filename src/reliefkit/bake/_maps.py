"""Per-image post-processing of baked maps: UV charts, bump from height, edge padding.

Bump (docs/conventions.md): (b_u, b_v) = partial derivatives of the height with respect
to u and v, in height units (mesh units) per UV unit. They are finite differences of
the baked height map itself, so the two maps are consistent by construction:
central differences inside a UV chart, one-sided next to its border, whose own texels
(straddling the seam) take their interior neighbours' derivative rather than being
differenced (see :func:`height_gradient`); zero for an isolated texel. Texel (r, c) has u = (c + 0.5) / W
and v = 1 - (r + 0.5) / H, so a step of one column is du = 1 / W and one row *down*
is dv = -1 / H.

Padding fills the uncovered texels within ``padding`` texels (Euclidean) of a covered
one, in one of three modes (:data:`._settings.PADDING_MODES`, see :func:`pad_plan`):

- ``adjacent`` (Blender's "Adjacent Faces", its default): each texel continues the face
  on the other side of its island's edge, so a bilinear or mip-mapped lookup that
  reaches past the island reads what lies beyond the UV seam on the surface;
- ``extend`` (Blender's "Extend"): rounds of averaging the filled neighbours;
- ``nearest``: the value of a nearest covered texel.

The nearest covered texels are found by compiled kernels (``_map_kernels``, Cython, free
of the GIL) in bands of rows, so an 8192^2 map needs a band's few small arrays at a time
and the work is about one pass over the mask plus a little per filled texel; every mode
is a plan made once from the coverage (:class:`PadPlan`) and applied to each map.
"""

from __future__ import annotations

import sys

import numpy as np

from dataclasses import dataclass

from ._map_kernels import (
    adjacent_plan,
    copy_texels,
    extend_apply,
    extend_plan,
    height_bump,
    pad_pairs,
    reframe_normals,
    taps_apply,
)
from ._raster import texel_triangles

__all__ = [
    "uv_charts",
    "height_gradient",
    "pad",
    "pad_sources",
    "fill_from",
    "UVLayout",
    "uv_layout",
    "PadPlan",
    "pad_plan",
]

#: Faces a padding texel is carried across at most, past the first (Blender's: further, the
#: cumulated rounding is not worth it).
_HOPS = 3
#: Rounds of averaging around the islands before the adjacent faces are read (Blender's: a
#: bilinear tap on an island's edge then reads those, not the background).
_PRE_EXTEND = 2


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


@dataclass(frozen=True, eq=False)
class UVLayout:
    """LOW's UV triangles in texel coordinates and, per edge, the face beyond it on the surface.

    Attributes
    ----------
    tri : ndarray of shape (m, 3, 2), float64
        :func:`._raster.texel_triangles` of LOW's corner UVs.
    neighbour : ndarray of shape (m, 3), int32
        The face sharing edge j (corners j and j + 1) of each face in 3-D, on the same UV
        chart or across a seam; -1 on LOW's boundary.
    corner_a, corner_b : ndarray of shape (m, 3), int8
        The neighbour's corners at the vertices of corners j and j + 1.
    normal, tangent : ndarray of shape (m, 3, 3) and (m, 3, 4), float32, or None
        LOW's smooth normal and MikkTSpace tangent and sign per corner, the frame of a
        tangent-space normal map (None: the maps have none).
    """

    tri: np.ndarray
    neighbour: np.ndarray
    corner_a: np.ndarray
    corner_b: np.ndarray
    normal: np.ndarray | None = None
    tangent: np.ndarray | None = None


def uv_layout(
    faces: np.ndarray,
    corner_uvs: np.ndarray,
    shape: tuple[int, int],
    *,
    normal: np.ndarray | None = None,
    tangent: np.ndarray | None = None,
) -> UVLayout:
    """:class:`UVLayout` of a mesh: its welded ``faces`` (m, 3) and ``corner_uvs`` (m, 3, 2) on an H x W map.

    An edge of more than two faces (non-manifold) pairs them in face order, two by two.
    ``normal`` and ``tangent``: the per-corner tangent frame, for tangent-space normal maps.
    """
    faces = np.asarray(faces, dtype=np.int64)
    m = len(faces)
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((np.arange(3 * m), hi, lo))
    same = (lo[order][1:] == lo[order][:-1]) & (hi[order][1:] == hi[order][:-1])
    # the first two half-edges of each run of equal edges, then the next two, ...: pair (i, i + 1)
    # where the two are equal and i starts its pair
    start = np.r_[True, ~same]
    run = np.cumsum(start) - 1
    first_of_run = np.flatnonzero(start)
    pos = np.arange(3 * m) - first_of_run[run]
    left = np.flatnonzero(same & (pos[:-1] % 2 == 0))
    h0, h1 = order[left], order[left + 1]
    neighbour = np.full(3 * m, -1, np.int64)
    corner_a = np.zeros(3 * m, np.int8)
    corner_b = np.zeros(3 * m, np.int8)
    for x, y in ((h0, h1), (h1, h0)):
        fy, jy = np.divmod(y, 3)
        neighbour[x] = fy
        # the neighbour's corner holding x's first vertex: its edge's first corner, or its second
        at_first = faces.reshape(-1)[y] == a[x]
        corner_a[x] = np.where(at_first, jy, (jy + 1) % 3)
        corner_b[x] = np.where(at_first, (jy + 1) % 3, jy)
    return UVLayout(
        tri=np.ascontiguousarray(texel_triangles(corner_uvs, shape), dtype=np.float64),
        neighbour=neighbour.reshape(m, 3).astype(np.int32),
        corner_a=corner_a.reshape(m, 3),
        corner_b=corner_b.reshape(m, 3),
        normal=None if normal is None else np.asarray(normal, np.float32),
        tangent=None if tangent is None else np.asarray(tangent, np.float32),
    )


@dataclass(frozen=True, eq=False)
class PadPlan:
    """What padding writes where, found once from the coverage and applied to every map.

    Attributes
    ----------
    mode : str
        ``adjacent``, ``extend`` or ``nearest`` (:func:`pad_plan`).
    width : int
        W, texels per row.
    copy : (dst, src) of int64 arrays
        ``nearest``: each filled texel and the texel it copies.
    pre, post : (dst, nbrs) of an int64 and a uint8 array
        Rounds of the extend filter (:func:`._map_kernels.extend_plan`): ``adjacent`` runs
        ``pre`` before reading the adjacent faces and ``post`` for what they did not reach;
        ``extend`` runs ``post`` alone.
    taps : (dst, taps, weights, where, jacobian)
        ``adjacent``: the texels continued from the faces beyond the seams, their bilinear
        taps, and where they were carried (:func:`._map_kernels.adjacent_plan`).
    layout : UVLayout or None
        ``adjacent``: LOW's layout, whose frames re-express tangent-space normals.
    """

    mode: str
    width: int
    copy: tuple = (np.empty(0, np.int64), np.empty(0, np.int64))
    pre: tuple = (np.empty(0, np.int64), np.empty(0, np.uint8))
    taps: tuple = (
        np.empty(0, np.int64),
        np.empty((0, 4), np.int64),
        np.empty((0, 4), np.float32),
        np.empty((0, 6)),
        np.empty((0, 4)),
    )
    post: tuple = (np.empty(0, np.int64), np.empty(0, np.uint8))
    layout: UVLayout | None = None

    @property
    def counts(self) -> dict[str, int]:
        """Texels filled each way: ``adjacent`` (from the faces beyond the seams), ``extend``, ``nearest``."""
        return {"adjacent": len(self.taps[0]), "extend": len(self.post[0]), "nearest": len(self.copy[0])}

    def apply(self, images: list[np.ndarray], kinds: list[str] | None = None, *, y: str = "opengl") -> None:
        """Pad every image (H, W, C) or (H, W) in place.

        ``kinds`` (one per image, default all ``"plain"``) says what an adjacent face's value
        means in another chart: ``"plain"`` the same everywhere (height, AO, object-space
        vectors); ``"tangent"`` a tangent-space normal map (green per ``y``), re-expressed in
        the frame of the island padded (:class:`UVLayout` frames); ``"bump"`` (dh/du, dh/dv),
        turned by the UV map between the two charts. Only ``adjacent`` carries values across
        charts, so only it reads ``kinds``.
        """
        if self.mode == "nearest":
            fill_from(images, *self.copy)
            return
        kinds = kinds or ["plain"] * len(images)
        for img, kind in zip(images, kinds):
            h, w = img.shape[:2]
            own = img.dtype == np.float32 and img.flags.c_contiguous
            flat = img.reshape(h * w, -1) if own else np.ascontiguousarray(img, dtype=np.float32).reshape(h * w, -1)
            if self.mode == "adjacent":
                extend_apply(flat, w, *self.pre)
                dst, taps, weights, where, jacobian = self.taps
                values = taps_apply(flat, dst, taps, weights)
                if kind == "tangent" and self.layout is not None and self.layout.tangent is not None:
                    values = _reframe_normals(values, where, self.layout, y)
                elif kind == "bump":
                    values = _turn_slopes(values, jacobian, (h, w))
                flat[dst] = values
            extend_apply(flat, w, *self.post)
            if not own:
                img[...] = flat.reshape(img.shape).astype(img.dtype)


def _reframe_normals(values: np.ndarray, where: np.ndarray, layout: UVLayout, y: str) -> np.ndarray:
    """Encoded tangent-space normals read in the chart beyond a seam, re-expressed in the padded island's frame.

    A tangent-space texel is relative to the frame where it lies, so the margin must hold the
    normal relative to the padded island's frame continued there, not to the other chart's
    (whose tangent turns by any angle at a seam: 83 degrees in the median on the bunny's
    xatlas charts). The normal axis is shared across the seam (LOW's welded smooth normals),
    so the two frames differ by a turn (or a mirror) in the tangent plane
    (:func:`._map_kernels.reframe_normals`).
    """
    values = np.ascontiguousarray(values, dtype=np.float32)
    if len(values):
        reframe_normals(
            values,
            np.ascontiguousarray(where, dtype=np.float64),
            layout.tri,
            np.ascontiguousarray(layout.normal, dtype=np.float32),
            np.ascontiguousarray(layout.tangent, dtype=np.float32),
            y == "directx",
        )
    return values


def _turn_slopes(values: np.ndarray, jacobian: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(dh/du, dh/dv) read in the chart beyond a seam, as slopes along the padded island's u and v.

    The height there is the neighbour's at the carried point, so its gradient is the
    neighbour's pulled back by the carry's linear part: grad_A = J^T grad_B, with J in UV units
    (texel x = u W - 0.5, y = (1 - v) H - 0.5: J_uv = D^-1 J D, D = diag(W, -H)).
    """
    h, w = shape
    j00, j01, j10, j11 = jacobian[:, 0], jacobian[:, 1] * (-h / w), jacobian[:, 2] * (-w / h), jacobian[:, 3]
    gu, gv = values[:, 0].astype(np.float64), values[:, 1].astype(np.float64)
    return np.stack([j00 * gu + j10 * gv, j01 * gu + j11 * gv], axis=1).astype(np.float32)


def pad_plan(
    valid: np.ndarray,
    padding: int,
    mode: str = "nearest",
    *,
    face: np.ndarray | None = None,
    layout: UVLayout | None = None,
) -> PadPlan:
    """How to pad maps of this coverage: the texels within ``padding`` of a valid one, and their values.

    Parameters
    ----------
    valid : ndarray of shape (H, W), bool
        Texels that hold baked values.
    padding : int
        Largest Euclidean distance (texels, between texel centres) filled.
    mode : {'adjacent', 'extend', 'nearest'}
        ``nearest``: each texel copies a nearest valid texel. ``extend`` (Blender's "Extend"):
        ``padding`` rounds in which every texel beside a filled one (4-neighbour) takes the
        mean of its filled 8-neighbours, weighted 2 beside and 1 diagonal; a texel more than
        ``padding`` steps (4-connected) away stays empty. ``adjacent`` (Blender's "Adjacent
        Faces"): each texel is carried across the edge of the face of its nearest valid
        texel into the face on the other side of the UV seam (the same point along the edge,
        the same distance from it in units of its length) and takes the bilinear value there;
        two rounds of ``extend`` first give the taps on islands' edges values, and ``extend``
        fills what no face reaches (beyond an island's corners, at LOW's boundary).
    face : ndarray of shape (H * W,) or (H, W), int32
        LOW face of each valid texel (``adjacent``).
    layout : UVLayout
        LOW's :func:`uv_layout` for this map's size (``adjacent``).

    Returns
    -------
    PadPlan
    """
    h, w = valid.shape
    dst, src = pad_sources(valid, padding)
    if mode == "nearest":
        return PadPlan(mode=mode, width=w, copy=(dst, src))
    assigned = np.ascontiguousarray(valid, dtype=np.bool_).reshape(-1).view(np.uint8).copy()
    if mode == "extend":
        return PadPlan(mode=mode, width=w, post=extend_plan(assigned, w, dst, int(padding)))
    if mode != "adjacent":
        raise ValueError(f"padding mode must be adjacent, extend or nearest, got {mode!r}")
    if face is None or layout is None:
        if len(dst):
            raise ValueError("padding by adjacent faces needs each texel's LOW face and LOW's UV layout")
        return PadPlan(mode=mode, width=w)
    pre = extend_plan(assigned, w, dst, _PRE_EXTEND)
    ok, taps, weights, where, jacobian = adjacent_plan(
        dst,
        src,
        np.ascontiguousarray(face, dtype=np.int32).reshape(-1),
        w,
        h,
        layout.tri,
        layout.neighbour,
        layout.corner_a,
        layout.corner_b,
        assigned,
        _HOPS,
    )
    filled = np.ascontiguousarray(valid, dtype=np.bool_).reshape(-1).view(np.uint8).copy()
    filled[dst[ok]] = 1
    post = extend_plan(filled, w, dst, int(padding))
    return PadPlan(
        mode=mode,
        width=w,
        pre=pre,
        taps=(dst[ok], taps[ok], weights[ok], where[ok], jacobian[ok]),
        post=post,
        layout=layout,
    )
