"""Pictures of one comparison and plots of a sweep, as PNG bytes (matplotlib's Agg backend).

The report only shows these; no metric depends on them (STYLE.md, habit 10).
"""

from __future__ import annotations

import io
import math

import numpy as np

from ._context import MetricContext
from ._image_metrics import ATTRIBUTION_ORDER
from ._sweep import Envelope, metric_value, point_label

__all__ = ["png_bytes", "comparison_pictures", "sweep_plot", "angle_plot", "attribution_plot", "envelope_plot",
           "MASK_COLOURS", "SWEEP_PLOT_KEYS"]

#: Overlay colour (sRGB) of each attribution mask in ``masks.png``.
MASK_COLOURS = {
    "silhouette": (1.0, 0.15, 0.15),
    "cast_shadow": (0.2, 0.45, 1.0),
    "self_shadow": (1.0, 0.85, 0.1),
    "averted": (1.0, 0.2, 1.0),
    "grazing": (0.1, 0.9, 0.9),
}

#: (title, metric keys drawn on one panel) of the sweep plots.
SWEEP_PLOT_KEYS = (
    ("silhouette: pixels", ("silhouette.pixels",)),
    ("silhouette: contour distance (px)", ("silhouette.contour_mean_px", "silhouette.contour_hausdorff_px")),
    ("cast shadow: 1 - IoU", ("cast_shadow.one_minus_iou",)),
    ("cast shadow: border roughness", ("cast_shadow.border_roughness",)),
    ("self-shadowing: missed rate", ("self_shadow.rate",)),
    ("light-averted normals", ("averted.rate", "averted.leaked_energy")),
    ("terminator step: bump / disp", ("terminator.ratio_step", "terminator.ratio_step_fixed")),
    ("image: RMSE and mean FLIP", ("image.rmse", "image.flip_mean")),
    ("image: SSIM", ("image.ssim",)),
    ("uv shift vs parallax (texels)", ("grazing.uv_shift_median_texels", "grazing.parallax_median_texels")),
)


def png_bytes(image: np.ndarray) -> bytes:
    """PNG of an (H, W[, 3]) float image in [0, 1] (display values), 8 bit."""
    import imagecodecs

    q = np.round(np.clip(np.asarray(image, np.float32), 0.0, 1.0) * 255.0).astype(np.uint8)
    return imagecodecs.png_encode(np.ascontiguousarray(q), level=6)


def _colormap(values: np.ndarray, name: str, vmax: float) -> np.ndarray:
    from matplotlib import colormaps

    v = np.clip(np.nan_to_num(values) / max(vmax, 1e-12), 0.0, 1.0)
    return colormaps[name](v)[..., :3].astype(np.float32)


def comparison_pictures(ctx: MetricContext) -> dict[str, bytes]:
    """PNG bytes of ``bump``, ``disp``, ``diff`` (|B - D|, inferno, scaled to its max), ``flip``
    (FLIP map, magma, 0..1) and ``masks`` (D's image in grey with each error mask in its colour)."""
    diff = np.abs(ctx.enc_b - ctx.enc_d).mean(axis=-1)
    fmap, _ = ctx.flip
    labels = ctx.attribution_labels
    grey = np.repeat(ctx.enc_d.mean(axis=-1, keepdims=True), 3, axis=-1) * 0.6
    overlay = grey.copy()
    for k, name in enumerate(ATTRIBUTION_ORDER):
        if name in MASK_COLOURS:
            sel = labels == k
            colour = np.asarray(MASK_COLOURS[name], np.float32)
            # grazing is a region, not an error: tint it so the image stays readable
            overlay[sel] = 0.5 * grey[sel] + 0.5 * colour if name == "grazing" else colour
    return {
        "bump": png_bytes(ctx.enc_b),
        "disp": png_bytes(ctx.enc_d),
        "diff": png_bytes(_colormap(diff, "inferno", float(diff.max()))),
        "flip": png_bytes(_colormap(fmap, "magma", 1.0)),
        "masks": png_bytes(overlay),
    }


