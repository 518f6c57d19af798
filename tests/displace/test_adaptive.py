"""Adaptive subdivision: meets its bound, conforming, no slivers, far fewer faces than uniform."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.displace import DisplaceSettings, displace, refine_adaptive, subdivide
from reliefkit.errors import InputError
from reliefkit.mesh import corner_angles, is_watertight
from reliefkit.textures import Texture


def test_refine_adaptive_meets_texel_bound(spot, mesh_edge_lengths):
    shape = (256, 256)
    m = refine_adaptive(spot, np.zeros((spot.n_vertices, 0)), metric="texels", bound=1.0, texture_shape=shape).mesh
    assert mesh_edge_lengths(m, "texels", shape).max() <= 1.0
    assert is_watertight(m.faces)


def test_refine_adaptive_meets_length_bound_and_is_conforming(spot, mesh_edge_lengths):
    bound = 0.01 * spot.diagonal()
    m = subdivide(spot, scheme="midpoint", max_edge="1%")
    assert mesh_edge_lengths(m, "length").max() <= bound
    # conforming: no T-junctions means every edge has exactly two faces on a closed input
    assert is_watertight(m.faces)
    # the surface is unchanged by flat bisection: same area
    from reliefkit.mesh import double_areas

    assert double_areas(m.vertices, m.faces).sum() == pytest.approx(double_areas(spot.vertices, spot.faces).sum())


def test_refine_adaptive_has_no_slivers(spot):
    # longest-edge bisection keeps angles bounded below (Rivara): at most a factor ~2 worse
    m = subdivide(spot, scheme="midpoint", max_edge="0.8%")
    a0 = np.degrees(corner_angles(spot.vertices, spot.faces)).min()
    a1 = np.degrees(corner_angles(m.vertices, m.faces)).min()
    print(f"min angle: input {a0:.2f} deg, refined {a1:.2f} deg")
    assert a1 >= a0 / 2.5


def test_refine_adaptive_uses_fewer_faces_than_uniform(spot, brick, mesh_edge_lengths):
    # 4K-style argument at test size: resolving one texel of a 512 map everywhere uniformly
    # needs the level of the longest edge; adaptive splits only where edges are long
    r = displace(spot, height=Texture(brick), settings=DisplaceSettings(scheme="midpoint", max_edge="auto"))
    lengths = mesh_edge_lengths(r.base, "texels", brick.shape)
    assert lengths.max() <= 1.0
    longest0 = mesh_edge_lengths(spot, "texels", brick.shape).max()
    uniform_level = int(np.ceil(np.log2(longest0)))
    assert r.faces_out < spot.n_faces * 4**uniform_level / 4
    assert r.watertight


def test_refine_adaptive_keeps_uv_consistency(spot):
    m = refine_adaptive(spot, spot.vertices.copy(), metric="length", bound=0.05).mesh
    # UV seams stay seams: still more UVs than positions, no UV index shared by two positions
    owner = np.full(len(m.uvs), -1)
    owner[m.uv_faces.ravel()] = m.faces.ravel()
    np.testing.assert_array_equal(owner[m.uv_faces], m.faces)


def test_refine_adaptive_rejects_bad_bound(spot):
    with pytest.raises(InputError):
        refine_adaptive(spot, np.zeros((spot.n_vertices, 0)), metric="length", bound=0.0)


def test_refine_adaptive_refuses_blowup(spot):
    with pytest.raises(InputError, match="exceed"):
        refine_adaptive(spot, np.zeros((spot.n_vertices, 0)), metric="length", bound=1e-5, max_faces=100_000)


@pytest.mark.parametrize("scheme, smooth_levels", [("loop", 1), ("loop", 2), ("midpoint", 1)])
def test_subdivide_and_displace_share_the_adaptive_policy(spot, brick, mesh_edge_lengths, scheme, smooth_levels):
    # one rule for both: smooth_levels Loop levels, then bisection to 2% of LOW's diagonal
    # (not of the Loop-smoothed mesh's: 0.4% smaller for spot, which gave subdivide 23,584 faces
    # where displace made 23,572 with one smoothing level)
    m = subdivide(spot, scheme=scheme, max_edge="2%", smooth_levels=smooth_levels)
    settings = DisplaceSettings(scheme=scheme, max_edge="2%", smooth_levels=smooth_levels)
    r = displace(spot, height=Texture(brick), settings=settings)
    np.testing.assert_array_equal(m.faces, r.base.faces)
    np.testing.assert_array_equal(m.uv_faces, r.base.uv_faces)
    np.testing.assert_array_equal(m.vertices, r.base.vertices)
    assert mesh_edge_lengths(m, "length").max() <= 0.02 * spot.diagonal()


def test_subdivide_rejects_negative_smooth_levels(spot):
    with pytest.raises(InputError, match="smooth_levels"):
        subdivide(spot, max_edge="2%", smooth_levels=-1)
    with pytest.raises(InputError, match="smooth_levels"):
        DisplaceSettings(max_edge="2%", smooth_levels=-1)


@pytest.mark.parametrize("value", [0, -1, "0%", "-2%", "nan", "inf", "abc"])
def test_max_edge_zero_negative_and_garbage_share_one_message(spot, value):
    # 0 used to say "must be > 0" and -1 "must be a finite length >= 0"
    pattern = "max_edge must be a length > 0, in mesh units or N% of the bounding-box diagonal"
    with pytest.raises(InputError, match=pattern):
        DisplaceSettings(max_edge=value)
    with pytest.raises(InputError, match=pattern):
        subdivide(spot, max_edge=value)


def test_max_edge_far_too_fine_is_refused_before_refining(spot, brick):
    # 0.0001% of spot's diagonal: the area bound says ~10^12 faces, refused with that estimate
    # before the first bisection pass (it used to run for minutes first)
    settings = DisplaceSettings(scheme="midpoint", max_edge="0.0001%")
    with pytest.raises(InputError, match=r"would exceed the limit of 40,000,000 faces: it makes at least [\d,]+"):
        displace(spot, height=Texture(brick), settings=settings)


@pytest.mark.parametrize("max_edge", ["2%", "0.8%"])
def test_min_faces_is_a_lower_bound(spot, max_edge):
    from reliefkit.displace._adaptive import min_faces

    bound = 0.01 * float(max_edge[:-1]) * spot.diagonal()
    refined = subdivide(spot, scheme="midpoint", max_edge=max_edge)
    assert spot.n_faces <= min_faces(spot, metric="length", bound=bound, texture_shape=None) <= refined.n_faces
