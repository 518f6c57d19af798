"""Environment maps: lookup directions (hand-checked), rendered cube maps, reflections."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.render import (CUBE_FACES, Camera, CubeMap, EquirectMap, Material, Scene, SceneObject, render,
                              render_cube_map)
from reliefkit.textures import Texture


@pytest.fixture(scope="module")
def equirect():
    # every texel's colour is its own (u, v), so a lookup returns where it read
    h, w = 64, 128
    u = (np.arange(w) + 0.5) / w
    v = 1 - (np.arange(h) + 0.5) / h
    uu, vv = np.meshgrid(u, v)
    return EquirectMap(texture=Texture(np.stack([uu, vv, np.zeros_like(uu)], axis=-1).astype(np.float32)))


@pytest.mark.parametrize("direction, uv", [
    ((1, 0, 0), (0.5, 0.5)),      # e1 = +x: the centre of the image
    ((0, 1, 0), (0.75, 0.5)),     # azimuth +90 degrees: a quarter to the right
    ((0, -1, 0), (0.25, 0.5)),
    ((1, 0, 1), (0.5, 0.75)),     # latitude 45 degrees: half way up
    ((0, 0, 1), (0.5, 1.0)),      # zenith: top row (longitude is arbitrary there)
    ((-1, 0, -1), (0.0, 0.25)),
])
def test_equirect_direction_to_uv_hand_checked(equirect, direction, uv):
    got = equirect.direction_to_uv(np.array([direction], float))[0]
    np.testing.assert_allclose(got[1], uv[1], atol=1e-12)
    if abs(uv[1] - 1.0) > 1e-9:
        assert min(abs(got[0] - uv[0]), 1 - abs(got[0] - uv[0])) < 1e-12


def test_equirect_uv_to_direction_inverts(equirect, rng):
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(equirect.uv_to_direction(equirect.direction_to_uv(d)), d, atol=1e-12)


def test_equirect_lookup_reads_the_texel_of_the_direction(equirect):
    got = equirect.lookup(np.array([[0.0, 1.0, 0.3]]))[0]
    expected = equirect.direction_to_uv(np.array([[0.0, 1.0, 0.3]]))[0]
    np.testing.assert_allclose(got[:2], expected, atol=1e-6)


def test_equirect_other_up_axis():
    m = EquirectMap(texture=Texture(np.zeros((4, 8, 3), np.float32)), up=(0, 1, 0))
    assert m.direction_to_uv(np.array([[0.0, 1.0, 0.0]]))[0, 1] == pytest.approx(1.0)


@pytest.mark.parametrize("direction, face, uv", [
    ((1, 0, 0), "+x", (0.5, 0.5)),
    ((1, 0, 0.5), "+x", (0.5, 0.75)),    # up on +x is +z
    ((1, 0.5, 0), "+x", (0.25, 0.5)),    # looking along +x with +z up, +y is on the left
    ((0, -2, 1), "-y", (0.5, 0.75)),
    ((0.5, 0, 1), "+z", (0.75, 0.5)),    # +z face: up -y, right = z x (-y) = +x
    ((0, 0.5, 1), "+z", (0.5, 0.25)),
    ((0, 0.5, -1), "-z", (0.5, 0.75)),   # -z face: up +y
])
def test_cube_direction_to_face_uv_hand_checked(direction, face, uv):
    f, got = CubeMap.direction_to_face_uv(np.array([direction], float))
    assert CUBE_FACES[f[0]][0] == face
    np.testing.assert_allclose(got[0], uv, atol=1e-12)


def test_cube_map_bad_faces_raise():
    with pytest.raises(InputError, match="six"):
        CubeMap(faces=(Texture(np.zeros((4, 4, 3), np.float32)),) * 5)
    with pytest.raises(InputError, match="square"):
        CubeMap(faces=(Texture(np.zeros((4, 8, 3), np.float32)),) * 6)


@pytest.fixture(scope="module")
def room(unit_sphere):
    # a red ball far along +x and a green one far along -z: seen from the origin, nearly point-like directions
    red = unit_sphere.replace(vertices=unit_sphere.vertices * 6 + [20.0, 0.0, 0.0])
    green = unit_sphere.replace(vertices=unit_sphere.vertices * 6 + [0.0, 0.0, -20.0])
    return (SceneObject(mesh=red, material=Material(base_color=(1, 0, 0)), name="red"),
            SceneObject(mesh=green, material=Material(base_color=(0, 1, 0)), name="green"))


def test_render_cube_map_faces_see_the_scene(room):
    scene = Scene(objects=room, camera=Camera(eye=(0, -1, 0), target=(0, 0, 0)), ambient=1.0,
                  background=(0.1, 0.1, 0.1))
    cube = render_cube_map(scene, (0, 0, 0), size=32)
    np.testing.assert_allclose(cube.lookup(np.array([[1.0, 0.0, 0.0]]))[0], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(cube.lookup(np.array([[0.0, 0.0, -1.0]]))[0], [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(cube.lookup(np.array([[0.0, 1.0, 0.0]]))[0], [0.1, 0.1, 0.1], atol=1e-6)
    # the red ball's angular radius asin(6/20): a direction 5 degrees off its centre still sees it
    off = math.radians(5)
    np.testing.assert_allclose(cube.lookup(np.array([[math.cos(off), math.sin(off), 0.0]]))[0], [1, 0, 0], atol=1e-6)


def test_render_envmap_reflection_matches_traced_reflection(room, unit_sphere):
    # a mirror ball at the map's centre: for a far environment, environment mapping and ray tracing agree
    camera = Camera(eye=(-5, -5, 1), target=(0, 0, 0), width=64, height=64)
    base = Scene(objects=room, camera=camera, ambient=1.0, background=(0.1, 0.1, 0.1))
    cube = render_cube_map(base, (0, 0, 0), size=64)
    traced = base.replace(objects=room + (SceneObject(mesh=unit_sphere, material=Material(mirror=1.0), name="ball"),))
    mapped = base.replace(objects=room + (SceneObject(mesh=unit_sphere, material=Material(mirror=1.0, environment=cube),
                                                      name="ball"),))
    a, b = render(traced), render(mapped)
    ball = a.object_id == 2
    close = np.abs(a.image[ball] - b.image[ball]).max(axis=1) < 0.05
    print(f"mirror ball: {close.mean():.1%} of {ball.sum()} pixels agree within 0.05")
    assert close.mean() > 0.97
    assert (a.image[ball][:, 0] > 0.9).sum() > 5  # the red ball is reflected (near the rim)


def test_render_equirect_background_along_rays(equirect, unit_sphere):
    scene = Scene(objects=(SceneObject(mesh=unit_sphere),), camera=Camera(eye=(0, -5, 0), target=(0, 0, 0), width=16,
                                                                          height=16), background=equirect)
    result = render(scene)
    miss = ~result.coverage
    dirs = -result.view_dir[miss]
    np.testing.assert_allclose(result.image[miss], equirect.lookup(dirs), atol=1e-5)


def test_envmap_from_dict_equirect_file(tmp_path, unit_sphere):
    from reliefkit.render import envmap_from_dict, load_scene
    from reliefkit.textures import save_texture

    sky = np.zeros((8, 16, 3), np.float32)
    sky[:4] = [0.2, 0.4, 0.9]  # upper hemisphere blue, lower black
    save_texture(sky, tmp_path / "sky.exr")
    env = envmap_from_dict({"type": "equirect", "path": "sky.exr", "intensity": 2.0}, base_dir=tmp_path)
    np.testing.assert_allclose(env.lookup(np.array([[0.3, 0.1, 0.9]]))[0], [0.4, 0.8, 1.8], atol=1e-6)
    np.testing.assert_allclose(env.lookup(np.array([[0.3, 0.1, -0.9]]))[0], 0.0, atol=1e-6)
    with pytest.raises(InputError, match="unknown equirect"):
        envmap_from_dict({"type": "equirect", "path": "sky.exr", "flip": True}, base_dir=tmp_path)
    with pytest.raises(InputError, match="not found"):
        envmap_from_dict({"type": "equirect", "path": "none.exr"}, base_dir=tmp_path)
