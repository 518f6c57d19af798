"""Uniform subdivision, midpoint (flat) and Loop (smooth), carrying face-corner UVs.

Every level splits each triangle into four at its edge midpoints. Positions are
welded, so a UV seam never opens: the new vertex of a seam edge is one position
with two texture coordinates (one per side), exactly as the input had.

Besides positions, subdivision carries a *domain* attribute per welded vertex --
the LOW mesh's position and smooth normal, interpolated linearly (midpoint rule).
After L levels these are exactly LOW's barycentric interpolation at the new
vertex, whichever scheme moved the positions; displacement uses them as the
direction field the bump path shades with (docs/conventions.md).

Loop's stencils (Loop 1987; boundary rules as in Hoppe et al. 1994):
odd (edge) vertices 3/8 (a + b) + 1/8 (c + d), 1/2 (a + b) on boundaries; even
vertices (1 - n beta) v + beta sum(neighbours) with Warren's weights beta = 3/(8n)
(3/16 for n = 3), 3/4 v + 1/8 (b0 + b1) on boundaries. These are exactly the stencils
of ``igl.loop``, so libigl serves as an independent check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import Mesh
from ._edges import unique_edges

__all__ = ["Refined", "refine_uniform", "loop_positions", "check_uniform_faces", "SCHEMES", "MAX_FACES"]

from ._settings import MAX_FACES, SCHEMES, check_uniform_faces  # noqa: E402 - declared with the settings


@dataclass(frozen=True, eq=False)
class Refined:
    """A refined mesh and its domain attributes.

    Attributes
    ----------
    mesh : Mesh
        Refined welded positions (moved by the scheme), faces, face-corner UVs.
    domain : ndarray of shape (n, d)
        Per refined vertex, LOW's per-vertex attributes interpolated linearly
        (columns 0:3 position on LOW, 3:6 unnormalised smooth normal, then any extra).
    uv_domain : ndarray of shape (k, d) or None
        Per refined UV (face-corner attribute), LOW's per-UV attributes interpolated
        linearly -- e.g. MikkTSpace tangents, which differ across seams.
    """

    mesh: Mesh
    domain: np.ndarray
    uv_domain: np.ndarray | None = None


def _four(f: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """Children (v0, m01, m20), (v1, m12, m01), (v2, m20, m12), (m01, m12, m20), CCW kept."""
    m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
    out = np.empty((len(f), 4, 3), dtype=f.dtype)
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = f[:, 0], m01, m20
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2] = f[:, 1], m12, m01
    out[:, 2, 0], out[:, 2, 1], out[:, 2, 2] = f[:, 2], m20, m12
    out[:, 3] = mid
    return out.reshape(-1, 3)


def loop_positions(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray, corner_edge: np.ndarray) -> np.ndarray:
    """Loop-subdivided positions: the even vertices, then one odd vertex per edge.

    Parameters
    ----------
    vertices : (n, 3) positions before the split
    faces : (m, 3)
    edges, corner_edge : from :func:`reliefkit.displace._edges.unique_edges`
    """
    n = len(vertices)
    e = len(edges)
    face_count = np.bincount(corner_edge.ravel(), minlength=e)
    if (face_count > 2).any():
        raise InputError(
            f"Loop subdivision needs a manifold mesh: {int((face_count > 2).sum())} edges are shared by more "
            "than two faces; repair the mesh or use --scheme midpoint"
        )
    boundary = face_count == 1
    # odd vertices: opposite corners c (corner j+2 of the face owning corner edge j)
    opp = np.roll(faces, -2, axis=1)  # opp[:, j] is the corner opposite corner edge j
    opp_sum = np.zeros((e, 3))
    for c in range(3):
        opp_sum[:, c] = np.bincount(corner_edge.ravel(), weights=vertices[opp.ravel(), c], minlength=e)
    ends = vertices[edges[:, 0]] + vertices[edges[:, 1]]
    odd = np.where(boundary[:, None], 0.5 * ends, 0.375 * ends + 0.125 * opp_sum)

    # even vertices: neighbour sums over unique edges
    valence = np.bincount(edges.ravel(), minlength=n).astype(np.float64)
    nb_sum = np.zeros((n, 3))
    bnd_sum = np.zeros((n, 3))
    bnd_edges = edges[boundary]
    for c in range(3):
        nb_sum[:, c] = np.bincount(edges[:, 0], weights=vertices[edges[:, 1], c], minlength=n) + np.bincount(
            edges[:, 1], weights=vertices[edges[:, 0], c], minlength=n
        )
        bnd_sum[:, c] = np.bincount(bnd_edges[:, 0], weights=vertices[bnd_edges[:, 1], c], minlength=n) + np.bincount(
            bnd_edges[:, 1], weights=vertices[bnd_edges[:, 0], c], minlength=n
        )
    on_boundary = np.bincount(bnd_edges.ravel(), minlength=n) > 0
    beta = np.where(valence == 3, 3.0 / 16.0, 3.0 / (8.0 * np.maximum(valence, 1)))
    even = (1 - valence * beta)[:, None] * vertices + beta[:, None] * nb_sum
    even = np.where(on_boundary[:, None], 0.75 * vertices + 0.125 * bnd_sum, even)
    return np.concatenate([even, odd])


def _four_edges(f: np.ndarray, edges: np.ndarray, ce: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every face 1-to-4 and number the new edges without sorting.

    Old edge i = (lo, hi) with midpoint n + i becomes edges 2i = (lo, mid) and
    2i + 1 = (hi, mid); face k adds interior edges 2e + 3k + (0, 1, 2) =
    (m01, m12), (m12, m20), (m20, m01). Returns new faces, edges, corner edges,
    ordered as :func:`_four`.
    """
    m, e = len(f), len(edges)
    mid = ce + n
    faces4 = _four(f, mid)
    # child of corner edge j adjacent to its start corner j, and to its end corner j+1
    start_is_lo = edges[ce, 0] == f
    near_start = 2 * ce + (~start_is_lo)
    near_end = 2 * ce + start_is_lo
    idx = ce.dtype
    interior = (2 * e + 3 * np.arange(m, dtype=idx))[:, None] + np.arange(3, dtype=idx)[None, :]
    ce4 = np.empty((m, 4, 3), dtype=idx)
    ce4[:, 0, 0], ce4[:, 0, 1], ce4[:, 0, 2] = near_start[:, 0], interior[:, 2], near_end[:, 2]
    ce4[:, 1, 0], ce4[:, 1, 1], ce4[:, 1, 2] = near_start[:, 1], interior[:, 0], near_end[:, 0]
    ce4[:, 2, 0], ce4[:, 2, 1], ce4[:, 2, 2] = near_start[:, 2], interior[:, 1], near_end[:, 1]
    ce4[:, 3] = interior
    edges4 = np.empty((2 * e + 3 * m, 2), dtype=edges.dtype)
    edges4[0 : 2 * e : 2, 0] = edges[:, 0]
    edges4[1 : 2 * e : 2, 0] = edges[:, 1]
    edges4[0 : 2 * e, 1] = np.repeat(n + np.arange(e, dtype=edges.dtype), 2)
    a = mid
    b = np.roll(mid, -1, axis=1)  # interior edges (m01, m12), (m12, m20), (m20, m01)
    inner = edges4[2 * e :].reshape(m, 3, 2)
    np.minimum(a, b, out=inner[:, :, 0])
    np.maximum(a, b, out=inner[:, :, 1])
    return faces4, edges4, ce4.reshape(-1, 3)


