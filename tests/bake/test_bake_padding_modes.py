"""Padding modes: ``extend`` (Blender's "Extend"), ``adjacent`` (Blender's "Adjacent Faces"), ``nearest``.

Blender reference: ``tests/data/blender/bake_bunny_margin.npz``, made by
``tests/data/blender/bake_margin_fixture.py``: Blender 3.4.1 Cycles bakes the bunny pair of
``bake_bunny_blender_normal.png`` (256^2, tangent space) with margin 0, then with a 4-texel
margin of each type. Blender 3.4.1's "Adjacent Faces" margin gives the very bytes of its
"Extend" margin (the fixture's two margins are equal; so were an EMIT bake of positions on a
smart-projected sphere, with and without selected-to-active): its extend filter is what it
writes, so it is what ``extend`` is held to here, and ``adjacent`` is tested against a field
known across a seam.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from reliefkit import Mesh, load_mesh
from reliefkit.bake import BakeSettings, bake
from reliefkit.bake._maps import pad_plan
from reliefkit.textures import load_texture

BLENDER = Path(__file__).parents[1] / "data" / "blender"


@pytest.fixture(scope="module")
def margin():
    return np.load(BLENDER / "bake_bunny_margin.npz")


def _unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def _angles(a, b):
    return np.degrees(np.arccos(np.clip((_unit(2.0 * a - 1.0) * _unit(2.0 * b - 1.0)).sum(-1), -1.0, 1.0)))


def test_extend_is_blenders_extend_filter(margin):
    # Blender's own margin-0 bake, padded by our plan, is Blender's margin texel for texel
    image = load_texture(BLENDER / "bake_bunny_blender_normal.png").data[..., :3].astype(np.float32).copy()
    baked = margin["baked"]
    image[~baked] = 0.0
    plan = pad_plan(baked, int(margin["margin"]), "extend")
    plan.apply([image])
    filled = np.zeros(baked.size, bool)
    filled[plan.post[0]] = True
    assert np.array_equal(filled.reshape(baked.shape), margin["extend_mask"])  # the same 14,135 texels
    theirs = margin["extend"] / 65535.0
    # measured 1.5e-5: the 16-bit rounding of the two PNGs
    assert np.abs(image[margin["extend_mask"]] - theirs).max() < 4.0 / 65535.0


def test_blender_34_adjacent_faces_margin_is_its_extend_margin(margin):
    assert np.array_equal(margin["adjacent_faces_mask"], margin["extend_mask"])
    diff = np.abs(margin["adjacent_faces"].astype(np.int64) - margin["extend"].astype(np.int64))
    assert diff.max() <= 1


def test_bake_extend_padding_against_blenders_margin(margin, sample_mesh_path):
    high = load_mesh(sample_mesh_path("bunny.obj"))
    low = load_mesh(BLENDER / "bake_bunny_low.obj")
    mask = margin["extend_mask"]
    theirs = np.zeros(mask.shape + (3,), np.float32)
    theirs[mask] = margin["extend"] / 65535.0
    stats = {}
    for mode in ("nearest", "extend"):
        result = bake(
            high,
            low,
            settings=BakeSettings(
                maps=("normal",), size=256, front=0.02, rear=0.02, padding=int(margin["margin"]), padding_mode=mode
            ),
        )
        ours, valid = result.maps["normal"], result.uv_coverage > 0
        padded = mask & ~valid  # Blender's margin beyond our conservative edge texels
        a = _angles(ours[padded], theirs[padded])
        stats[mode] = (np.median(a), np.percentile(a, 95), np.mean(a > 10.0))
        inside = margin["baked"] & valid
        reference = load_texture(BLENDER / "bake_bunny_blender_normal.png").data[..., :3]
        assert np.percentile(_angles(ours[inside], reference[inside]), 99) < 0.5
    # measured on 11,939 texels: nearest median 3.1, p95 13.4, 9.5% over 10 degrees; extend 2.1, 10.5, 5.5%
    # (what is left: our first ring is baked at the island's edge, Blender's averaged from inside)
    assert stats["extend"][0] < 2.5 and stats["extend"][1] < 12.0 and stats["extend"][2] < 0.07
    assert stats["extend"][0] < stats["nearest"][0] and stats["extend"][2] < stats["nearest"][2]


# ---------------------------------------------------------------------------------------------- across a seam

AMP = 0.02


def _field(x, y):
    return AMP * np.sin(3.0 * x + 1.0) * np.cos(2.0 * y)


def _field_gradient(x, y):
    return 3.0 * AMP * np.cos(3.0 * x + 1.0) * np.cos(2.0 * y), -2.0 * AMP * np.sin(3.0 * x + 1.0) * np.sin(2.0 * y)


def _grid(n, lo, hi, z=None):
    t = np.linspace(lo, hi, n + 1)
    x, y = np.meshgrid(t, t)
    v = np.stack([x.ravel(), y.ravel(), (np.zeros_like(x) if z is None else z(x, y)).ravel()], 1)
    i = np.arange((n + 1) * n).reshape(n, n + 1)[:, :n].ravel()
    return v, np.concatenate([np.stack([i, i + 1, i + n + 2], 1), np.stack([i, i + n + 2, i + n + 1], 1)])


@pytest.fixture(scope="module")
def seam_pair():
    """The unit square cut at x = 0.5 into two UV charts, the right one turned 90 degrees; HIGH a smooth field.

    Left chart: (u, v) = (0.05, 0.1) + 0.4 (x, y); right: (u, v) = (0.9 - 0.4 y, 0.55 + 0.4 (x - 0.5)).
    """
    v, f = _grid(8, 0.0, 1.0)
    right = v[f].mean(1)[:, 0] > 0.5
    corner = v[f]  # (m, 3, 3)
    uv = np.where(
        right[:, None, None],
        np.stack([0.9 - 0.4 * corner[..., 1], 0.55 + 0.4 * (corner[..., 0] - 0.5)], -1),
        np.stack([0.05 + 0.4 * corner[..., 0], 0.1 + 0.4 * corner[..., 1]], -1),
    )
    low = Mesh(v, f, uv.reshape(-1, 2), np.arange(3 * len(f)).reshape(-1, 3))
    hv, hf = _grid(200, -0.2, 1.2, _field)
    return Mesh(hv, hf), low


def _bake_seam(seam_pair, mode, maps=("normal", "height", "bump")):
    high, low = seam_pair
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the split UVs: nothing to warn about but charts
        return bake(
            high,
            low,
            settings=BakeSettings(maps=maps, size=128, front=0.05, rear=0.05, padding=4, padding_mode=mode),
        )


def _beyond_the_seam(result, size=128):
    """Padding texels of the left chart beyond its seam edge (u = 0.25), away from its corners."""
    valid = result.uv_coverage > 0
    rows, cols = np.nonzero(~valid)
    u, v = (cols + 0.5) / size, 1.0 - (rows + 0.5) / size
    sel = (u > 0.25) & (u < 0.25 + 3.0 / size) & (v > 0.15) & (v < 0.45)
    return rows[sel], cols[sel], (u[sel] - 0.05) / 0.4, (v[sel] - 0.1) / 0.4


def test_adjacent_padding_continues_the_surface_across_the_seam(seam_pair):
    results = {mode: _bake_seam(seam_pair, mode) for mode in ("nearest", "adjacent")}
    rows, cols, x, y = _beyond_the_seam(results["adjacent"])
    assert len(rows) > 50
    gx, gy = _field_gradient(x, y)
    errors = {}
    for mode, result in results.items():
        h = result.maps["height"][rows, cols, 0]
        b = result.maps["bump"][rows, cols]
        # the left chart's frame: T = +x, B = +y, N = +z, so its tangent normal is normalize(-g_x, -g_y, 1)
        n = _unit(np.stack([-gx, -gy, np.ones_like(gx)], -1))
        errors[mode] = (
            np.abs(h - _field(x, y)).max(),
            np.median(np.abs(b - np.stack([gx / 0.4, gy / 0.4], -1))),
            np.degrees(
                np.arccos(np.clip((_unit(2.0 * result.maps["normal"][rows, cols] - 1.0) * n).sum(-1), -1, 1))
            ).max(),
        )
    # the heights, slopes (dh/du: the right chart's, turned 90 degrees) and normals (re-expressed in the left
    # chart's frame) of the surface beyond the seam; the nearest texel's copy is the seam's own
    # measured: height 2.2e-4 at most (1% of the amplitude; the nearest texel's copy 2.5e-3), slopes 1e-3 in
    # the median (of 0.15), normals 0.03 degrees at most (the copy's 0.38)
    height, slope, angle = errors["adjacent"]
    assert height < 0.02 * AMP and slope < 0.02 * 3.0 * AMP / 0.4 and angle < 0.1
    assert errors["nearest"][0] > 5 * height and errors["nearest"][1] > 5 * slope and errors["nearest"][2] > 4 * angle


def test_adjacent_padding_makes_lookups_by_the_seam_continuous(seam_pair):
    # bilinear lookups inside the left chart within 1.5 texels of the seam, at full and half resolution
    rng = np.random.default_rng(5)
    u = 0.25 - rng.random(3000) * 1.5 / 128
    v = 0.15 + rng.random(3000) * 0.3
    truth = _field((u - 0.05) / 0.4, (v - 0.1) / 0.4)
    worst = {}
    for mode in ("nearest", "extend", "adjacent"):
        img = _bake_seam(seam_pair, mode, maps=("height",)).maps["height"][..., 0]
        x, y = u * 128 - 0.5, (1.0 - v) * 128 - 0.5
        errors = []
        for _ in range(2):
            x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
            fx, fy = x - x0, y - y0
            got = (
                img[y0, x0] * (1 - fx) * (1 - fy)
                + img[y0, x0 + 1] * fx * (1 - fy)
                + img[y0 + 1, x0] * (1 - fx) * fy
                + img[y0 + 1, x0 + 1] * fx * fy
            )
            errors.append(np.percentile(np.abs(got - truth), 95))
            img = 0.25 * (img[0::2, 0::2] + img[1::2, 0::2] + img[0::2, 1::2] + img[1::2, 1::2])  # the next mip
            x, y = (x + 0.5) / 2 - 0.5, (y + 0.5) / 2 - 0.5
        worst[mode] = errors
    # measured p95 (mip 0 / 1): nearest 1.6e-4 / 3.2e-4, extend 1.5e-4 / 3.2e-4, adjacent 1.1e-4 / 4.4e-5. At
    # mip 0 the island's own edge texels dominate (baked at the edge's nearest point, up to half a texel
    # from their centre); at mip 1 the lookups reach the padding itself
    assert worst["adjacent"][0] < 0.85 * min(worst["nearest"][0], worst["extend"][0])
    assert worst["adjacent"][1] < 0.25 * min(worst["nearest"][1], worst["extend"][1])


def test_padding_modes_pad_the_same_texels_and_leave_the_baked_ones(seam_pair):
    results = {mode: _bake_seam(seam_pair, mode, maps=("height",)) for mode in ("nearest", "extend", "adjacent")}
    valid = results["nearest"].uv_coverage > 0
    for mode, result in results.items():
        assert np.array_equal(result.maps["height"][valid], results["nearest"].maps["height"][valid]), mode
        assert result.stats["padding_texels"][mode] > 0, mode
    # LOW's outer boundary has no face beyond it: the extend filter pads there
    counts = results["adjacent"].stats["padding_texels"]
    assert counts["adjacent"] > 0 and counts["extend"] > 0 and counts["nearest"] == 0
