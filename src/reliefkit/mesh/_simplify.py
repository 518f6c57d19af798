"""Decimation with fast-simplification (quadric edge collapse); repaired for lowpoly so that every command accepts it.

Works on the welded mesh, so UV seams never open into holes; UVs cannot
survive a collapse and are dropped (unwrap the result, see :func:`lowpoly`).

fast-simplification can leave, on scans and other noisy surfaces, pairs of
faces over the same three vertices wound oppositely (a fold: their edges are
shared by four faces), edges shared by four faces where two sheets pinch
together, and faces of (near) zero area; ``relief displace`` refuses the last,
Loop subdivision the first two. ``simplify(..., repair=True)`` removes them (see ``_repair``),
and :func:`lowpoly` always does.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._progress import ProgressCallback, report
from ..errors import InputError, ProcessingError
from ._checks import MeshWarning, check_float32_range, edge_counts, is_watertight, misoriented_edges
from ._mesh import Mesh, require_mesh
from ._normals import double_areas
from ._unwrap import _is_int, check_unwrap_options, unwrap

__all__ = ["simplify", "lowpoly"]

_MIN_FACES = 4  # a tetrahedron: the smallest closed mesh
# faces of double area at most this times the squared diagonal are collapsed: 100x below what check_mesh
# refuses (1e-14), so that rounding to the 9 digits an OBJ keeps cannot bring one back
_AREA_TOL = 1e-12
_REPAIR_ROUNDS = 8  # collapses can make new faults next to the old ones; a few rounds clear them


def check_face_count(faces: int) -> None:
    """Raise :class:`InputError` unless ``faces`` is a usable target count (callers validate first)."""
    if not _is_int(faces) or faces < _MIN_FACES:
        raise InputError(f"faces must be an integer of at least {_MIN_FACES}, got {faces!r}")


def simplify(
    mesh: Mesh,
    *,
    faces: int,
    aggressiveness: float = 7.0,
    repair: bool = False,
    progress: ProgressCallback | None = None,
) -> Mesh:
    """Decimate ``mesh`` to about ``faces`` triangles.

    Parameters
    ----------
    mesh : Mesh
        The detailed mesh (welded positions).
    faces : int
        Target triangle count, at least 4. fast-simplification stops within a
        few faces of it; a target at or above the current count returns the
        mesh's geometry unchanged.
    aggressiveness : float, default 7.0
        fast-simplification's ``agg``: lower keeps the shape better, higher is
        faster.
    repair : bool, default False
        Remove the faults fast-simplification leaves (see Notes), as
        :func:`lowpoly` does; without it the result is fast-simplification's own.
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    Mesh
        New positions and faces, no UVs or file normals, unused vertices
        removed. With ``repair``: edge-manifold (every edge in at most two
        faces), without faces of zero area or two faces over the same vertices,
        and consistently oriented when ``mesh`` is.

    Raises
    ------
    InputError
        If ``faces`` is not an integer >= 4, or the geometry is out of float32's
        range (:func:`reliefkit.mesh.check_float32_range`).
    ProcessingError
        If decimation leaves no faces, or (with ``repair``) faults the repair
        cannot remove.

    Notes
    -----
    With ``repair``, fast-simplification's result is mended in a few vectorised
    rounds: faces with a repeated vertex are dropped; faces over the same three vertices cancel
    in oppositely wound pairs (one of those left is kept); the shortest edge of
    each face whose area is below 1e-12 of the squared diagonal, and each edge
    shared by more than two faces, is collapsed to its midpoint (the usual edge
    collapse: the faces on it vanish and their neighbours close over them).
    When that leaves more than 1% fewer faces than ``faces``, the mesh is decimated
    once more to a target raised by the shortfall.
    """
    import fast_simplification

    require_mesh(mesh)
    check_face_count(faces)
    check_float32_range(mesh)
    if not isinstance(aggressiveness, (int, float)) or not 0 <= aggressiveness <= 20:
        raise InputError(f"aggressiveness must be in 0..20 (fast-simplification's agg), got {aggressiveness!r}")
    report(progress, 0, 1, "decimating")
    if faces >= mesh.n_faces:
        report(progress, 1, 1, "kept")
        return Mesh(mesh.vertices, mesh.faces)
    oriented = repair and misoriented_edges(mesh.faces) == 0

    def decimate(target: int) -> tuple[np.ndarray, np.ndarray]:
        points, triangles = fast_simplification.simplify(
            # a copy: its binding takes writable arrays only, and a Mesh's are read-only
            np.array(mesh.vertices),
            mesh.faces.astype(np.int32),
            target_count=target,
            agg=float(aggressiveness),
        )
        points, triangles = np.asarray(points, dtype=np.float64), np.asarray(triangles, dtype=np.int64)
        if not repair:
            if len(triangles) == 0:
                raise ProcessingError(f"decimating {mesh.n_faces} faces to {faces} left none: ask for more faces")
            used, remap = np.unique(triangles, return_inverse=True)
            return points[used], remap.reshape(-1, 3)
        return _repair(points, triangles, faces=faces, oriented=oriented)

    points, triangles = decimate(int(faces))
    short = faces - len(triangles)
    if repair and short > 0.01 * faces:
        # the repair removed folds (a noisy scan can lose 10%): decimate less, once, to land nearer the target
        retry = decimate(min(mesh.n_faces - 1, int(faces) + short))
        if abs(len(retry[1]) - faces) < short:
            points, triangles = retry
    report(progress, 1, 1, "decimated")
    return Mesh(points, triangles)


def _repair(points: np.ndarray, triangles: np.ndarray, *, faces: int, oriented: bool) -> tuple[np.ndarray, np.ndarray]:
    """Remove the faults fast-simplification leaves (see :func:`simplify`'s Notes); drop unused points.

    Parameters
    ----------
    points : (n, 3) float64, mesh units
    triangles : (m, 3) int64
    faces : int
        The target, for messages.
    oriented : bool
        Whether the input was consistently oriented, so the result must be.

    Raises
    ------
    ProcessingError
        No faces left, or edges still shared by more than two faces after the rounds.
    """
    diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) if len(points) else 0.0
    for _ in range(_REPAIR_ROUNDS):
        repeated = (triangles == np.roll(triangles, 1, axis=1)).any(axis=1)
        triangles = _cancel_duplicates(triangles[~repeated])
        if len(triangles) == 0:
            break
        corners = points[triangles]
        degenerate = double_areas(points, triangles) <= 2 * _AREA_TOL * diagonal**2
        edges, count, _ = edge_counts(triangles)
        crowded = edges[count > 2]
        if not degenerate.any() and len(crowded) == 0:
            break
        # the shortest edge of each degenerate face: from corner j to corner j + 1
        length = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2)[degenerate]
        j = np.argmin(length, axis=1)
        bad = triangles[degenerate]
        pairs = np.concatenate(
            [np.stack([bad[np.arange(len(bad)), j], bad[np.arange(len(bad)), (j + 1) % 3]], axis=1), crowded]
        )
        points, triangles = _collapse(points, triangles, pairs)
    if len(triangles) == 0:
        raise ProcessingError(
            f"decimating to {faces:,} faces left only faces folded onto each other, no surface: ask for more faces"
        )
    _, count, _ = edge_counts(triangles)
    crowded = int((count > 2).sum())
    if crowded:
        raise ProcessingError(
            f"decimating to {faces:,} faces left {crowded} edges shared by more than two faces that collapsing "
            "does not remove (the surface folds onto itself there): ask for more --faces"
        )
    if oriented and misoriented_edges(triangles):
        raise ProcessingError(f"decimating to {faces:,} faces left inconsistently wound faces: ask for more --faces")
    used, remap = np.unique(triangles, return_inverse=True)
    return points[used], remap.reshape(-1, 3)


def _cancel_duplicates(triangles: np.ndarray) -> np.ndarray:
    """Faces over the same three vertices: opposite windings cancel in pairs; of those left, the first is kept."""
    key = np.sort(triangles, axis=1)
    order = np.lexsort(key.T[::-1])
    same = np.all(key[order[1:]] == key[order[:-1]], axis=1)
    if not same.any():
        return triangles
    group = np.empty(len(triangles), dtype=np.int64)
    group[order] = np.concatenate([[0], np.cumsum(~same)])
    # +1 when the face runs through its sorted vertices cyclically (a, b, c), -1 when as (a, c, b)
    start = np.argmin(triangles, axis=1)
    second = triangles[np.arange(len(triangles)), (start + 1) % 3]
    winding = np.where(second == key[:, 1], 1, -1)
    net = np.bincount(group, weights=winding).astype(np.int64)
    # keep the first face of each group wound as the group's net winding; none where the windings cancel
    candidates = np.flatnonzero(winding == np.sign(net[group]))
    _, first = np.unique(group[candidates], return_index=True)
    keep = np.zeros(len(triangles), dtype=bool)
    keep[candidates[first]] = True
    return triangles[keep]


def _collapse(points: np.ndarray, triangles: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge each connected set of ``pairs`` of vertices into one at their mean; faces follow."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    k, label = connected_components(graph, directed=False)
    size = np.bincount(label, minlength=k).astype(np.float64)
    merged = np.stack([np.bincount(label, weights=points[:, c], minlength=k) for c in range(3)], axis=1) / size[:, None]
    return merged, label[triangles]


def lowpoly(
    mesh: Mesh,
    *,
    faces: int,
    resolution: int | None = None,
    padding: int = 2,
    progress: ProgressCallback | None = None,
) -> Mesh:
    """A coarse, UV-mapped stand-in for ``mesh``: :func:`simplify` then :func:`unwrap`.

    Parameters
    ----------
    mesh : Mesh
        The detailed mesh (e.g. a scan).
    faces : int
        Target triangle count of the result.
    resolution, padding : int, optional
        Passed to :func:`reliefkit.mesh.unwrap` (texels).
    progress : callable, optional
        ``progress(done, total, label)`` over both steps.

    Returns
    -------
    Mesh
        About ``faces`` triangles with xatlas UVs: a LOW for ``relief bake``.

    Raises
    ------
    InputError
        If ``resolution`` or ``padding`` is not a sensible integer (before
        decimating), or as :func:`simplify` and :func:`unwrap`.

    Warns
    -----
    MeshWarning
        When ``faces`` is not below the mesh's face count (nothing is
        decimated), and when decimating a watertight mesh left it open, which
        ``relief bake`` and ``relief displace`` then treat as holes. (The folds
        fast-simplification leaves at small targets, which opened Spot below
        about 100 faces, are repaired (``simplify(..., repair=True)``); what is left is
        edge-manifold.)
    """
    check_unwrap_options(resolution=resolution, padding=padding)
    # validated properly by simplify; only a usable target can be 'too large'
    if isinstance(mesh, Mesh) and _is_int(faces) and faces >= mesh.n_faces:
        warnings.warn(
            f"the mesh has {mesh.n_faces:,} faces, not more than the {faces:,} asked for: it is not "
            "decimated, only unwrapped (ask for fewer --faces)",
            MeshWarning,
            stacklevel=2,
        )

    def step(offset: int) -> ProgressCallback | None:
        if progress is None:
            return None
        return lambda done, total, label: progress(offset + int(done >= total), 2, label)

    coarse = simplify(mesh, faces=faces, repair=True, progress=step(0))
    if coarse.n_faces < mesh.n_faces and not is_watertight(coarse.faces) and is_watertight(mesh.faces):
        warnings.warn(
            f"decimating to {faces:,} faces opened the watertight mesh (holes or non-manifold edges "
            "in the result): ask for more --faces",
            MeshWarning,
            stacklevel=2,
        )
    return unwrap(coarse, resolution=resolution, padding=padding, progress=step(1))
