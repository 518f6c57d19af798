"""The report's words: the verdict paragraph, the five error panels' texts and the metric table's units.

Everything here reads a ``metrics.json`` document (docs/metrics.md, "metrics.json") and
nothing else, so a report written again from that file says the same. The numbers and
their units follow docs/metrics.md; the five errors of bump mapping are numbered as there:
1 grazing-angle distortion, 2 silhouette, 3 cast shadow, 4 self-shadowing, 5 light-averted
normals and the shadow terminator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._budget import default_budget

__all__ = [
    "ERRORS",
    "ErrorFinding",
    "NOISE_LEVEL",
    "below_noise",
    "budget_sentence",
    "describe_key",
    "error_findings",
    "fmt",
    "key_group",
    "main_index",
    "METRIC_GROUPS",
    "verdict",
    "verdict_parts",
]

#: A comparison is *below noise* when no pixel of the two display-encoded images differs by
#: this much (one 8-bit display level, ``image.max_abs_error`` < 1/255): both renders would
#: save to the same 8-bit PNG, so there is no error to attribute and the shares would be
#: rounding noise. The report then draws no attribution bar for it.
NOISE_LEVEL = 1.0 / 255.0

#: The five errors of bump mapping, in docs/metrics.md's numbering: (mask name, title).
ERRORS = (
    ("grazing", "1 · Grazing-angle distortion"),
    ("silhouette", "2 · Silhouette"),
    ("cast_shadow", "3 · Cast shadow"),
    ("self_shadow", "4 · Self-shadowing"),
    ("averted", "5 · Light-averted normals, terminator"),
)

#: Rows of the metric table: (title, docs/metrics.md section, metric groups), in this order;
#: a group no entry names goes to the last, "other metrics".
METRIC_GROUPS = (
    ("1 · Grazing-angle distortion", "grazing", ("grazing",)),
    ("2 · Silhouette", "silhouette", ("silhouette",)),
    ("3 · Cast shadow", "cast_shadow", ("cast_shadow",)),
    ("4 · Self-shadowing", "self_shadow", ("self_shadow",)),
    ("5 · Light-averted normals and the terminator", "averted, terminator", ("averted", "terminator", "bump_shadows")),
    ("Whole image", "image", ("image",)),
    ("Attribution of the error to the five masks", "attribution", ("attribution",)),
)

_FRACTION = "fraction (0–1)"
_LIGHT = "fraction of the true object's light"
_DISPLAY = "display units (0–1)"

#: Unit and one-line definition of each scalar key (docs/metrics.md has the full ones).
_DEFINITIONS: dict[str, tuple[str, str]] = {
    "silhouette.pixels": ("px", "pixels the object covers in one path only"),
    "silhouette.one_minus_iou": (_FRACTION, "those pixels / the pixels either path covers (1 − IoU)"),
    "silhouette.contour_mean_px": ("px", "mean distance between the two outlines, both ways"),
    "silhouette.contour_hausdorff_px": ("px", "largest distance between the two outlines (Hausdorff)"),
    "silhouette.below_resolution": ("true/false", "the outlines differ by less than 1 px everywhere"),
    "silhouette.contour_off_percent": ("%", "share of the outlines' length more than 1 px from the other outline"),
    "cast_shadow.contour_off_percent": ("%", "share of the shadow borders' length more than 1 px from the other"),
    "silhouette.share": (_FRACTION, "silhouette pixels / all pixels of the image"),
    "silhouette.area_bump_px": ("px", "size: the bump path's object pixels"),
    "silhouette.area_disp_px": ("px", "size: the displacement path's object pixels"),
    "cast_shadow.pixels": ("px", "ground pixels (seen in both) shadowed in one path only"),
    "cast_shadow.one_minus_iou": (_FRACTION, "those pixels / the pixels either shadow covers (1 − IoU)"),
    "cast_shadow.area_error_percent": ("%", "those pixels / the true shadow's area"),
    "cast_shadow.below_resolution": ("true/false", "the shadow borders differ by less than 1 px everywhere"),
    "cast_shadow.contour_mean_px": ("px", "mean distance between the two shadow borders, both ways"),
    "cast_shadow.contour_hausdorff_px": ("px", "largest distance between the two shadow borders"),
    "cast_shadow.border_roughness": ("ratio", "roughness of the true border / of the bump path's (1 = alike)"),
    "cast_shadow.roughness_excess": ("ratio", "border_roughness − 1"),
    "cast_shadow.roughness_bump": ("ratio", "the bump shadow border's length / its 2-px-smoothed length"),
    "cast_shadow.roughness_disp": ("ratio", "the true shadow border's length / its 2-px-smoothed length"),
    "cast_shadow.area_bump_px": ("px", "size: the bump path's shadow on the ground"),
    "cast_shadow.area_disp_px": ("px", "size: the true shadow on the ground"),
    "cast_shadow.perimeter_bump_px": ("px", "size: length of the bump shadow's border"),
    "cast_shadow.perimeter_disp_px": ("px", "size: length of the true shadow's border"),
    "cast_shadow.available": ("true/false", "some ground is seen in both renders"),
    "self_shadow.pixels": ("px", "pixels the true relief shadows (facing the light) that the bump path lights"),
    "self_shadow.rate": (_FRACTION, "those pixels / the bump path's lit object pixels"),
    "self_shadow.radiance_rmse": (_DISPLAY, "RMSE of the two images on those pixels"),
    "self_shadow.luminance_excess": ("linear luminance", "mean of Y_B − Y_D on those pixels"),
    "self_shadow.energy_share": (_LIGHT, "light the bump path adds there / all light of the true object"),
    "averted.pixels": ("px", "bump normal faces the light, coarse or true normal faces away"),
    "averted.rate": (_FRACTION, "those pixels / the bump path's pixels facing the light"),
    "averted.coarse_pixels": ("px", "bump normal faces the light, coarse normal faces away"),
    "averted.coarse_rate": (_FRACTION, "coarse_pixels / the bump path's pixels facing the light"),
    "averted.coarse_lit_pixels": ("px", "of coarse_pixels, those whose shadow ray reaches the light"),
    "averted.true_pixels": ("px", "bump normal faces the light, the true surface faces away"),
    "averted.true_rate": (_FRACTION, "true_pixels / the bump path's pixels facing the light"),
    "averted.max_beyond_terminator_deg": ("deg", "largest angle past the coarse terminator of such a pixel"),
    "averted.leaked_energy": (_LIGHT, "light wrongly received on those pixels"),
    "averted.missed_pixels": ("px", "pixels the true surface lights that the bump path leaves dark"),
    "averted.missed_energy": (_LIGHT, "light the bump path misses on those pixels"),
    "averted.leaked_energy_unfixed": (_LIGHT, "leaked_energy without the terminator fix"),
    "averted.fix_removed_share": (_FRACTION, "share of the leaked light the terminator fix removes"),
    "terminator.available": ("true/false", "a coarse terminator is in view"),
    "terminator.band_pixels": ("px", "size: pixels of the band around the coarse terminator"),
    "terminator.band_width_px": ("px", "size: half-width of that band"),
    "terminator.step_bump": ("linear luminance", "mean luminance step across the coarse terminator, bump path"),
    "terminator.step_disp": ("linear luminance", "the same step in the displacement path"),
    "terminator.step_fixed": ("linear luminance", "the step with the terminator fix"),
    "terminator.ratio_step": ("ratio", "step_bump / step_disp (1 = as soft as the truth)"),
    "terminator.ratio_step_fixed": ("ratio", "step_fixed / step_disp"),
    "terminator.fix_reduction_step": (_FRACTION, "1 − step_fixed / step_bump"),
}
for _path in ("bump", "disp", "fixed"):
    _who = {"bump": "bump path", "disp": "displacement path", "fixed": "bump path with the fix"}[_path]
    _DEFINITIONS[f"terminator.jump_max_{_path}"] = ("luminance / px", f"largest luminance gradient in the band, {_who}")
    _DEFINITIONS[f"terminator.jump_p95_{_path}"] = ("luminance / px", f"95th percentile of that gradient, {_who}")
for _stat in ("max", "p95"):
    _DEFINITIONS[f"terminator.ratio_{_stat}"] = ("ratio", f"jump_{_stat}_bump / jump_{_stat}_disp")
    _DEFINITIONS[f"terminator.ratio_{_stat}_fixed"] = ("ratio", f"jump_{_stat}_fixed / jump_{_stat}_disp")
    _DEFINITIONS[f"terminator.fix_reduction_{_stat}"] = (_FRACTION, f"1 − jump_{_stat}_fixed / jump_{_stat}_bump")
_DEFINITIONS.update(
    {
        "image.rmse": (_DISPLAY, "root mean squared difference over the pixels either render covers"),
        "image.psnr_db": ("dB", "quality: 10 log10(1 / MSE); higher is better, none for identical images"),
        "image.ssim": ("quality (0–1)", "mean structural similarity; 1 for identical images"),
        "image.dssim": (_FRACTION, "(1 − SSIM) / 2"),
        "image.flip_mean": ("FLIP (0–1)", "mean NVIDIA FLIP difference over the pixels either render covers"),
        "image.flip_mean_image": ("FLIP (0–1)", "FLIP's own mean over the whole image"),
        "image.flip_object": ("FLIP (0–1)", "mean FLIP on the object and its cast shadow"),
        "image.rmse_object": (_DISPLAY, "RMSE on the object and its cast shadow"),
        "image.max_abs_error": (_DISPLAY, "largest difference of any pixel and channel"),
        "image.region_pixels": ("px", "size: pixels either render covers"),
        "image.object_pixels": ("px", "size: pixels of the object and its cast shadow, either render"),
        "grazing.curve_area_rmse": (_DISPLAY, "RMSE by view angle, averaged over the angle bins"),
        "grazing.uv_shift_mean_texels": ("texels", "mean of |uv_B − uv_D|: how far the texture slides"),
        "grazing.uv_shift_median_texels": ("texels", "median of |uv_B − uv_D|"),
        "grazing.uv_shift_p95_texels": ("texels", "95th percentile of |uv_B − uv_D|"),
        "grazing.parallax_mean_texels": ("texels", "mean of the parallax prediction |h| tan θ"),
        "grazing.parallax_median_texels": ("texels", "median of the parallax prediction |h| tan θ"),
        "grazing.parallax_ratio": ("ratio", "median uv shift / median prediction (1 = the classic parallax)"),
        "attribution.total_squared_error": ("display units²", "sum of the squared error (RGB mean) over the region"),
        "attribution.total_flip": ("FLIP × px", "sum of the FLIP map over the region"),
    }
)

_ATTRIBUTED = {
    "pixels": ("px", "pixels attributed to {mask}"),
    "mse_share": ("%", "share of the squared error on those pixels"),
    "flip_share": ("%", "share of FLIP on those pixels"),
}

# the bump path's shadow policies (docs/metrics.md, "averted"), for the verdict and the table
_POLICIES = {
    "coarse": "with shadow rays meeting the coarse mesh",
    "none": "with no shadows on the object (a rasteriser without shadow maps)",
    "displaced": "with the displaced mesh as an unseen shadow proxy",
}

_ANGLE_WORDS = {
    "view_angle": "view angle",
    "light_elevation": "light elevation",
    "light_azimuth": "light azimuth",
    "camera_azimuth": "camera azimuth",
}


def describe_key(key: str) -> tuple[str, str]:
    """Unit and one-line definition of a metric table key (``group.key``, ``group.per_light.I.key`` or a
    nested ``group.name.key``); ``("", "")`` for a key of a metric these tables do not know."""
    if key in _DEFINITIONS:
        return _DEFINITIONS[key]
    parts = key.split(".")
    if len(parts) == 4 and parts[1] == "per_light":
        unit, text = describe_key(f"{parts[0]}.{parts[3]}")
        return unit, f"{text} (light {parts[2]})" if text else ""
    if len(parts) == 3 and parts[0] == "attribution" and parts[2] in _ATTRIBUTED:
        unit, text = _ATTRIBUTED[parts[2]]
        return unit, text.format(mask=parts[1].replace("_", " "))
    if len(parts) == 3 and parts[0] == "bump_shadows" and parts[1] in _POLICIES:
        unit, text = describe_key(f"averted.{parts[2]}")
        return unit, f"{text}, {_POLICIES[parts[1]]}" if text else ""
    return "", ""


def key_group(key: str) -> int:
    """Index into :data:`METRIC_GROUPS` of the row of ``key``; ``len(METRIC_GROUPS)`` for other metrics."""
    group = key.split(".", 1)[0]
    return next((i for i, (_, _, names) in enumerate(METRIC_GROUPS) if group in names), len(METRIC_GROUPS))


# -- numbers in words ------------------------------------------------------------


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def fmt(v, sig: int = 2) -> str:
    """``v`` with ``sig`` significant digits and no exponent for everyday sizes ("n/a" for None or NaN).

    >>> fmt(2.5158), fmt(0.008764), fmt(483.2), fmt(0.04), fmt(0)
    ('2.5', '0.0088', '483', '0.04', '0')
    """
    if not _finite(v):
        return "n/a"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 10**sig:
        return f"{v:,.0f}"
    if a < 1e-4:
        return f"{v:.{sig - 1}e}"
    digits = max(sig - 1 - math.floor(math.log10(a)), 0)
    text = f"{v:.{digits}f}"
    # trailing zeros would claim a precision the value was not given with (0.04 is not 0.040)
    return text.rstrip("0").rstrip(".") if "." in text else text


def _pct(fraction, sig: int = 2) -> str:
    """A fraction as a percentage ("3.2%")."""
    return "n/a" if not _finite(fraction) else f"{fmt(100.0 * fraction, sig)}%"


def _get(record: dict, dotted: str):
    v = record.get("metrics", {})
    for p in dotted.split("."):
        v = v.get(p) if isinstance(v, dict) else None
    return v


# -- which record, and is there an error -------------------------------------------


def main_index(records: list[dict]) -> int:
    """The record the report shows in full: the largest amplitude (the last such in grid order), else the last."""
    amps = [r["params"]["settings"].get("amplitude") for r in records]
    known = [a for a in amps if _finite(a)]
    if not known:
        return len(records) - 1
    top = max(known)
    return max(i for i, a in enumerate(amps) if a == top)


def below_noise(record: dict) -> bool:
    """True when no pixel differs by :data:`NOISE_LEVEL` (one 8-bit display level) between the paths.

    Without ``image.max_abs_error`` (the image metric not run) a zero total squared error
    of the attribution decides.
    """
    worst = _get(record, "image.max_abs_error")
    if _finite(worst):
        return worst < NOISE_LEVEL
    total = _get(record, "attribution.total_squared_error")
    return _finite(total) and total == 0


# -- the five errors ----------------------------------------------------------------


@dataclass(frozen=True)
class ErrorFinding:
    """What one error of bump mapping amounts to in one comparison.

    Attributes
    ----------
    name : str
        The mask name (:data:`ERRORS`).
    title : str
    number : str
        Its size with units, for the panel ("up to 2.5 px").
    clause : str
        The same in the verdict's sentence ("the outline is off by up to 2.5 px ...").
    meaning : str
        One sentence of what the error is.
    """

    name: str
    title: str
    number: str
    clause: str
    meaning: str


_MEANING = {
    "grazing": "Bump mapping shades the coarse surface, so the texture does not shift by the real relief's "
    "parallax: seen at a flat angle, features are drawn where the coarse surface is, not where "
    "they stand.",
    "silhouette": "The outline stays the coarse mesh's: bumps never break the silhouette, as the displaced "
    "surface's do.",
    "cast_shadow": "Shadows on the ground are cast by the coarse mesh: their borders stay smooth where the "
    "real relief makes them jagged.",
    "self_shadow": "Bumps do not shadow each other: these pixels are lit by bump mapping but lie in a "
    "neighbouring bump's shadow on the real surface.",
    "averted": "Perturbed normals face the light where the real surface faces away (or the reverse): light "
    "leaks past the terminator, and the coarse shadow then cuts it off in a hard line.",
}


def _grazing(m: dict) -> tuple[str, str] | None:
    g = m.get("grazing")
    if not isinstance(g, dict) or not _finite(g.get("uv_shift_median_texels")):
        return None
    number = (
        f"texture slides {fmt(g['uv_shift_median_texels'])} texels (median; 95th percentile "
        f"{fmt(g.get('uv_shift_p95_texels'))} texels)"
    )
    clause = (
        f"the texture slides by {fmt(g['uv_shift_median_texels'])} texels (median; 95th percentile "
        f"{fmt(g.get('uv_shift_p95_texels'))} texels"
    )
    if _finite(g.get("parallax_ratio")):
        clause += f"; {fmt(g['parallax_ratio'], 3)} × the parallax h tan θ of the real relief"
    clause += ")"
    edges, rmse = g.get("bin_edges_deg") or [], g.get("rmse_by_angle") or []
    bins = [(i, v) for i, v in enumerate(rmse) if _finite(v) and i + 1 < len(edges)]
    if len(bins) > 1:
        (i0, v0), (i1, v1) = bins[0], bins[-1]
        clause += (
            f", and the RMSE grows from {fmt(v0)} face-on ({edges[i0]:g}–{edges[i0 + 1]:g}° from the "
            f"coarse normal) to {fmt(v1)} at {edges[i1]:g}–{edges[i1 + 1]:g}° (display units, 0–1)"
        )
        number += f"; RMSE {fmt(v0)} face-on, {fmt(v1)} at {edges[i1]:g}–{edges[i1 + 1]:g}°"
    return number, clause


def _silhouette(m: dict) -> tuple[str, str] | None:
    s = m.get("silhouette")
    if not isinstance(s, dict) or "pixels" not in s:
        return None
    if s.get("pixels") == 0:
        return "identical outlines (0 px)", "the outline is the same"
    area = f"{_pct(s.get('one_minus_iou'))} of the object's area, {s['pixels']:,} px, changes side"
    if _finite(s.get("contour_off_percent")) and not s.get("below_resolution"):
        area = f"{fmt(s['contour_off_percent'])}% of its length more than 1 px off; {area}"
    if s.get("below_resolution"):
        return (
            f"below resolution (< 1 px); {s['pixels']:,} px differ",
            f"the outline differs by less than a pixel (below resolution; {area})",
        )
    far, mean = fmt(s.get("contour_hausdorff_px")), fmt(s.get("contour_mean_px"))
    return (f"off by up to {far} px (mean {mean} px)", f"the outline is off by up to {far} px (mean {mean} px; {area})")


def _cast_shadow(m: dict) -> tuple[str, str] | None:
    c = m.get("cast_shadow")
    if not isinstance(c, dict) or "pixels" not in c:
        return None
    if c.get("available") is False:
        return "no ground in view", "no ground receives a cast shadow"
    pct = c.get("area_error_percent")
    if not _finite(pct) and _finite(c.get("area_disp_px")) and c["area_disp_px"]:
        pct = 100.0 * c["pixels"] / c["area_disp_px"]
    if not _finite(pct):  # only the bump path has a shadow
        pct = 100.0 if c.get("pixels") else 0.0
    if c.get("below_resolution") or not _finite(c.get("contour_hausdorff_px")):
        border = "its border within a pixel, below resolution"
    else:
        border = f"its border by up to {fmt(c['contour_hausdorff_px'])} px"
    clause = (
        f"the cast shadow's area is off by {fmt(pct)}% ({c['pixels']:,} px of the true shadow's "
        f"{c.get('area_disp_px', 0):,} px; {border})"
    )
    return f"area off by {fmt(pct)}% ({c['pixels']:,} px)", clause


def _self_shadow(m: dict) -> tuple[str, str] | None:
    s = m.get("self_shadow")
    if not isinstance(s, dict) or not _finite(s.get("rate")):
        return None
    return (
        f"{_pct(s['rate'])} of lit pixels ({s.get('pixels', 0):,} px)",
        f"{_pct(s['rate'])} of the lit pixels ({s.get('pixels', 0):,} px) should be self-shadowed",
    )


def _averted(m: dict) -> tuple[str, str] | None:
    a = m.get("averted")
    if not isinstance(a, dict) or not _finite(a.get("rate")):
        return None
    number = (
        f"{_pct(a['rate'])} of lit pixels; light leaked {_pct(a.get('leaked_energy'))}, "
        f"missed {_pct(a.get('missed_energy'))}"
    )
    clause = (
        f"{_pct(a['rate'])} of the lit pixels ({a.get('pixels', 0):,} px) face away from the light on the "
        f"real or the coarse surface: {_pct(a.get('leaked_energy'))} of the true object's light leaks in "
        f"there, and {_pct(a.get('missed_energy'))} is missed where the real surface is lit"
    )
    t = m.get("terminator")
    if isinstance(t, dict) and t.get("available") and _finite(t.get("ratio_step")):
        clause += f"; the luminance step at the shadow terminator is {fmt(t['ratio_step'], 3)} × the true one's"
        number += f"; terminator step {fmt(t['ratio_step'], 3)} × the true one"
    return number, clause


_VERDICT_ORDER = ("silhouette", "cast_shadow", "self_shadow", "averted", "grazing")

_FINDERS = {
    "grazing": _grazing,
    "silhouette": _silhouette,
    "cast_shadow": _cast_shadow,
    "self_shadow": _self_shadow,
    "averted": _averted,
}


def error_findings(record: dict) -> list[ErrorFinding]:
    """The five errors of one record, in :data:`ERRORS` order; those whose metric was not run are left out."""
    out = []
    for name, title in ERRORS:
        found = _FINDERS[name](record.get("metrics", {}))
        if found is not None:
            out.append(ErrorFinding(name=name, title=title, number=found[0], clause=found[1], meaning=_MEANING[name]))
    return out


# -- the verdict -------------------------------------------------------------------


def _amplitude_words(amplitude: float, relief: dict | None, diagonal: float | None) -> str:
    """ "amplitude 0.08 mesh units (2.8% of the mesh's 2.9-unit bounding-box diagonal; relief ...)"."""
    extra = []
    if _finite(diagonal) and diagonal > 0:
        extra.append(f"{_pct(amplitude / diagonal)} of the mesh's bounding-box diagonal of {fmt(diagonal)} mesh units")
    if isinstance(relief, dict) and _finite(relief.get("peak_to_peak")) and amplitude:
        extra.append(f"relief {fmt(amplitude * relief['peak_to_peak'])} mesh units peak to peak")
    return f"amplitude {amplitude:g} mesh units" + (f" ({'; '.join(extra)})" if extra else "")


def _and(words: list[str]) -> str:
    """ "a", "a and b", "a, b and c"."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _budget(doc: dict) -> tuple[str, str, float]:
    """(label, metric, threshold) of the envelope's budget, with or without a worded budget."""
    env = doc.get("envelope") or {}
    settings = doc.get("envelope_settings") or {}
    default = default_budget()  # a document that names no budget had the default one
    metric = env.get("metric") or settings.get("metric") or default.metric
    threshold = env.get("threshold", settings.get("threshold", default.threshold))
    for source in (env.get("budget"), settings.get("budget")):
        if isinstance(source, str) and source:
            return source, metric, threshold
        if isinstance(source, dict) and source.get("label"):
            return source["label"], metric, threshold
    unit = describe_key(metric)[0]
    unit = "" if unit in ("", _FRACTION, "ratio") or unit.startswith("FLIP") else f" {unit}"
    return f"{metric} at most {threshold:g}{unit}", metric, threshold


