"""Validity checks on meshes: finite coordinates, area, degenerate faces, manifoldness."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._mesh import Mesh
from ._normals import double_areas

__all__ = [
    "MeshReport",
    "MeshWarning",
    "check_mesh",
    "is_watertight",
    "edge_counts",
    "misoriented_edges",
    "warn_misoriented",
    "check_float32_range",
    "MAX_COORDINATE",
    "MIN_RESOLUTION",
]

# Open3D's ray casting, xatlas, fast-simplification and the PLY writer's normals work in float32 (max ~3.4e38,
# 24-bit mantissa). Beyond MAX_COORDINATE, squared lengths (~1e30, and sums of them) near float32's range; a
# mesh whose bounding-box diagonal is below MIN_RESOLUTION of its largest |coordinate| has fewer than
# 2**11 float32 steps across it (spacing 2**-23 of the magnitude): faces collapse and ray hits miss.
MAX_COORDINATE = 1e15
MIN_RESOLUTION = 2.0**-12


class MeshWarning(UserWarning):
    """Advice about an input mesh that is usable but will give poor results (the CLI prints it as one line)."""


@dataclass(frozen=True, kw_only=True)
class MeshReport:
    """What :func:`check_mesh` found. Counts of faces and edges.

    ``watertight`` is :func:`is_watertight` of the faces (its Notes give the rule).
    """

    n_vertices: int
    n_faces: int
    degenerate_faces: int
    boundary_edges: int
    nonmanifold_edges: int
    watertight: bool
    area: float


def edge_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected edges with how often they are used and how often as (a<b).

    Returns
    -------
    edges : ndarray of shape (e, 2)
        Sorted vertex pairs.
    count : ndarray of shape (e,)
        Faces using the edge.
    forward : ndarray of shape (e,)
        How many of those faces traverse it from the lower to the higher index.
    """
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    lo = directed.min(axis=1)
    hi = directed.max(axis=1)
    key = lo * (int(faces.max(initial=0)) + 1) + hi
    uniq, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    forward = np.bincount(inverse, weights=(directed[:, 0] < directed[:, 1]), minlength=len(uniq))
    n = int(faces.max(initial=0)) + 1
    return np.stack([uniq // n, uniq % n], axis=1), count, forward.astype(np.int64)


def is_watertight(faces: np.ndarray) -> bool:
    """True when ``faces`` is a closed, consistently oriented 2-manifold (edge-wise).

    Parameters
    ----------
    faces : ndarray of shape (m, 3), int
        Triangles (vertex indices of a welded mesh).

    Returns
    -------
    bool
        True when no face repeats a vertex index and every edge is shared by
        exactly two faces that traverse it in opposite directions. False for no faces.

    Notes
    -----
    This is the one definition of watertight in reliefkit; :func:`check_mesh`
    reports it. A face with a repeated index, such as ``(0, 0, 1)``, is degenerate:
    its edge ``(0, 0)`` is a loop rather than a side shared with a neighbour, so a
    mesh containing one is not a closed surface. trimesh agrees (its ``is_watertight``
    wants every sorted edge used exactly twice; (0, 0) is used once); libigl's
    ``is_edge_manifold`` only counts faces per edge and does not decide this case.
    Without this rule the directed-edge test below would call ``[[0, 0, 1]]``
    closed, since its edges (0, 1) and (1, 0) pair up and (0, 0) is its own reverse.

    Equivalently to the edge rule: the directed edges are all distinct and their
    reverses are the same set. Two sorts of int64 keys, no ``np.unique`` bookkeeping.
    """
    faces = np.asarray(faces)
    if len(faces) == 0:
        return False
    nxt = np.roll(faces, -1, axis=1)  # corner edge j runs from corner j to corner j + 1
    if (faces == nxt).any():  # a repeated index in some face
        return False
    n = np.int64(faces.max() + 1)
    a = faces.ravel().astype(np.int64, copy=False)
    b = nxt.ravel().astype(np.int64, copy=False)
    forward = np.sort(a * n + b)
    if (forward[1:] == forward[:-1]).any():
        return False
    return bool(np.array_equal(forward, np.sort(b * n + a)))


def misoriented_edges(faces: np.ndarray) -> int:
    """Count edges shared by two faces that traverse it in the same direction.

    Such a pair is wound inconsistently: one face's normal points in, so the
    angle-weighted smooth normals of its vertices (and anything displaced or
    shaded along them) are wrong there.

    Parameters
    ----------
    faces : ndarray of shape (m, 3), int

    Returns
    -------
    int
        Edges used by exactly two faces in the same direction (0 for a
        coherently oriented mesh; non-manifold edges are not counted).
    """
    faces = np.asarray(faces)
    if len(faces) == 0:
        return 0
    _, count, forward = edge_counts(faces)
    return int(((count == 2) & (forward != 1)).sum())


def warn_misoriented(faces: np.ndarray, what: str = "the mesh") -> int:
    """Warn (:class:`MeshWarning`) when ``faces`` are not coherently oriented; return the edge count."""
    n = misoriented_edges(faces)
    if n:
        warnings.warn(
            f"{what} has {n} edge{'s' if n != 1 else ''} whose two faces are wound the same way (inconsistently "
            "oriented faces): normals and displacement are wrong there; re-orient the faces coherently "
            "(MeshLab 'Re-Orient all faces coherently', or trimesh `fix_normals()`)",
            MeshWarning,
            stacklevel=3,
        )
    return n


def check_float32_range(mesh: Mesh | np.ndarray, what: str = "the mesh") -> None:
    """Refuse geometry that float32 cannot hold or resolve, before any stage works on it.

    Parameters
    ----------
    mesh : Mesh or ndarray of shape (n, 3)
        The mesh, or its vertex positions (mesh units); finite (see :func:`check_mesh`).
    what : str, optional
        How the message names the mesh (a file path, ``"HIGH"``, ...).

    Raises
    ------
    InputError
        A coordinate beyond ``MAX_COORDINATE`` (1e15) in magnitude, or a bounding-box
        diagonal below ``MIN_RESOLUTION`` (2**-12) of the largest |coordinate| (a mesh
        far from the origin for its size).

    Notes
    -----
    Open3D's ray casting, xatlas, fast-simplification and the PLY writer's normals
    work in float32; geometry outside these bounds crashed the bake (Open3D's miss
    id 4294967295 used as an index) and kept xatlas busy for minutes. :func:`load_mesh`
    calls this on every file, :func:`check_mesh` (displace, bake's LOW) and
    :func:`reliefkit.mesh.unwrap` on every mesh.
    """
    vertices = mesh.vertices if isinstance(mesh, Mesh) else np.asarray(mesh, dtype=np.float64)
    if len(vertices) == 0:
        return
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    reach = float(np.maximum(np.abs(lo), np.abs(hi)).max())
    if reach > MAX_COORDINATE:
        raise InputError(
            f"{what} has coordinates up to {reach:.3g} in magnitude, beyond {MAX_COORDINATE:.0e}: float32 (ray "
            "casting, xatlas, PLY) cannot hold its squared distances; scale it to a sensible unit (or fix the file)"
        )
    across = float(np.linalg.norm(hi - lo))
    if 0 < reach and across < reach * MIN_RESOLUTION:
        raise InputError(
            f"{what} at distance {reach:.6g} from the origin is only {across:.3g} across: float32 cannot resolve it; "
            "move it near the origin (subtract its centre)"
        )


def check_mesh(mesh: Mesh, *, allow_degenerate: bool = False, area_tol: float = 1e-14) -> MeshReport:
    """Validate a mesh and report its manifoldness.

    Parameters
    ----------
    mesh : Mesh
    allow_degenerate : bool, optional
        If False (default), zero-area faces are an error: they have no normal and
        no tangent frame, so displacement and baking are undefined there.
    area_tol : float, optional
        Faces with area below ``area_tol * diagonal**2`` count as degenerate.

    Raises
    ------
    InputError
        NaN/inf coordinates, geometry out of float32's range (:func:`check_float32_range`),
        a mesh with zero total area, degenerate faces.
    """
    if not np.isfinite(mesh.vertices).all():
        bad = int((~np.isfinite(mesh.vertices)).any(axis=1).sum())
        raise InputError(f"mesh has {bad} vertices with NaN or infinite coordinates: fix or remove them")
    if mesh.n_faces == 0:
        raise InputError("mesh has no faces")
    if mesh.uvs is not None and not np.isfinite(mesh.uvs).all():
        raise InputError("mesh has NaN or infinite texture coordinates: fix the UV map")
    check_float32_range(mesh)
    diag = mesh.diagonal()
    a2 = double_areas(mesh.vertices, mesh.faces)
    if diag == 0 or a2.sum() <= 0:
        raise InputError("mesh has zero area (all faces degenerate): nothing to displace, bake or render")
    degenerate = int((a2 <= 2 * area_tol * diag * diag).sum())
    if degenerate and not allow_degenerate:
        raise InputError(
            f"mesh has {degenerate} degenerate (zero-area) faces of {mesh.n_faces}: remove them "
            "(e.g. MeshLab 'Remove Zero Area Faces', or trimesh `update_faces(nondegenerate_faces())`)"
        )
    _, count, _ = edge_counts(mesh.faces)
    return MeshReport(
        n_vertices=mesh.n_vertices,
        n_faces=mesh.n_faces,
        degenerate_faces=degenerate,
        boundary_edges=int((count == 1).sum()),
        nonmanifold_edges=int((count > 2).sum()),
        watertight=is_watertight(mesh.faces),
        area=float(a2.sum() / 2),
    )
