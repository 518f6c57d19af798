"""Tests for mip-maps and summed-area tables (reliefkit.textures._filtering).

Reference values are brute-force area averages over the texels of scikit-image's
brick photograph, computed here with explicit per-texel overlap weights.
"""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.textures import MipMap, SummedAreaTable, Texture, footprint_texels, sample


def _brute_box(img: np.ndarray, uv, half, mode: str) -> np.ndarray:
    """Exact average of the piecewise-constant image over a UV box (overlap-weighted texels)."""
    h, w = img.shape[:2]
    x0, x1 = (uv[0] - half[0]) * w, (uv[0] + half[0]) * w
    y0, y1 = (1 - uv[1] - half[1]) * h, (1 - uv[1] + half[1]) * h
    if mode == "clamp":
        x0, x1, y0, y1 = np.clip(x0, 0, w), np.clip(x1, 0, w), np.clip(y0, 0, h), np.clip(y1, 0, h)
    cols = np.arange(int(np.floor(x0)), int(np.ceil(x1)))
    rows = np.arange(int(np.floor(y0)), int(np.ceil(y1)))
    wc = np.clip(np.minimum(cols + 1, x1) - np.maximum(cols, x0), 0, None)
    wr = np.clip(np.minimum(rows + 1, y1) - np.maximum(rows, y0), 0, None)
    if mode == "mirror":

        def fold(i, n):
            m = np.mod(i, 2 * n)
            return np.where(m < n, m, 2 * n - 1 - m)

        ri, ci = fold(rows, h), fold(cols, w)
    else:
        ri, ci = np.mod(rows, h), np.mod(cols, w)
    sub = img[ri][:, ci].astype(np.float64)
    return np.einsum("r,c,rck->k", wr, wc, sub) / (wr.sum() * wc.sum())


@pytest.fixture(scope="module")
def brick_rgb() -> np.ndarray:
    """A 150 x 123 crop of skimage's brick (odd sizes), three channels with different gains."""
    import skimage.data

    g = skimage.data.brick()[100:250, 37:160].astype(np.float32) / 255.0
    return np.stack([g, g**2, 1 - g], axis=-1)


@pytest.mark.parametrize("mode", ["wrap", "clamp", "mirror"])
def test_summed_area_table_box_matches_brute_force(brick_rgb, mode):
    sat = SummedAreaTable(brick_rgb, address_mode=mode)
    rng = np.random.default_rng(5)
    # boxes cross the borders (for clamp the centre stays inside, so some of the box does too)
    # and range from sub-texel to 0.6 of the image
    uv = rng.uniform(0.0, 1.0, size=(40, 2)) if mode == "clamp" else rng.uniform(-0.2, 1.2, size=(40, 2))
    half = rng.uniform(0.001, 0.3, size=(40, 2))
    got = sat.box(uv, half)
    expected = np.stack([_brute_box(brick_rgb, c, e, mode) for c, e in zip(uv, half)])
    assert got.shape == (40, 3) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, atol=2e-6)


def test_summed_area_table_wrap_box_larger_than_image(brick_rgb):
    # a box of 3 x 2 whole tiles averages to the image mean, wherever it sits
    sat = SummedAreaTable(brick_rgb, address_mode="wrap")
    got = sat.box(np.array([[0.37, 0.81]]), np.array([1.5, 1.0]))
    np.testing.assert_allclose(got[0], brick_rgb.reshape(-1, 3).mean(axis=0, dtype=np.float64), atol=1e-6)


def test_summed_area_table_zero_box_is_texel(brick_rgb):
    sat = SummedAreaTable(brick_rgb)
    h, w = brick_rgb.shape[:2]
    uv = np.array([[(7 + 0.3) / w, 1 - (11 + 0.6) / h]])  # inside texel row 11, column 7
    np.testing.assert_array_equal(sat.box(uv, 0.0)[0], brick_rgb[11, 7])


def test_summed_area_table_clamp_clips(brick_rgb):
    # a box hanging off the left edge averages only its part inside the image
    sat = SummedAreaTable(brick_rgb, address_mode="clamp")
    h, w = brick_rgb.shape[:2]
    got = sat.box(np.array([[0.0, 0.5]]), np.array([10 / w, 0.5]))
    np.testing.assert_allclose(got[0], brick_rgb[:, :10].reshape(-1, 3).mean(axis=0, dtype=np.float64), atol=1e-6)