def _amplitude_limits(valid: list[list], amplitudes: list[float]) -> list[float | None]:
    """Per row, the largest amplitude up to which every cell is valid (None when the first is not)."""
    limits = []
    for row in valid:
        ok = 0
        while ok < len(row) and row[ok]:
            ok += 1
        limits.append(float(amplitudes[ok - 1]) if ok else None)
    return limits


def _limit_words(limit: float | None, amplitudes: list[float], relief, diagonal) -> str:
    """How far a budget holds, to follow "bump mapping stays within your budget"."""
    top = max(amplitudes) if amplitudes else None
    if limit is None:
        return f"not even at the smallest swept amplitude ({min(amplitudes):g} mesh units)"
    above = [a for a in amplitudes if a > limit]
    over = f"; over from amplitude {min(above):g} mesh units on" if above else ""
    if limit == 0:
        return f"only without relief (amplitude 0{over})"
    if top is not None and limit >= top:
        return f"at every swept amplitude, up to at least {_amplitude_words(limit, relief, diagonal)}"
    return f"up to {_amplitude_words(limit, relief, diagonal)}{over.replace('; over', ', over')}"


def _envelope_amplitudes(doc: dict, env: dict) -> list[float]:
    if env.get("amplitudes"):
        return [float(a) for a in env["amplitudes"]]
    swept = next((a["values"] for a in doc.get("sweep", ()) if a.get("name") == "amplitude"), None)
    if swept:
        return sorted(float(a) for a in swept)
    relief = doc.get("relief") or {}
    p2p, wl = relief.get("peak_to_peak"), relief.get("wavelength")
    if _finite(p2p) and p2p > 0 and _finite(wl):
        return [r * wl / p2p for r in env.get("ratio", ())]
    return [float(i) for i in range(len(env.get("ratio", ())))]


