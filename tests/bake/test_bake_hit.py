"""``BakeSettings.hit``: the first HIGH hit from the ray's start, or the one nearest LOW."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from reliefkit import InputError, Mesh
from reliefkit.bake import BakeSettings, bake
from reliefkit.textures import Texture

AMPLITUDE = 0.002  # of spot's displacement, mesh units (spot's diagonal is 2.59)


def _quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's UVs reach slightly outside [0, 1]: bake warns
        return fn(*args, **kw)


def uv_sphere(m: int = 32, n: int = 16) -> Mesh:
    """Unit sphere, longitude x latitude grid, welded positions, equirectangular UVs with a seam."""
    lat = np.pi * np.arange(1, n) / n
    lon = 2 * np.pi * np.arange(m) / m
    ring = np.stack(
        [np.sin(lat)[:, None] * np.cos(lon), np.sin(lat)[:, None] * np.sin(lon), np.cos(lat)[:, None] * np.ones(m)],
        axis=-1,
    ).reshape(-1, 3)
    v = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]])
    vid = np.empty((n + 1, m + 1), np.int64)
    vid[0], vid[n] = 0, len(v) - 1
    vid[1:n, :m] = 1 + np.arange((n - 1) * m).reshape(n - 1, m)
    vid[1:n, m] = vid[1:n, 0]
    uu, vv = np.meshgrid(np.arange(m + 1) / m, 1 - np.arange(n + 1) / n)
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    tid = np.arange((n + 1) * (m + 1)).reshape(n + 1, m + 1)
    a, b, c, d = tid[:-1, :-1], tid[1:, :-1], tid[1:, 1:], tid[:-1, 1:]
    # counter-clockwise seen from outside; no triangle with two pole corners
    tf = np.concatenate([np.stack([a, b, c], -1)[:-1].reshape(-1, 3), np.stack([a, c, d], -1)[1:].reshape(-1, 3)])
    return Mesh(v, vid.ravel()[tf], uv, tf)


@pytest.fixture(scope="module")
def spot_bumpy(spot):
    """spot displaced by +-AMPLITUDE (a smooth UV pattern), midpoint level 2."""
    from reliefkit.displace import DisplaceSettings, displace

    u = (np.arange(64) + 0.5) / 64
    h = 0.5 + 0.5 * np.sin(2 * np.pi * 3 * u)[None, :] * np.cos(2 * np.pi * 3 * u)[:, None]
    return displace(
        spot,
        height=Texture(h[..., None].astype(np.float32)),
        settings=DisplaceSettings(scale=2 * AMPLITUDE, midlevel=0.5, scheme="midpoint", level=2),
    ).mesh


def test_bake_hit_nearest_removes_spikes_of_first_hit_in_concave_regions(spot, spot_bumpy):
    # front 2% (0.052) is wider than spot's tightest concave folds: there the pushed-out ray start lies
    # inside HIGH, the first hit is at t ~ 0 and the height reads ~ +front
    base = dict(maps=("height", "normal"), size=256, front="2%", rear="1%", padding=0)
    first = _quiet(bake, spot_bumpy, spot, settings=BakeSettings(**base))
    nearest = _quiet(bake, spot_bumpy, spot, settings=BakeSettings(**base, hit="nearest"))
    covered = first.uv_coverage > 0
    h_first = np.abs(first.maps["height"][..., 0][covered])
    h_nearest = np.abs(nearest.maps["height"][..., 0][covered])
    spikes = h_first > 1.01 * AMPLITUDE
    assert spikes.sum() >= 20
    assert h_first.max() > 10 * AMPLITUDE
    assert not (h_nearest > 1.01 * AMPLITUDE).any()
    # elsewhere the two agree (the first hit is the nearest one)
    assert np.array_equal(h_first[~spikes], h_nearest[~spikes])
    assert nearest.stats["miss_rate"] == first.stats["miss_rate"] == 0.0


def test_bake_hit_nearest_equals_first_on_a_convex_pair():
    from reliefkit.displace import DisplaceSettings, displace

    low = uv_sphere()
    high = displace(
        low,
        height=Texture(np.ones((8, 8, 1), np.float32)),
        settings=DisplaceSettings(scale=0.01, midlevel=0.0, scheme="midpoint", level=2),
    ).mesh
    base = dict(maps=("normal", "height", "bump"), size=128, front="1%", rear="1%", padding=2)
    first = _quiet(bake, high, low, settings=BakeSettings(**base))
    nearest = _quiet(bake, high, low, settings=BakeSettings(**base, hit="nearest"))
    h = first.maps["height"][..., 0][first.uv_coverage > 0]
    assert 0.009 < h.min() <= h.max() < 0.0101  # pushed out by 0.01 (less between the midpoint vertices)
    for name in base["maps"]:
        assert np.array_equal(first.maps[name], nearest.maps[name]), name
    assert np.array_equal(first.coverage, nearest.coverage)


def test_bake_hit_nearest_with_a_cage_and_tiles(spot, spot_bumpy):
    # with a cage the target is the cage's distance to P; bands of 16 rows give the same maps
    cage = spot.replace(vertices=spot.vertices + 0.03 * _unit_normals(spot))
    settings = dict(maps=("height",), size=64, rear="1%", padding=0, hit="nearest")
    whole = _quiet(bake, spot_bumpy, spot, cage=cage, settings=BakeSettings(**settings))
    banded = _quiet(bake, spot_bumpy, spot, cage=cage, settings=BakeSettings(**settings, tile=1024))
    assert np.array_equal(whole.maps["height"], banded.maps["height"])
    h = whole.maps["height"][..., 0][whole.uv_coverage > 0]
    assert np.abs(h).max() <= 1.01 * AMPLITUDE


def _unit_normals(mesh: Mesh) -> np.ndarray:
    from reliefkit.mesh import vertex_normals

    n = vertex_normals(mesh.vertices, mesh.faces)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_bake_settings_hit_default_round_trip_and_rejects_unknown():
    assert BakeSettings().hit == "first"
    s = BakeSettings(hit="nearest")
    assert s.to_dict()["hit"] == "nearest"
    assert BakeSettings.from_dict(s.to_dict()) == s
    with pytest.raises(InputError, match="hit must be one of first, nearest"):
        BakeSettings(hit="last")
