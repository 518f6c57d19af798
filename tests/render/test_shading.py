"""Shading-normal modes: geometric, tangent-space normal map, Blinn bump."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.mesh import plane
from reliefkit.render import Camera, DirectionalLight, Material, Scene, SceneObject, render
from reliefkit.textures import Texture

LIGHT = (DirectionalLight.from_angles(-60, 35),)


def _render(mesh, material, camera):
    return render(
        Scene(objects=(SceneObject(mesh=mesh, material=material),), camera=camera, lights=LIGHT, ambient=0.05)
    )


@pytest.fixture(scope="module")
def sphere_camera():
    return Camera(eye=(0.5, -4, 1.5), target=(0, 0, 0), width=96, height=96)


@pytest.fixture(scope="module")
def geometric(uv_sphere, sphere_camera):
    return _render(uv_sphere, Material(), sphere_camera)


def test_render_flat_normal_map_equals_geometric(uv_sphere, sphere_camera, geometric):
    # tangent-space (0, 0, 1) = rgb (0.5, 0.5, 1) decodes to normalize(N): the geometric normal
    flat = Texture(np.tile(np.array([0.5, 0.5, 1.0], np.float32), (8, 8, 1)))
    result = _render(uv_sphere, Material(shading="normal_map", normal_map=flat), sphere_camera)
    np.testing.assert_allclose(result.shading_normal, geometric.shading_normal, atol=1e-6, equal_nan=True)
    np.testing.assert_allclose(result.image, geometric.image, atol=1e-6)
    np.testing.assert_array_equal(result.shadow, geometric.shadow)


@pytest.mark.parametrize("source", ["height_map", "bump_map"])
def test_render_flat_height_map_in_bump_mode_equals_geometric(uv_sphere, sphere_camera, geometric, source):
    # a constant height has zero derivatives, and N' = |P_u x P_v| n normalises back to n
    maps = {
        "height_map": Texture(np.full((16, 16), 0.7, np.float32)),
        "bump_map": Texture(np.zeros((16, 16, 2), np.float32)),
    }
    result = _render(uv_sphere, Material(shading="bump", bump_scale=0.2, **{source: maps[source]}), sphere_camera)
    np.testing.assert_allclose(result.shading_normal, geometric.shading_normal, atol=1e-6, equal_nan=True)
    np.testing.assert_allclose(result.image, geometric.image, atol=1e-6)


@pytest.fixture(scope="module")
def square():
    # the 2 x 3 rectangle z = 0: u = s = (x + 1) / 2, v = t = (y + 1.5) / 3, so P_u = (2, 0, 0), P_v = (0, 3, 0)
    return plane(width=2.0, height=3.0).tessellate(3, 3)


@pytest.fixture(scope="module")
def top_camera():
    return Camera(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov=40, width=48, height=48)


def test_render_bump_ramp_matches_displaced_slope(square, top_camera):
    # height h = a s (a linear ramp across the texture); the displaced surface z = a (x + 1) / 2 has the
    # normal (-a/2, 0, 1) normalised, which Blinn's formula reproduces exactly for a plane
    a = 0.3
    w = 64
    ramp = ((np.arange(w) + 0.5) / w).astype(np.float32)
    height = Texture(np.tile(ramp, (w, 1)))
    result = _render(
        square, Material(shading="bump", height_map=height, bump_scale=a, address_mode="clamp"), top_camera
    )
    inside = result.coverage & (result.uv[:, :, 0] > 2 / w) & (result.uv[:, :, 0] < 1 - 2 / w)
    expected = np.array([-a / 2, 0.0, 1.0]) / math.hypot(a / 2, 1.0)
    np.testing.assert_allclose(
        result.shading_normal[inside], np.broadcast_to(expected, (int(inside.sum()), 3)), atol=1e-5
    )
    # the geometric normal stays the coarse one
    np.testing.assert_allclose(result.geometric_normal[inside][:, 2], 1.0)


def test_render_bump_map_equals_height_map_derivatives(square, top_camera):
    # the derivative map (b_u, b_v) = (a, 0) per UV unit is the ramp's exact derivative
    a = 0.3
    w = 64
    ramp = ((np.arange(w) + 0.5) / w).astype(np.float32)
    by_height = _render(
        square,
        Material(shading="bump", height_map=Texture(np.tile(ramp, (w, 1))), bump_scale=a, address_mode="clamp"),
        top_camera,
    )
    bump = np.zeros((w, w, 2), np.float32)
    bump[:, :, 0] = 1.0
    by_bump = _render(square, Material(shading="bump", bump_map=Texture(bump), bump_scale=a), top_camera)
    inside = by_height.coverage & (by_height.uv[:, :, 0] > 2 / w) & (by_height.uv[:, :, 0] < 1 - 2 / w)
    np.testing.assert_allclose(by_bump.shading_normal[inside], by_height.shading_normal[inside], atol=1e-5)


def test_render_bump_map_png_offset_is_half(square, top_camera):
    # integer maps store signed derivatives around 0.5
    bump = Texture(np.full((8, 8, 2), 0.5, np.float32), bit_depth=16)
    result = _render(square, Material(shading="bump", bump_map=bump, bump_scale=1.0), top_camera)
    np.testing.assert_allclose(result.shading_normal[result.coverage][:, 2], 1.0)


@pytest.mark.parametrize("y, sign", [("opengl", 1.0), ("directx", -1.0)])
def test_render_tilted_normal_map_decodes_in_tangent_frame(square, top_camera, y, sign):
    # on the plane the MikkTSpace frame is T = +x (direction of increasing u), B = +y, N = +z, so the
    # tangent-space normal (sin t, sin t', cos) decodes to the same world vector (green flipped for DirectX)
    nt = np.array([0.3, 0.2, math.sqrt(1 - 0.13)])
    nmap = Texture(np.tile(((nt + 1) / 2).astype(np.float32), (8, 8, 1)))
    result = _render(square, Material(shading="normal_map", normal_map=nmap, normal_map_y=y), top_camera)
    expected = np.array([nt[0], sign * nt[1], nt[2]])
    np.testing.assert_allclose(
        result.shading_normal[result.coverage], np.broadcast_to(expected, (int(result.coverage.sum()), 3)), atol=1e-5
    )
    # the light term uses the shading normal, n_dot_l_geometric the coarse one
    L = np.asarray(LIGHT[0].direction_to_light)
    np.testing.assert_allclose(result.n_dot_l_shading[result.coverage][:, 0], expected @ L, atol=1e-5)
    np.testing.assert_allclose(result.n_dot_l_geometric[result.coverage][:, 0], L[2], atol=1e-6)


def test_render_random_bumps_change_shading_not_geometry(uv_sphere, sphere_camera, geometric):
    rng = np.random.default_rng(7)
    height = Texture(rng.random((64, 64)).astype(np.float32))
    result = _render(uv_sphere, Material(shading="bump", height_map=height, bump_scale=0.01), sphere_camera)
    np.testing.assert_array_equal(result.coverage, geometric.coverage)
    np.testing.assert_allclose(result.geometric_normal, geometric.geometric_normal, equal_nan=True)
    cov = result.coverage
    angle = np.degrees(np.arccos(np.clip(np.sum(result.shading_normal[cov] * result.geometric_normal[cov], 1), -1, 1)))
    assert 1.0 < np.median(angle) < 45.0


def test_render_terminator_fix_darkens_only_where_geometry_disagrees(uv_sphere, sphere_camera):
    # Chiang et al. 2019: G = 1 wherever g = (Ng.L) / ((Ns.L)(Ng.Ns)) >= 1 (always true for Ns = Ng), and
    # G < 1 only where the bumped normal receives more light than the coarse one allows
    rng = np.random.default_rng(5)
    height = Texture(rng.random((64, 64)).astype(np.float32))
    plain = _render(uv_sphere, Material(shading="bump", height_map=height, bump_scale=0.02), sphere_camera)
    fixed = _render(
        uv_sphere, Material(shading="bump", height_map=height, bump_scale=0.02, terminator_fix=True), sphere_camera
    )
    assert (fixed.image <= plain.image + 1e-6).all()
    cov = plain.coverage
    darker = (fixed.image[..., 0] < plain.image[..., 0] - 1e-6) & cov
    assert 0 < darker.sum() < cov.sum()
    geo_fix = _render(uv_sphere, Material(terminator_fix=True), sphere_camera)
    geo = _render(uv_sphere, Material(), sphere_camera)
    np.testing.assert_allclose(geo_fix.image, geo.image, atol=1e-6)
