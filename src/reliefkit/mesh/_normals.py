"""Face and smooth vertex normals.

Smooth normals weight each face normal by the face's corner angle at the vertex,
as Blender does (libigl: ``PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE``; its default
area weighting differs by degrees). They are always computed on the *welded*
mesh, so UV seams never become creases.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["face_normals", "vertex_normals", "corner_angles", "double_areas"]


def _cross_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p = vertices[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def double_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Twice each triangle's area, shape (m,), mesh units squared."""
    return np.linalg.norm(_cross_edges(vertices, faces), axis=1)


def unit_rows(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectors along the last axis scaled to unit length, and their lengths.

    Parameters
    ----------
    v : ndarray of shape (..., d)

    Returns
    -------
    unit : ndarray of shape (..., d)
        ``v / |v|``; a vector of zero length is divided by 1 (stays as it is, no NaN).
    length : ndarray of shape (..., 1)
        ``|v|``, in the units of ``v``.
    """
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1), length


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (right-hand rule on the CCW corners), shape (m, 3).

    Degenerate faces get a zero normal rather than NaN.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        unit, length = unit_rows(_cross_edges(vertices, faces))
    # zero also where the length underflows to 0 or is NaN (unit_rows leaves those rows as they are)
    return np.where(length > 0, unit, 0.0)


def _angles_from_edges(e: tuple[np.ndarray, np.ndarray, np.ndarray], dbl_area: np.ndarray) -> np.ndarray:
    # corner j lies between edge e_j (leaving it) and -e_{j-1} (arriving); its sine is
    # twice the area over the two lengths, so atan2(2A, dot) needs no square roots and
    # stays accurate for tiny and near-pi angles, unlike acos.
    dots = [-np.einsum("ij,ij->i", e[j], e[j - 1]) for j in range(3)]
    return np.stack([np.arctan2(dbl_area, d) for d in dots], axis=1)


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angle of each face corner in radians, shape (m, 3)."""
    p = vertices[faces]
    e = (p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2])
    return _angles_from_edges(e, np.linalg.norm(np.cross(e[0], -e[2]), axis=1))


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted smooth vertex normals (Blender's rule), shape (n, 3), unit length.

    Parameters
    ----------
    vertices : ndarray of shape (n, 3)
        Welded positions.
    faces : ndarray of shape (m, 3)
        CCW triangles.

    Returns
    -------
    ndarray of shape (n, 3), float64
        Unit normals; a vertex used by no non-degenerate face gets (0, 0, 0)
        (zero-area faces are ignored).

    Raises
    ------
    InputError
        ``faces`` index vertices that do not exist.

    Notes
    -----
    libigl's ``per_vertex_normals`` with ``PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE``
    (its default weights by area, which differs from Blender by degrees), to
    ~1e-15, computed by the compiled kernel :func:`._kernels.angle_weighted_normals`:
    ~3x faster than libigl's on 1.5M faces, and free of the GIL, so the bake runs it
    beside Open3D's index build. Unlike libigl's it leaves zero-area faces out
    rather than spreading NaN from them onto their corners.
    """
    from ._kernels import angle_weighted_normals

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    # the kernel does not bounds-check
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise InputError(f"faces index vertices 0..{len(v) - 1} but contain {f.min()}..{f.max()}")
    out = np.empty_like(v)
    angle_weighted_normals(v, f, out)
    return out
