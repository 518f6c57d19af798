"""compare_files(): report.html, metrics.json and PNGs; the report's verdict, panels, table and plots.

The report in a real browser: test_report_browser.py.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pytest
from _compare_shapes import grid_plane
from skimage.transform import resize

from reliefkit import save_mesh
from reliefkit.compare import METRICS_SCHEMA_VERSION, CompareSettings, compare_files
from reliefkit.errors import InputError
from reliefkit.textures import load_texture, save_texture


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, brick):
    d = tmp_path_factory.mktemp("inputs")
    save_mesh(grid_plane(8), d / "plane.obj")
    save_texture(resize(brick, (64, 64), anti_aliasing=True).astype(np.float32), d / "brick.png", bit_depth=16)
    return d / "plane.obj", d / "brick.png"


@pytest.fixture(scope="module")
def _report_run(tmp_path_factory, inputs):
    """A report over a 2 x 2 sweep with the envelope: its folder, its metrics and the figures of its plots."""
    from reliefkit.compare import _pictures

    low, height = inputs
    out = tmp_path_factory.mktemp("report")
    figures = []
    png = _pictures._png
    with pytest.MonkeyPatch.context() as mp:  # each plot's figure, as drawn into the report's PNGs
        mp.setattr(_pictures, "_png", lambda fig: figures.append(fig) or png(fig))
        doc = compare_files(
            low,
            out,
            height=height,
            sweep=("amplitude=0:0.1:2", "view_angle=30,60"),
            settings=CompareSettings(width=64, height_px=64, level=2, max_edge=None, terminator_fix=True),
            envelope_threshold=0.02,
        )
    return out, doc, figures


@pytest.fixture(scope="module")
def report(_report_run):
    out, doc, _ = _report_run
    return out, doc


def test_compare_files_writes_report_metrics_and_pngs(report):
    out, doc = report
    assert (out / "report.html").stat().st_size > 10_000
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk == doc
    assert doc["schema"] == METRICS_SCHEMA_VERSION
    assert sorted(p.name for p in out.iterdir()) == doc["outputs"]
    # no temporary files left behind by the atomic writes
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    for name in doc["outputs"]:
        if name.endswith(".png"):
            assert load_texture(out / name).height > 0


def test_compare_files_one_record_per_sweep_point_with_all_parameters(report):
    _, doc = report
    assert [r["params"]["sweep"] for r in doc["records"]] == [
        {"amplitude": 0.0, "view_angle": 30.0},
        {"amplitude": 0.0, "view_angle": 60.0},
        {"amplitude": 0.1, "view_angle": 30.0},
        {"amplitude": 0.1, "view_angle": 60.0},
    ]
    rec = doc["records"][-1]
    assert rec["params"]["settings"]["amplitude"] == 0.1
    assert rec["params"]["settings"]["camera_elevation"] == pytest.approx(30.0)
    assert {"camera", "lights", "ground", "bump_path", "disp_path", "texture_shape"} <= set(rec["params"])
    assert set(rec["metrics"]) == {
        "silhouette",
        "cast_shadow",
        "self_shadow",
        "averted",
        "terminator",
        "image",
        "grazing",
        "attribution",
    }
    assert "fix_removed_share" in rec["metrics"]["averted"]
    # the terminator keys are stable: present in every record, with or without a terminator in view
    assert rec["metrics"]["terminator"]["step_fixed"] is not None
    for group in ("cast_shadow", "self_shadow", "averted", "terminator"):
        assert [r["light"] for r in rec["metrics"][group]["per_light"]] == [0]
    assert doc["inputs"]["height"].endswith("brick.png")


def test_compare_files_report_table_has_terminator_jump(report):
    out, _ = report
    text = (out / "report.html").read_text()
    for key in ("terminator.step_bump", "terminator.ratio_step", "terminator.fix_reduction_step"):
        assert f">{key}<" in text
    # one light: its per-light record repeats the top-level keys and gets no rows of its own
    assert "per_light" not in text


def test_compare_files_envelope_over_ratio_and_view_angle(report):
    _, doc = report
    env = doc["envelope"]
    assert env["angle_name"] == "view_angle" and env["angles"] == [30.0, 60.0]
    assert env["ratio"][0] == 0.0 and env["ratio"][1] > 0
    # zero relief is always valid
    assert env["valid"][0][0] and env["valid"][1][0]
    assert doc["relief"]["wavelength"] > 0


def test_compare_files_bad_input_writes_nothing(tmp_path, inputs):
    low, _ = inputs
    out = tmp_path / "out"
    with pytest.raises(InputError, match="no points"):
        compare_files(low, out, height=inputs[1], sweep=("amplitude=0:1:0",))
    with pytest.raises(InputError, match="height map"):
        compare_files(low, out)
    with pytest.raises(InputError, match="does not exist"):
        compare_files(low, out, height=tmp_path / "missing.png")
    assert not out.exists()


def test_report_rows_list_each_light_when_there_are_several():
    from reliefkit.compare._report import _scalar_rows

    def record(pixels):
        per = [{"light": i, "pixels": p, "rate": None} for i, p in enumerate(pixels)]
        return {"metrics": {"self_shadow": {"pixels": pixels[0], "rate": None, "per_light": per}}}

    rows = dict(_scalar_rows([record([3, 7]), record([4])]))
    assert rows["self_shadow.pixels"] == [3, 4]
    assert rows["self_shadow.per_light.1.pixels"] == [7, None]  # the second record has one light
    assert rows["self_shadow.per_light.0.rate"] == [None, None]
    assert not any(k.endswith(".light") for k in rows)


def test_sweep_plot_leaves_keys_without_values_out_of_the_legend(monkeypatch):
    import matplotlib.axes

    from reliefkit.compare import _pictures

    records = [
        {
            "params": {"sweep": {"amplitude": a}},
            "metrics": {"terminator": {"ratio_step": 1.0 + a, "ratio_step_fixed": None}},
        }
        for a in (0.0, 0.04)
    ]
    labels = []
    legend = matplotlib.axes.Axes.legend

    def spy(self, *args, **kwargs):
        labels.append(self.get_legend_handles_labels()[1])
        return legend(self, *args, **kwargs)

    monkeypatch.setattr(
        _pictures, "SWEEP_PLOT_KEYS", (("terminator step", ("terminator.ratio_step", "terminator.ratio_step_fixed")),)
    )
    monkeypatch.setattr(matplotlib.axes.Axes, "legend", spy)
    assert _pictures.sweep_plot(records, "amplitude").startswith(b"\x89PNG")
    assert labels == [["ratio_step"]]


TINY = dict(width=32, height_px=32, level=1, max_edge=None)


def test_compare_files_removes_a_previous_runs_files_only(tmp_path, inputs):
    low, height = inputs
    out = tmp_path / "st"
    first = compare_files(
        low, out, height=height, sweep=("amplitude=0:0.1:3",), metrics=["image"], settings=CompareSettings(**TINY)
    )
    assert {"p02_bump.png", "sweep_amplitude.png"} <= set(first["outputs"])
    (out / "notes.txt").write_text("mine")
    (out / "p01_mine.png").write_bytes(b"mine")
    for looks_like_ours in ("p07_bump.png", "sweep_mine.png", "envelope.png"):  # never written by the first run
        (out / looks_like_ours).write_bytes(b"mine")
    second = compare_files(low, out, height=height, metrics=["image"], settings=CompareSettings(amplitude=0.05, **TINY))
    # the folder holds this run's report and the user's own files, nothing left from the sweep
    mine = ["notes.txt", "p01_mine.png", "p07_bump.png", "sweep_mine.png", "envelope.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted({*second["outputs"], *mine})
    assert all((out / n).read_bytes() == b"mine" for n in mine if n not in second["outputs"])
    assert not (out / "p01_bump.png").exists() and not (out / "sweep_amplitude.png").exists()


def test_compare_files_never_removes_files_without_a_compare_metrics_json(tmp_path, inputs):
    low, height = inputs
    out = tmp_path / "other"
    out.mkdir()
    (out / "p05_bump.png").write_bytes(b"someone else's")
    compare_files(low, out, height=height, metrics=["image"], settings=CompareSettings(**TINY))
    assert (out / "p05_bump.png").read_bytes() == b"someone else's"


def test_compare_files_checks_the_envelope_metric_before_any_work(tmp_path, inputs):
    low, height = inputs
    calls = []
    with pytest.raises(InputError, match=r"unknown metric key 'image.flipmean'.*image\.flip_mean"):
        compare_files(
            low,
            tmp_path / "env",
            height=height,
            envelope_metric="image.flipmean",
            progress=lambda *a: calls.append(a),
            settings=CompareSettings(**TINY),
        )
    assert not calls and not (tmp_path / "env").exists()


@pytest.mark.parametrize("where", ["file", "proc"])
def test_compare_files_unwritable_folder_is_an_input_error(tmp_path, inputs, where):
    low, height = inputs
    calls = []
    out = height / "x" if where == "file" else "/proc/reliefkit-report"
    with pytest.raises(InputError, match="cannot write the report folder"):
        compare_files(low, out, height=height, progress=lambda *a: calls.append(a), settings=CompareSettings(**TINY))
    assert not calls


def _scene(folder, camera: str):
    """A scene template in ``folder`` with ``camera`` (the [camera] table's lines), one light and a plane."""
    save_mesh(grid_plane(2), folder / "plane.obj")
    path = folder / "scene.toml"
    path.write_text(f"[camera]\n{camera}[[lights]]\nelevation = 45\n[[objects]]\nmesh = 'plane.obj'\n")
    return path


def test_compare_files_failed_run_removes_the_folder_it_made(tmp_path, inputs):
    low, height = inputs
    scene = _scene(tmp_path, "eye = [0, 0, 10]\ntarget = [0, 0, 20]\nup = [0, 1, 0]\nwidth = 16\nheight = 16\n")
    with pytest.raises(InputError, match="sees nothing|sees neither"):
        compare_files(
            low, tmp_path / "a" / "b", height=height, scene=scene, settings=CompareSettings(level=1, max_edge=None)
        )
    assert not (tmp_path / "a").exists()


def test_report_header_shows_the_scene_size_and_no_unused_amplitude(tmp_path, inputs):
    low, height = inputs
    scene = _scene(tmp_path, "eye = [0, -3, 3]\ntarget = [0, 0, 0]\nwidth = 40\nheight = 24\n")
    compare_files(
        low,
        tmp_path / "sc",
        height=height,
        scene=scene,
        metrics=["image"],
        settings=CompareSettings(level=1, max_edge=None),
    )
    assert "40x24 px from the scene template" in (tmp_path / "sc" / "report.html").read_text()
    flat = tmp_path / "flat.png"
    save_texture(np.zeros((8, 8, 3), np.float32) + np.array([0.5, 0.5, 1.0], np.float32), flat)
    compare_files(low, tmp_path / "nm", normal_map=flat, high=low, metrics=["image"], settings=CompareSettings(**TINY))
    text = (tmp_path / "nm" / "report.html").read_text()
    said = _verdict_text(text)
    assert said.startswith("For the normal map against the given displaced mesh, seen at a view angle of")
    assert "amplitude" not in said  # none was used, so none is claimed, nor a sweep over it suggested
    assert "amplitude" not in text.split("<h2 id='errors'>")[1].split("</h2>")[0]


@pytest.fixture(scope="module")
def small_sweep_report(tmp_path_factory, inputs) -> Path:
    """The folder of a small two-point sweep report, made once; a test that changes it works on a copy."""
    low, height = inputs
    out = tmp_path_factory.mktemp("small-sweep") / "rep"
    compare_files(
        low, out, height=height, sweep=("amplitude=0:0.1:2",), metrics=["image"], settings=CompareSettings(**TINY)
    )
    return out


@pytest.mark.parametrize("name", ["p00_bump.png", "sweep_height.png"])
def test_compare_files_refuses_an_input_it_would_replace_or_remove(tmp_path, inputs, small_sweep_report, name):
    import shutil

    low, height = inputs
    out = shutil.copytree(small_sweep_report, tmp_path / "rep")
    if name == "sweep_height.png":  # a name the first report listed as its own
        doc = json.loads((out / "metrics.json").read_text())
        doc["outputs"].append(name)
        (out / "metrics.json").write_text(json.dumps(doc))
    moved = out / name
    moved.write_bytes(Path(height).read_bytes())
    before = moved.read_bytes()
    with pytest.raises(InputError, match="lies in the report folder"):
        compare_files(low, out, height=moved, metrics=["image"], settings=CompareSettings(**TINY))
    assert moved.read_bytes() == before


def test_compare_files_reads_a_metrics_json_nested_too_deeply_as_not_its_own(tmp_path, inputs):
    # the folder's metrics.json is the user's file here: json.loads meets the recursion limit on it, which
    # must neither end the run with a traceback nor make its neighbours look like a previous report's
    low, height = inputs
    out = tmp_path / "deep"
    out.mkdir()
    (out / "metrics.json").write_text(
        '{"schema": "reliefkit.compare/1", "outputs": ' + "[" * 100_000 + "]" * 100_000 + "}"
    )
    (out / "p05_bump.png").write_bytes(b"someone else's")
    doc = compare_files(low, out, height=height, metrics=["image"], settings=CompareSettings(**TINY))
    assert (out / "p05_bump.png").read_bytes() == b"someone else's"
    assert json.loads((out / "metrics.json").read_text())["outputs"] == doc["outputs"]


# -- the report's words, panels, table and plots ------------------------------------------


def _verdict_text(page: str) -> str:
    """The verdict paragraph of a report page, as plain text."""
    m = re.search(r"<p class='verdict' id='verdict'>(.*?)</p>", page, re.S)
    assert m, "the report has no verdict paragraph"
    return html.unescape(re.sub(r"<[^>]+>", "", m.group(1)))


def test_report_opens_with_the_verdict_in_units(report):
    out, doc = report
    page = (out / "report.html").read_text()
    said = _verdict_text(page)
    # before any heading, table or picture: it answers the question the report is read for
    start = page.index("id='verdict'")
    assert start < page.index("<h2") and start < page.index("<table") and start < page.index("<img")
    # the largest amplitude, in mesh units and as a share of the plane's diagonal (2 x 2: 2.83)
    assert said.startswith(
        "At amplitude 0.1 mesh units (3.5% of the mesh's bounding-box diagonal of 2.8 mesh units; relief "
    )
    assert "seen at a view angle of 60° (from the up axis)" in said
    for unit in (" px", "%", " texels", "mesh units"):
        assert unit in said
    # the envelope's answer, one clause per swept view angle
    assert "Bump mapping stays within your budget (" in said and "at view angle" in said
    # no placeholder headings
    assert "Shown in full" not in page and ">comparison<" not in page


def test_report_has_a_panel_per_error_with_its_number_meaning_and_zoom(report):
    from reliefkit.compare._verdict import ERRORS

    out, doc = report
    page = (out / "report.html").read_text()
    panels = re.findall(r"<figure class='panel' id='error-(\w+)'>(.*?)</figure>", page, re.S)
    assert [name for name, _ in panels] == [name for name, _ in ERRORS]
    for name, body in panels:
        # the zoom is there exactly when the mask has pixels (compare wrote its picture)
        assert ("<img" in body) == (f"zoom_{name}.png" in doc["outputs"])
        number = html.unescape(re.search(r"<div class='num'>(.*?)</div>", body).group(1))
        assert re.search(r"px|%|texels", number), (name, number)
        assert re.search(r"<figcaption>\w.+\.</figcaption>", body), name
    assert "zoom_silhouette.png" in doc["outputs"]  # the relief of 0.1 moves the plane's outline


def test_metric_table_is_grouped_by_error_with_a_unit_and_a_definition_per_row(report):
    out, _ = report
    table = (out / "report.html").read_text().split("<table id='metrics'>")[1].split("</table>")[0]
    groups = [html.unescape(g).strip() for g in re.findall(r"<tr class='group'><th [^>]*>([^<]*)", table)]
    assert groups == [
        "1 · Grazing-angle distortion",
        "2 · Silhouette",
        "3 · Cast shadow",
        "4 · Self-shadowing",
        "5 · Light-averted normals and the terminator",
        "Whole image",
        "Attribution of the error to the five masks",
    ]
    rows = re.findall(r"<tr><td class='k'>([^<]*)</td><td class='u'>([^<]*)</td><td class='d'>([^<]*)</td>", table)
    assert len(rows) > 60
    # every key of the metrics compare computes has its unit and definition
    assert [key for key, unit, definition in rows if not unit or not definition] == []
    units = dict((k, u) for k, u, _ in rows)
    assert units["silhouette.contour_hausdorff_px"] == "px" and units["grazing.uv_shift_p95_texels"] == "texels"


def _record(metrics: dict, *, amplitude: float | None = 0.05, sweep: dict | None = None) -> dict:
    """A metrics.json record with ``metrics``, seen at 60 degrees and lit from 35 degrees."""
    settings = {"amplitude": amplitude, "view_angle": 60.0, "light_elevation": 35.0, "light_azimuth": 120.0}
    return {"params": {"settings": settings, "sweep": sweep or {}}, "metrics": metrics}


_IMAGE = {"max_abs_error": 0.5, "flip_mean": 0.08}


def test_verdict_says_below_resolution_instead_of_a_sub_pixel_distance():
    from reliefkit.compare._verdict import verdict

    sil = {
        "pixels": 40,
        "one_minus_iou": 0.01,
        "contour_mean_px": 0.21,
        "contour_hausdorff_px": 0.43,
        "below_resolution": True,
    }
    doc = {
        "inputs": {},
        "sweep": [],
        "envelope": None,
        "records": [_record({"silhouette": sil, "image": _IMAGE})],
        "envelope_settings": {"metric": "image.flip_mean", "threshold": 0.05},
    }
    said = verdict(doc, diagonal=2.0)
    assert "the outline differs by less than a pixel (below resolution" in said
    assert "0.43" not in said and "0.21" not in said
    assert said.startswith("At amplitude 0.05 mesh units (2.5% of the mesh's bounding-box diagonal of 2 mesh units)")
    assert (
        "Here bump mapping is over your budget (image.flip_mean at most 0.05: image.flip_mean = 0.08); sweep "
        "the amplitude (--sweep amplitude=0:0.1:5)"
    ) in said


_OLD_ENVELOPE = {
    "ratio": [0.0, 0.1, 0.2],
    "angle_name": "view_angle",
    "angles": [30.0, 60.0],
    "metric": "silhouette.contour_hausdorff_px",
    "threshold": 1.0,
    "values": [[0.0, 0.5, 2.0], [0.0, 1.5, 3.0]],
    "valid": [[True, True, False], [True, False, False]],
    "reduced_over": [],
}


def _envelope_doc(envelope: dict) -> dict:
    records = [
        _record({"image": _IMAGE}, amplitude=a, sweep={"amplitude": a, "view_angle": 60.0}) for a in (0.0, 0.02, 0.04)
    ]
    return {
        "inputs": {},
        "sweep": [{"name": "amplitude", "values": [0.0, 0.02, 0.04]}, {"name": "view_angle", "values": [30.0, 60.0]}],
        "envelope": envelope,
        "relief": {"peak_to_peak": 1.0, "wavelength": 0.2},
        "records": records,
        "envelope_settings": {"metric": envelope["metric"], "threshold": envelope["threshold"]},
    }


def test_budget_sentence_reads_an_envelope_without_budget_words_or_limits():
    from reliefkit.compare._verdict import budget_sentence

    doc = _envelope_doc(_OLD_ENVELOPE)
    said = budget_sentence(doc, doc["records"][-1])
    # the threshold in the metric's unit, and each row's limit found from its valid cells
    assert said == (
        "Bump mapping stays within your budget (silhouette.contour_hausdorff_px at most 1 px) up to "
        "amplitude 0.02 mesh units (relief 0.02 mesh units peak to peak), over from amplitude 0.04 mesh "
        "units on at view angle 30°; only without relief (amplitude 0; over from amplitude 0.02 mesh "
        "units on) at view angle 60°, at this light."
    )


@pytest.mark.parametrize(
    "budget", [{"label": "the outline off by at most 1 px", "unit": "px"}, "the outline off by at most 1 px"]
)
def test_budget_sentence_reads_the_budget_words_and_limits_when_given(budget):
    from reliefkit.compare._verdict import budget_sentence

    env = dict(
        _OLD_ENVELOPE,
        budget=budget,
        amplitudes=[0.0, 0.02, 0.04],
        max_valid_amplitude=[0.04, None],
        reduced_over=["light_azimuth"],
    )
    doc = _envelope_doc(env)
    said = budget_sentence(doc, doc["records"][-1], diagonal=4.0)
    assert said == (
        "Bump mapping stays within your budget (the outline off by at most 1 px) at every swept "
        "amplitude, up to at least amplitude 0.04 mesh units (1% of the mesh's bounding-box diagonal "
        "of 4 mesh units; relief 0.04 mesh units peak to peak) at view angle 30°; not even at the "
        "smallest swept amplitude (0 mesh units) at view angle 60°, in the worst case over light "
        "azimuth."
    )


def test_budget_sentence_of_an_amplitude_sweep_without_an_angle():
    from reliefkit.compare._verdict import budget_sentence

    records = [
        _record({"image": {"max_abs_error": 0.5, "flip_mean": f}}, amplitude=a, sweep={"amplitude": a})
        for a, f in ((0.0, 0.0), (0.02, 0.01), (0.04, 0.2))
    ]
    doc = {
        "inputs": {},
        "sweep": [{"name": "amplitude", "values": [0.0, 0.02, 0.04]}],
        "envelope": None,
        "records": records,
        "envelope_settings": {"metric": "image.flip_mean", "threshold": 0.05},
    }
    assert budget_sentence(doc, records[-1]) == (
        "Bump mapping stays within your budget (image.flip_mean at most 0.05) up to amplitude 0.02 mesh units, "
        "over from amplitude 0.04 mesh units on at this view and light."
    )


def test_below_noise_is_less_than_one_8_bit_display_level():
    from reliefkit.compare._verdict import below_noise, verdict

    assert below_noise(_record({"image": {"max_abs_error": 0.9 / 255}}))
    assert not below_noise(_record({"image": {"max_abs_error": 1.1 / 255}}))
    # without the image metric, only an attribution of exactly nothing is noise
    assert below_noise(_record({"attribution": {"total_squared_error": 0.0}}))
    assert not below_noise(_record({"attribution": {"total_squared_error": 1e-6}}))
    doc = {
        "inputs": {},
        "sweep": [],
        "envelope": None,
        "envelope_settings": {"metric": "image.rmse", "threshold": 0.1},
        "records": [_record({"image": {"max_abs_error": 0.0, "rmse": 0.0}}, amplitude=0.0)],
    }
    assert "bump mapping and displacement agree: no pixel differs by one 8-bit display level" in verdict(doc)


def test_attribution_bars_leave_out_comparisons_below_noise(monkeypatch, report):
    import matplotlib.axes

    from reliefkit.compare._pictures import attribution_plot

    out, doc = report
    records = doc["records"]
    quiet = [r for r in records if r["params"]["sweep"]["amplitude"] == 0]
    assert quiet and attribution_plot(quiet) is None  # the plane at amplitude 0: both paths are the same image
    bars = []
    bar = matplotlib.axes.Axes.bar

    def spy(self, x, *args, **kwargs):
        bars.append(len(x))
        return bar(self, x, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "bar", spy)
    assert attribution_plot(records).startswith(b"\x89PNG")
    assert set(bars) == {len(records) - len(quiet)}
    page = (out / "report.html").read_text()
    assert "No bar for amplitude=0, view_angle=30; amplitude=0, view_angle=60: below noise" in page


def test_every_plot_axis_names_its_unit(_report_run):
    from reliefkit.compare import _pictures

    _, doc, figures = _report_run
    # the report's own plots: a sweep plot per swept axis, the angles, the attribution bars, the envelope
    assert {f"sweep_{axis}.png" for axis in ("amplitude", "view_angle")} | {
        "angles.png",
        "attribution.png",
        "envelope.png",
    } <= set(doc["outputs"])
    assert len(figures) == 5
    unit = re.compile(r"\(.+\)|%")
    checked = 0
    for fig in figures:
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            labels = [ax.get_ylabel()] if ax.get_label() == "<colorbar>" else [ax.get_xlabel(), ax.get_ylabel()]
            for label in labels:
                if label == "sweep point":  # the attribution's categories: each tick names its swept values
                    continue
                assert unit.search(label), (ax.get_title(), label)
                checked += 1
    assert checked >= 2 * (2 * len(_pictures.SWEEP_PLOT_KEYS) + 2 + 1) + 2 + 1


def test_densest_window_frames_the_densest_part_of_a_mask():
    from reliefkit.compare._pictures import densest_window

    w = np.zeros((100, 120))
    w[70:80, 10:20] = 1.0  # the dense part
    w[::9, ::13] = 1.0  # scattered pixels elsewhere
    r, c = densest_window(w, 25)
    assert r <= 70 and r + 25 >= 80 and c <= 10 and c + 25 >= 20
    # a mask filling the image is framed in its middle
    assert densest_window(np.ones((41, 41)), 10) == (15, 15)


def test_error_zooms_crop_around_each_non_empty_mask():
    import imagecodecs
    from types import SimpleNamespace

    from reliefkit.compare._pictures import MASK_COLOURS, error_zooms

    shape = (64, 96)
    empty = np.zeros(shape, bool)
    sil = empty.copy()
    sil[40:48, 70:78] = True
    grey = np.full((*shape, 3), 0.5, np.float32)
    ctx = SimpleNamespace(
        shape=shape,
        enc_b=grey,
        enc_d=grey,
        sq_error=np.zeros(shape),
        grazing_mask=empty,
        silhouette_mask=sil,
        cast_shadow_mask=empty,
        self_shadow_mask=empty,
        averted_mask=empty,
    )
    zooms = error_zooms(ctx)
    assert set(zooms) == {"silhouette"}  # no picture for an empty mask
    img = imagecodecs.png_decode(zooms["silhouette"])
    # a 16 px window (a quarter of 64), enlarged 8 times: bump | gap | displacement with the mask in red
    assert img.shape == (128, (16 + 1 + 16) * 8, 3)
    red = np.all(img == np.round(np.asarray(MASK_COLOURS["silhouette"]) * 0.8 * 255 + 0.5 * 0.2 * 255), axis=-1)
    assert red[:, 17 * 8 :].sum() == 8 * 8 * 64 and not red[:, : 17 * 8].any()