def refine_uniform(
    mesh: Mesh,
    domain: np.ndarray,
    *,
    scheme: str,
    level: int,
    uv_domain: np.ndarray | None = None,
    max_faces: int = MAX_FACES,
) -> Refined:
    """Subdivide every face ``level`` times with the given scheme.

    Parameters
    ----------
    mesh : Mesh
        Welded input with optional face-corner UVs.
    domain : ndarray of shape (n, d)
        Per-vertex attributes interpolated linearly (see :class:`Refined`).
    scheme : {'loop', 'midpoint'}
    level : int
        Number of 1-to-4 splits; faces grow by 4**level.
    uv_domain : ndarray of shape (k, d), optional
        Per-UV attributes interpolated linearly (needs UVs).
    max_faces : int
        Refuse (:func:`check_uniform_faces`), before the first split, a level
        that would make more faces than this.

    Notes
    -----
    Edges are numbered once with a sort and then carried through the levels
    (:func:`_four_edges`), so each level costs O(faces) without sorting.
    """
    check_choice("subdivision scheme", scheme, SCHEMES)
    if level < 0:
        raise InputError(f"subdivision level must be >= 0, got {level}")
    check_uniform_faces(mesh.n_faces, level, max_faces=max_faces)
    v, f = mesh.vertices, mesh.faces
    uv, uf = mesh.uvs, mesh.uv_faces
    dom = np.asarray(domain, dtype=np.float64)
    if uv_domain is not None:
        if uv is None or len(uv_domain) != len(uv):
            raise InputError("uv_domain needs one row per UV of the mesh")
        uv = np.hstack([uv, np.asarray(uv_domain, dtype=np.float64)])  # carried together, split at the end
    if level == 0:
        return _finish(v, f, uv, uf, dom, uv_domain is not None)
    # int32 indices where the final sizes allow: the levels are memory-bound gathers
    # and scatters, so halving the index width is nearly halving the time
    idx = np.int32 if len(f) * 4**level * 3 < 2**31 - 1 else np.int64
    edges, ce = (a.astype(idx) for a in unique_edges(f, len(v)))
    f = f.astype(idx)
    if uf is not None:
        uv_edges, uce = (a.astype(idx) for a in unique_edges(uf, len(uv)))
        uf = uf.astype(idx)
    for _ in range(level):
        n = len(v)
        if scheme == "loop":
            v = loop_positions(v, f, edges, ce)
        else:
            v = np.concatenate([v, 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])])
        dom = np.concatenate([dom, 0.5 * (dom[edges[:, 0]] + dom[edges[:, 1]])])
        f, edges, ce = _four_edges(f, edges, ce, n)
        if uf is not None:
            k = len(uv)
            uv = np.concatenate([uv, 0.5 * (uv[uv_edges[:, 0]] + uv[uv_edges[:, 1]])])
            uf, uv_edges, uce = _four_edges(uf, uv_edges, uce, k)
    return _finish(v, f, uv, uf, dom, uv_domain is not None)


def _finish(v, f, uv, uf, dom, has_uv_domain: bool) -> Refined:
    if has_uv_domain:
        return Refined(Mesh(v, f, uv[:, :2], uf), dom, uv[:, 2:])
    return Refined(Mesh(v, f, uv, uf), dom)
