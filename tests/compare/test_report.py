"""compare_files(): report.html, metrics.json and PNGs; the report in headless Chromium."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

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
