"""Tests for texture sampling and M_T (reliefkit.textures._sampling, _transform).

Texel (r, c) of an H x W image has its centre at u = (c + 0.5) / W,
v = 1 - (r + 0.5) / H (docs/conventions.md); hand-computed values below follow from it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.textures import FILTERS, TextureTransform, address, sample, texel_centers, uv_to_texel

# a 2 x 3 image: row 0 (top) = 0, 1, 2; row 1 (bottom) = 3, 4, 5
SMALL = np.arange(6, dtype=np.float32).reshape(2, 3)


def _uv(c: float, r: float, shape=(2, 3)) -> np.ndarray:
    """UV of continuous texel position (column c, row r)."""
    h, w = shape
    return np.array([[(c + 0.5) / w, 1 - (r + 0.5) / h]])


@pytest.mark.parametrize("filter", FILTERS)
def test_sample_at_texel_centres_returns_texels(brick, filter):
    uv = texel_centers(*brick.shape)
    got = sample(brick, uv, filter=filter)
    assert got.shape == brick.shape + (1,) and got.dtype == np.float32
    np.testing.assert_allclose(got[:, :, 0], brick, atol=1e-6)


def test_texel_centers_and_uv_to_texel_agree():
    uv = texel_centers(4, 7)
    x, y = uv_to_texel(uv, (4, 7))
    np.testing.assert_allclose(x, np.broadcast_to(np.arange(7), (4, 7)), atol=1e-12)
    np.testing.assert_allclose(y, np.broadcast_to(np.arange(4)[:, None], (4, 7)), atol=1e-12)
    assert uv[0, 0, 1] > uv[-1, 0, 1]  # row 0 is the top


def test_sample_bilinear_midway_hand_computed():
    # halfway between columns 0 and 1 of the top row: (0 + 1) / 2
    assert sample(SMALL, _uv(0.5, 0))[0, 0] == pytest.approx(0.5)
    # halfway between rows: (1 + 4) / 2
    assert sample(SMALL, _uv(1, 0.5))[0, 0] == pytest.approx(2.5)
    # centre of the 2 x 2 block of columns 1, 2: (1 + 2 + 4 + 5) / 4
    assert sample(SMALL, _uv(1.5, 0.5))[0, 0] == pytest.approx(3.0)
    # a quarter of the way from column 0 to 1 and from row 0 to 1: bilinear weights
    expected = 0.75 * (0.75 * 0 + 0.25 * 1) + 0.25 * (0.75 * 3 + 0.25 * 4)
    assert sample(SMALL, _uv(0.25, 0.25))[0, 0] == pytest.approx(expected)


@pytest.mark.parametrize(
    "mode, expected",
    [
        # u = 0 is half a texel left of column 0: wrap mixes in column 2, clamp and mirror repeat column 0
        ("wrap", (0 + 2) / 2),
        ("clamp", 0.0),
        ("mirror", 0.0),
    ],
)
def test_sample_address_modes_at_left_border(mode, expected):
    assert sample(SMALL, np.array([[0.0, 0.75]]), address_mode=mode)[0, 0] == pytest.approx(expected)


@pytest.mark.parametrize(
    "mode, expected",
    [
        # one and a half texels left of column 0: wrap -> between columns 1 and 2, clamp -> column 0,
        # mirror (GL_MIRRORED_REPEAT: ..., 1, 0 | 0, 1, 2 | 2, 1, ...) -> between columns 1 and 0
        ("wrap", (1 + 2) / 2),
        ("clamp", 0.0),
        ("mirror", (1 + 0) / 2),
    ],
)
def test_sample_address_modes_beyond_border(mode, expected):
    assert sample(SMALL, _uv(-1.5, 0), address_mode=mode)[0, 0] == pytest.approx(expected)


def test_address_integer_indices():
    idx = np.arange(-4, 8)
    np.testing.assert_array_equal(address(idx, 3, "wrap"), np.mod(idx, 3))
    np.testing.assert_array_equal(address(idx, 3, "clamp"), np.clip(idx, 0, 2))
    np.testing.assert_array_equal(address(idx, 3, "mirror"), [2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0, 1])


@pytest.mark.parametrize("filter", FILTERS)
def test_sample_wrap_is_periodic(brick, rng, filter):
    uv = rng.random((200, 2))
    np.testing.assert_allclose(
        sample(brick, uv + [3.0, -2.0], filter=filter), sample(brick, uv, filter=filter), atol=1e-5
    )


@pytest.mark.parametrize("filter", ["bilinear", "bicubic"])
def test_sample_mirror_is_symmetric_about_borders(brick, rng, filter):
    uv = rng.random((200, 2))
    a = sample(brick, uv, filter=filter, address_mode="mirror")
    np.testing.assert_allclose(sample(brick, -uv, filter=filter, address_mode="mirror"), a, atol=1e-5)
    np.testing.assert_allclose(sample(brick, 2 - uv, filter=filter, address_mode="mirror"), a, atol=1e-5)


@pytest.mark.parametrize("filter", ["bilinear", "bicubic"])
def test_sample_reproduces_linear_ramp(rng, filter):
    """Bilinear and Catmull-Rom reproduce polynomials of degree 1 exactly (Keys 1981)."""
    h, w = 16, 20
    rows, cols = np.mgrid[0:h, 0:w]
    ramp = (0.01 * cols + 0.02 * rows + 0.1).astype(np.float32)
    # interior points: the 4 x 4 bicubic taps stay inside, so addressing plays no part
    c = rng.uniform(1, w - 3, 300)
    r = rng.uniform(1, h - 3, 300)
    uv = np.stack([(c + 0.5) / w, 1 - (r + 0.5) / h], axis=1)
    got = sample(ramp, uv, filter=filter, address_mode="clamp")[:, 0]
    np.testing.assert_allclose(got, 0.01 * c + 0.02 * r + 0.1, atol=1e-5)


def test_sample_nearest_picks_containing_texel():
    # anywhere inside texel (r=1, c=2) returns 5
    for dc, dr in [(-0.49, -0.49), (0.49, 0.49), (0.0, 0.3)]:
        assert sample(SMALL, _uv(2 + dc, 1 + dr), filter="nearest")[0, 0] == 5


def test_sample_keeps_leading_shape_and_channels(rng):
    img = rng.random((5, 6, 3)).astype(np.float32)
    assert sample(img, np.zeros((2, 4, 2))).shape == (2, 4, 3)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"filter": "lanczos"}, "unknown filter"), ({"address_mode": "border"}, "unknown address mode")],
)
def test_sample_bad_options_raise(kwargs, match):
    with pytest.raises(InputError, match=match):
        sample(SMALL, np.zeros((1, 2)), **kwargs)


def test_sample_bad_uv_raises():
    with pytest.raises(InputError, match="uv must have shape"):
        sample(SMALL, np.zeros((4, 3)))
    with pytest.raises(InputError, match="NaN"):
        sample(SMALL, np.array([[0.5, np.nan]]))


# -- M_T ----------------------------------------------------------------------------------------
def test_texture_transform_quarter_cylinder_seed():
    h = 2.5
    mt = TextureTransform.scale(math.pi / 2, h)
    # u = s pi/2, v = t h
    np.testing.assert_allclose(mt.to_surface([[1.0, 1.0], [0.5, 0.2]]), [[math.pi / 2, h], [math.pi / 4, 0.5]])
    # s = 2u/pi, t = v/h
    np.testing.assert_allclose(mt.to_texture([[math.pi / 4, h / 2]]), [[0.5, 0.5]])


def test_texture_transform_inverse_round_trip(rng):
    mt = TextureTransform(a_u=2.0, b_u=0.5, c_u=-0.3, a_v=-0.25, b_v=1.5, c_v=0.7)
    st = rng.random((100, 2))
    np.testing.assert_allclose(mt.to_texture(mt.to_surface(st)), st, atol=1e-12)
    inv = mt.inverse()
    np.testing.assert_allclose(inv.to_surface(mt.to_surface(st)), st, atol=1e-12)
    np.testing.assert_allclose(inv.inverse().matrix, mt.matrix, atol=1e-12)
    np.testing.assert_allclose(mt.jacobian() @ mt.matrix[:, :2], np.eye(2), atol=1e-12)
    assert TextureTransform.from_dict(mt.to_dict()) == mt
    assert TextureTransform.from_matrix(np.vstack([mt.matrix, [0, 0, 1]])) == mt


def test_texture_transform_identity_and_singular():
    assert TextureTransform().is_identity() and TextureTransform.identity().is_identity()
    assert not TextureTransform.scale(2, 1).is_identity()
    with pytest.raises(InputError, match="singular"):
        TextureTransform(a_u=1, b_u=2, a_v=2, b_v=4)
    with pytest.raises(InputError, match="finite"):
        TextureTransform(a_u=float("nan"))
    with pytest.raises(InputError, match="2x3 or 3x3"):
        TextureTransform.from_matrix(np.eye(2))


def test_sample_with_transform_reads_inverse(brick, rng):
    # a general affine M_T: sampling at surface (u, v) reads the texture at (s, t) = M_T^-1 (u, v)
    mt = TextureTransform(a_u=2.0, b_u=0.3, c_u=0.1, a_v=0.0, b_v=0.5, c_v=-0.2)
    uv = rng.random((300, 2))
    np.testing.assert_allclose(sample(brick, uv, transform=mt), sample(brick, mt.to_texture(uv)), atol=1e-6)
    np.testing.assert_array_equal(sample(brick, uv, transform=TextureTransform()), sample(brick, uv))
