"""Edge padding and the map building of :func:`reliefkit.bake._accumulate.finish`, against plain references.

The compiled kernels (``_maps.pad_sources``, ``_accumulate._finish_map``) replace numpy and
scipy formulations; these tests hold them to those formulations: padding against scipy's
exact Euclidean distance transform of the whole map, the maps and ranges against the numpy
steps they fuse (bit for bit), on small maps with every edge case the kernels branch on
(rows not a multiple of 8 texels, masks touching the border, no / all valid texels, ...).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.ndimage import binary_dilation, distance_transform_edt

from reliefkit.bake import BakeSettings
from reliefkit.bake._accumulate import (
    SUM_CHANNELS,
    Accumulation,
    _build,
    _maps_and_ranges,
    _valid_runs_of,
    finish,
)
from reliefkit.bake._maps import height_gradient, pad, pad_sources

# ------------------------------------------------------------------ padding


def _texel_ids(h: int, w: int, nch: int) -> np.ndarray:
    """(H, W, C) float32 image whose channels name the texel: r * W + c, then r, then c (exact in float32)."""
    r, c = np.mgrid[0:h, 0:w]
    planes = [r * w + c, r, c][:nch] + [r * w + c] * max(0, nch - 3)
    return np.stack(planes, axis=-1).astype(np.float32)


def _squared(dist: np.ndarray) -> np.ndarray:
    """Integer squared distances from scipy's Euclidean ones (square roots of integers)."""
    return np.rint(dist.astype(np.float64) ** 2).astype(np.int64)


def _assert_padded(before: np.ndarray, after: np.ndarray, valid: np.ndarray, padding: int) -> None:
    """``after`` is ``before`` padded exactly: checked against scipy's whole-map distance transform.

    Every invalid texel within ``padding`` (Euclidean, texel centres) of a valid one holds the
    value of a valid texel at exactly the minimal distance (ties: any of them); every other
    texel is untouched. ``before`` holds texel ids (:func:`_texel_ids`) on valid texels.
    """
    h, w = valid.shape
    if valid.any() and padding > 0:
        dist = distance_transform_edt(~valid)
        filled = ~valid & (dist <= padding)
    else:
        dist = np.full(valid.shape, np.inf)
        filled = np.zeros(valid.shape, bool)
    # untouched: valid texels and invalid ones beyond the radius
    assert np.array_equal(after[~filled], before[~filled])
    if not filled.any():
        return
    src = after[filled][:, 0].astype(np.int64)  # channel 0 is the source's flat index
    sr, sc = np.divmod(src, w)
    assert valid[sr, sc].all(), "a texel was filled from an invalid one"
    # all channels of a filled texel come from the same source texel
    assert np.array_equal(after[filled], before[sr, sc])
    rr, cc = np.nonzero(filled)
    # a nearest valid texel: its distance is the minimal one, compared as exact integer squares
    # (np.hypot may round differently from scipy's sqrt by an ulp)
    assert np.array_equal((sr - rr) ** 2 + (sc - cc) ** 2, _squared(dist[filled]))


def _pad_and_check(valid: np.ndarray, padding: int, nch: int = 1, **kw) -> None:
    h, w = valid.shape
    before = np.where(valid[..., None], _texel_ids(h, w, nch), np.float32(-1.0))
    after = before.copy()
    pad([after], valid, padding, **kw)
    _assert_padded(before, after, valid, padding)


