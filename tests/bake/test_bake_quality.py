"""What a bake reports about suspect texels, on real data with many small UV charts.

HIGH is pymeshlab's ``cow.obj`` (5,804 triangles: horns, ears, udder, tail); LOW is
``tests/data/cow_low300.obj``, the cow decimated to 300 faces and unwrapped by
``reliefkit.mesh.lowpoly(cow, faces=300, resolution=512, padding=2)`` (xatlas: 55 charts,
many of a few hundred texels at 256^2). Its thin parts are where a ray window of 5% of the
diagonal (0.107) reaches both sides of HIGH.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from reliefkit import load_mesh
from reliefkit.bake import BakeSettings, BakeWarning, bake

DATA = Path(__file__).parents[1] / "data"
BASE = dict(maps=("normal", "height"), size=256, front="5%", rear="5%", padding=0)


@pytest.fixture(scope="module")
def cow(sample_mesh_path):
    return load_mesh(sample_mesh_path("cow.obj")), load_mesh(DATA / "cow_low300.obj")


def _bake(high, low, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BakeWarning)
        result = bake(high, low, settings=BakeSettings(**(BASE | kw)))
    return result, [str(w.message) for w in caught]


def test_nearest_hit_takes_the_front_of_high_so_few_texels_point_inwards(cow):
    high, low = cow
    result, messages = _bake(high, low, hit="nearest")
    baked = result.uv_coverage > 0
    z = 2.0 * result.maps["normal"][..., 2] - 1.0
    # the back of a thin part nearer LOW than its front was taken before: 413 of 36,719 texels (1.12%)
    # had z < 0; with the fronts only 58 (0.16%)
    assert np.count_nonzero((z < 0) & baked) < 0.003 * baked.sum()
    inward = result.stats["inward_texels"]
    assert 0 < inward["texels"] < 0.002 * baked.sum()  # measured 25
    assert inward["fraction"] == inward["texels"] / baked.sum()
    top = inward["charts"][0]
    assert top["texels"] <= top["chart_texels"] and 0.0 <= min(top["uv"]) <= max(top["uv"]) <= 1.0
    line = next(m for m in messages if "point into LOW's surface" in m)
    assert "\n" not in line and f"UV chart {top['chart']}" in line


def test_first_hit_reports_the_inward_texels_and_where(cow):
    high, low = cow
    result, messages = _bake(high, low)
    inward = result.stats["inward_texels"]
    baked = result.uv_coverage > 0
    # Blender's rule keeps the back faces a ray meets first (measured 230 texels, 0.63%): reported, and
    # the same texels the map shows with z < 0
    z = 2.0 * result.maps["normal"][..., 2] - 1.0
    assert inward["texels"] > 0.004 * baked.sum()
    assert inward["texels"] >= np.count_nonzero((z < 0) & baked) - result.stats["skewed_frame_texels"]["texels"]
    # clustered in small charts: the charts listed are a few hundred texels, the cow's body chart 15,000
    assert all(c["chart_texels"] < 3000 for c in inward["charts"][:2])
    assert any("try --hit nearest" in m for m in messages)


def test_window_end_texels_are_counted_and_the_other_heights_reported(cow):
    high, low = cow
    result, messages = _bake(high, low, hit="nearest", front="1%", rear="1%")
    ends = result.stats["window_end_texels"]
    front, rear = result.stats["front"], result.stats["rear"]
    assert ends["start"] > 0 and ends["end"] > 0
    # the texels whose ray hit (a miss takes the closest point of HIGH, wherever it lies)
    h = result.maps["height"][..., 0][result.coverage == 1.0]
    assert np.count_nonzero(h >= 0.95 * front) <= ends["start"]
    assert np.count_nonzero(h <= -0.95 * rear) <= ends["end"]
    lo, hi = ends["height_range_of_others"]
    assert result.stats["ranges"]["height"][0] <= lo <= hi <= result.stats["ranges"]["height"][1]
    line = next(m for m in messages if "at an end of the ray window" in m)
    assert f"{ends['start']} at its start, {ends['end']} at its end" in line


def test_a_window_that_holds_the_relief_has_no_window_end_texels(flat_low, field_high):
    result, messages = _bake(field_high, flat_low, maps=("height",), size=32, front=0.05, rear=0.05)
    assert result.stats["window_end_texels"] == {"start": 0, "end": 0, "height_range_of_others": None, "charts": []}
    assert "inward_texels" not in result.stats  # no normal map
    assert not [m for m in messages if "ray window" in m]
