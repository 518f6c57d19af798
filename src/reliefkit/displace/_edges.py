"""Edge bookkeeping shared by uniform and adaptive subdivision.

Corner edge ``j`` of face ``f`` runs from corner ``j`` to corner ``(j + 1) % 3``.
Welded edges (positions) and UV edges are numbered separately: a UV seam edge is
one welded edge but two UV edges, which is what lets a seam vertex keep one
position and two texture coordinates.
"""

from __future__ import annotations

import numpy as np

__all__ = ["corner_edges", "number_edges", "unique_edges"]


def corner_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Endpoints of every corner edge, each of shape (m, 3)."""
    return faces, np.roll(faces, -1, axis=1)


def number_edges(a: np.ndarray, b: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Number the undirected edges ``(a[i], b[i])`` (1-D arrays of vertex indices below ``n_vertices``).

    Returns
    -------
    edges : ndarray of shape (e, 2), int64
        The distinct vertex pairs (lower index first), sorted.
    index : ndarray of shape (len(a),), int64
        Index into ``edges`` of each input pair.
    """
    key = np.minimum(a, b) * np.int64(n_vertices) + np.maximum(a, b)
    uniq, index = np.unique(key, return_inverse=True)
    return np.stack([uniq // n_vertices, uniq % n_vertices], axis=1), index


def unique_edges(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Number the undirected edges of ``faces``.

    Returns
    -------
    edges : ndarray of shape (e, 2), int64
        Vertex pairs (lower index first), sorted.
    corner_edge : ndarray of shape (m, 3), int64
        Index into ``edges`` of corner edge j of face f.
    """
    a, b = corner_edges(faces)
    edges, index = number_edges(a.ravel(), b.ravel(), n_vertices)
    return edges, index.reshape(faces.shape)
