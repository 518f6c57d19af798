"""Face and smooth vertex normals.

Smooth normals weight each face normal by the face's corner angle at the vertex,
as Blender does (libigl: ``PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE``; its default
area weighting differs by degrees). They are always computed on the *welded*
mesh, so UV seams never become creases.
"""

from __future__ import annotations

import numpy as np

__all__ = ["face_normals", "vertex_normals", "corner_angles", "double_areas"]


def _cross_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    p = vertices[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def double_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Twice each triangle's area, shape (m,), mesh units squared."""
    return np.linalg.norm(_cross_edges(vertices, faces), axis=1)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit face normals (right-hand rule on the CCW corners), shape (m, 3).

    Degenerate faces get a zero normal rather than NaN.
    """
    n = _cross_edges(vertices, faces)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0, n / np.where(length > 0, length, 1), 0.0)


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angle of each face corner in radians, shape (m, 3)."""
    p = vertices[faces]
    angles = np.empty(faces.shape, dtype=np.float64)
    for j in range(3):
        a = p[:, (j + 1) % 3] - p[:, j]
        b = p[:, (j + 2) % 3] - p[:, j]
        # atan2(|a x b|, a . b) is accurate for tiny and near-pi angles, unlike acos.
        angles[:, j] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    return angles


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
        Unit normals; a vertex used by no (non-degenerate) face gets (0, 0, 0).
    """
    fn = face_normals(vertices, faces)
    w = corner_angles(vertices, faces)
    out = np.zeros((len(vertices), 3), dtype=np.float64)
    for j in range(3):
        # bincount per component is ~5x faster than np.add.at on millions of faces.
        contrib = fn * w[:, j : j + 1]
        for c in range(3):
            out[:, c] += np.bincount(faces[:, j], weights=contrib[:, c], minlength=len(vertices))
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(length > 0, out / np.where(length > 0, length, 1), 0.0)
