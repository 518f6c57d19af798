"""Decimation with fast-simplification (quadric edge collapse).

Works on the welded mesh, so UV seams never open into holes; UVs cannot
survive a collapse and are dropped (unwrap the result, see :func:`lowpoly`).
"""

from __future__ import annotations

import warnings

import numpy as np

from .._progress import ProgressCallback, report
from ..errors import InputError, ProcessingError
from ._checks import MeshWarning, is_watertight
from ._mesh import Mesh, require_mesh
from ._unwrap import _is_int, check_unwrap_options, unwrap

__all__ = ["simplify", "lowpoly"]

_MIN_FACES = 4  # a tetrahedron: the smallest closed mesh


def check_face_count(faces: int) -> None:
    """Raise :class:`InputError` unless ``faces`` is a usable target count (callers validate first)."""
    if not _is_int(faces) or faces < _MIN_FACES:
        raise InputError(f"faces must be an integer of at least {_MIN_FACES}, got {faces!r}")


def simplify(mesh: Mesh, *, faces: int, aggressiveness: float = 7.0, progress: ProgressCallback | None = None) -> Mesh:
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
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    Mesh
        New positions and faces, no UVs or file normals, unused vertices
        removed.

    Raises
    ------
    InputError
        If ``faces`` is not an integer >= 4.
    ProcessingError
        If decimation leaves no faces.
    """
    import fast_simplification

    require_mesh(mesh)
    check_face_count(faces)
    if not isinstance(aggressiveness, (int, float)) or not 0 <= aggressiveness <= 20:
        raise InputError(f"aggressiveness must be in 0..20 (fast-simplification's agg), got {aggressiveness!r}")
    report(progress, 0, 1, "decimating")
    if faces >= mesh.n_faces:
        report(progress, 1, 1, "kept")
        return Mesh(mesh.vertices, mesh.faces)
    points, triangles = fast_simplification.simplify(
        mesh.vertices, mesh.faces.astype(np.int32), target_count=int(faces), agg=float(aggressiveness)
    )
    triangles = np.asarray(triangles, dtype=np.int64)
    if len(triangles) == 0:
        raise ProcessingError(f"decimating {mesh.n_faces} faces to {faces} left none: ask for more faces")
    used, remap = np.unique(triangles, return_inverse=True)
    report(progress, 1, 1, "decimated")
    return Mesh(np.asarray(points, dtype=np.float64)[used], remap.reshape(-1, 3))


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
        decimated), and when decimating a watertight mesh left it open or
        non-manifold (fast-simplification does at small targets: about 100
        faces and fewer for Keenan Crane's Spot), which ``relief bake`` and
        ``relief displace`` then treat as holes.
    """
    check_unwrap_options(resolution=resolution, padding=padding)
    # validated properly by simplify; only a usable target can be 'too large'
    if isinstance(mesh, Mesh) and _is_int(faces) and faces >= mesh.n_faces:
        warnings.warn(f"the mesh has {mesh.n_faces:,} faces, not more than the {faces:,} asked for: it is not "
                      "decimated, only unwrapped (ask for fewer --faces)", MeshWarning, stacklevel=2)

    def step(offset: int) -> ProgressCallback | None:
        if progress is None:
            return None
        return lambda done, total, label: progress(offset + int(done >= total), 2, label)

    coarse = simplify(mesh, faces=faces, progress=step(0))
    if coarse.n_faces < mesh.n_faces and not is_watertight(coarse.faces) and is_watertight(mesh.faces):
        warnings.warn(f"decimating to {faces:,} faces opened the watertight mesh (holes or non-manifold edges "
                      "in the result): ask for more --faces", MeshWarning, stacklevel=2)
    return unwrap(coarse, resolution=resolution, padding=padding, progress=step(1))