def _figure(n_panels: int, *, cols: int = 3, size=(4.0, 3.0)):
    from matplotlib.figure import Figure

    rows = max(1, math.ceil(n_panels / cols))
    cols = min(cols, n_panels)
    fig = Figure(figsize=(size[0] * cols, size[1] * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def sweep_plot(records: list[dict], axis: str) -> bytes:
    """Every metric of :data:`SWEEP_PLOT_KEYS` against the swept ``axis``; one line per value of the other axes."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        others = tuple(sorted((k, v) for k, v in r["params"]["sweep"].items() if k != axis))
        groups.setdefault(others, []).append(r)
    fig, axes = _figure(len(SWEEP_PLOT_KEYS))
    styles = ("-", "--", ":")
    for ax, (title, keys) in zip(axes, SWEEP_PLOT_KEYS):
        for gi, (others, rs) in enumerate(list(groups.items())[:8]):
            rs = sorted(rs, key=lambda r: r["params"]["sweep"][axis])
            x = [r["params"]["sweep"][axis] for r in rs]
            tag = point_label(dict(others))
            for ki, key in enumerate(keys):
                y = [metric_value(r, key) for r in rs]
                if all(v is None for v in y):  # e.g. the *_fixed keys without --terminator-fix: no empty legend entry
                    continue
                y = [np.nan if v is None else v for v in y]
                label = key.split(".", 1)[1] + (f" ({tag})" if tag else "")
                ax.plot(x, y, styles[ki % 3], marker="o", ms=3, color=f"C{gi}", label=label)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(axis, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if (len(keys) > 1 or len(groups) > 1) and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    return _png(fig)


def angle_plot(records: list[dict]) -> bytes:
    """RMSE against the view angle to the coarse normal, and uv shift against its parallax prediction."""
    fig, axes = _figure(2, cols=2, size=(5.0, 3.4))
    for i, r in enumerate(records[:10]):
        g = r["metrics"].get("grazing", {})
        edges = np.asarray(g.get("bin_edges_deg", []), float)
        if edges.size < 2:
            continue
        centres = 0.5 * (edges[1:] + edges[:-1])
        tag = point_label(r["params"]["sweep"]) or "this comparison"
        rm = [np.nan if v is None else v for v in g.get("rmse_by_angle", [])]
        axes[0].plot(centres, rm, marker="o", ms=3, color=f"C{i}", label=tag)
        for key, style in (("uv_shift_by_angle", "-"), ("parallax_by_angle", "--")):
            vals = g.get(key)
            if vals:
                axes[1].plot(centres, [np.nan if v is None else v for v in vals], style, color=f"C{i}",
                             label=f"{'measured' if key.startswith('uv') else 'h tan(theta)'} ({tag})")
    axes[0].set(title="image RMSE by view angle", xlabel="angle between view ray and coarse normal (deg)",
                ylabel="RMSE (display units)")
    axes[1].set(title="uv shift between paths (median)", xlabel="view angle (deg)", ylabel="texels")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # without the grazing metric there is nothing to label
            ax.legend(fontsize=6)
    return _png(fig)


def attribution_plot(records: list[dict]) -> bytes:
    """Stacked bars: the share of the squared error (left) and of FLIP (right) each mask explains."""
    fig, axes = _figure(2, cols=2, size=(5.0, 3.4))
    labels = [", ".join(f"{v:g}" for v in r["params"]["sweep"].values()) or "-" for r in records]
    x = np.arange(len(records))
    for ax, share in zip(axes, ("mse_share", "flip_share")):
        bottom = np.zeros(len(records))
        for k, name in enumerate(ATTRIBUTION_ORDER):
            vals = np.array([r["metrics"].get("attribution", {}).get(name, {}).get(share, 0.0) for r in records])
            ax.bar(x, vals, bottom=bottom, color=MASK_COLOURS.get(name, (0.6, 0.6, 0.6)), label=name)
            bottom += vals
        ax.set_xticks(x, labels, rotation=45, fontsize=7)
        ax.set(title=f"attribution ({share.replace('_', ' ')}, %)", ylim=(0, 100))
        ax.legend(fontsize=6)
    return _png(fig)


def envelope_plot(env: Envelope) -> bytes:
    """The validity envelope: the error over (height / wavelength, angle), threshold contour, valid cells."""
    fig, axes = _figure(1, cols=1, size=(6.0, 4.2))
    ax = axes[0]
    values = np.array([[np.nan if v is None else v for v in row] for row in env.values], float)
    x = np.asarray(env.ratio, float)
    y = np.asarray(env.angles, float)
    mesh = ax.pcolormesh(x, y, values, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=env.metric)
    valid = np.asarray(env.valid, bool)
    yy, xx = np.meshgrid(y, x, indexing="ij")
    ax.scatter(xx[valid], yy[valid], marker="o", facecolors="none", edgecolors="white", s=30,
               label=f"bump valid ({env.metric} <= {env.threshold:g})")
    ax.scatter(xx[~valid], yy[~valid], marker="x", color="red", s=20, label="bump invalid")
    if values.shape[0] > 1 and values.shape[1] > 1 and np.isfinite(values).all():
        ax.contour(x, y, values, levels=[env.threshold], colors="white", linewidths=1.5)
    ax.set(xlabel="relief height / wavelength", ylabel=f"{env.angle_name} (deg)",
           title="validity envelope of bump mapping")
    ax.legend(fontsize=7, loc="upper left")
    return _png(fig)
