"""Whole-image error, error 1 (grazing-angle distortion) and the error attribution.

Definitions: docs/metrics.md, sections "image", "grazing" and "attribution".
"""

from __future__ import annotations

import math

import numpy as np
from skimage.metrics import structural_similarity

from ..textures import sample

# registered first: attribution, registered here, reads the masks of those metrics and comes last
from . import _geometry_metrics, _shading_metrics, _terminator_metrics  # noqa: F401  (registration)
from ._context import MetricContext
from ._registry import register_metric

__all__ = ["image_metric", "grazing_metric", "attribution_metric", "attribution_labels", "ATTRIBUTION_ORDER"]

#: Mask priority of the attribution: a pixel counts for the first mask that contains it.
ATTRIBUTION_ORDER = ("silhouette", "cast_shadow", "self_shadow", "averted", "grazing", "interior")

# beyond this view angle tan(theta) explodes and the parallax prediction is meaningless
_MAX_PARALLAX_ANGLE = 80.0


@register_metric(
    "image",
    keys=(
        "rmse",
        "psnr_db",
        "ssim",
        "dssim",
        "flip_mean",
        "flip_mean_image",
        "flip_object",
        "rmse_object",
        "max_abs_error",
        "region_pixels",
        "object_pixels",
    ),
)
def image_metric(ctx: MetricContext) -> dict:
    """RMSE, PSNR, SSIM and mean FLIP of B against D over the covered region.

    Images are display-encoded (data range 1). ``psnr_db`` is infinite for identical
    images (None in metrics.json). ``ssim`` is the mean of scikit-image's SSIM map over
    the region (None for images under 7 px). ``flip_mean`` averages the FLIP
    map over the region, ``flip_mean_image`` is FLIP's mean over the whole image.
    ``flip_object`` and ``rmse_object`` are measured on the object and its cast
    shadow only (``object_pixels``; :attr:`MetricContext.object_region`), so a
    small object on a large ground plane is judged by its own pixels.
    """
    region = ctx.region
    obj = ctx.object_region
    sq = ctx.sq_error[region]
    mse = float(sq.mean()) if sq.size else 0.0
    rmse = math.sqrt(mse)
    psnr = 10.0 * math.log10(1.0 / mse) if mse > 0 else float("inf")
    if min(ctx.shape) >= 7:
        _, smap = structural_similarity(ctx.enc_d, ctx.enc_b, channel_axis=2, data_range=1.0, full=True)
        ssim = float(smap.mean(axis=-1)[region].mean()) if region.any() else 1.0
    else:
        ssim = None
    fmap, fmean = ctx.flip
    return {
        "rmse": rmse,
        "psnr_db": psnr,
        "ssim": ssim,
        "dssim": None if ssim is None else (1.0 - ssim) / 2.0,
        "flip_mean": float(fmap[region].mean()) if region.any() else 0.0,
        "flip_mean_image": fmean,
        "flip_object": float(fmap[obj].mean()) if obj.any() else 0.0,
        "rmse_object": float(np.sqrt(ctx.sq_error[obj].mean())) if obj.any() else 0.0,
        "object_pixels": int(np.count_nonzero(obj)),
        "max_abs_error": float(np.abs(ctx.enc_b - ctx.enc_d).max()),
        "region_pixels": int(np.count_nonzero(region)),
    }


def _wrap(delta: np.ndarray) -> np.ndarray:
    # tiling textures: a step of 0.98 in u is really -0.02
    return delta - np.round(delta)


def _binned(values: np.ndarray, angle: np.ndarray, edges: np.ndarray, reduce) -> list:
    idx = np.clip(np.digitize(angle, edges) - 1, 0, len(edges) - 2)
    return [reduce(values[idx == k]) if np.any(idx == k) else None for k in range(len(edges) - 1)]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x)))


