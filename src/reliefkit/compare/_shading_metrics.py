"""Errors 4 and 5: missing self-shadows and light-averted bump normals; the terminator fix.

Definitions: docs/metrics.md, sections "self_shadow", "averted" and
"terminator fix".
"""

from __future__ import annotations

import numpy as np

from ._context import MetricContext, luminance
from ._geometry_metrics import _ratio
from ._registry import per_light, register_metric

__all__ = [
    "self_shadow_metric",
    "averted_metric",
    "terminator_factor",
    "leaked_energy",
]


def _masked_rmse(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    if not mask.any():
        return 0.0
    return float(np.sqrt(np.mean((a[mask] - b[mask]) ** 2)))


def leaked_energy(
    luma_b: np.ndarray, luma_d: np.ndarray, mask: np.ndarray, obj_d: np.ndarray, *, total: np.ndarray | None = None
) -> float:
    """Light wrongly received on ``mask``: sum of max(0, Y_B - Y_D) over the mask / sum of Y_D on D's object.

    Y is linear Rec. 709 luminance. 0 when D's object receives no light.
    ``total``: the luminance whose sum over D's object normalises (default
    ``luma_d``; the missed light passes D's as ``luma_b`` and says so).
    """
    excess = np.maximum(luma_b - luma_d, 0.0)[mask].sum(dtype=np.float64)
    return _ratio(excess, (luma_d if total is None else total)[obj_d].sum(dtype=np.float64))


@register_metric(
    "self_shadow",
    keys=(
        "pixels",
        "rate",
        "radiance_rmse",
        "luminance_excess",
        "energy_share",
    ),
)
@per_light
def self_shadow_metric(ctx: MetricContext) -> dict:
    """Pixels D's geometry shadows (facing the key light) that B lights (N'.L > 0, unoccluded).

    ``rate`` = pixels / B's lit object pixels; ``radiance_rmse`` (display
    units) and ``luminance_excess`` (mean linear Y_B - Y_D) on those pixels;
    ``energy_share`` = their excess luminance / D's total object luminance.
    """
    m = ctx.self_shadow_mask
    n = int(np.count_nonzero(m))
    return {
        "pixels": n,
        "rate": _ratio(n, np.count_nonzero(ctx.lit_b)),
        "radiance_rmse": _masked_rmse(ctx.enc_b, ctx.enc_d, m),
        "luminance_excess": float(np.mean(ctx.luma_b[m] - ctx.luma_d[m])) if n else 0.0,
        "energy_share": leaked_energy(ctx.luma_b, ctx.luma_d, m, ctx.obj_d),
    }


@register_metric(
    "averted",
    keys=(
        "pixels",
        "rate",
        "coarse_pixels",
        "coarse_rate",
        "coarse_lit_pixels",
        "true_pixels",
        "true_rate",
        "leaked_energy",
        "missed_pixels",
        "missed_energy",
        "max_beyond_terminator_deg",
        "leaked_energy_unfixed",
        "fix_removed_share",
    ),
)
@per_light
def averted_metric(ctx: MetricContext) -> dict:
    """Bump normals facing the key light where the coarse or the true normal faces away.

    ``pixels`` / ``rate``: the union mask, over B's object pixels with N'.L > 0;
    ``coarse_pixels`` / ``coarse_rate``: N'.L > 0 >= N_g.L (the light-averted
    side of the coarse mesh); ``true_pixels`` / ``true_rate``: N'.L > 0 >= N_D.L;
    ``coarse_lit_pixels``: coarse-averted pixels whose shadow ray reaches the
    light in B (where light really leaks; elsewhere B's own shadow hides it);
    ``max_beyond_terminator_deg``: how far past the coarse terminator
    (N_g.L = 0) coarse-averted pixels lie, degrees; ``leaked_energy``
    (:func:`leaked_energy` on the union mask); and the opposite error,
    ``missed_pixels`` / ``missed_energy``: pixels the true surface turns to the
    key light and lets it reach (N_D.L > 0, unshadowed) where the bump path
    stays dark (N'.L <= 0 or shadowed), and the light it misses there, sum of
    max(0, Y_D - Y_B) / sum of Y_D on D's object. With the terminator fix the
    leaked energy is that of the fixed image, and ``leaked_energy_unfixed``
    and ``fix_removed_share`` (the fraction of it the fix removes) are added.
    """
    m = ctx.averted_mask
    coarse, true = ctx.averted_coarse_mask, ctx.averted_true_mask
    lit_d = ctx.obj_d & (ctx.ndl_d > 0) & ~ctx.shadow_d
    missed = ctx.obj_both & lit_d & ~ctx.lit_b
    facing_b = ctx.obj_b & (ctx.ndl_b > 0)
    beyond = np.degrees(np.arccos(np.clip(ctx.ndl_coarse[coarse], -1.0, 1.0))) - 90.0
    out = {
        "pixels": int(np.count_nonzero(m)),
        "rate": _ratio(np.count_nonzero(m), np.count_nonzero(facing_b)),
        "coarse_pixels": int(np.count_nonzero(coarse)),
        "coarse_rate": _ratio(np.count_nonzero(coarse), np.count_nonzero(facing_b)),
        "coarse_lit_pixels": int(np.count_nonzero(coarse & ~ctx.shadow_b)),
        "true_pixels": int(np.count_nonzero(true)),
        "true_rate": _ratio(np.count_nonzero(true), np.count_nonzero(facing_b & ctx.obj_d)),
        "max_beyond_terminator_deg": float(beyond.max()) if beyond.size else 0.0,
        "leaked_energy": leaked_energy(ctx.luma_b, ctx.luma_d, m, ctx.obj_d),
        "missed_pixels": int(np.count_nonzero(missed)),
        "missed_energy": leaked_energy(ctx.luma_d, ctx.luma_b, missed, ctx.obj_d, total=ctx.luma_d),
    }
    if ctx.bump_image is not None:
        unfixed = leaked_energy(luminance(ctx.bump.image), ctx.luma_d, m, ctx.obj_d)
        out["leaked_energy_unfixed"] = unfixed
        out["fix_removed_share"] = _ratio(unfixed - out["leaked_energy"], unfixed)
    return out


def terminator_factor(result, light: int) -> np.ndarray:
    """Chiang, Li & Burley's (2019) bump shadowing term G for one light, (H, W) float32.

    Per pixel, the term that ``Material(terminator_fix=True)`` applies per
    light and per sample (what the ``terminator_fix`` setting renders with),
    to inspect where the fix acts.

    Parameters
    ----------
    result : RenderResult
        The bump path's render (its geometric normal is the coarse smooth normal).
    light : int
        Light index.

    Notes
    -----
    g = min(1, (N_g.L) / ((N_s.L)(N_g.N_s))), clipped to [0, 1], and
    G = -g^3 + g^2 + g: 1 where the bump normal tilts no further than the
    coarse normal, falling smoothly to 0 at the coarse terminator. Where
    N_s.L <= 0 the light contributes nothing anyway and G = 1.
    """
    ndl_g = np.asarray(result.n_dot_l_geometric, np.float64)[..., light]
    ndl_s = np.asarray(result.n_dot_l_shading, np.float64)[..., light]
    ng = np.asarray(result.geometric_normal, np.float64)
    ns = np.asarray(result.shading_normal, np.float64)
    ngs = np.sum(ng * ns, axis=-1)
    den = ndl_s * ngs
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(den > 0, ndl_g / np.where(den > 0, den, 1.0), 0.0)
    g = np.clip(g, 0.0, 1.0)
    G = -(g**3) + g**2 + g
    return np.where(ndl_s > 0, G, 1.0).astype(np.float32)
