"""``compare_files``: paths in; ``report.html``, ``metrics.json`` and PNGs out (CLI and batch).

Layout of the output folder (docs/metrics.md, "Pictures"): ``report.html``
(self-contained: every image is inlined as base64 and also written beside it),
``metrics.json`` (docs/metrics.md, "metrics.json"), per sweep point ``pNN_bump.png``,
``pNN_disp.png``, ``pNN_diff.png``, ``pNN_flip.png``, ``pNN_masks.png``, for the
comparison shown in full ``zoom_<error>.png`` (the five error panels), and the plots
``sweep_<axis>.png``, ``angles.png``, ``attribution.png`` (not when every comparison is
below noise), ``envelope.png``. The report's text is :mod:`reliefkit.compare._verdict`'s. Every file
is written atomically, and only after all comparisons succeeded: all the report's files are
renamed into place together (``reliefkit._atomic.atomic_paths``), so an interrupted run leaves
the previous report whole. The folder is created and checked before any work; files an earlier
compare wrote there (as its metrics.json lists them) that this run does not are removed with
those renames (:func:`_previous_outputs`), nothing else; an input in that folder under one of
these names is refused.
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from .._outputs import check_output_folder
from .._atomic import atomic_paths
from .._progress import ProgressCallback
from ..errors import InputError
from ._compare import _mesh, compare_sweep, json_safe, texel_length
from ._settings import CompareSettings
from ._pictures import (
    MASK_COLOURS,
    angle_plot,
    attribution_plot,
    comparison_pictures,
    envelope_plot,
    error_zooms,
    sweep_plot,
)
from ._sweep import (
    Budget,
    SweepAxis,
    check_swept_settings,
    check_sweep_size,
    height_wavelength,
    parse_sweep,
    point_label,
    resolve_budget,
    validity_envelope,
)
from ._verdict import (
    METRIC_GROUPS,
    NOISE_LEVEL,
    below_noise,
    describe_key,
    error_findings,
    key_group,
    main_index,
    verdict_parts,
)

__all__ = ["compare_files", "METRICS_SCHEMA_VERSION", "write_report"]

#: ``schema`` of metrics.json; bumped when a documented key changes meaning (2: ``seconds`` became
#: ``timings``, as in every stage's summary).
METRICS_SCHEMA_VERSION = "reliefkit.compare/2"

_PICTURES = (
    ("bump", "bump path"),
    ("disp", "displacement path"),
    ("diff", "|B - D|"),
    ("flip", "FLIP"),
    ("masks", "error masks"),
)


def _path_or_none(p) -> str | None:
    return None if p is None else os.fspath(p)


def compare_files(
    low: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    height: str | os.PathLike | None = None,
    normal_map: str | os.PathLike | None = None,
    high: str | os.PathLike | None = None,
    scene: str | os.PathLike | None = None,
    settings: CompareSettings | None = None,
    sweep: tuple[str | SweepAxis, ...] = (),
    budget: str | None = None,
    envelope_metric: str | None = None,
    envelope_threshold: float | None = None,
    metrics: list[str] | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Compare the bump path and the displacement path of files and write the report.

    Parameters
    ----------
    low : path
        Coarse mesh with UVs (the bump path).
    outdir : path
        Output folder (created).
    height, normal_map, high : path, optional
        See :func:`reliefkit.compare.compare`.
    scene : path, optional
        Scene template (TOML/JSON, ``reliefkit.render.load_scene``).
    settings : CompareSettings, optional
        Every option of the comparisons (default ``CompareSettings()``), as
        :func:`reliefkit.compare.compare` takes them.
    sweep : sequence of str or SweepAxis
        E.g. ``("amplitude=0:0.05:11", "view_angle=0:80:5")``.
    budget : str, optional
        The validity envelope's error budget in words: ``outline=1px``,
        ``shadow=5%``, ``self-shadow=2%`` or ``flip=0.05``
        (:func:`reliefkit.compare.parse_budget`; default
        :data:`reliefkit.compare.DEFAULT_BUDGET`).
    envelope_metric, envelope_threshold :
        Instead of ``budget``: any error (``"group.key"``) and its bound.
    metrics : list of str, optional
        Registered metric names (default: all).
    progress : callable, optional

    Returns
    -------
    dict
        The content of ``metrics.json`` (docs/metrics.md): inputs, sweep, the
        envelope and its budget, one record per comparison (its settings, metrics
        and timings), outputs, ``timings``.

    Raises
    ------
    InputError
        Bad input (before anything is written).
    """
    t0 = time.perf_counter()
    settings = CompareSettings() if settings is None else settings
    check_output_folder(outdir, low, height, normal_map, high, scene)
    axes = tuple(a if isinstance(a, SweepAxis) else parse_sweep(a) for a in sweep)
    check_sweep_size(axes, terminator_fix=settings.terminator_fix)
    check_swept_settings(axes, settings.amplitude)
    chosen = resolve_budget(budget, envelope_metric, envelope_threshold, metrics=metrics)
    out = Path(outdir)
    previous = _previous_outputs(out)
    _check_inputs_not_replaced(out, previous, low=low, height=height, normal_map=normal_map, high=high, scene=scene)
    created = _make_output_folder(out)
    try:
        doc = _compare_and_write(
            low,
            out,
            height=height,
            normal_map=normal_map,
            high=high,
            scene=scene,
            axes=axes,
            budget=chosen,
            metrics=metrics,
            progress=progress,
            t0=t0,
            settings=settings,
            previous=previous,
        )
    except BaseException:
        for folder in reversed(created):  # a failed run leaves no folder it made
            try:
                folder.rmdir()
            except OSError:
                pass
        raise
    return doc