def test_summed_area_table_bad_input_raises(brick_rgb):
    sat = SummedAreaTable(brick_rgb)
    with pytest.raises(InputError, match="half_extent_uv"):
        sat.box(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(InputError, match="NaN"):
        sat.box(np.array([[np.nan, 0.0]]), 0.1)
    with pytest.raises(InputError, match="address mode"):
        SummedAreaTable(brick_rgb, address_mode="border")


def test_mipmap_levels_power_of_two_are_box_means(brick):
    mip = MipMap(brick)
    assert mip.n_levels == 10  # 512 -> 1
    assert [lv.shape[:2] for lv in mip.levels][:3] == [(512, 512), (256, 256), (128, 128)]
    level3 = brick.reshape(64, 8, 64, 8).mean(axis=(1, 3))
    np.testing.assert_allclose(mip.levels[3].data[:, :, 0], level3, atol=1e-6)
    np.testing.assert_allclose(mip.levels[-1].data[0, 0, 0], brick.mean(dtype=np.float64), atol=1e-6)


def test_mipmap_odd_sizes_keep_mean(brick_rgb):
    mip = MipMap(brick_rgb)
    shapes = [lv.shape[:2] for lv in mip.levels]
    assert shapes[:3] == [(150, 123), (75, 62), (38, 31)] and shapes[-1] == (1, 1)
    mean = brick_rgb.reshape(-1, 3).mean(axis=0, dtype=np.float64)
    for lv in mip.levels:
        # every coarse texel is the exact area average of the finer texels it covers
        np.testing.assert_allclose(lv.data.reshape(-1, 3).mean(axis=0, dtype=np.float64), mean, atol=2e-6)


def test_mipmap_odd_level_equals_area_average(brick_rgb):
    # level 1 texel (r, c) of a 150 x 123 image covers columns [c 123/62, (c+1) 123/62] of level 0
    mip = MipMap(brick_rgb)
    level1 = mip.levels[1]
    rng = np.random.default_rng(3)
    h1, w1 = level1.height, level1.width
    for r, c in zip(rng.integers(0, h1, 10), rng.integers(0, w1, 10)):
        centre = np.array([(c + 0.5) / w1, 1 - (r + 0.5) / h1])
        expected = _brute_box(brick_rgb, centre, (0.5 / w1, 0.5 / h1), "wrap")
        np.testing.assert_allclose(level1.data[r, c], expected, atol=2e-6)


def test_mipmap_footprint_one_is_bilinear(brick):
    mip = MipMap(brick)
    uv = np.random.default_rng(1).random((100, 2))
    np.testing.assert_allclose(mip.sample(uv, 1.0), sample(brick, uv), atol=1e-6)
    np.testing.assert_allclose(mip.sample(uv, 0.25), sample(brick, uv), atol=1e-6)


def test_mipmap_integer_levels_and_blend(brick):
    mip = MipMap(brick, address_mode="clamp")
    uv = np.random.default_rng(2).random((50, 2))
    at2 = sample(mip.levels[2], uv, address_mode="clamp")
    at3 = sample(mip.levels[3], uv, address_mode="clamp")
    np.testing.assert_allclose(mip.sample(uv, 4.0), at2, atol=1e-6)
    # footprint 2^2.25: a quarter of the way from level 2 to level 3
    np.testing.assert_allclose(mip.sample(uv, 2**2.25), 0.75 * at2 + 0.25 * at3, atol=1e-6)
    # footprints beyond the image read the 1 x 1 level: the image mean
    np.testing.assert_allclose(mip.sample(uv, 1e6), brick.mean(dtype=np.float64), atol=1e-6)


def test_mipmap_approximates_box_average(brick):
    """Averaging 16 x 16-texel boxes: the mip-map is far closer to the truth than point sampling."""
    sat = SummedAreaTable(brick)
    mip = MipMap(brick)
    uv = np.random.default_rng(9).random((400, 2))
    truth = sat.box(uv, 8 / 512)
    err_mip = np.abs(mip.sample(uv, 16.0) - truth).mean()
    err_point = np.abs(sample(brick, uv) - truth).mean()
    assert err_mip < 0.5 * err_point


def test_mipmap_bad_input_raises(brick):
    mip = MipMap(Texture(brick))
    with pytest.raises(InputError, match="footprint"):
        mip.sample(np.zeros((4, 2)), -1.0)
    with pytest.raises(InputError, match="footprint"):
        mip.sample(np.zeros((4, 2)), np.ones(3))
    with pytest.raises(InputError, match="uv"):
        mip.sample(np.zeros((4, 3)), 1.0)


def test_footprint_texels_is_longer_axis():
    # du/dx = 2 texels of a 64-wide image, dv/dy = 3 texels of a 32-high one
    got = footprint_texels(np.array([[2 / 64, 0.0]]), np.array([[0.0, 3 / 32]]), (32, 64))
    np.testing.assert_allclose(got, [3.0])


def test_filters_approach_supersampled_checker():
    """Minified checker (8-texel squares seen through 12-texel pixels): both filters beat point sampling.

    Ground truth is a 32 x 32 supersampling of each pixel's box with nearest reads,
    independent of either filter.
    """
    from reliefkit.textures import procedural_image

    tex = procedural_image("checker", 128, frequency=16)
    rng = np.random.default_rng(21)
    uv = rng.random((60, 2))
    half = 6 / 128
    grid = (np.arange(32) + 0.5) / 32 * 2 - 1  # offsets in [-1, 1]
    offsets = np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2) * half
    truth = sample(tex, (uv[:, None, :] + offsets[None]).reshape(-1, 2), filter="nearest").reshape(60, -1).mean(1)
    point = np.abs(sample(tex, uv)[:, 0] - truth).mean()
    sat = np.abs(SummedAreaTable(tex).box(uv, half)[:, 0] - truth).mean()
    mip = np.abs(MipMap(tex).sample(uv, 12.0)[:, 0] - truth).mean()
    assert sat < 0.02  # exact box average; what is left is the supersampling error
    assert mip < 0.5 * point and sat < 0.1 * point