def budget_sentence(doc: dict, record: dict, *, diagonal: float | None = None) -> str:
    """Up to which amplitude bump mapping stays within the envelope's budget, in words.

    Reads the validity envelope (``doc["envelope"]``: a row per angle, with or without
    ``budget`` and ``max_valid_amplitude``); without one, an amplitude-only sweep's
    records at this view and light; for one comparison, whether it is within budget.
    """
    label, metric, threshold = _budget(doc)
    relief = doc.get("relief")
    env = doc.get("envelope")
    if env and env.get("valid"):
        amps = _envelope_amplitudes(doc, env)
        limits = env.get("max_valid_amplitude")
        if not limits or len(limits) != len(env["valid"]):
            limits = _amplitude_limits(env["valid"], amps)
        angle = _ANGLE_WORDS.get(env.get("angle_name"), str(env.get("angle_name", "angle")).replace("_", " "))
        by_limit: dict = {}
        for a, lim in zip(env.get("angles", ()), limits):
            by_limit.setdefault(lim, []).append(a)
        parts = []
        for lim, angles in by_limit.items():
            at = _and([f"{a:g}°" for a in angles])
            parts.append(f"{_limit_words(lim, amps, relief, diagonal)} at {angle}{'s' if len(angles) > 1 else ''} {at}")
        other = "light" if env.get("angle_name") in ("view_angle", "camera_azimuth") else "view"
        where = (
            f", in the worst case over {_and([x.replace('_', ' ') for x in env['reduced_over']])}"
            if env.get("reduced_over")
            else f", at this {other}"
        )
        return f"Bump mapping stays within your budget ({label}) {'; '.join(parts)}{where}."
    from ._sweep import metric_value

    records = doc.get("records", [])
    swept = [a["name"] for a in doc.get("sweep", ())]
    if swept == ["amplitude"] and len(records) > 1:
        rs = sorted(records, key=lambda r: r["params"]["sweep"]["amplitude"])
        amps = [r["params"]["sweep"]["amplitude"] for r in rs]
        vals = [metric_value(r, metric) for r in rs]
        limit = _amplitude_limits([[v is not None and v <= threshold for v in vals]], amps)[0]
        return (
            f"Bump mapping stays within your budget ({label}) {_limit_words(limit, amps, relief, diagonal)} "
            "at this view and light."
        )
    value = metric_value(record, metric)
    if value is None:
        return f"Your budget ({label}) cannot be judged: {metric} was not measured."
    within = "within" if value <= threshold else "over"
    hint = ""
    if not swept and _finite(record["params"]["settings"].get("amplitude")):
        top = record["params"]["settings"]["amplitude"]
        hint = f"; sweep the amplitude (--sweep amplitude=0:{2 * top:g}:5) to find up to which amplitude it holds"
    return f"Here bump mapping is {within} your budget ({label}: {metric} = {fmt(value, 3)}){hint}."