# names of the files compare writes (the module docstring's layout)
_OUTPUT_NAME = re.compile(
    r"(report\.html|metrics\.json|p\d{2,}_(bump|disp|diff|flip|masks)\.png|"
    r"zoom_(grazing|silhouette|cast_shadow|self_shadow|averted)\.png|"
    r"sweep_[a-z_]+\.png|angles\.png|attribution\.png|envelope\.png)"
)


def _previous_outputs(out: Path) -> set[str]:
    """Files of an earlier ``relief compare`` in ``out``: those its metrics.json lists, plus compare's own names.

    Nothing is taken from a folder without a compare metrics.json, and only plain
    files directly in ``out`` are, so no other file is ever removed.
    """
    try:
        doc = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # RecursionError: a file nested thousands deep is not ours
        return set()
    if not isinstance(doc, dict) or not str(doc.get("schema", "")).startswith("reliefkit.compare/"):
        return set()
    listed = {
        n for n in doc.get("outputs", ()) if isinstance(n, str) and Path(n).name == n and _OUTPUT_NAME.fullmatch(n)
    }
    # only what that run said it wrote: a file of the user's that merely looks like ours (p07_bump.png) stays
    return {n for n in listed if (out / n).is_file() and not (out / n).is_symlink()}


def _check_inputs_not_replaced(out: Path, previous: set[str], **inputs) -> None:
    """Refuse an input lying in the report folder under a name this run writes or removes.

    Inputs are never overwritten (docs/metrics.md, "Pictures": no other file is touched): a height map saved as
    ``report/p00_bump.png`` would be replaced by a render, one listed by the
    previous report's metrics.json would be removed as stale.
    """
    folder = out.resolve() if out.exists() else None
    if folder is None:
        return
    for key, value in inputs.items():
        if not isinstance(value, (str, os.PathLike)):
            continue
        path = Path(value).resolve()
        if path.parent == folder and (_OUTPUT_NAME.fullmatch(path.name) or path.name in previous):
            raise InputError(
                f"the {key} input {value} lies in the report folder {out} under a name the report "
                "writes or replaces: move it out of that folder, or give another -o"
            )


def _make_output_folder(out: Path) -> list[Path]:
    """Create ``out`` (and missing parents) and check it can be written, before any work.

    Returns
    -------
    list of Path
        The folders created, outermost first (removed again if the run fails).

    Raises
    ------
    InputError
        The folder cannot be created (a parent is a file, a read-only or virtual
        file system) or written.
    """
    missing = [p for p in (out, *out.parents) if not p.exists()][::-1]
    created: list[Path] = []
    try:
        for folder in missing:
            folder.mkdir()
            created.append(folder)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        for folder in reversed(created):
            folder.rmdir()
        reason = exc.strerror or type(exc).__name__
        raise InputError(
            f"cannot write the report folder {out}: {reason} ({exc.filename or out}); "
            "choose a folder you can write (-o DIR)"
        ) from None
    return created