@register_metric(
    "grazing",
    keys=(
        "curve_area_rmse",
        "uv_shift_mean_texels",
        "uv_shift_median_texels",
        "uv_shift_p95_texels",
        "parallax_mean_texels",
        "parallax_median_texels",
        "parallax_ratio",
    ),
)
def grazing_metric(ctx: MetricContext) -> dict:
    """Error against the view angle to the coarse normal, and the uv shift against parallax.

    Curves (one value per bin of ``bin_edges_deg``, None for an empty bin):
    ``pixels_by_angle``, ``rmse_by_angle`` (display units), ``flip_by_angle``;
    ``curve_area_rmse`` = the RMSE curve averaged over the non-empty bins'
    width. On pixels where both renders see the same object: ``uv_shift_*``
    = |uv_B - uv_D| in texels (mean, median, p95, and ``uv_shift_by_angle``);
    with a height map, ``parallax_*`` = |h(uv_D)| tan(theta) times the local
    texel density (texels per mesh unit), theta < 80 deg, and
    ``parallax_ratio`` = median shift / median prediction.
    """
    edges = np.linspace(0.0, 90.0, int(ctx.angle_bins) + 1)
    m = ctx.obj_both & np.isfinite(ctx.view_angle)
    ang = ctx.view_angle[m]
    sq = ctx.sq_error[m]
    fmap, _ = ctx.flip
    rmse_curve = _binned(sq, ang, edges, _rms)
    widths = np.diff(edges)
    filled = [(r, w) for r, w in zip(rmse_curve, widths) if r is not None]
    area = sum(r * w for r, w in filled) / sum(w for _, w in filled) if filled else 0.0
    out = {
        "bin_edges_deg": edges.tolist(),
        "pixels_by_angle": _binned(np.ones_like(sq), ang, edges, lambda x: int(x.size)),
        "rmse_by_angle": rmse_curve,
        "flip_by_angle": _binned(fmap[m], ang, edges, lambda x: float(x.mean())),
        "curve_area_rmse": float(area),
    }
    same = m & (np.asarray(ctx.bump.object_id) == np.asarray(ctx.disp.object_id))
    keys = (
        "uv_shift_mean_texels",
        "uv_shift_median_texels",
        "uv_shift_p95_texels",
        "uv_shift_by_angle",
        "parallax_mean_texels",
        "parallax_median_texels",
        "parallax_by_angle",
        "parallax_ratio",
    )
    out.update(dict.fromkeys(keys))
    if ctx.texture_shape is None or not same.any():
        return out
    rows, cols = ctx.texture_shape
    uv_b = np.asarray(ctx.bump.uv, np.float64)[same]
    uv_d = np.asarray(ctx.disp.uv, np.float64)[same]
    shift = np.linalg.norm(_wrap(uv_b - uv_d) * np.array([cols, rows]), axis=-1)
    ang_s = ctx.view_angle[same]
    out.update(
        uv_shift_mean_texels=float(shift.mean()),
        uv_shift_median_texels=float(np.median(shift)),
        uv_shift_p95_texels=float(np.percentile(shift, 95)),
        uv_shift_by_angle=_binned(shift, ang_s, edges, lambda x: float(np.median(x))),
    )
    if ctx.height is None:
        return out
    h = ctx.scale * (sample(ctx.height, uv_d, filter="bilinear")[:, 0] - ctx.midlevel)
    density = ctx.texels_per_unit[same]
    ok = np.isfinite(density) & (ang_s < _MAX_PARALLAX_ANGLE)
    if not ok.any():
        return out
    pred = np.abs(h[ok]) * np.tan(np.radians(ang_s[ok])) * density[ok]
    med_pred = float(np.median(pred))
    out.update(
        parallax_mean_texels=float(pred.mean()),
        parallax_median_texels=med_pred,
        parallax_by_angle=_binned(pred, ang_s[ok], edges, lambda x: float(np.median(x))),
        parallax_ratio=float(np.median(shift[ok]) / med_pred) if med_pred > 0 else None,
    )
    return out


def attribution_labels(ctx: MetricContext) -> np.ndarray:
    """Per pixel, the index in :data:`ATTRIBUTION_ORDER` of the mask that explains it; -1 outside the region.

    The metrics and pictures read it once computed, as ``ctx.attribution_labels``.
    """
    labels = np.full(ctx.shape, -1, dtype=np.int8)
    todo = ctx.region | ctx.silhouette_mask
    masks = (ctx.silhouette_mask, ctx.cast_shadow_mask, ctx.self_shadow_mask, ctx.averted_mask, ctx.grazing_mask, todo)
    for k, mask in enumerate(masks):
        take = todo & mask
        labels[take] = k
        todo = todo & ~take
    return labels


@register_metric(
    "attribution",
    keys=(
        "total_squared_error",
        "total_flip",
    ),
)
def attribution_metric(ctx: MetricContext) -> dict:
    """Split the total squared error and the total FLIP into the error masks plus the rest.

    Each pixel counts once, for the first mask of :data:`ATTRIBUTION_ORDER`
    that contains it; ``interior`` is everything else in the region. For each
    name: ``pixels``, ``mse_share`` and ``flip_share`` in percent (summing to
    100; all 0 when the total error is 0).
    """
    labels = ctx.attribution_labels
    fmap, _ = ctx.flip
    inside = labels >= 0
    total_sq = float(ctx.sq_error[inside].sum(dtype=np.float64))
    total_flip = float(fmap[inside].sum(dtype=np.float64))
    out: dict = {"order": list(ATTRIBUTION_ORDER), "total_squared_error": total_sq, "total_flip": total_flip}
    for k, name in enumerate(ATTRIBUTION_ORDER):
        sel = labels == k
        sq = float(ctx.sq_error[sel].sum(dtype=np.float64))
        fl = float(fmap[sel].sum(dtype=np.float64))
        out[name] = {
            "pixels": int(np.count_nonzero(sel)),
            "mse_share": 100.0 * sq / total_sq if total_sq > 0 else 0.0,
            "flip_share": 100.0 * fl / total_flip if total_flip > 0 else 0.0,
        }
    return out
