"""Adaptive, conforming subdivision: split edges until each is shorter than a bound.

Longest-edge bisection (Rivara 1984): whenever a triangle has an edge to split,
its longest edge is split too (propagated until stable), and the triangle is cut
into 2, 3 or 4 children, always through the midpoint of its longest edge. Every
split edge is split on both of its faces, so there are no T-junctions (hence no
cracks), and the smallest angle stays bounded below (no slivers), unlike naive
1-to-2 splits.

The length metric is either the UV length in texels of the height map (``'texels'``:
``|duv * (W, H)|``, taking the longest of the UV edges over a seam) or the 3D length
in mesh units (``'length'``). UVs and domain attributes are interpolated linearly.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import Mesh, double_areas, signed_uv_areas
from ._edges import corner_edges, number_edges, unique_edges
from ._settings import MAX_FACES, SCHEMES, check_max_edge, check_smooth_levels, check_uniform_faces
from ._subdivide import Refined, refine_uniform

__all__ = ["refine_adaptive", "edge_lengths", "check_max_edge", "check_smooth_levels", "min_faces"]

_MAX_PASSES = 40
# the largest area of a triangle whose edges are all at most 1 long (equilateral)
_MAX_UNIT_AREA = np.sqrt(3.0) / 4.0


def min_faces(mesh: Mesh, *, metric: str, bound: float, texture_shape: tuple[int, int] | None) -> int:
    """A lower bound on the faces refinement to ``bound`` makes, without refining.

    Bisection preserves area (3D, and UV area in texels), and a triangle whose
    edges are all at most ``bound`` has at most the equilateral area
    sqrt(3)/4 bound**2, so at least total area / that many faces remain.
    """
    if metric == "texels" and texture_shape is not None and mesh.uvs is not None:
        h, w = texture_shape
        area = float(np.abs(signed_uv_areas(mesh.corner_uvs())).sum()) * h * w
    else:
        area = float(double_areas(mesh.vertices, mesh.faces).sum()) / 2
    return max(mesh.n_faces, int(area / (_MAX_UNIT_AREA * bound * bound)))


def edge_lengths(
    mesh: Mesh, edges: np.ndarray, corner_edge: np.ndarray, *, metric: str, texture_shape: tuple[int, int] | None
) -> np.ndarray:
    """Length of each welded edge in the chosen metric, shape (e,)."""
    if metric == "length":
        return np.linalg.norm(mesh.vertices[edges[:, 0]] - mesh.vertices[edges[:, 1]], axis=1)
    if metric != "texels" or texture_shape is None or mesh.uvs is None:
        raise InputError("texel-based edge lengths need a mesh with UVs and a texture size")
    h, w = texture_shape
    a = mesh.uvs[mesh.uv_faces]
    b = np.roll(a, -1, axis=1)
    corner_len = np.hypot((b[..., 0] - a[..., 0]) * w, (b[..., 1] - a[..., 1]) * h)
    out = np.zeros(len(edges))
    np.maximum.at(out, corner_edge.ravel(), corner_len.ravel())
    return out


def refine_adaptive(
    mesh: Mesh,
    domain: np.ndarray,
    *,
    metric: str,
    bound: float,
    texture_shape: tuple[int, int] | None = None,
    max_faces: int = MAX_FACES,
    uv_domain: np.ndarray | None = None,
    scheme: str = "midpoint",
    smooth_levels: int = 1,
) -> Refined:
    """Split until every edge is at most ``bound`` long (in ``metric``).

    This is the one adaptive policy: :func:`~reliefkit.displace.subdivide` and
    :func:`~reliefkit.displace.displace` both call it with their settings.

    Parameters
    ----------
    mesh : Mesh
    domain : ndarray of shape (n, d)
        Per-vertex attributes interpolated linearly at new vertices.
    metric : {'texels', 'length'}
    bound : float
        Maximum edge length, texels or mesh units; must be > 0.
    texture_shape : (H, W), optional
        Needed by the texel metric.
    max_faces : int
        Stop with an error before exceeding this many faces.
    uv_domain : ndarray of shape (k, d), optional
        Per-UV attributes interpolated linearly at new UVs.
    scheme : {'midpoint', 'loop'}
        ``'midpoint'`` bisects ``mesh`` as given. ``'loop'`` first smooths it by
        ``smooth_levels`` uniform Loop levels, then bisects flat.
    smooth_levels : int
        Uniform Loop levels before bisection (``scheme='loop'`` only), >= 0.

    Returns
    -------
    Refined

    Notes
    -----
    ``bound`` is resolved by the caller; a ``'N%'`` length is of the diagonal of
    ``mesh`` as passed -- the mesh the user gave the percentage of -- never of
    the Loop-smoothed mesh, which is smaller.
    """
    if not bound > 0:
        raise InputError(f"max_edge must be a length > 0, got {bound!r}")
    check_choice("subdivision scheme", scheme, SCHEMES)
    check_smooth_levels(smooth_levels)
    if scheme == "loop" and smooth_levels > 0:
        check_uniform_faces(
            mesh.n_faces,
            int(smooth_levels),
            max_faces=max_faces,
            name="smooth_levels",
            fix="lower smooth_levels (uniform Loop levels before the adaptive splits)",
        )
        mesh, domain, uv_domain = _smoothed(mesh, domain, uv_domain, int(smooth_levels), max_faces)
    # refuse a bound far too fine before the first pass, not after minutes of passes
    estimate = min_faces(mesh, metric=metric, bound=bound, texture_shape=texture_shape)
    if estimate > max_faces:
        raise InputError(
            f"max_edge {bound:g} {'texels' if metric == 'texels' else 'mesh units'} would exceed the limit of "
            f"{max_faces:,} faces: it makes at least {estimate:,} (surface area / the largest triangle with "
            "edges that short); raise --max-edge"
        )
    v, f = mesh.vertices, mesh.faces
    uv, uf = mesh.uvs, mesh.uv_faces
    dom = np.asarray(domain, dtype=np.float64)
    extra = None if uv_domain is None else np.asarray(uv_domain, dtype=np.float64)
    for _ in range(_MAX_PASSES):
        current = Mesh(v, f, uv, uf)
        edges, ce = unique_edges(f, len(v))
        length = edge_lengths(current, edges, ce, metric=metric, texture_shape=texture_shape)
        marked = length > bound
        if not marked.any():
            return Refined(current, dom, extra)
        # longest edge per face; ties broken by edge index so neighbours agree
        face_len = length[ce] + ce * 1e-12 * max(length.max(), 1.0) / max(len(edges), 1)
        longest = np.argmax(face_len, axis=1)
        longest_edge = ce[np.arange(len(f)), longest]
        while True:
            needs = marked[ce].any(axis=1)
            newly = needs & ~marked[longest_edge]
            if not newly.any():
                break
            marked[longest_edge[newly]] = True
        n_marked_per_face = marked[ce].sum(axis=1)
        projected = len(f) + int(n_marked_per_face.sum())
        if projected > max_faces:
            raise InputError(
                f"adaptive subdivision would exceed {max_faces:,} faces: raise --max-edge (now {bound:g} "
                f"{'texels' if metric == 'texels' else 'mesh units'}) or use a smaller height map"
            )
        v, f, uv, uf, dom, new_uv_ends = _split_marked(v, f, uv, uf, dom, edges, ce, marked, longest)
        if extra is not None:
            extra = np.concatenate([extra, 0.5 * (extra[new_uv_ends[:, 0]] + extra[new_uv_ends[:, 1]])])
    raise InputError(f"adaptive subdivision did not reach the edge bound in {_MAX_PASSES} passes")


def _smoothed(
    mesh: Mesh, domain: np.ndarray, uv_domain: np.ndarray | None, levels: int, max_faces: int
) -> tuple[Mesh, np.ndarray, np.ndarray | None]:
    """``levels`` uniform Loop levels, with the domain attributes carried linearly."""
    r = refine_uniform(mesh, domain, scheme="loop", level=levels, uv_domain=uv_domain, max_faces=max_faces)
    return r.mesh, r.domain, r.uv_domain


def _rotate(a: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Rotate each row of (m, 3) ``a`` left by ``shift`` (so column 0 = old column shift)."""
    idx = (np.arange(3)[None, :] + shift[:, None]) % 3
    return np.take_along_axis(a, idx, axis=1)


