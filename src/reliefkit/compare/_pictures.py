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
from ._verdict import below_noise, describe_key

__all__ = [
    "png_bytes",
    "comparison_pictures",
    "error_zooms",
    "densest_window",
    "sweep_plot",
    "angle_plot",
    "attribution_plot",
    "envelope_plot",
    "MASK_COLOURS",
    "SWEEP_PLOT_KEYS",
    "SWEEP_UNITS",
]

#: Overlay colour (sRGB) of each attribution mask in ``masks.png``.
MASK_COLOURS = {
    "silhouette": (1.0, 0.15, 0.15),
    "cast_shadow": (0.2, 0.45, 1.0),
    "self_shadow": (1.0, 0.85, 0.1),
    "averted": (1.0, 0.2, 1.0),
    "grazing": (0.1, 0.9, 0.9),
}

#: (title, metric keys drawn on one panel, the y axis's label with its unit) of the sweep plots.
SWEEP_PLOT_KEYS = (
    ("2 silhouette: pixels", ("silhouette.pixels",), "pixels differing (px)"),
    (
        "2 silhouette: contour distance",
        ("silhouette.contour_mean_px", "silhouette.contour_hausdorff_px"),
        "outline distance (px)",
    ),
    ("3 cast shadow: 1 - IoU", ("cast_shadow.one_minus_iou",), "1 - IoU (fraction, 0-1)"),
    ("3 cast shadow: border roughness", ("cast_shadow.border_roughness",), "true / bump roughness (ratio)"),
    ("4 self-shadowing: missed rate", ("self_shadow.rate",), "share of lit pixels (fraction, 0-1)"),
    ("5 light-averted normals", ("averted.rate", "averted.leaked_energy"), "share (fraction, 0-1)"),
    ("5 terminator step: bump / disp", ("terminator.ratio_step", "terminator.ratio_step_fixed"), "bump / disp (ratio)"),
    ("image: RMSE and mean FLIP", ("image.rmse", "image.flip_mean", "image.flip_object"), "display units / FLIP (0-1)"),
    ("image: SSIM", ("image.ssim",), "SSIM (quality, 0-1)"),
    (
        "1 uv shift vs parallax",
        ("grazing.uv_shift_median_texels", "grazing.parallax_median_texels"),
        "median shift (texels)",
    ),
)

#: The x axis's label, with its unit, of each swept parameter.
SWEEP_UNITS = {
    "amplitude": "amplitude (mesh units per unit of height)",
    "light_elevation": "key light elevation (deg)",
    "light_azimuth": "key light azimuth (deg)",
    "view_angle": "view angle from the up axis (deg)",
    "camera_azimuth": "camera azimuth (deg)",
}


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


def densest_window(weight: np.ndarray, size: int) -> tuple[int, int]:
    """Top-left (row, column) of the ``size`` x ``size`` window holding the largest sum of ``weight``.

    Among windows within 0.1% of the largest sum, the one whose centre lies nearest
    the weights' centroid, so that a uniform mask is framed in its middle rather than
    at its first corner.
    """
    w = np.nan_to_num(np.asarray(weight, np.float64))
    rows, cols = w.shape
    size = int(min(size, rows, cols))
    c = np.zeros((rows + 1, cols + 1))
    c[1:, 1:] = w.cumsum(axis=0).cumsum(axis=1)
    sums = c[size:, size:] - c[:-size, size:] - c[size:, :-size] + c[:-size, :-size]
    best = sums.max()
    if best <= 0:
        return (rows - size) // 2, (cols - size) // 2
    rr, cc = np.nonzero(sums >= best * (1.0 - 1e-3))
    yy, xx = np.mgrid[0:rows, 0:cols]
    cy, cx = (w * yy).sum() / w.sum(), (w * xx).sum() / w.sum()
    k = int(np.argmin((rr + size / 2.0 - cy) ** 2 + (cc + size / 2.0 - cx) ** 2))
    return int(rr[k]), int(cc[k])


#: Side of a zoom's window as a share of the render's smaller side, and its bounds in pixels.
_ZOOM_SHARE, _ZOOM_MIN_PX = 0.25, 16
#: Displayed size a zoom's crop is enlarged to (whole pixel factors, so pixels stay square).
_ZOOM_DISPLAY_PX = 128


