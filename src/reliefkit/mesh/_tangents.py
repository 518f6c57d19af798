"""MikkTSpace tangent frames and the tangent-space normal transform.

Conventions (docs/conventions.md, "Tangent space and normal maps"):

- Per face corner, a unit tangent ``T`` (the direction of increasing u on the
  surface, orthogonalised against the normal) and a sign ``s`` (+1 or -1, -1
  where the UVs are mirrored), exactly as Morten Mikkelsen's MikkTSpace computes
  them (Blender, glTF 2.0, Unity, Unreal).
- The bitangent is never stored: ``B = s * cross(N, T)``, per pixel from the
  interpolated N and T (the MikkTSpace shader convention).
- A tangent-space normal ``(x, y, z)`` means ``normalize(x T + y B + z N)`` with
  the interpolated, *unnormalised* T, B, N (:func:`tangent_to_world`); baking
  uses the exact inverse (:func:`world_to_tangent`), so a bake followed by a
  render of the same mesh gives back the same world normals.

Implementation: Open3D ships MikkTSpace (``compute_tangent_space``) but stores one
tangent per *vertex* of its mesh. We give it what MikkTSpace itself expects, one
vertex per face corner (positions, normals and UVs repeated per corner): MikkTSpace
merges corners whose position, normal and UV are bitwise equal before it groups
them, so the result per corner is MikkTSpace's own, with its handling of UV seams,
mirrored UVs and degenerate triangles. tests/mesh/test_tangents.py checks this
against Blender 3.4's ``mesh.calc_tangents()`` on real meshes.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, ProcessingError
from ._mesh import Mesh, require_mesh
from ._normals import unit_rows, vertex_normals

__all__ = ["tangents", "bitangents", "tangent_to_world", "world_to_tangent"]

# |det(T, B, N)| / (|T| |B| |N|) below which a frame is treated as singular: at
# float32 precision (~1e-7) an inverse of a frame this flat is mostly rounding
# (public so that the baker's compiled encoder applies the same rule)
SINGULAR_FRAME = 1e-6


def _corner_normals(mesh: Mesh, normals: np.ndarray | None) -> np.ndarray:
    """Normals per face corner, shape (m, 3, 3), float32, validated."""
    m, n = mesh.n_faces, mesh.n_vertices
    if normals is None:
        return vertex_normals(mesh.vertices, mesh.faces)[mesh.faces].astype(np.float32)
    normals = np.asarray(normals)
    if normals.shape == (n, 3):
        normals = normals[mesh.faces]
    elif normals.shape != (m, 3, 3):
        raise InputError(
            f"normals must be per vertex, shape ({n}, 3), or per face corner, shape ({m}, 3, 3); "
            f"got {normals.shape}: pass vertex_normals(mesh.vertices, mesh.faces) or leave it out"
        )
    if not np.isfinite(normals).all():
        raise InputError("normals contain NaN or infinite values: recompute them (leave `normals` out)")
    return normals.astype(np.float32)


def tangents(mesh: Mesh, normals: np.ndarray | None = None) -> np.ndarray:
    """MikkTSpace tangent and bitangent sign per face corner.

    Parameters
    ----------
    mesh : Mesh
        A mesh with UVs (``mesh.uvs`` / ``mesh.uv_faces``).
    normals : ndarray of shape (n, 3) or (m, 3, 3), optional
        The shading normals MikkTSpace orthogonalises against, per welded vertex
        or per face corner (split normals). Default: the angle-weighted smooth
        vertex normals of the welded mesh (:func:`reliefkit.mesh.vertex_normals`),
        which is what Blender uses for a smooth-shaded mesh. Bake and render
        must use the same normals as here.

    Returns
    -------
    ndarray of shape (m, 3, 4), float32
        ``[..., :3]`` the unit tangent of corner ``j`` of face ``i`` (mesh
        units, world space), ``[..., 3]`` the bitangent sign, +1 or -1.

    Raises
    ------
    InputError
        If the mesh has no UVs or ``normals`` has the wrong shape or NaNs.
    ProcessingError
        If the installed Open3D has no ``compute_tangent_space`` (needs 0.20).

    Notes
    -----
    Computed by MikkTSpace itself (Open3D's copy of mikktspace.c), so it shares
    its rules: corners are merged only where position, normal and UV are all
    equal (a UV seam or a mirrored chart splits the frame, as it must); each
    face's contribution is weighted by its corner angle; triangles with zero
    area in 3-D take the frame of a neighbour at the same vertex. Where there
    is no information at all (an isolated triangle with zero UV area, or a
    zero normal) MikkTSpace's own fallback ``(1, 0, 0)`` with sign -1 is
    returned. Positions, normals and UVs go through float32, as in
    MikkTSpace.

    References
    ----------
    .. [1] M. Mikkelsen, "Simulation of wrinkled surfaces revisited", MSc
       thesis, University of Copenhagen, 2008; http://www.mikktspace.com/

    Examples
    --------
    >>> from reliefkit.mesh import load_mesh, tangents
    >>> frames = tangents(load_mesh("tests/data/spot.obj"))
    >>> frames.shape
    (5856, 3, 4)
    """
    import open3d as o3d

    require_mesh(mesh)
    mesh.require_uvs("MikkTSpace tangents")
    corner_normals = _corner_normals(mesh, normals)
    m = mesh.n_faces
    if m == 0:
        return np.zeros((0, 3, 4), dtype=np.float32)
    if not hasattr(o3d.t.geometry.TriangleMesh, "compute_tangent_space"):
        raise ProcessingError(
            f"Open3D {o3d.__version__} has no MikkTSpace (compute_tangent_space): install open3d-cpu>=0.20"
        )
    unindexed = o3d.t.geometry.TriangleMesh()
    unindexed.vertex.positions = o3d.core.Tensor(mesh.corners().reshape(-1, 3).astype(np.float32))
    unindexed.vertex.normals = o3d.core.Tensor(np.ascontiguousarray(corner_normals.reshape(-1, 3)))
    unindexed.triangle.indices = o3d.core.Tensor(np.arange(3 * m, dtype=np.int32).reshape(m, 3))
    unindexed.triangle.texture_uvs = o3d.core.Tensor(mesh.corner_uvs().astype(np.float32))
    unindexed.compute_tangent_space(bake=False)
    frames = unindexed.vertex.tangents.numpy().reshape(m, 3, 4).astype(np.float32, copy=True)
    # MikkTSpace writes exactly +-1; keep the sign a clean +-1 whatever the float noise
    frames[..., 3] = np.where(frames[..., 3] < 0, -1.0, 1.0)
    return frames


def bitangents(normals: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """Bitangents ``B = sign * cross(N, T)`` (the MikkTSpace convention).

    Parameters
    ----------
    normals : ndarray of shape (..., 3)
        Normals, interpolated or not (not renormalised here).
    tangents : ndarray of shape (..., 4)
        Tangent xyz and sign, as from :func:`tangents` (or interpolated: only
        the sign of the fourth component is used, negative meaning -1).

    Returns
    -------
    ndarray of shape (..., 3)
        In the dtype of ``tangents``.
    """
    normals = np.asarray(normals)
    tangents = np.asarray(tangents)
    if normals.shape[-1:] != (3,) or tangents.shape[-1:] != (4,):
        raise InputError(
            f"bitangents needs normals (..., 3) and tangents (..., 4) with sign; got {normals.shape} and {tangents.shape}"
        )
    sign = np.where(tangents[..., 3:4] < 0, -1, 1).astype(tangents.dtype)
    return (sign * np.cross(normals, tangents[..., :3])).astype(tangents.dtype, copy=False)


def _frame_arrays(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    arrays = tuple(np.asarray(a) for a in arrays)
    for a in arrays:
        if a.shape[-1:] != (3,):
            raise InputError(f"tangent-space vectors and frames must have shape (..., 3), got {a.shape}")
    dtype = np.result_type(*arrays, np.float32)
    return tuple(a.astype(dtype, copy=False) for a in arrays)


def tangent_to_world(n_ts: np.ndarray, T: np.ndarray, B: np.ndarray, N: np.ndarray) -> np.ndarray:
    """Decode a tangent-space normal: ``normalize(x T + y B + z N)``.

    Parameters
    ----------
    n_ts : ndarray of shape (..., 3)
        Tangent-space normals (x along T, y along B, z along N), e.g. decoded
        from a normal map as ``2 rgb - 1`` (OpenGL convention, green up).
    T, B, N : ndarray of shape (..., 3)
        The interpolated tangent, bitangent and normal, *not* renormalised
        (MikkTSpace's pixel-shader convention; see :func:`bitangents`).
        All four arrays broadcast against each other.

    Returns
    -------
    ndarray of shape (..., 3)
        Unit world-space normals; zero where the result is zero.
    """
    n_ts, T, B, N = _frame_arrays(n_ts, T, B, N)
    world = n_ts[..., 0:1] * T + n_ts[..., 1:2] * B + n_ts[..., 2:3] * N
    return unit_rows(world)[0]


def world_to_tangent(n: np.ndarray, T: np.ndarray, B: np.ndarray, N: np.ndarray) -> np.ndarray:
    """Encode a world normal in tangent space: the exact inverse of :func:`tangent_to_world`.

    Solves ``x T + y B + z N = n`` for ``(x, y, z)`` (Cramer's rule on the
    frame, which need not be orthonormal) and normalises the result, so that
    ``tangent_to_world(world_to_tangent(n, T, B, N), T, B, N) == n`` for unit
    ``n`` (to rounding) and a bake rendered with the same frames returns the
    baked normals.

    Parameters
    ----------
    n : ndarray of shape (..., 3)
        World-space normals (need not be unit length).
    T, B, N : ndarray of shape (..., 3)
        The same interpolated, unnormalised frame as the renderer uses.

    Returns
    -------
    ndarray of shape (..., 3)
        Unit tangent-space normals. Where the frame is singular
        (``|det(T, B, N)| <= 1e-6 |T| |B| |N|``, e.g. a zero tangent) the flat
        normal ``(0, 0, 1)`` is returned.
    """
    n, T, B, N = _frame_arrays(n, T, B, N)
    bxn, nxt, txb = np.cross(B, N), np.cross(N, T), np.cross(T, B)
    det = np.einsum("...i,...i->...", T, bxn)[..., None]
    scale = (np.linalg.norm(T, axis=-1) * np.linalg.norm(B, axis=-1) * np.linalg.norm(N, axis=-1))[..., None]
    # x = det(n, B, N) / det etc.; the common 1/det only changes length, but its sign matters
    solved = np.stack(
        np.broadcast_arrays(
            np.einsum("...i,...i->...", n, bxn),
            np.einsum("...i,...i->...", n, nxt),
            np.einsum("...i,...i->...", n, txb),
        ),
        axis=-1,
    ) * np.sign(det)
    singular = np.abs(det) <= SINGULAR_FRAME * scale
    flat = np.zeros(3, dtype=solved.dtype)
    flat[2] = 1
    return np.where(singular, flat, unit_rows(solved)[0])