@pytest.mark.parametrize("shape", [(70, 90), (33, 17), (1, 50), (50, 1), (64, 64), (9, 200)])
@pytest.mark.parametrize("padding", [1, 3, 8, 15])
def test_pad_fills_each_texel_from_a_nearest_valid_texel(rng, shape, padding):
    # islands (dilated seeds) and scattered single texels: straight and ragged coverage edges
    seeds = rng.random(shape) < 0.01
    valid = binary_dilation(seeds, iterations=int(rng.integers(0, 4))) | (rng.random(shape) < 0.002)
    if not valid.any():
        valid[shape[0] // 2, shape[1] // 2] = True
    _pad_and_check(valid, padding, nch=int(rng.choice([1, 3])))


@pytest.mark.parametrize("nch", [1, 2, 3, 4])
def test_pad_fills_every_channel_of_several_images_alike(rng, nch):
    valid = binary_dilation(rng.random((41, 67)) < 0.01, iterations=2)
    h, w = valid.shape
    first = np.where(valid[..., None], _texel_ids(h, w, nch), np.float32(-1.0))
    second = np.where(valid[..., None], _texel_ids(h, w, 1) * 2.0, np.float32(-1.0)).astype(np.float32)
    a, b = first.copy(), second.copy()
    pad([a, b], valid, 6)
    _assert_padded(first, a, valid, 6)
    # the second image (one shared mask) took its values from the very same texels
    filled = a[..., 0] != first[..., 0]
    assert np.array_equal(b[filled][:, 0], 2.0 * a[filled][:, 0])
    assert np.array_equal(b[~filled], second[~filled])


def test_pad_random_masks_match_the_distance_transform(rng):
    # dense and sparse noise, widths on both sides of multiples of 8 (the kernels read 8 texels a word)
    for _ in range(60):
        h, w = (int(x) for x in rng.integers(1, 48, 2))
        valid = rng.random((h, w)) < rng.choice([0.003, 0.05, 0.3, 0.7, 0.97])
        _pad_and_check(valid, int(rng.integers(1, 20)))


def test_pad_valid_texels_on_the_border_and_corners():
    valid = np.zeros((31, 45), bool)
    valid[0, 0] = valid[-1, -1] = valid[0, -1] = True  # three corners
    valid[:, 0] = True  # first column
    _pad_and_check(valid, 7, nch=3)
    only_last_row = np.zeros((20, 23), bool)
    only_last_row[-1, 5:9] = True
    _pad_and_check(only_last_row, 4)


def test_pad_no_valid_all_valid_padding_zero_leave_images_alone(rng):
    image = rng.random((16, 24, 3)).astype(np.float32)
    for valid, padding in (
        (np.zeros((16, 24), bool), 8),
        (np.ones((16, 24), bool), 8),
        (rng.random((16, 24)) < 0.3, 0),
    ):
        after = image.copy()
        pad([after], valid, padding)
        assert np.array_equal(after, image)
        dst, src = pad_sources(valid, padding)
        assert len(dst) == len(src) == 0
    pad([], rng.random((16, 24)) < 0.3, 8)  # no image: nothing to do


def test_pad_larger_than_the_map_fills_everything(rng):
    valid = np.zeros((13, 29), bool)
    valid[6, 3] = True
    valid[2, 20] = True
    _pad_and_check(valid, 1000, nch=2)
    image = np.where(valid, 1.0, 0.0).astype(np.float32)[..., None]
    pad([image], valid, 1000)
    assert np.all(image == 1.0)


def test_pad_accepts_block_views_other_dtypes_and_strided_images(rng):
    # ``block`` is accepted (and unused); a non-contiguous mask, a float64 and a strided image take
    # the fallbacks, with the same result
    valid = binary_dilation(rng.random((40, 60)) < 0.01, iterations=2)
    valid_t = np.ascontiguousarray(valid.T).T  # a transposed, non C-contiguous view
    h, w = valid.shape
    ref = np.where(valid[..., None], _texel_ids(h, w, 3), np.float32(-1.0))
    fast = ref.copy()
    pad([fast], valid, 5, block=16)
    as64 = ref.astype(np.float64)
    pad([as64], valid_t, 5)
    strided = np.zeros((h, w, 6), np.float32)[..., ::2]
    strided[...] = ref
    pad([strided], valid, 5)
    _assert_padded(ref, fast, valid, 5)
    assert np.array_equal(as64, fast.astype(np.float64))
    assert np.array_equal(strided, fast)
    flat2d = ref[..., 0].copy()  # (H, W) images as one channel
    pad([flat2d], valid, 5)
    assert np.array_equal(flat2d, fast[..., 0])


def test_pad_rejects_an_image_of_another_shape():
    with pytest.raises(ValueError):
        pad([np.zeros((4, 5, 1), np.float32)], np.ones((5, 4), bool), 2)


def test_pad_sources_are_row_major_and_at_the_distance_of_the_nearest(rng):
    valid = binary_dilation(rng.random((57, 83)) < 0.005, iterations=3)
    dst, src = pad_sources(valid, 9)
    assert dst.dtype == src.dtype == np.int64
    assert np.all(np.diff(dst) > 0)  # each filled texel once, in row-major order
    h, w = valid.shape
    dist = distance_transform_edt(~valid)
    expected = np.flatnonzero(~valid & (dist <= 9))
    assert np.array_equal(dst, expected)
    dr, dc = np.divmod(dst, w)
    sr, sc = np.divmod(src, w)
    assert valid[sr, sc].all()
    assert np.array_equal((dr - sr) ** 2 + (dc - sc) ** 2, _squared(dist.ravel()[dst]))


# ------------------------------------------------------------------ runs of valid texels


def test_valid_runs_and_chart_clearing_match_numpy(rng):
    for n in (1, 7, 8, 9, 63, 64, 65, 1000, 4099):
        for density in (0.0, 0.05, 0.5, 0.95, 1.0):
            valid = rng.random(n) < density
            valid[: int(rng.integers(0, 3))] = bool(rng.integers(0, 2))  # runs touching the start
            chart = rng.integers(0, 5, n).astype(np.int32)
            expected_chart = np.where(valid, chart, -1)
            runs = _valid_runs_of(valid, chart)
            edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
            expected = np.stack([np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)], axis=1).ravel()
            assert np.array_equal(runs, expected)
            assert np.array_equal(chart, expected_chart)
    # an unaligned mask (a view one byte in) reads the same
    base = rng.random(301) < 0.4
    assert np.array_equal(_valid_runs_of(base[1:]), _valid_runs_of(base[1:].copy()))