def error_zooms(ctx: MetricContext) -> dict[str, bytes]:
    """Zoomed crops where each error of bump mapping is densest, as PNG bytes keyed by mask name.

    Each picture is the bump path's render beside the displacement path's with the error's
    mask in its :data:`MASK_COLOURS` colour, cropped to the square (a quarter of the render's
    smaller side, at least 16 px) that holds most of the mask (:func:`densest_window`) and
    enlarged by a whole factor. ``grazing`` is a region, not an error: its window holds the
    most squared error on it, and it is tinted, not painted. A mask with no pixel gives no
    picture.
    """
    masks = {
        "grazing": ctx.grazing_mask,
        "silhouette": ctx.silhouette_mask,
        "cast_shadow": ctx.cast_shadow_mask,
        "self_shadow": ctx.self_shadow_mask,
        "averted": ctx.averted_mask,
    }
    rows, cols = ctx.shape
    size = int(min(max(_ZOOM_MIN_PX, round(_ZOOM_SHARE * min(rows, cols))), rows, cols))
    zoom = max(1, math.ceil(_ZOOM_DISPLAY_PX / size))
    out: dict[str, bytes] = {}
    for name, mask in masks.items():
        mask = np.asarray(mask, bool)
        if not mask.any():
            continue
        weight = np.where(mask, ctx.sq_error, 0.0) if name == "grazing" else mask.astype(np.float64)
        if name == "grazing" and not weight.any():
            weight = mask.astype(np.float64)
        r, c = densest_window(weight, size)
        win = (slice(r, r + size), slice(c, c + size))
        colour = np.asarray(MASK_COLOURS[name], np.float32)
        alpha = 0.45 if name == "grazing" else 0.8
        disp = ctx.enc_d[win].copy()
        sel = mask[win]
        disp[sel] = (1.0 - alpha) * disp[sel] + alpha * colour
        gap = np.ones((size, max(1, size // 32), 3), np.float32)
        tile = np.concatenate([ctx.enc_b[win], gap, disp], axis=1)
        out[name] = png_bytes(np.repeat(np.repeat(tile, zoom, axis=0), zoom, axis=1))
    return out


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
    for ax, (title, keys, *ylabel) in zip(axes, SWEEP_PLOT_KEYS):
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
        ax.set_xlabel(SWEEP_UNITS.get(axis, axis), fontsize=8)
        if ylabel:
            ax.set_ylabel(ylabel[0], fontsize=7)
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
                axes[1].plot(
                    centres,
                    [np.nan if v is None else v for v in vals],
                    style,
                    color=f"C{i}",
                    label=f"{'measured' if key.startswith('uv') else 'h tan(theta)'} ({tag})",
                )
    axes[0].set(
        title="image RMSE by view angle",
        xlabel="angle between view ray and coarse normal (deg)",
        ylabel="RMSE (display units, 0-1)",
    )
    axes[1].set(
        title="uv shift between paths (median)",
        xlabel="angle between view ray and coarse normal (deg)",
        ylabel="uv shift (texels)",
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # without the grazing metric there is nothing to label
            ax.legend(fontsize=6)
    return _png(fig)


def attribution_plot(records: list[dict]) -> bytes | None:
    """Stacked bars: the share of the squared error (left) and of FLIP (right) each mask explains.

    Records below noise (:func:`~reliefkit.compare._verdict.below_noise`: no pixel differs by
    one 8-bit display level) get no bar, their shares being rounding noise; None when
    every record is below noise.
    """
    records = [r for r in records if not below_noise(r)]
    if not records:
        return None
    fig, axes = _figure(2, cols=2, size=(5.0, 3.4))
    labels = [point_label(r["params"]["sweep"]) or "this comparison" for r in records]
    x = np.arange(len(records))
    for ax, share in zip(axes, ("mse_share", "flip_share")):
        bottom = np.zeros(len(records))
        for k, name in enumerate(ATTRIBUTION_ORDER):
            vals = np.array([r["metrics"].get("attribution", {}).get(name, {}).get(share, 0.0) for r in records])
            ax.bar(x, vals, bottom=bottom, color=MASK_COLOURS.get(name, (0.6, 0.6, 0.6)), label=name)
            bottom += vals
        tilted = len(records) > 1
        ax.set_xticks(x, labels, rotation=30 if tilted else 0, ha="right" if tilted else "center", fontsize=7)
        what = "squared error" if share == "mse_share" else "FLIP"
        ax.set(
            title=f"share of the {what} each error explains",
            ylim=(0, 100),
            ylabel=f"% of the total {what}",
            xlabel="sweep point",
        )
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
    unit = describe_key(env.metric)[0]
    fig.colorbar(mesh, ax=ax, label=f"{env.metric} ({unit})" if unit else env.metric)
    valid = np.asarray(env.valid, bool)
    yy, xx = np.meshgrid(y, x, indexing="ij")
    ax.scatter(
        xx[valid],
        yy[valid],
        marker="o",
        facecolors="none",
        edgecolors="white",
        s=30,
        label=f"bump valid ({env.metric} <= {env.threshold:g})",
    )
    ax.scatter(xx[~valid], yy[~valid], marker="x", color="red", s=20, label="bump invalid")
    if values.shape[0] > 1 and values.shape[1] > 1 and np.isfinite(values).all():
        ax.contour(x, y, values, levels=[env.threshold], colors="white", linewidths=1.5)
    ax.set(
        xlabel="relief height / wavelength (ratio of lengths, no unit)",
        ylabel=SWEEP_UNITS.get(env.angle_name, f"{env.angle_name} (deg)"),
        title="validity envelope of bump mapping",
    )
    amplitudes = np.asarray(getattr(env, "amplitudes", ()) or (), float)
    if amplitudes.size == x.size and x.size > 1 and x[-1] > 0 and np.all(np.diff(x) > 0):
        # the amplitudes are proportional to the ratio: a second scale reads them off in mesh units
        per = amplitudes[-1] / x[-1]
        top = ax.secondary_xaxis("top", functions=(lambda r: r * per, lambda a: a / per))
        top.set_xlabel("amplitude (mesh units per unit of height)")
    ax.legend(fontsize=7, loc="upper left")
    return _png(fig)
