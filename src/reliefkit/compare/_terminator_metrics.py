"""Error 5, seen as an edge: the radiance jump across the coarse shadow terminator.

Definitions: docs/metrics.md, section "terminator" (literature.md 5.5,
"max |grad L_B| across the coarse terminator vs D, with no fix / Chiang").
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from ._context import MetricContext, luminance
from ._geometry_metrics import _ratio
from ._registry import per_light, register_metric

__all__ = [
    "terminator_metric",
    "terminator_distance",
    "terminator_band",
    "luminance_gradient",
    "terminator_profile",
    "crossing_step",
]

# the robust companion of the maximum: one bright outlier pixel must not decide it alone
_ROBUST_PERCENTILE = 95.0


def _neighbour_pairs(object_id: np.ndarray, axis: int) -> tuple[tuple, tuple, np.ndarray]:
    """Index slices of each pixel and its next neighbour along ``axis``, and where both lie on one object."""
    a = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
    b = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
    same = (object_id[a] >= 0) & (object_id[a] == object_id[b])
    return a, b, same


def terminator_distance(ndl_coarse: np.ndarray, object_id: np.ndarray) -> np.ndarray:
    """Signed distance, in whole pixels, from each pixel to the coarse terminator (N_g.L = 0).

    Parameters
    ----------
    ndl_coarse : ndarray of shape (H, W)
        N_g.L of the coarse smooth normal (unclamped cosine; NaN off the object).
    object_id : ndarray of shape (H, W), int
        The render's object ids (>= 0 on an object).

    Returns
    -------
    ndarray of shape (H, W), int64
        ``k + 1`` on the lit side (N_g.L > 0) and ``-(k + 1)`` on the averted
        side, k = the Euclidean distance to the nearest crossing pixel rounded
        to whole pixels; 0 off the object, and everywhere when the object has
        no terminator.

    Notes
    -----
    A crossing is a pair of horizontal or vertical neighbours on the same
    object with N_g.L > 0 at one and N_g.L <= 0 at the other; both pixels of
    the pair are crossing pixels (k = 0), so the two sides' first bins (+1
    and -1) are one pixel apart.
    """
    lit = np.asarray(ndl_coarse) > 0
    oid = np.asarray(object_id)
    crossing = np.zeros(lit.shape, dtype=bool)
    for axis in (0, 1):
        a, b, same = _neighbour_pairs(oid, axis)
        flip = same & (lit[a] != lit[b])
        crossing[a] |= flip
        crossing[b] |= flip
    if not crossing.any():
        return np.zeros(lit.shape, dtype=np.int64)
    k = np.rint(distance_transform_edt(~crossing)).astype(np.int64) + 1
    return np.where(oid >= 0, np.where(lit, k, -k), 0)


def terminator_band(ndl_coarse: np.ndarray, object_id: np.ndarray, *, width: int) -> np.ndarray:
    """Object pixels within ``width`` pixels (Euclidean, rounded) of the coarse terminator, (H, W) bool.

    See :func:`terminator_distance`; ``width`` 0 keeps the crossing pixels only.
    """
    return _within(terminator_distance(ndl_coarse, object_id), width)


def _within(distance: np.ndarray, width: int) -> np.ndarray:
    """The band of :func:`terminator_band` from a :func:`terminator_distance` map."""
    d = np.abs(distance)
    return (d >= 1) & (d <= int(width) + 1)


def luminance_gradient(luma: np.ndarray, object_id: np.ndarray) -> np.ndarray:
    """Image-space gradient magnitude of linear luminance, per pixel, (H, W) float64.

    Forward differences ``dx = Y[r, c+1] - Y[r, c]``, ``dy = Y[r+1, c] - Y[r, c]``,
    ``|grad Y| = sqrt(dx^2 + dy^2)``, in luminance per pixel; NaN where either
    neighbour is not on the pixel's own object (so silhouettes never count).
    """
    y = np.asarray(luma, dtype=np.float64)
    oid = np.asarray(object_id)
    sq = np.zeros(y.shape)
    ok = np.ones(y.shape, dtype=bool)
    for axis in (0, 1):
        a, b, same = _neighbour_pairs(oid, axis)
        d = np.zeros(y.shape)
        d[a] = np.where(same, y[b] - y[a], 0.0)
        valid = np.zeros(y.shape, dtype=bool)
        valid[a] = same
        sq += d * d
        ok &= valid
    return np.where(ok, np.sqrt(sq), np.nan)


def terminator_profile(luma: np.ndarray, distance: np.ndarray, on_object: np.ndarray, *, width: int) -> np.ndarray:
    """Mean luminance at each signed distance from the terminator: the edge averaged along its length.

    Parameters
    ----------
    luma : ndarray of shape (H, W)
        Linear luminance of a render.
    distance : ndarray of shape (H, W), int
        :func:`terminator_distance` (of the bump path's coarse normal).
    on_object : ndarray of shape (H, W), bool
        The render's object pixels (each path averages its own).
    width : int
        Band half-width, pixels.

    Returns
    -------
    ndarray of shape (2 width + 2,), float64
        Means at distances -(width + 1) .. -1 (averted side), then +1 .. +(width + 1)
        (lit side); NaN for a distance with no pixel.
    """
    w = int(width) + 1
    bins = np.concatenate([np.arange(-w, 0), np.arange(1, w + 1)])
    d = np.asarray(distance)
    sel = on_object & _within(d, width)
    idx = np.searchsorted(bins, d[sel])
    y = np.asarray(luma, dtype=np.float64)[sel]
    count = np.bincount(idx, minlength=bins.size)
    total = np.bincount(idx, weights=y, minlength=bins.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def crossing_step(luma: np.ndarray, ndl_coarse: np.ndarray, coarse_id: np.ndarray, object_id: np.ndarray) -> float:
    """Mean luminance jump across the coarse terminator: |Y(lit side) - Y(averted side)| over its crossings.

    A crossing is a pair of horizontal or vertical neighbours on one object of
    the coarse render (``coarse_id``) whose N_g.L has opposite signs (as in
    :func:`terminator_distance`), kept where both pixels lie on one object of
    this render too. Each pair's jump is taken on its own, then averaged along
    the terminator: a relief running along the terminator shifts a profile
    averaged before differencing by whole stripes (reading D's stripes as a
    step), but not the jump at the line itself. 0 without crossings.
    """
    lit = np.asarray(ndl_coarse) > 0
    y = np.asarray(luma, dtype=np.float64)
    oid = np.asarray(object_id)
    jumps = []
    for axis in (0, 1):
        a, b, same = _neighbour_pairs(np.asarray(coarse_id), axis)
        pairs = same & (lit[a] != lit[b]) & (oid[a] >= 0) & (oid[a] == oid[b])
        jumps.append(np.abs(y[b] - y[a])[pairs])
    values = np.concatenate(jumps)
    return float(values.mean()) if values.size else 0.0


def _jumps(grad: np.ndarray, band: np.ndarray) -> tuple[float, float, int]:
    """Max and robust percentile of ``grad`` on ``band`` (0 on an empty band), and the pixels used."""
    values = grad[band & np.isfinite(grad)]
    if not values.size:
        return 0.0, 0.0, 0
    return float(values.max()), float(np.percentile(values, _ROBUST_PERCENTILE)), int(values.size)


def _path_jumps(
    luma: np.ndarray,
    object_id: np.ndarray,
    distance: np.ndarray,
    width: int,
    ndl_coarse: np.ndarray,
    coarse_id: np.ndarray,
) -> dict:
    """``max``, ``p95`` (per-pixel gradient on the band), ``step`` (:func:`crossing_step`) and ``pixels`` of one render."""
    oid = np.asarray(object_id)
    gmax, gp95, n = _jumps(luminance_gradient(luma, oid), _within(distance, width))
    return {"max": gmax, "p95": gp95, "step": crossing_step(luma, ndl_coarse, coarse_id, oid), "pixels": n}


def _jump_ratio(bump: float, disp: float) -> float:
    """bump / disp; 1 when both are 0 (no edge in either), infinite when only D is flat."""
    return _ratio(bump, disp, empty=1.0 if bump == 0 else float("inf"))


@register_metric(
    "terminator",
    keys=(
        "step_bump",
        "step_disp",
        "ratio_step",
        "jump_max_bump",
        "jump_max_disp",
        "ratio_max",
        "jump_p95_bump",
        "jump_p95_disp",
        "ratio_p95",
        "band_pixels",
        "band_width_px",
        "step_fixed",
        "ratio_step_fixed",
        "jump_max_fixed",
        "ratio_max_fixed",
        "jump_p95_fixed",
        "ratio_p95_fixed",
        "fix_reduction_step",
        "fix_reduction_max",
        "fix_reduction_p95",
    ),
)
@per_light
def terminator_metric(ctx: MetricContext) -> dict:
    """Luminance jump across the key light's coarse terminator, bump path against displacement.

    The band: object pixels within ``ctx.terminator_band`` pixels of the zero
    level set of B's N_g.L (:func:`terminator_distance`). For B without the
    fix (``*_bump``), D (``*_disp``) and, with the terminator fix, the fixed
    image (``*_fixed``; None without it): ``jump_max_*`` and ``jump_p95_*``,
    the maximum and 95th percentile on the band of :func:`luminance_gradient`;
    ``step_*``, the mean jump across the terminator line
    (:func:`crossing_step`: each crossing's own jump, averaged along it). All in
    linear luminance per pixel. ``ratio_*`` = bump / disp (1 when both are 0),
    ``ratio_*_fixed`` = fixed / disp, ``fix_reduction_*`` = 1 - fixed / bump.
    """
    width = int(ctx.terminator_band)
    dist = terminator_distance(ctx.ndl_coarse, ctx.bump.object_id)
    line = (ctx.ndl_coarse, ctx.bump.object_id)  # the crossings: of B's coarse terminator, for every path
    bump = _path_jumps(luminance(ctx.bump.image), ctx.bump.object_id, dist, width, *line)
    disp = _path_jumps(ctx.luma_d, ctx.disp.object_id, dist, width, *line)
    out = {
        "available": bool(bump["pixels"] and disp["pixels"]),
        "band_pixels": int(np.count_nonzero(_within(dist, width))),
        "band_width_px": width,
    }
    fixed = _path_jumps(ctx.luma_b, ctx.bump.object_id, dist, width, *line) if ctx.bump_image is not None else None
    stats = ("max", "p95", "step")
    names = {"max": "jump_max", "p95": "jump_p95", "step": "step"}
    for path, values in (("bump", bump), ("disp", disp), ("fixed", fixed)):
        out.update({f"{names[stat]}_{path}": None if values is None else values[stat] for stat in stats})
    out.update({f"ratio_{stat}": _jump_ratio(bump[stat], disp[stat]) for stat in stats})
    out.update(
        {f"ratio_{stat}_fixed": None if fixed is None else _jump_ratio(fixed[stat], disp[stat]) for stat in stats}
    )
    out.update(
        {
            f"fix_reduction_{stat}": None if fixed is None else _ratio(bump[stat] - fixed[stat], bump[stat])
            for stat in stats
        }
    )
    return out
