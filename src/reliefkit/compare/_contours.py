"""Contours of binary masks: symmetric contour distances and perimeters, in pixels.

Contours are the 0.5 iso-lines of the mask (scikit-image ``find_contours`` on
the mask padded by one pixel, so a mask touching the image border still has a
closed contour). Coordinates are (row, column) in pixels.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from skimage.measure import find_contours

__all__ = ["mask_contours", "contour_points", "contour_length", "curve_distance", "contour_distance", "perimeter"]

# contour vertices are at most ~0.7 px apart; resampling to this spacing keeps
# point-to-point distances within spacing/2 of the point-to-curve distance
_SPACING = 0.25


def mask_contours(mask: np.ndarray) -> list[np.ndarray]:
    """The closed contours of ``mask`` as a list of (k, 2) arrays of (row, col)."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    padded = np.pad(m, 1).astype(np.float32)
    return [c - 1.0 for c in find_contours(padded, 0.5)]


def contour_points(contours: list[np.ndarray], *, spacing: float = _SPACING) -> np.ndarray:
    """Points along all ``contours`` (:func:`mask_contours`), at most ``spacing`` px apart, shape (k, 2)."""
    out = []
    for c in contours:
        seg = np.diff(c, axis=0)
        length = np.linalg.norm(seg, axis=1)
        steps = np.maximum(np.ceil(length / spacing).astype(np.int64), 1)
        start = np.repeat(c[:-1], steps, axis=0)
        d = np.repeat(seg / steps[:, None], steps, axis=0)
        k = np.arange(steps.sum()) - np.repeat(np.cumsum(steps) - steps, steps)
        out.append(start + d * k[:, None])
    return np.concatenate(out) if out else np.empty((0, 2))


def contour_length(contours: list[np.ndarray]) -> float:
    """Total length of ``contours`` (:func:`mask_contours`), pixels (0 for none)."""
    return float(sum(np.linalg.norm(np.diff(c, axis=0), axis=1).sum() for c in contours))


def perimeter(mask: np.ndarray) -> float:
    """Total length of the contours of ``mask``, pixels (0 for an empty mask)."""
    return contour_length(mask_contours(mask))


def curve_distance(ca: list[np.ndarray], cb: list[np.ndarray]) -> tuple[float, float]:
    """Symmetric mean and Hausdorff distance between two sets of contours (:func:`mask_contours`), pixels.

    Returns
    -------
    mean, hausdorff : float
        ``mean`` = average of the two directed mean distances (each point of
        A's contours to the nearest of B's, and back); ``hausdorff`` = the
        largest of all those distances. Both 0 when both sets are empty, NaN
        when exactly one is.
    """
    pa, pb = contour_points(ca), contour_points(cb)
    if len(pa) == 0 and len(pb) == 0:
        return 0.0, 0.0
    if len(pa) == 0 or len(pb) == 0:
        return float("nan"), float("nan")
    dab, _ = cKDTree(pb).query(pa)
    dba, _ = cKDTree(pa).query(pb)
    return float(0.5 * (dab.mean() + dba.mean())), float(max(dab.max(), dba.max()))


def contour_distance(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Symmetric mean and Hausdorff distance between the contours of two masks, pixels.

    :func:`curve_distance` of their :func:`mask_contours`: both 0 when both
    masks are empty, NaN when exactly one is.
    """
    return curve_distance(mask_contours(a), mask_contours(b))