def _compare_and_write(
    low,
    out: Path,
    *,
    height,
    normal_map,
    high,
    scene,
    axes,
    budget: Budget,
    metrics,
    progress,
    t0: float,
    settings: CompareSettings,
    previous: set[str] = frozenset(),
) -> dict:
    """Run the comparisons and write every file of the report; return the metrics.json content.

    ``previous``: the files of an earlier report in ``out``; those this one does
    not rewrite are removed when its files are renamed into place.
    """
    mesh = _mesh(low, "LOW mesh")  # loaded once: the comparisons and the texel length read it
    results = compare_sweep(
        mesh,
        height,
        sweep=axes,
        normal_map=normal_map,
        high=high,
        scene=scene,
        settings=settings,
        metrics=metrics,
        progress=progress,
    )
    records = [r.to_dict() for r in results]
    inputs = {
        "low": _path_or_none(low),
        "height": _path_or_none(height),
        "normal_map": _path_or_none(normal_map),
        "high": _path_or_none(high),
        "scene": _path_or_none(scene),
    }
    relief, envelope = None, None
    ctx0 = results[0].context
    if ctx0.height is not None:
        tl = texel_length(mesh, ctx0.height.shape[:2])
        wl = height_wavelength(ctx0.height, mesh_units_per_texel=tl)
        p2p = float(ctx0.height.max() - ctx0.height.min())
        relief = {"peak_to_peak": p2p, "wavelength": wl, "texel_length": tl}
        envelope = validity_envelope(records, peak_to_peak=p2p, wavelength=wl, budget=budget)
    files: dict[str, bytes] = {}
    for i, r in enumerate(results):
        for key, data in comparison_pictures(r.context).items():
            files[f"p{i:02d}_{key}.png"] = data
    # the five error panels zoom into the comparison the report shows in full
    for key, data in error_zooms(results[main_index(records)].context).items():
        files[f"zoom_{key}.png"] = data
    if len(results) > 1:
        for a in axes:
            files[f"sweep_{a.name}.png"] = sweep_plot(records, a.name)
    files["angles.png"] = angle_plot(records)
    bars = attribution_plot(records)
    if bars is not None:  # None: every comparison is below noise, with no error to attribute
        files["attribution.png"] = bars
    if envelope is not None:
        files["envelope.png"] = envelope_plot(envelope)
    doc = {
        "schema": METRICS_SCHEMA_VERSION,
        "inputs": inputs,
        "sweep": [a.to_dict() for a in axes],
        "envelope_settings": {
            "metric": budget.metric,
            "threshold": float(budget.threshold),
            "budget": budget.to_dict(),
        },
        "relief": relief,
        "records": records,
        "envelope": None if envelope is None else envelope.to_dict(),
        "outputs": sorted(["report.html", "metrics.json", *files]),
        "timings": {"total": time.perf_counter() - t0},
    }
    doc = json_safe(doc)
    with atomic_paths() as group:
        for name, data in files.items():
            group.write_bytes(out / name, data)
        group.write_text(out / "metrics.json", json.dumps(doc, indent=1))
        group.write_text(out / "report.html", write_report(doc, files, diagonal=_bbox_diagonal(mesh)))
        for name in sorted(previous - set(doc["outputs"])):
            group.remove(out / name)  # a previous compare's file this run did not rewrite
    return doc


