"""Errors 2 and 3 of bump mapping: the smooth silhouette and the smooth cast shadow.

Definitions: docs/metrics.md, sections "silhouette" and "cast_shadow".
"""

from __future__ import annotations

import numpy as np

from ._context import MetricContext
from ._contours import contour_length, curve_distance, mask_contours, roughness
from ._registry import per_light, register_metric

__all__ = ["silhouette_metric", "cast_shadow_metric", "mask_overlap"]


def _ratio(num: float, den: float, empty: float = 0.0) -> float:
    return float(num) / float(den) if den else float(empty)


def mask_overlap(b: np.ndarray, d: np.ndarray, *, contours: tuple[list, list] | None = None) -> dict:
    """Pixel counts, symmetric difference and 1 - IoU of two masks, plus contour distances.

    Parameters
    ----------
    b, d : ndarray of shape (H, W), bool
        The bump path's and the displacement path's mask.
    contours : (list, list), optional
        :func:`mask_contours` of ``b`` and ``d``, when the caller needs them
        too (default: found here).

    Returns
    -------
    dict
        ``pixels`` (|B xor D|), ``one_minus_iou`` (|B xor D| / |B or D|, 0 when
        both are empty), ``area_bump_px``, ``area_disp_px``, ``contour_mean_px``,
        ``contour_hausdorff_px`` (see :func:`contour_distance`), ``contour_off_percent`` (the share of
        both outlines' length more than 1 px from the other, %) and ``below_resolution``
        (``contour_hausdorff_px`` under 1 px).
    """
    b = np.asarray(b, bool)
    d = np.asarray(d, bool)
    sym = int(np.count_nonzero(b ^ d))
    union = int(np.count_nonzero(b | d))
    cb, cd = contours if contours is not None else (mask_contours(b), mask_contours(d))
    mean, haus, off = curve_distance(cb, cd, off_px=1.0)
    return {
        "pixels": sym,
        "one_minus_iou": _ratio(sym, union),
        "area_bump_px": int(np.count_nonzero(b)),
        "area_disp_px": int(np.count_nonzero(d)),
        "contour_mean_px": mean,
        "contour_hausdorff_px": haus,
        "contour_off_percent": 100.0 * off,
        # the outlines differ by less than a pixel everywhere: a number would claim more than the render shows
        "below_resolution": bool(haus < 1.0) if np.isfinite(haus) else False,
    }


@register_metric(
    "silhouette",
    keys=(
        "pixels",
        "one_minus_iou",
        "contour_mean_px",
        "contour_hausdorff_px",
        "contour_off_percent",
        "share",
        "area_bump_px",
        "area_disp_px",
    ),
)
def silhouette_metric(ctx: MetricContext) -> dict:
    """Coverage masks of the object in B and D: symmetric difference, 1 - IoU, contour distances.

    Also ``share`` = |B xor D| / image pixels.
    """
    out = mask_overlap(ctx.obj_b, ctx.obj_d, contours=ctx.obj_contours)
    out["share"] = out["pixels"] / float(ctx.obj_b.size)
    return out


@register_metric(
    "cast_shadow",
    keys=(
        "pixels",
        "one_minus_iou",
        "area_error_percent",
        "contour_mean_px",
        "contour_off_percent",
        "contour_hausdorff_px",
        "border_roughness",
        "roughness_excess",
        "roughness_bump",
        "roughness_disp",
        "area_bump_px",
        "area_disp_px",
        "perimeter_bump_px",
        "perimeter_disp_px",
    ),
)
@per_light
def cast_shadow_metric(ctx: MetricContext) -> dict:
    """Key-light shadow masks on the ground, over ground pixels seen in both renders.

    Adds ``perimeter_bump_px``, ``perimeter_disp_px``; ``roughness_bump`` and
    ``roughness_disp``, each border's :func:`roughness` (its length over that
    of the same border smoothed over 2 px at the same area: 1 for a smooth
    border of any size); ``border_roughness`` = roughness_disp / roughness_bump
    (1 when both are alike, above 1 when the true shadow's border is more
    jagged than the bump path's smooth one) and ``roughness_excess`` =
    border_roughness - 1; and ``available`` (False when no ground pixel is
    seen in both renders).
    """
    sb, sd = ctx.shadow_ground_b, ctx.shadow_ground_d
    cb, cd = ctx.shadow_contours  # for the distances and the perimeters
    out = mask_overlap(sb, sd, contours=(cb, cd))
    rb, rd = roughness(cb), roughness(cd)
    rough = rd / rb
    out.update(
        available=bool(ctx.ground_both.any()),
        perimeter_bump_px=contour_length(cb),
        perimeter_disp_px=contour_length(cd),
        roughness_bump=rb,
        roughness_disp=rd,
        border_roughness=rough,
        roughness_excess=rough - 1.0,
        # the shadow's error as a share of the true shadow's area (100 when only B has a shadow)
        area_error_percent=100.0 * _ratio(out["pixels"], out["area_disp_px"], empty=0.0 if not out["pixels"] else 1.0),
    )
    return out
