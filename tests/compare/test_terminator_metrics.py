"""The terminator jump: its band and profile on synthetic images, and both paths on a sphere lit from the side."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.compare import CompareSettings, compare, luminance_gradient, terminator_band
from reliefkit.compare._terminator_metrics import terminator_distance, terminator_profile

# the sphere seen from -y, lit from +x at elevation 0: its coarse terminator is the vertical
# great circle x = 0, seen face-on as a straight line through the middle of the disc
SIDE_LIT = dict(
    width=96,
    height_px=96,
    camera_azimuth=-90.0,
    camera_elevation=0.0,
    light_azimuth=0.0,
    light_elevation=0.0,
    ground=False,
    level=2,
    max_edge=None,
    terminator_fix=True,
)
ALBEDO = 0.8  # CompareSettings.base_color, grey: its luminance


def _column_ramp(rows: int = 12, cols: int = 20, zero_at: float = 9.5):
    """N.L = column - zero_at on an image that is all object: the terminator between columns 9 and 10."""
    ndl = np.broadcast_to(np.arange(cols) - zero_at, (rows, cols)).astype(np.float32)
    return ndl, np.zeros((rows, cols), np.int32)


def test_terminator_band_straight_terminator_is_columns():
    ndl, oid = _column_ramp()
    d = terminator_distance(ndl, oid)
    # the two columns either side of the crossing are at +-1, then one more per column
    assert (d[:, 9] == -1).all() and (d[:, 10] == 1).all() and (d[:, 13] == 4).all() and (d[:, 6] == -4).all()
    band = terminator_band(ndl, oid, width=2)
    assert band.any(axis=0).tolist() == [c in range(7, 13) for c in range(20)]
    assert band.all(axis=0)[7:13].all()


def test_terminator_band_empty_without_terminator_or_off_object():
    ndl, oid = _column_ramp(zero_at=-1.0)  # every pixel faces the light
    assert not terminator_band(ndl, oid, width=3).any()
    ndl, oid = _column_ramp()
    assert not terminator_band(ndl, np.full_like(oid, -1), width=3).any()


def test_terminator_profile_of_a_step_is_its_height():
    ndl, oid = _column_ramp()
    luma = np.where(ndl > 0, 0.7, 0.1)
    prof = terminator_profile(luma, terminator_distance(ndl, oid), oid >= 0, width=2)
    assert prof == pytest.approx([0.1, 0.1, 0.1, 0.7, 0.7, 0.7])


def test_luminance_gradient_step_inside_object_not_across_silhouette():
    ndl, oid = _column_ramp()
    luma = np.where(ndl > 0, 0.7, 0.1)
    oid[:, 15:] = -1  # background from column 15: that edge must not count
    g = luminance_gradient(luma, oid)
    # forward differences: the step shows at the last dark column, |0.7 - 0.1|
    assert g[:-1, 9] == pytest.approx(0.6)
    assert np.nanmax(g) == pytest.approx(0.6)
    assert np.isnan(g[:, 14:]).all() and np.isnan(g[-1]).all()


def test_terminator_metric_smooth_sphere_equal_jumps_and_lambert_slope(bumpy_sphere):
    low, height = bumpy_sphere
    res = compare(low, height, settings=CompareSettings(amplitude=0.0, **SIDE_LIT), metrics=["terminator"])
    m = res.metrics["terminator"]
    assert m["available"] and m["band_pixels"] > 0
    # zero amplitude: both paths see the same facets and normals, and G = 1 where N_s = N_g
    for stat in ("max", "p95", "step"):
        assert m[f"ratio_{stat}"] == pytest.approx(1.0, abs=1e-3)
        assert m[f"fix_reduction_{stat}"] == pytest.approx(0.0, abs=1e-6)
    # a smooth terminator has no step: across it is Lambert's ramp, clamped at 0. The terminator x = 0 is a
    # plane through the eye, seen as the disc's vertical diameter; one pixel across it at the sphere's front
    # (depth d - r) is (d - r) / f mesh units, and N.L = x / r there, so the luminance rises by
    # albedo (d - r) / (f r) per pixel; the crossing lies anywhere between a pair's two centres, so the lit
    # one is on average half a pixel past it: a mean jump of half that slope (10%: where the line falls
    # between the centres of ~100 pairs, the band's other rows and LOW's 7.5-degree facets)
    cam = res.params["camera"]
    d = float(np.linalg.norm(cam["eye"]))
    f = cam["height"] / 2 / math.tan(math.radians(cam["fov"] / 2))
    assert m["step_disp"] == pytest.approx(0.5 * ALBEDO * (d - 1.0) / f, rel=0.10)


def test_terminator_metric_bumped_sphere_hard_terminator_and_fix_softens_it(bumpy_sphere):
    low, height = bumpy_sphere
    m = compare(low, height, settings=CompareSettings(amplitude=0.08, **SIDE_LIT), metrics=["terminator"]).metrics[
        "terminator"
    ]
    # B's coarse surface shadows every bump normal past its terminator at once: a coherent step
    # along the line, where D's real relief fades out over several pixels (measured ratio 2.7)
    assert m["ratio_step"] > 1.5
    # Chiang et al.'s G falls smoothly to 0 at the coarse terminator (measured reduction 73%)
    assert m["step_fixed"] < m["step_bump"] and m["fix_reduction_step"] > 0.3
    assert m["jump_max_fixed"] < m["jump_max_bump"]
    assert [r["light"] for r in m["per_light"]] == [0]


def test_terminator_metric_without_fix_keeps_the_fixed_keys_as_none(bumpy_sphere):
    low, height = bumpy_sphere
    fixed = compare(low, height, settings=CompareSettings(amplitude=0.08, **SIDE_LIT), metrics=["terminator"]).metrics[
        "terminator"
    ]
    plain = compare(
        low,
        height,
        settings=CompareSettings(amplitude=0.08, **{**SIDE_LIT, "terminator_fix": False}),
        metrics=["terminator"],
    ).metrics["terminator"]
    assert plain.keys() == fixed.keys()
    assert all(plain[k] is None for k in plain if "fixed" in k or k.startswith("fix_"))
    # the unfixed jumps are those of the plain render, whether or not the fix is rendered too
    assert plain["step_bump"] == fixed["step_bump"] and plain["jump_max_bump"] == fixed["jump_max_bump"]