def _bbox_diagonal(mesh) -> float | None:
    """Length of the diagonal of LOW's axis-aligned bounding box, mesh units (None for no vertex)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) if len(v) else None


# -- HTML ---------------------------------------------------------------------------

_CSS = """
body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1400px}
h1{font-size:22px} h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ccc}
h3{font-size:14px;margin:0 0 4px 0}
p.verdict{font-size:15px;line-height:1.5;background:#eef4fb;padding:10px 14px;border-left:5px solid #3a78c2;
max-width:1100px}
p.inputs{font-size:12px;color:#555}
.row{display:flex;flex-wrap:wrap;gap:10px} figure{margin:0;text-align:center;font-size:12px}
figure img.px{width:220px;height:auto;image-rendering:pixelated;border:1px solid #ddd}
figure.panel{width:214px;text-align:left;border:1px solid #ddd;padding:8px;background:#fafafa}
figure.panel img.zoom{width:100%;height:auto;image-rendering:pixelated}
figure.panel .num{font-weight:bold;margin:4px 0} figure.panel .none{color:#777;font-style:italic}
img.plot{max-width:100%;border:1px solid #eee}
table{border-collapse:collapse;font-size:12px} td,th{border:1px solid #ddd;padding:2px 6px;text-align:right}
th{background:#f4f4f4;text-align:left} td.k{text-align:left;font-family:monospace} td.u,td.d{text-align:left}
td.d{color:#555;max-width:360px} tr.group th{text-align:left;background:#e6ecf3;font-size:13px}
tr.group span{font-weight:normal;color:#555;font-size:11px}
.swatch{display:inline-block;width:12px;height:12px;margin:0 4px 0 10px;vertical-align:middle}
.note{background:#f7f7ee;padding:8px;border-left:4px solid #cc4} .cap{font-size:10px;color:#777}
"""


def _img(files: dict[str, bytes], name: str, cls: str, alt: str) -> str:
    data = base64.b64encode(files[name]).decode("ascii")
    return (
        f'<img class="{cls}" alt="{html.escape(alt)}" title="{html.escape(name)}" src="data:image/png;base64,{data}">'
    )


def _fmt(v) -> str:
    if v is None:
        return "&ndash;"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape(str(v))


def _metric_keys(values: dict, prefix: str) -> list[str]:
    """Dotted keys of a metric's scalars; ``per_light`` records as ``prefix.per_light.I.key`` for several lights."""
    keys: list[str] = []
    for k, v in values.items():
        if isinstance(v, (int, float)) or v is None:
            keys.append(f"{prefix}.{k}")
        elif isinstance(v, dict):
            keys.extend(f"{prefix}.{k}.{kk}" for kk, vv in v.items() if isinstance(vv, (int, float)))
        elif k == "per_light" and len(v) > 1:
            # one light: its record repeats the top-level keys, so only several lights get rows
            for i, rec in enumerate(v):
                keys.extend(
                    f"{prefix}.per_light.{i}.{kk}"
                    for kk, vv in rec.items()
                    if kk != "light" and (isinstance(vv, (int, float)) or vv is None)
                )
    return keys


def _lookup(metrics: dict, key: str):
    """The value at a dotted key of ``_metric_keys`` (list items by index), None where it is missing."""
    v = metrics
    for p in key.split("."):
        if isinstance(v, dict):
            v = v.get(p)
        elif isinstance(v, list) and p.isdigit() and int(p) < len(v):
            v = v[int(p)]
        else:
            return None
    return v


def _scalar_rows(records: list[dict]) -> list[tuple[str, list]]:
    keys = [k for group, values in records[0]["metrics"].items() for k in _metric_keys(values, group)]
    return [(key, [_lookup(r["metrics"], key) for r in records]) for key in keys]


def _point_label(r: dict) -> str:
    """The swept values of a record, or "this comparison" for a single one (table columns, sweep points)."""
    return point_label(r["params"]["sweep"]) or "this comparison"


def _where(r: dict) -> str:
    """The settings of a record in words, for headings: amplitude (when it applies), view and light."""
    s = r["params"]["settings"]
    words = [
        f"amplitude {s['amplitude']:g} mesh units" if s.get("amplitude") is not None else "",
        f"view angle {s['view_angle']:g}&deg;" if s.get("view_angle") is not None else "",
        f"light elevation {s['light_elevation']:g}&deg;" if s.get("light_elevation") is not None else "",
        f"light azimuth {s['light_azimuth']:g}&deg;" if s.get("light_azimuth") is not None else "",
    ]
    return ", ".join(w for w in words if w) or "this comparison"


def _verdict_html(doc: dict, diagonal: float | None) -> str:
    """The verdict paragraph, its budget sentence in bold (the answer the reader came for)."""
    body, policies, budget = (html.escape(x) for x in verdict_parts(doc, diagonal=diagonal))
    text = " ".join(x for x in (body, policies, f"<strong>{budget}</strong>") if x)
    return f"<p class='verdict' id='verdict'>{text}</p>"


def _panels(record: dict, files: dict[str, bytes]) -> list[str]:
    """One figure per error of bump mapping: its zoom (where the error is densest), number and meaning."""
    e = html.escape
    parts = ["<div class='row'>"]
    for f in error_findings(record):
        name = f"zoom_{f.name}.png"
        picture = (
            _img(files, name, "zoom", f"{f.title}: bump path and displacement, zoomed")
            + "<div class='cap'>left: bump path; right: displacement, this error in colour</div>"
            if name in files
            else "<p class='none'>No such pixel in this view.</p>"
        )
        parts.append(
            f"<figure class='panel' id='error-{f.name}'><h3>{e(f.title)}</h3>{picture}"
            f"<div class='num'>{e(f.number)}</div><figcaption>{e(f.meaning)}</figcaption></figure>"
        )
    parts.append("</div>")
    return parts


def _metric_table(records: list[dict]) -> list[str]:
    """The metric table: a row per scalar key, grouped by error (:data:`METRIC_GROUPS`), with unit and definition."""
    e = html.escape
    rows = _scalar_rows(records)
    order = sorted(range(len(rows)), key=lambda i: (key_group(rows[i][0]), i))
    titles = [*((t, section) for t, section, _ in METRIC_GROUPS), ("Other metrics", None)]
    width = 3 + len(records)
    parts = [
        "<table id='metrics'><tr><th>metric</th><th>unit</th><th>definition</th>"
        + "".join(f"<th>{e(_point_label(r))}</th>" for r in records)
        + "</tr>"
    ]
    group = None
    for i in order:
        key, vals = rows[i]
        g = key_group(key)
        if g != group:
            group = g
            title, section = titles[g]
            where = "" if section is None else f" <span>docs/metrics.md, section {e(section)}</span>"
            parts.append(f"<tr class='group'><th colspan='{width}' id='metrics-{g}'>{e(title)}{where}</th></tr>")
        unit, definition = describe_key(key)
        parts.append(
            f"<tr><td class='k'>{e(key)}</td><td class='u'>{e(unit)}</td><td class='d'>{e(definition)}</td>"
            + "".join(f"<td>{_fmt(v)}</td>" for v in vals)
            + "</tr>"
        )
    parts.append("</table>")
    return parts


def write_report(doc: dict, files: dict[str, bytes], *, diagonal: float | None = None) -> str:
    """The HTML text of the report for a metrics.json document and its PNGs (inlined).

    Parameters
    ----------
    doc : dict
        The ``metrics.json`` content.
    files : dict of str to bytes
        The PNGs by file name (``zoom_<error>.png`` for the error panels).
    diagonal : float, optional
        LOW's bounding-box diagonal, mesh units: the verdict also gives the amplitude as a share of it.

    Returns
    -------
    str
        The page: first the verdict (:func:`reliefkit.compare._verdict.verdict`), then a panel
        per error of bump mapping, the renders, the plots and the metric table.
    """
    records = doc["records"]
    main = main_index(records)
    shown = records[main]
    if diagonal is None:  # a record that carries LOW's diagonal itself (not written by this version)
        diagonal = shown["params"].get("bbox_diagonal")
    e = html.escape
    s = shown["params"]["settings"]
    scene_note = " from the scene template" if doc["inputs"].get("scene") else ""
    parts = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>reliefkit compare</title>"
        f"<style>{_CSS}</style></head><body>",
        "<h1>Bump mapping vs displacement</h1>",
        _verdict_html(doc, diagonal),
        "<p class='inputs'>Inputs: "
        + ", ".join(f"{k} = <code>{e(str(v))}</code>" for k, v in doc["inputs"].items() if v is not None)
        + f"; renders of {s['width']}x{s['height_px']} px{scene_note}. Bump path (B): the coarse mesh with "
        "bump-mapped normals; displacement path (D, the reference): the mesh really displaced. Each number's "
        "unit and definition: the metric table below (docs/metrics.md has the full ones).</p>",
    ]
    if (
        any(r["params"]["settings"]["amplitude"] == 0 for r in records)
        and len(records) > 1
        and shown["params"]["settings"].get("disp_normals") == "geometric"
    ):
        parts.append(
            "<p>Records at amplitude 0 are the baseline: the same geometry in both paths, but the "
            "displaced mesh's normals come from its finer facets (docs/metrics.md, "
            '"The zero-amplitude baseline").</p>'
        )
    averted = shown["metrics"].get("averted", {})
    if "fix_removed_share" in averted:
        share = averted["fix_removed_share"]
        parts.append(
            "<p class='note'>Shadow-terminator fix (Chiang, Li &amp; Burley 2019) applied to the bump "
            f"path: it removes <b>{_fmt(100 * share if share is not None else None)}%</b> of the light "
            "wrongly received by light-averted bump normals (error 5): leaked light "
            f"{_fmt(averted.get('leaked_energy_unfixed'))} &rarr; {_fmt(averted.get('leaked_energy'))} "
            "of the true object's.</p>"
        )
    parts.append(f"<h2 id='errors'>The five errors of bump mapping at {_where(shown)}</h2>")
    parts.extend(_panels(shown, files))
    parts.append(f"<h2>Renders at {_where(shown)}</h2><div class='row'>")
    for key, title in _PICTURES:
        parts.append(
            f"<figure>{_img(files, f'p{main:02d}_{key}.png', 'px', title)}<figcaption>{title}</figcaption></figure>"
        )
    parts.append(
        "</div><p>Masks: "
        + "".join(
            f"<span class='swatch' style='background:rgb({int(c[0] * 255)},{int(c[1] * 255)},{int(c[2] * 255)})'></span>"
            f"{n.replace('_', ' ')}"
            for n, c in MASK_COLOURS.items()
        )
        + "</p>"
    )
    parts.append("<h2>Where the error comes from</h2>")
    if "attribution.png" in files:
        quiet = [_point_label(r) for r in records if below_noise(r)]
        parts.append(
            "<p>Each pixel's error counted for the first error mask that holds it (silhouette, cast "
            "shadow, self-shadow, light-averted, grazing), the rest as interior shading."
            + (
                f" No bar for {e('; '.join(quiet))}: below noise (no pixel differs by one 8-bit display level, 1/255)."
                if quiet
                else ""
            )
            + "</p>"
            f"<p>{_img(files, 'attribution.png', 'plot', 'attribution of the error')}</p>"
        )
    else:
        parts.append(
            f"<p>Nothing to attribute: in every comparison no pixel differs by one 8-bit display level "
            f"({NOISE_LEVEL:.4f}), below noise.</p>"
        )
    sweeps = sorted(n for n in files if n.startswith("sweep_"))
    if sweeps:
        parts.append("<h2>Every error along the sweep</h2>")
        parts.extend(f"<p>{_img(files, name, 'plot', name)}</p>" for name in sweeps)
    if "angles.png" in files:
        parts.append(
            f"<h2>Error by view angle (error 1)</h2><p>{_img(files, 'angles.png', 'plot', 'error by view angle')}</p>"
        )
    if doc.get("envelope") is not None:
        env = doc["envelope"]
        budget = env.get("budget")
        label = budget.get("label") if isinstance(budget, dict) else budget
        bound = (
            f"{e(label)} ({e(env['metric'])} at most {env['threshold']:g})"
            if label
            else f"{e(env['metric'])} at or below {env['threshold']:g}"
        )
        parts.append(
            f"<h2>Validity envelope</h2><p>Where bump mapping keeps {bound}, over relief height / "
            f"wavelength and {e(env['angle_name'].replace('_', ' '))}"
            + (
                f"; each cell is the worst case (largest value) over {e(', '.join(env['reduced_over']))}"
                if env.get("reduced_over")
                else ""
            )
            + ".</p>"
            f"<p>{_img(files, 'envelope.png', 'plot', 'validity envelope')}</p>"
        )
    parts.append("<h2>Metrics</h2>")
    parts.extend(_metric_table(records))
    if len(records) > 1:
        parts.append("<h2>Every sweep point</h2>")
        for i, r in enumerate(records):
            parts.append(f"<details><summary>{e(_point_label(r))}</summary><div class='row'>")
            for key, title in _PICTURES:
                parts.append(
                    f"<figure>{_img(files, f'p{i:02d}_{key}.png', 'px', title)}"
                    f"<figcaption>{title}</figcaption></figure>"
                )
            parts.append("</div></details>")
    parts.append("</body></html>")
    return "\n".join(parts)