def _shadow_policies(record: dict) -> str:
    b = record.get("metrics", {}).get("bump_shadows")
    if not isinstance(b, dict):
        return ""
    parts = []
    used = b.get("used")
    for policy, words in _POLICIES.items():
        p = b.get(policy)
        if isinstance(p, dict):
            tag = " (used here)" if policy == used else ""
            parts.append(f"{_pct(p.get('leaked_energy'))} / {_pct(p.get('missed_energy'))} {words}{tag}")
    return (
        ("Light bump mapping receives too much / misses, as a share of the true object's: " + "; ".join(parts) + ".")
        if parts
        else ""
    )


def verdict(doc: dict, *, diagonal: float | None = None) -> str:
    """:func:`verdict_parts` as one paragraph of plain text."""
    return " ".join(x for x in verdict_parts(doc, diagonal=diagonal) if x)


def verdict_parts(doc: dict, *, diagonal: float | None = None) -> tuple[str, str, str]:
    """The report's first paragraph: where and by how much bump mapping lies, and up to what amplitude
    it stays within budget, with units.

    Parameters
    ----------
    doc : dict
        A ``metrics.json`` document.
    diagonal : float, optional
        The bounding-box diagonal of LOW, mesh units (the amplitude is also given as a share of it).

    Returns
    -------
    tuple of str
        The sentences of one paragraph about the record the report shows in full
        (:func:`main_index`: one comparison, or a sweep's largest amplitude): what each
        error amounts to, the light leaked and missed under each shadow policy of the bump
        path ('' unless measured: one comparison), and the budget (:func:`budget_sentence`).
    """
    records = doc["records"]
    record = records[main_index(records)]
    s = record["params"]["settings"]
    amplitude = s.get("amplitude")
    inputs = doc.get("inputs") or {}
    if _finite(amplitude):
        what = f"At {_amplitude_words(amplitude, doc.get('relief'), diagonal)}"
    elif inputs.get("normal_map") and inputs.get("high"):
        what = "For the normal map against the given displaced mesh"
    else:
        what = "For this comparison"
    seen = [
        f"seen at a view angle of {s['view_angle']:g}° (from the up axis)" if _finite(s.get("view_angle")) else "",
        f"lit from {s['light_elevation']:g}° above the horizon" if _finite(s.get("light_elevation")) else "",
    ]
    view = ", ".join([what, " and ".join(x for x in seen if x)]) if any(seen) else what
    if below_noise(record):
        body = f"{view}, bump mapping and displacement agree: no pixel differs by one 8-bit display level (1/255)."
    else:
        # the order of the question a reader asks: outline and shadows first, shading last
        found = {f.name: f.clause for f in error_findings(record)}
        clauses = [found[n] for n in _VERDICT_ORDER if n in found]
        flip_key = "flip_object" if _finite(_get(record, "image.flip_object")) else "flip_mean"
        flip = _get(record, f"image.{flip_key}")
        if _finite(flip):
            where = "on the object and its shadow" if flip_key == "flip_object" else "over the image"
            clauses.append(f"the mean FLIP difference {where} is {fmt(flip)} (0 = identical, 1 = opposite)")
        body = f"{view}: " + "; ".join(clauses) + "." if clauses else f"{view}."
    return body, _shadow_policies(record), budget_sentence(doc, record, diagonal=diagonal)
