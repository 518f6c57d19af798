"""Uniform subdivision, midpoint (flat) and Loop (smooth), carrying face-corner UVs.

Every level splits each triangle into four at its edge midpoints. Positions are
welded, so a UV seam never opens: the new vertex of a seam edge is one position
with two texture coordinates (one per side), exactly as the input had.

Besides positions, subdivision carries a *domain* attribute per welded vertex --
for displacement, the LOW mesh's smooth normal -- interpolated linearly (midpoint
rule). After L levels it is exactly LOW's barycentric interpolation at the new
vertex, whichever scheme moved the positions; displacement uses it as the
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
from ._kernels import loop_level, midpoints, split_faces
from ._threads import concurrently, parallel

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
        (for :func:`~reliefkit.displace.displace`: LOW's unnormalised smooth normal).
    uv_domain : ndarray of shape (k, d) or None
        Per refined UV (face-corner attribute), LOW's per-UV attributes interpolated
        linearly -- e.g. MikkTSpace tangents, which differ across seams.
    """

    mesh: Mesh
    domain: np.ndarray
    uv_domain: np.ndarray | None = None


def loop_positions(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray, corner_edge: np.ndarray) -> np.ndarray:
    """Loop-subdivided positions: the even vertices, then one odd vertex per edge.

    Parameters
    ----------
    vertices : (n, 3) positions before the split
    faces : (m, 3)
    edges, corner_edge : from :func:`reliefkit.displace._edges.unique_edges`

    Raises
    ------
    InputError
        An edge shared by more than two faces (Loop's stencils need a manifold mesh).
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f, ed, ce = (np.ascontiguousarray(a, np.int64) for a in (faces, edges, corner_edge))
    # the kernel does not bounds-check
    if v.ndim != 2 or v.shape[1] != 3 or f.shape[1:] != (3,) or ce.shape != f.shape or ed.shape[1:] != (2,):
        raise InputError("loop_positions needs vertices (n, 3), faces and corner_edge (m, 3), edges (e, 2)")
    for index, size in ((f, len(v)), (ed, len(v)), (ce, len(ed))):
        if index.size and (index.min() < 0 or index.max() >= size):
            raise InputError(f"loop_positions: an index outside [0, {size})")
    out = np.empty((len(v) + len(ed), 3))
    _loop_into(v, f, ed, ce, out)
    return out


def _loop_into(v: np.ndarray, faces: np.ndarray, edges: np.ndarray, corner_edge: np.ndarray, out: np.ndarray) -> None:
    bad = loop_level(v, faces, edges, corner_edge, out)
    if bad:
        raise InputError(
            f"Loop subdivision needs a manifold mesh: {bad} edges are shared by more "
            "than two faces; repair the mesh or use --scheme midpoint"
        )


def level_sizes(n_vertices: int, n_faces: int, n_edges: int, level: int) -> list[tuple[int, int, int]]:
    """(vertices, faces, edges) before each of ``level`` uniform splits and after the last.

    A split adds a vertex per edge, makes four faces of each and two edges of each
    edge plus three inside each face: exact for the numbering of :func:`refine_uniform`.
    """
    sizes = [(n_vertices, n_faces, n_edges)]
    for _ in range(level):
        n, m, e = sizes[-1]
        sizes.append((n + e, 4 * m, 2 * e + 3 * m))
    return sizes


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
    Edges are numbered once with a sort and then carried through the levels, so
    each level costs O(faces) without sorting. Vertices: a level keeps the old
    ones and appends the midpoint of edge i as vertex n + i. Faces: face k's
    children are faces 4k .. 4k + 3, (v0, m01, m20), (v1, m12, m01), (v2, m20, m12),
    (m01, m12, m20), counter-clockwise kept, where m01 is the midpoint of corner edge
    0 (corner 0 to 1). Edges: old edge i = (lo, hi) becomes edges 2i = (lo, mid) and
    2i + 1 = (hi, mid); face k adds 2e + 3k + (0, 1, 2) = (m01, m12), (m12, m20),
    (m20, m01). Each array is allocated once at its final size and every level is
    written into it in place by the compiled loops of ``_kernels`` (one pass per
    array; the numpy form made a temporary per step and was 5-6x slower at 6M faces).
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
    welded = _Topology(f, len(v), level)
    texture = None if uf is None else _Topology(uf, len(uv), level)
    out = {}

    def positions() -> None:
        # Loop moves the old vertices too: two buffers, each level reads one and writes the other
        pos = _grown(v, welded.n_final)
        spare = np.empty((welded.n_final, 3)) if scheme == "loop" else None
        carried = _grown(dom, welded.n_final)
        for step in range(level):
            n, m, e = welded.sizes[step]
            edges, faces, corner_edge = welded.edges[:e], welded.faces[:m], welded.corner_edge[:m]
            if spare is not None:
                _loop_into(pos[:n], faces, edges, corner_edge, spare[: n + e])
                pos, spare = spare, pos
            else:
                midpoints(pos, edges, n)
            if carried.shape[1]:
                midpoints(carried, edges, n)
            welded.split(step)
        out["positions"], out["domain"] = pos, carried

    def texture_coordinates() -> None:
        if texture is not None:
            coords = _grown(uv, texture.n_final)
            for step in range(level):
                k, _, e = texture.sizes[step]
                midpoints(coords, texture.edges[:e], k)
                texture.split(step)
            out["uvs"] = coords

    # the welded and the UV topology are independent: one core each on a large mesh
    concurrently(positions, texture_coordinates, threads=parallel(welded.sizes[-1][1]))
    uf = None if texture is None else texture.faces
    return _finish(out["positions"], welded.faces, out.get("uvs"), uf, out["domain"], uv_domain is not None)


def _grown(a: np.ndarray, rows: int) -> np.ndarray:
    """``a`` (n, d) as float64 in the first rows of a new (rows, d) array; the rest is written by the levels."""
    out = np.empty((rows, a.shape[1]))
    out[: len(a)] = a
    return out


class _Topology:
    """Faces, corner edges and edges of every level of one index space (positions, or UVs), in place.

    ``sizes[l]`` is (vertices, faces, edges) before split ``l``; the buffers are
    allocated once: faces at the final count, corner edges and edges at the
    largest count a split still needs (the last split makes faces only).
    """

    def __init__(self, faces: np.ndarray, n_vertices: int, level: int) -> None:
        edges, corner_edge = unique_edges(faces, n_vertices)
        self.sizes = level_sizes(n_vertices, len(faces), len(edges), level)
        self.level = level
        self.n_final, m_final, _ = self.sizes[-1]
        self.faces = np.empty((m_final, 3), np.int64)
        self.faces[: len(faces)] = faces
        self.corner_edge = np.empty((self.sizes[level - 1][1], 3), np.int64)
        self.corner_edge[: len(faces)] = corner_edge
        self.edges = np.empty((self.sizes[level - 1][2], 2), np.int64)
        self.edges[: len(edges)] = edges

    def split(self, step: int) -> None:
        n, m, e = self.sizes[step]
        split_faces(self.faces, self.corner_edge, self.edges, m, e, n, step < self.level - 1)


def _finish(v, f, uv, uf, dom, has_uv_domain: bool) -> Refined:
    if has_uv_domain:
        return Refined(Mesh(v, f, uv[:, :2], uf), dom, uv[:, 2:])
    return Refined(Mesh(v, f, uv, uf), dom)
