"""Contours of binary masks: symmetric contour distances and perimeters, in pixels.

Contours are the 0.5 iso-lines of the mask (scikit-image ``find_contours`` on
the mask padded by one pixel, so a mask touching the image border still has a
closed contour). Coordinates are (row, column) in pixels, pixel centres at
whole numbers. Each contour vertex lies on the segment between two
neighbouring pixel centres, one inside and one outside; by default at its
middle, which makes a staircase whose wiggles bias nearest-point distances low
(2-6% on a sphere's silhouette ring) and their maximum up by up to half a
pixel's diagonal. Given the renderer's *crossings* (where the true outline
crosses each such segment, ``RenderResult.object_crossings``), each vertex
moves to the true outline instead, and the contours follow it to a small
fraction of a pixel.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from skimage.measure import find_contours

__all__ = [
    "mask_contours",
    "contour_points",
    "contour_length",
    "curve_distance",
    "contour_distance",
    "perimeter",
    "roughness",
    "ROUGHNESS_SIGMA_PX",
]

# contour vertices are at most ~0.7 px apart; resampling to this spacing keeps a point-to-point distance d
# within sqrt(d^2 + spacing^2 / 4) - d of the point-to-curve distance (0.001 px at d = 1 px)
_SPACING = 0.1
# the scale below which a border's detail counts as roughness: a curve smoothed over this many pixels
# (Gaussian sigma along its length) keeps its shape and loses its jaggies
ROUGHNESS_SIGMA_PX = 2.0
_ROUGHNESS_STEP = 0.25  # px between the points of a border being smoothed


def mask_contours(mask: np.ndarray, crossings: tuple[np.ndarray, np.ndarray] | None = None) -> list[np.ndarray]:
    """The closed contours of ``mask`` as a list of (k, 2) arrays of (row, col).

    Parameters
    ----------
    mask : ndarray of shape (H, W), bool
    crossings : (ndarray (H, W-1), ndarray (H-1, W)), optional
        Where the true outline crosses between horizontal and vertical
        neighbours, as a fraction of the way (NaN where unknown); the vertices
        on those segments are moved there.
    """
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    contours = [c - 1.0 for c in find_contours(np.pad(m, 1).astype(np.float32), 0.5)]
    if crossings is None:
        return contours
    return [_move_to_crossings(c, crossings, m.shape) for c in contours]


def _move_to_crossings(contour: np.ndarray, crossings: tuple[np.ndarray, np.ndarray], shape) -> np.ndarray:
    """Slide each vertex of ``contour`` (at the middle of a segment between pixel centres) to the crossing."""
    along_row, along_col = crossings
    out = contour.copy()
    r, c = contour[:, 0], contour[:, 1]
    h, w = shape
    # a vertex between columns j and j+1 of row i sits at (i, j + 0.5); between rows: (i + 0.5, j)
    on_row = np.isclose(c % 1.0, 0.5) & np.isclose(r % 1.0, 0.0)
    on_col = np.isclose(r % 1.0, 0.5) & np.isclose(c % 1.0, 0.0)
    i, j = np.rint(r).astype(np.int64), np.floor(c).astype(np.int64)
    ok = on_row & (i >= 0) & (i < h) & (j >= 0) & (j < w - 1)
    t = np.full(len(contour), np.nan)
    t[ok] = along_row[i[ok], j[ok]]
    good = ok & np.isfinite(t)
    out[good, 1] = j[good] + t[good]
    i, j = np.floor(r).astype(np.int64), np.rint(c).astype(np.int64)
    ok = on_col & (i >= 0) & (i < h - 1) & (j >= 0) & (j < w)
    t = np.full(len(contour), np.nan)
    t[ok] = along_col[i[ok], j[ok]]
    good = ok & np.isfinite(t)
    out[good, 0] = i[good] + t[good]
    return out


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


def roughness(contours: list[np.ndarray], *, sigma: float = ROUGHNESS_SIGMA_PX) -> float:
    """How jagged a border is: its length over that of the same border smoothed, at the same area.

    Each closed contour is resampled every 0.25 px, smoothed along its length
    by a Gaussian of ``sigma`` pixels, and scaled about its centroid back to
    its own enclosed area (smoothing shrinks a curve; a circle stays the same
    circle). A smooth border of any size reads 1; detail finer than ``sigma``
    makes it longer than its smoothed self. 1 for no contours.

    Parameters
    ----------
    contours : list of ndarray
        From :func:`mask_contours`.
    sigma : float
        Pixels.

    Returns
    -------
    float
        Total length / total smoothed length, >= about 1.
    """
    total = smooth = 0.0
    for c in contours:
        ring = _closed_resample(c, _ROUGHNESS_STEP)
        length = _ring_length(ring)
        total += length
        area = abs(_area(ring))
        if length < 8 * sigma or area <= 0:  # a speck: too small to have a shape apart from its detail
            smooth += length
            continue
        # circular convolution along the ring, by FFT: the curve has no ends
        n = len(ring)
        gap = np.minimum(np.arange(n), n - np.arange(n)) * _ROUGHNESS_STEP
        kernel = np.exp(-0.5 * (gap / sigma) ** 2)
        soft = np.fft.irfft(np.fft.rfft(ring, axis=0) * np.fft.rfft(kernel / kernel.sum())[:, None], n=n, axis=0)
        centre = soft.mean(axis=0)
        soft = centre + (soft - centre) * np.sqrt(area / max(abs(_area(soft)), 1e-12))
        smooth += _ring_length(soft)
    return total / smooth if smooth > 0 else 1.0


def _ring_length(ring: np.ndarray) -> float:
    """Length of the closed ring (k, 2) of points, the last joined to the first, px."""
    return float(np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1).sum())


def _closed_resample(c: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` px along closed polyline ``c`` (its last point repeats its first), no repeat."""
    closed = c if np.allclose(c[0], c[-1]) else np.vstack([c, c[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(s[-1] / spacing), 3)
    t = np.linspace(0.0, s[-1], n, endpoint=False)
    return np.stack([np.interp(t, s, closed[:, i]) for i in (0, 1)], axis=1)


def _area(ring: np.ndarray) -> float:
    """Signed area enclosed by closed ring (k, 2) (shoelace), px^2."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def perimeter(mask: np.ndarray) -> float:
    """Total length of the contours of ``mask``, pixels (0 for an empty mask)."""
    return contour_length(mask_contours(mask))


def curve_distance(ca: list[np.ndarray], cb: list[np.ndarray], *, off_px: float | None = None):
    """Symmetric mean and Hausdorff distance between two sets of contours (:func:`mask_contours`), pixels.

    Parameters
    ----------
    ca, cb : list of ndarray
    off_px : float, optional
        Also return the share of both contours' length lying farther than
        this from the other contour.

    Returns
    -------
    mean, hausdorff : float
        ``mean`` = average of the two directed mean distances (each point of
        A's contours to the nearest of B's, and back); ``hausdorff`` = the
        largest of all those distances. Both 0 when both sets are empty, NaN
        when exactly one is.
    off : float
        With ``off_px``: the fraction (0 to 1) of the points of both contours
        (taken every 0.1 px) farther than ``off_px`` from the other (1 when
        exactly one set is empty).
    """
    pa, pb = contour_points(ca), contour_points(cb)
    if len(pa) == 0 and len(pb) == 0:
        found = (0.0, 0.0, 0.0)
    elif len(pa) == 0 or len(pb) == 0:
        found = (float("nan"), float("nan"), 1.0)
    else:
        dab, _ = cKDTree(pb).query(pa)
        dba, _ = cKDTree(pa).query(pb)
        off = (
            0.0
            if off_px is None
            else float(np.count_nonzero(dab > off_px) + np.count_nonzero(dba > off_px)) / (len(dab) + len(dba))
        )
        found = (float(0.5 * (dab.mean() + dba.mean())), float(max(dab.max(), dba.max())), off)
    return found if off_px is not None else found[:2]


def contour_distance(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Symmetric mean and Hausdorff distance between the contours of two masks, pixels.

    :func:`curve_distance` of their :func:`mask_contours`: both 0 when both
    masks are empty, NaN when exactly one is.
    """
    return curve_distance(mask_contours(a), mask_contours(b))
