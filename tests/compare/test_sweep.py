"""Sweep parsing, sweep grids, the height map wavelength and the validity envelope."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.compare import height_wavelength, parse_sweep, sweep_points, validity_envelope
from reliefkit.errors import InputError


def test_parse_sweep_start_stop_count_includes_ends():
    axis = parse_sweep("amplitude=0:0.05:11")
    assert axis.name == "amplitude"
    assert len(axis.values) == 11
    assert axis.values[0] == 0.0 and axis.values[-1] == pytest.approx(0.05)
    assert np.allclose(np.diff(axis.values), 0.005)


def test_parse_sweep_list_and_single_point():
    assert parse_sweep("view_angle=0,30,60").values == (0.0, 30.0, 60.0)
    assert parse_sweep("light_elevation=10:10:1").values == parse_sweep("light_elevation=10").values == (10.0,)


@pytest.mark.parametrize("text, match", [
    ("amplitude=0:0.05:0", "no points"),
    ("amplitude=", "no points"),
    ("amplitude=0:1", "not understood"),
    ("amplitude=a:b:3", "not understood"),
    ("amplitude=0:1:2.5", "not understood"),
    ("amplitude", "not name=values"),
    ("wobble=0:1:3", "cannot sweep 'wobble'"),
    ("amplitude=0:0.1:1", "one point cannot include both ends"),
    ("amplitude=0.1,0.1", "repeats 0.1"),
    ("amplitude=nan,1", "not a finite number"),
])
def test_parse_sweep_bad_input_raises(text, match):
    with pytest.raises(InputError, match=match):
        parse_sweep(text)


def test_sweep_points_grid_last_axis_fastest():
    pts = sweep_points([parse_sweep("amplitude=0,1"), parse_sweep("view_angle=10,20,30")])
    assert len(pts) == 6
    assert pts[0] == {"amplitude": 0.0, "view_angle": 10.0}
    assert pts[1] == {"amplitude": 0.0, "view_angle": 20.0}
    assert sweep_points([]) == [{}]


def test_sweep_points_repeated_axis_raises():
    with pytest.raises(InputError, match="swept once"):
        sweep_points([parse_sweep("amplitude=0,1"), parse_sweep("amplitude=2")])


@pytest.mark.parametrize("period", [8, 16, 32])
def test_height_wavelength_sine_is_its_period(period):
    x = np.arange(128)
    h = 0.5 + 0.5 * np.sin(2 * np.pi * x / period)[None, :] * np.ones((64, 1))
    assert height_wavelength(h) == pytest.approx(period, rel=1e-6)
    assert height_wavelength(h, mesh_units_per_texel=0.5) == pytest.approx(period / 2, rel=1e-6)


def test_height_wavelength_constant_map_is_infinite():
    assert height_wavelength(np.full((8, 8), 0.3)) == float("inf")


def _record(amplitude, angle, flip):
    return {"params": {"sweep": {"amplitude": amplitude, "view_angle": angle}},
            "metrics": {"image": {"flip_mean": flip}}}


def test_validity_envelope_marks_cells_below_threshold():
    # synthetic error growing with amplitude and with the view angle
    records = [_record(a, v, a * (1 + v / 30)) for a in (0.0, 0.1, 0.2) for v in (0.0, 30.0, 60.0)]
    env = validity_envelope(records, peak_to_peak=1.0, wavelength=2.0, metric="image.flip_mean", threshold=0.15)
    assert env.angle_name == "view_angle"
    assert env.ratio == (0.0, 0.05, 0.1)
    assert env.angles == (0.0, 30.0, 60.0)
    assert env.valid == ((True, True, False), (True, False, False), (True, False, False))
    assert env.to_dict()["values"][2][1] == pytest.approx(0.3)


def test_validity_envelope_needs_amplitude_and_angle():
    records = [{"params": {"sweep": {"amplitude": a}}, "metrics": {}} for a in (0.0, 0.1)]
    assert validity_envelope(records, peak_to_peak=1.0, wavelength=1.0) is None


def test_validity_envelope_takes_the_worst_case_over_a_third_axis():
    # the error depends on the light azimuth too: a cell is valid only if it is valid at every azimuth,
    # whichever order the records come in
    def rec(a, v, az):
        return {"params": {"sweep": {"amplitude": a, "view_angle": v, "light_azimuth": az}},
                "metrics": {"image": {"flip_mean": a * (1 + v / 30) * (3.0 if az == 90.0 else 1.0)}}}

    records = [rec(a, v, az) for a in (0.0, 0.1) for v in (0.0, 60.0) for az in (90.0, 0.0)]
    env = validity_envelope(records, peak_to_peak=1.0, wavelength=1.0, metric="image.flip_mean", threshold=0.2)
    assert env.reduced_over == ("light_azimuth",)
    assert env.values[0][1] == pytest.approx(0.3) and env.values[1][1] == pytest.approx(0.9)
    assert env.valid == ((True, False), (True, False))
    assert env.to_dict()["reduced_over"] == ["light_azimuth"]


@pytest.mark.parametrize("key", ["image.ssim", "image.psnr_db", "image.region_pixels"])
def test_envelope_refuses_a_metric_where_larger_is_better(key):
    from reliefkit.compare import check_envelope_metric

    with pytest.raises(InputError, match="is not an error"):
        check_envelope_metric(key)
    assert check_envelope_metric("image.dssim") == "image.dssim"


@pytest.mark.parametrize("threshold", [-1.0, float("nan"), "x"])
def test_envelope_threshold_must_be_a_finite_error_bound(threshold):
    from reliefkit.compare import check_envelope_metric

    with pytest.raises(InputError, match="envelope_threshold must be a finite number >= 0"):
        check_envelope_metric("image.flip_mean", threshold=threshold)
    assert check_envelope_metric("image.flip_mean", threshold=0.0) == "image.flip_mean"