# ------------------------------------------------------------------ maps and ranges


def _numpy_maps(acc: Accumulation, valid: np.ndarray, settings: BakeSettings, tangent: bool) -> dict:
    """The maps as plain numpy computes them (the formulation the kernels replaced)."""
    s = settings
    h, w = s.shape
    want = set(s.maps)
    count = np.maximum(acc.n_valid, 1)
    sums = acc.sums
    maps = {}
    height = sums.pop("height")
    if s.samples != 1:
        height /= count
    height = height.reshape(h, w)
    if "height" in want:
        maps["height"] = height[..., None]
    if "bump" in want:
        maps["bump"] = height_gradient(height, acc.chart.reshape(h, w))
    if "normal" in want:
        nrm = sums.pop("normal")
        if s.samples != 1:
            length = np.sqrt(np.einsum("ij,ij->i", nrm, nrm))[:, None]
            nrm /= np.where(length > 0, length, 1.0)
        nrm[~valid] = np.array([0.0, 0.0, 1.0] if tangent else [0.0, 0.0, 0.0], np.float32)
        if s.y == "directx":
            nrm[:, 1] *= -1.0
        nrm += 1.0
        nrm *= 0.5
        maps["normal"] = nrm.reshape(h, w, 3)
    if "ao" in want:
        ao = sums.pop("ao") / count
        ao[~valid] = 1.0
        maps["ao"] = ao.reshape(h, w, 1)
    if "position" in want:
        maps["position"] = (sums.pop("position") / count[:, None]).reshape(h, w, 3)
    if "curvature" in want:
        maps["curvature"] = (sums.pop("curvature") / count).reshape(h, w, 1)
    return {name: maps[name] for name in s.maps}


def _numpy_ranges(maps: dict, valid: np.ndarray) -> dict:
    if not valid.any():
        return {}
    return {
        name: [float(m.reshape(len(valid), -1)[valid].min()), float(m.reshape(len(valid), -1)[valid].max())]
        for name, m in maps.items()
    }


def _random_accumulation(rng, settings: BakeSettings, *, empty: bool = False) -> Accumulation:
    h, w = settings.shape
    acc = Accumulation.zeros(settings, (0, h))
    n = h * w
    # coverage in islands, rows not a multiple of 8 texels, some islands on the border
    valid = binary_dilation(rng.random((h, w)) < 0.02, iterations=2).ravel()
    if empty:
        valid[:] = False
    k = settings.samples
    acc.n_valid[:] = np.where(valid, rng.integers(1, k + 1, n), 0).astype(np.uint8)
    acc.n_hit[:] = acc.n_valid
    acc.n_cov[:] = np.where(valid | (rng.random(n) < 0.1), k, 0).astype(np.uint8)
    acc.chart[:] = np.where(rng.random(n) < 0.9, rng.integers(0, 3, n), -1).astype(np.int32)
    for name, arr in acc.sums.items():
        values = rng.normal(size=arr.shape).astype(np.float32)
        if name == "normal" and k == 1:
            values /= np.linalg.norm(values, axis=1, keepdims=True)  # one sample: already unit
        if name == "normal":
            values[::97] = 0.0  # zero-length sums stay zero
        # invalid texels hold what a bake leaves there (zeros), but the maps must not depend on it
        arr[:] = np.where(valid.reshape((n,) + (1,) * (arr.ndim - 1)), values, np.float32(0.0))
    return acc


