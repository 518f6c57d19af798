"""compare_files(): report.html, metrics.json and PNGs; the report in headless Chromium."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from _compare_shapes import grid_plane
from skimage.transform import resize

from reliefkit import save_mesh
from reliefkit.compare import METRICS_SCHEMA_VERSION, compare_files
from reliefkit.errors import InputError
from reliefkit.textures import load_texture, save_texture

CHROMIUM = "/usr/bin/chromium"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, brick):
    d = tmp_path_factory.mktemp("inputs")
    save_mesh(grid_plane(8), d / "plane.obj")
    save_texture(resize(brick, (64, 64), anti_aliasing=True).astype(np.float32), d / "brick.png", bit_depth=16)
    return d / "plane.obj", d / "brick.png"


@pytest.fixture(scope="module")
def report(tmp_path_factory, inputs):
    low, height = inputs
    out = tmp_path_factory.mktemp("report")
    doc = compare_files(low, out, height=height, sweep=("amplitude=0:0.1:2", "view_angle=30,60"),
                        width=64, height_px=64, level=2, max_edge=None, terminator_fix=True,
                        envelope_threshold=0.02)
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
        {"amplitude": 0.0, "view_angle": 30.0}, {"amplitude": 0.0, "view_angle": 60.0},
        {"amplitude": 0.1, "view_angle": 30.0}, {"amplitude": 0.1, "view_angle": 60.0}]
    rec = doc["records"][-1]
    assert rec["params"]["settings"]["amplitude"] == 0.1
    assert rec["params"]["settings"]["camera_elevation"] == pytest.approx(30.0)
    assert {"camera", "lights", "ground", "bump_path", "disp_path", "texture_shape"} <= set(rec["params"])
    assert set(rec["metrics"]) == {"silhouette", "cast_shadow", "self_shadow", "averted", "terminator", "image",
                                   "grazing", "attribution"}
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


# CI installs chromium (.ci/run), so there a missing browser is a failure, not a skip
@pytest.mark.skipif(not os.path.exists(CHROMIUM) and not os.environ.get("CI"),
                    reason="Debian's chromium is not installed (apt-get install chromium)")
def test_report_opens_in_headless_chromium(report, tmp_path):
    out, _ = report
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}", "--window-size=1200,2000",
           (out / "report.html").resolve().as_uri()]
    subprocess.run(cmd, check=True, timeout=120, capture_output=True)
    img = load_texture(shot).data[..., :3]
    # not blank: many distinct colours (the renders and heat maps), not one flat page
    assert img.std() > 0.05
    assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 200
    shutil.rmtree(tmp_path / "profile", ignore_errors=True)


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

    records = [{"params": {"sweep": {"amplitude": a}}, "metrics": {"terminator": {"ratio_step": 1.0 + a, "ratio_step_fixed": None}}}
               for a in (0.0, 0.04)]
    labels = []
    legend = matplotlib.axes.Axes.legend

    def spy(self, *args, **kwargs):
        labels.append(self.get_legend_handles_labels()[1])
        return legend(self, *args, **kwargs)

    monkeypatch.setattr(_pictures, "SWEEP_PLOT_KEYS", (("terminator step", ("terminator.ratio_step", "terminator.ratio_step_fixed")),))
    monkeypatch.setattr(matplotlib.axes.Axes, "legend", spy)
    assert _pictures.sweep_plot(records, "amplitude").startswith(b"\x89PNG")
    assert labels == [["ratio_step"]]


TINY = dict(width=32, height_px=32, level=1, max_edge=None)


def test_compare_files_removes_a_previous_runs_files_only(tmp_path, inputs):
    low, height = inputs
    out = tmp_path / "st"
    first = compare_files(low, out, height=height, sweep=("amplitude=0:0.1:3",), metrics=["image"], **TINY)
    assert {"p02_bump.png", "sweep_amplitude.png"} <= set(first["outputs"])
    (out / "notes.txt").write_text("mine")
    (out / "p01_mine.png").write_bytes(b"mine")
    for looks_like_ours in ("p07_bump.png", "sweep_mine.png", "envelope.png"):  # never written by the first run
        (out / looks_like_ours).write_bytes(b"mine")
    second = compare_files(low, out, height=height, scale=0.05, metrics=["image"], **TINY)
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
    compare_files(low, out, height=height, metrics=["image"], **TINY)
    assert (out / "p05_bump.png").read_bytes() == b"someone else's"


def test_compare_files_checks_the_envelope_metric_before_any_work(tmp_path, inputs):
    low, height = inputs
    calls = []
    with pytest.raises(InputError, match=r"unknown metric key 'image.flipmean'.*image\.flip_mean"):
        compare_files(low, tmp_path / "env", height=height, envelope_metric="image.flipmean",
                      progress=lambda *a: calls.append(a), **TINY)
    assert not calls and not (tmp_path / "env").exists()


@pytest.mark.parametrize("where", ["file", "proc"])
def test_compare_files_unwritable_folder_is_an_input_error(tmp_path, inputs, where):
    low, height = inputs
    calls = []
    out = height / "x" if where == "file" else "/proc/reliefkit-report"
    with pytest.raises(InputError, match="cannot write the report folder"):
        compare_files(low, out, height=height, progress=lambda *a: calls.append(a), **TINY)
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
        compare_files(low, tmp_path / "a" / "b", height=height, scene=scene, level=1, max_edge=None)
    assert not (tmp_path / "a").exists()


def test_report_header_shows_the_scene_size_and_no_unused_amplitude(tmp_path, inputs):
    low, height = inputs
    scene = _scene(tmp_path, "eye = [0, -3, 3]\ntarget = [0, 0, 0]\nwidth = 40\nheight = 24\n")
    compare_files(low, tmp_path / "sc", height=height, scene=scene, metrics=["image"], level=1, max_edge=None)
    assert "40x24 px from the scene template" in (tmp_path / "sc" / "report.html").read_text()
    flat = tmp_path / "flat.png"
    save_texture(np.zeros((8, 8, 3), np.float32) + np.array([0.5, 0.5, 1.0], np.float32), flat)
    compare_files(low, tmp_path / "nm", normal_map=flat, high=low, metrics=["image"], **TINY)
    text = (tmp_path / "nm" / "report.html").read_text()
    assert "amplitude" not in text.split("Shown in full")[1].split("</p>")[0]


@pytest.mark.parametrize("name", ["p00_bump.png", "sweep_height.png"])
def test_compare_files_refuses_an_input_it_would_replace_or_remove(tmp_path, inputs, name):
    low, height = inputs
    out = tmp_path / "rep"
    compare_files(low, out, height=height, sweep=("amplitude=0:0.1:2",), metrics=["image"], **TINY)
    if name == "sweep_height.png":  # a name the first report listed as its own
        doc = json.loads((out / "metrics.json").read_text())
        doc["outputs"].append(name)
        (out / "metrics.json").write_text(json.dumps(doc))
    moved = out / name
    moved.write_bytes(Path(height).read_bytes())
    before = moved.read_bytes()
    with pytest.raises(InputError, match="lies in the report folder"):
        compare_files(low, out, height=moved, metrics=["image"], **TINY)
    assert moved.read_bytes() == before


def test_compare_files_reads_a_metrics_json_nested_too_deeply_as_not_its_own(tmp_path, inputs):
    # the folder's metrics.json is the user's file here: json.loads meets the recursion limit on it, which
    # must neither end the run with a traceback nor make its neighbours look like a previous report's
    low, height = inputs
    out = tmp_path / "deep"
    out.mkdir()
    (out / "metrics.json").write_text('{"schema": "reliefkit.compare/1", "outputs": ' + "[" * 100_000
                                      + "]" * 100_000 + "}")
    (out / "p05_bump.png").write_bytes(b"someone else's")
    doc = compare_files(low, out, height=height, metrics=["image"], **TINY)
    assert (out / "p05_bump.png").read_bytes() == b"someone else's"
    assert json.loads((out / "metrics.json").read_text())["outputs"] == doc["outputs"]
