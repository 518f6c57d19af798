"""Tests of the shading helpers behind the speed-ups: HIGH's hit normals and the map ranges."""

from __future__ import annotations

import numpy as np

from reliefkit.bake._accumulate import _build, _valid_runs_of
from reliefkit.bake._high import HighSurface
from reliefkit.mesh import vertex_normals


def test_hit_normals_equal_barycentric_blend_of_vertex_normals(spot):
    surface = HighSurface(spot)
    rng = np.random.default_rng(7)
    # rays from outside towards the centre: each hits spot's surface
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.concatenate([2.0 * d, -d], axis=1).astype(np.float32)
    _, face, uv = surface.cast(rays)
    assert (face != np.uint32(4294967295)).all()
    bary = np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1).astype(np.float64)
    # float64 reference: Open3D's (u, v) convention, P = v0 (1 - u - v) + v1 u + v2 v
    expected = surface.interpolate(vertex_normals(spot.vertices, spot.faces), face.astype(np.int64), bary)
    raw = surface.hit_normals(face, uv, unit=False)
    assert np.allclose(raw, expected, atol=1e-6)
    unit = surface.hit_normals(face, uv)
    assert np.allclose(unit, expected / np.linalg.norm(expected, axis=1, keepdims=True), atol=1e-6)
    assert np.allclose(np.linalg.norm(unit, axis=1), 1.0, atol=1e-6)


def test_ranges_equal_masked_min_max():
    rng = np.random.default_rng(3)
    maps = {
        "normal": rng.normal(size=(30, 40, 3)).astype(np.float32),
        "height": rng.normal(size=(30, 40, 1)).astype(np.float32),
    }
    valid = rng.random(1200) < 0.3
    runs = _valid_runs_of(valid)
    for name, m in maps.items():
        v = m.reshape(1200, -1)[valid]
        assert _build(m, m.shape[2], runs) == [float(v.min()), float(v.max())]
    assert _build(maps["height"], 1, _valid_runs_of(np.zeros(1200, bool))) is None