ALL_MAPS = tuple(SUM_CHANNELS) + ("bump",)


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("tangent,y", [(True, "opengl"), (True, "directx"), (False, "opengl")])
def test_fused_maps_and_ranges_equal_the_numpy_formulation(rng, samples, tangent, y):
    settings = BakeSettings(
        maps=ALL_MAPS, size=(37, 53), samples=samples, padding=0, y=y, normal_space="tangent" if tangent else "object"
    )
    acc = _random_accumulation(rng, settings)
    reference = copy.deepcopy(acc)
    valid = acc.n_valid > 0
    np.copyto(reference.chart, np.int32(-1), where=~valid)
    expected = _numpy_maps(reference, valid, settings, tangent)
    runs = _valid_runs_of(valid, acc.chart)
    maps, ranges = _maps_and_ranges(acc, runs, settings=settings, tangent=tangent)
    assert list(maps) == list(ALL_MAPS) == list(ranges)
    for name in ALL_MAPS:
        assert maps[name].dtype == np.float32 and maps[name].shape == expected[name].shape, name
        # bit for bit: the same float32 operations in the same order
        assert np.array_equal(maps[name], expected[name]), name
    assert ranges == _numpy_ranges(expected, valid)


def test_ranges_propagate_nan_of_valid_texels_only(rng):
    maps = {"a": rng.normal(size=(12, 10, 3)).astype(np.float32), "b": rng.normal(size=(12, 10, 1)).astype(np.float32)}
    valid = rng.random(120) < 0.5
    i_valid, i_invalid = np.flatnonzero(valid)[3], np.flatnonzero(~valid)[2]
    maps["a"].reshape(120, 3)[i_invalid, 1] = np.nan  # outside the coverage: ignored
    maps["b"].reshape(120)[i_valid] = np.nan  # inside: numpy's min / max are nan
    runs = _valid_runs_of(valid)
    assert _build(maps["a"], 3, runs) == _numpy_ranges({"a": maps["a"]}, valid)["a"]
    assert np.isnan(_build(maps["b"], 1, runs)).all()


def _finish_info() -> dict:
    return {
        "front": 0.1,
        "rear": 0.1,
        "ao_distance": 0.5,
        "uv_outside": 0,
        "high": {},
        "low": {},
        "timings": {},
        "warnings": [],
    }


@pytest.mark.parametrize("size", [(40, 56), (520, 512)])  # the larger map finds its pad sources on a thread
def test_finish_pads_the_fused_maps(rng, size):
    # nearest: the padding whose sources this test knows (the other modes: test_bake_padding_modes.py)
    settings = BakeSettings(
        maps=("normal", "height", "ao", "bump"), size=size, samples=1, padding=6, padding_mode="nearest"
    )
    acc = _random_accumulation(rng, settings)
    acc.info = _finish_info()
    reference = copy.deepcopy(acc)
    valid = acc.n_valid > 0
    np.copyto(reference.chart, np.int32(-1), where=~valid)
    expected = _numpy_maps(reference, valid, settings, True)
    result = finish(acc, settings=settings, tangent=True)
    assert result.stats["ranges"] == _numpy_ranges(expected, valid)
    assert {"maps", "padding"} <= set(result.timings)
    h, w = size
    mask = valid.reshape(h, w)
    dist = distance_transform_edt(~mask)
    filled = ~mask & (dist <= 6)
    # the source of each filled texel, from padding an image of texel ids with the same mask
    ids = np.where(mask[..., None], _texel_ids(h, w, 1), np.float32(-1.0))
    pad([ids], mask, 6)
    for name, m in result.maps.items():
        # padding only changes the filled texels ...
        assert np.array_equal(m[~filled], expected[name][~filled]), name
        # ... each to the value of a valid texel at the minimal distance (the one pad() picks, too)
        sr, sc = np.divmod(ids[filled][:, 0].astype(np.int64), w)
        assert np.array_equal(m[filled], expected[name][sr, sc]), name


def test_finish_with_no_valid_texel_has_no_ranges(rng):
    settings = BakeSettings(maps=("normal", "height"), size=(16, 24), samples=1, padding=4)
    acc = _random_accumulation(rng, settings, empty=True)
    acc.n_hit[:] = acc.n_cov  # every covered sample hit (so finish does not raise), none valid
    acc.info = _finish_info()
    result = finish(acc, settings=settings, tangent=True)
    assert result.stats["ranges"] == {}
    assert np.all(result.maps["normal"] == np.array([0.5, 0.5, 1.0], np.float32))
    assert np.all(result.maps["height"] == 0.0)