def _split_marked(v, f, uv, uf, dom, edges, ce, marked, longest):
    n = len(v)
    # new welded vertices at marked edge midpoints
    mark_ids = np.flatnonzero(marked)
    new_id = np.full(len(edges), -1, dtype=np.int64)
    new_id[mark_ids] = n + np.arange(len(mark_ids))
    ends = edges[mark_ids]
    v = np.concatenate([v, 0.5 * (v[ends[:, 0]] + v[ends[:, 1]])])
    dom = np.concatenate([dom, 0.5 * (dom[ends[:, 0]] + dom[ends[:, 1]])])

    # rotate faces so the longest edge is corner edge 0 (c0 -> c1)
    fr = _rotate(f, longest)
    cer = _rotate(ce, longest)
    m0 = new_id[cer[:, 0]]
    m1 = new_id[cer[:, 1]]
    m2 = new_id[cer[:, 2]]
    if uf is not None:
        ufr = _rotate(uf, longest)
        # UV midpoints: one per distinct marked UV edge (a seam edge has two)
        is_marked = new_id[cer] >= 0
        a, b = corner_edges(ufr)
        uv_ends, inv = number_edges(a[is_marked], b[is_marked], len(uv))
        uv_new = np.full(ufr.shape, -1, dtype=np.int64)
        uv_new[is_marked] = len(uv) + inv
        uv = np.concatenate([uv, 0.5 * (uv[uv_ends[:, 0]] + uv[uv_ends[:, 1]])])
        u0, u1, u2 = uv_new[:, 0], uv_new[:, 1], uv_new[:, 2]
    has0 = m0 >= 0
    has1 = m1 >= 0
    has2 = m2 >= 0
    # which edges each face splits (edge 0, the longest, whenever any is), shared by positions and UVs
    keep = ~has0
    only0 = has0 & ~has1 & ~has2
    with1 = has0 & has1 & ~has2
    with2 = has0 & ~has1 & has2
    both = has0 & has1 & has2

    def build(corner, mids):
        c0, c1, c2 = corner[:, 0], corner[:, 1], corner[:, 2]
        x0, x1, x2 = mids
        parts = [
            np.stack([c0, c1, c2], 1)[keep],
            np.stack([c0, x0, c2], 1)[only0],
            np.stack([x0, c1, c2], 1)[only0],
            np.stack([c0, x0, c2], 1)[with1],
            np.stack([x0, c1, x1], 1)[with1],
            np.stack([x0, x1, c2], 1)[with1],
            np.stack([c0, x0, x2], 1)[with2],
            np.stack([x2, x0, c2], 1)[with2],
            np.stack([x0, c1, c2], 1)[with2],
            np.stack([c0, x0, x2], 1)[both],
            np.stack([x2, x0, c2], 1)[both],
            np.stack([x0, c1, x1], 1)[both],
            np.stack([x0, x1, c2], 1)[both],
        ]
        return np.concatenate(parts)

    new_f = build(fr, (m0, m1, m2))
    if uf is None:
        return v, new_f, None, None, dom, None
    return v, new_f, uv, build(ufr, (u0, u1, u2)), dom, uv_ends
