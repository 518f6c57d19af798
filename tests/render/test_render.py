"""Analytic checks of the ray-cast renderer (real Open3D ray casting, small images)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.mesh import plane
from reliefkit.render import (
    GROUND_ID,
    Camera,
    DirectionalLight,
    GroundPlane,
    Material,
    PointLight,
    Scene,
    SceneObject,
    render,
)


def _scene(mesh, camera, lights=(), **kw):
    material = kw.pop("material", Material(base_color=(1.0, 1.0, 1.0)))
    return Scene(objects=(SceneObject(mesh=mesh, material=material),), camera=camera, lights=lights, **kw)


def test_render_sphere_coverage_matches_projected_area(unit_sphere):
    # A sphere of radius R at distance D subtends a cone of half-angle asin(R/D); centred on the axis, its image
    # is a disc of radius tan(asin(R/D)) on the image plane at distance 1, i.e. f * tan(...) pixels with the
    # focal length f = H / (2 tan(fov/2)).
    cam = Camera(eye=(0, -5, 0), target=(0, 0, 0), fov=40, width=200, height=200)
    result = render(_scene(unit_sphere, cam))
    f = cam.height / (2 * math.tan(math.radians(cam.fov) / 2))
    expected = math.pi * (f * math.tan(math.asin(1 / 5))) ** 2
    measured = int((result.object_id == 0).sum())
    print(f"sphere coverage: {measured} px, analytic {expected:.1f} px, error {measured / expected - 1:+.3%}")
    assert measured == pytest.approx(expected, rel=0.01)
    assert np.array_equal(result.coverage, result.object_id == 0)
    assert np.isinf(result.depth[~result.coverage]).all()
    assert result.depth[result.coverage].min() == pytest.approx(4.0, abs=1e-3)


def test_render_result_follows_the_stage_result_pattern(unit_sphere):
    # render() takes a Scene and keyword options, no settings object: timings and summary() as every stage
    import json

    cam = Camera(eye=(0, -5, 0), target=(0, 0, 0), fov=40, width=24, height=16)
    result = render(_scene(unit_sphere, cam, lights=(DirectionalLight.from_angles(0, 45),)), refine_outlines=True)
    timings = result.timings
    assert set(timings) == {"build", "render", "outlines", "total"}
    assert all(isinstance(t, float) and t >= 0 for t in timings.values())
    assert timings["total"] == result.info["seconds"] and timings["build"] == result.info["seconds_build"]
    summary = json.loads(json.dumps(result.summary()))
    assert summary["timings"] == timings and summary["coverage"] == pytest.approx(float(result.coverage.mean()))
    assert (summary["width"], summary["height"], summary["lights"]) == (24, 16, 1)
    assert not any(k.startswith("seconds") for k in summary)


def test_render_sphere_shadow_matches_analytic_ellipse(unit_sphere):
    # A sphere of radius R under a sun at elevation e casts an ellipse with semi-axes R and R / sin(e) (the
    # cylinder of light rays cut by the ground at angle e), area pi R^2 / sin(e). The camera looks straight
    # down at the shadow, so every ground pixel covers the same area (d * pixel_size)^2.
    sphere = unit_sphere.replace(vertices=unit_sphere.vertices + [0.0, 0.0, 3.0])
    elevation = 45.0
    light = DirectionalLight.from_angles(0.0, elevation)
    centre_x = -3.0 / math.tan(math.radians(elevation))
    cam = Camera(eye=(centre_x, 0, 20), target=(centre_x, 0, 0), up=(0, 1, 0), fov=20, width=200, height=200)
    scene = _scene(sphere, cam, (light,), ground=GroundPlane(height=0.0, size=40.0, normal=(0, 0, 1)))
    result = render(scene)
    shadowed = (result.object_id == GROUND_ID) & result.shadow[:, :, 0]
    pixel_area = (20.0 * cam.pixel_size) ** 2
    measured = shadowed.sum() * pixel_area
    expected = math.pi / math.sin(math.radians(elevation))
    print(f"shadow area: {measured:.4f}, analytic ellipse {expected:.4f}, error {measured / expected - 1:+.3%}")
    assert measured == pytest.approx(expected, rel=0.02)
    # its centre is where the ray through the sphere's centre meets the ground
    pos = result.position[shadowed]
    np.testing.assert_allclose(pos[:, :2].mean(axis=0), [centre_x, 0.0], atol=0.02)
    # the shadow rays never self-shadow the lit ground (no acne): every unshadowed ground pixel is fully lit
    lit = (result.object_id == GROUND_ID) & ~result.shadow[:, :, 0]
    np.testing.assert_allclose(result.image[lit], 0.8 * math.sin(math.radians(elevation)), rtol=1e-5)


def test_render_lambert_sphere_equals_clamped_n_dot_l(unit_sphere):
    cam = Camera(eye=(0, -4, 1), target=(0, 0, 0), width=96, height=96)
    light = DirectionalLight.from_angles(-50, 30, cast_shadows=False)
    result = render(_scene(unit_sphere, cam, (light,)))
    cov = result.coverage
    n = result.geometric_normal[cov]
    expected = np.maximum(n @ np.asarray(light.direction_to_light), 0.0)
    for c in range(3):
        np.testing.assert_allclose(result.image[cov][:, c], expected, atol=1e-6)
    # and the interpolated normal of the tessellated sphere is the analytic one P / |P| to ~1e-3
    p = result.position[cov]
    np.testing.assert_allclose(n, p / np.linalg.norm(p, axis=1, keepdims=True), atol=2e-3)
    np.testing.assert_allclose(result.n_dot_l_shading[cov][:, 0], n @ np.asarray(light.direction_to_light), atol=1e-6)
    assert np.isnan(result.n_dot_l_geometric[~cov]).all()


def test_render_point_light_inverse_square(unit_sphere):
    # a white plane under an isotropic point light: L = I cos(theta) / d^2 = I h / d^3
    mesh = plane(width=4, height=4).tessellate(2, 2)
    cam = Camera(eye=(0, -3, 3), target=(0, 0, 0), width=64, height=64)
    light = PointLight(position=(0.3, 0.2, 2.0), intensity=4.0)
    result = render(_scene(mesh, cam, (light,)))
    cov = result.coverage
    d = np.linalg.norm(result.position[cov] - light.position, axis=1)
    np.testing.assert_allclose(result.image[cov][:, 0], 4.0 * 2.0 / d**3, rtol=1e-4)
    assert not result.shadow.any()


def test_render_view_dir_points_to_eye(unit_sphere):
    cam = Camera(eye=(0, -4, 0), target=(0, 0, 0), width=32, height=32)
    result = render(_scene(unit_sphere, cam))
    cov = result.coverage
    towards = np.asarray(cam.eye) - result.position[cov]
    np.testing.assert_allclose(
        result.view_dir[cov], towards / np.linalg.norm(towards, axis=1, keepdims=True), atol=1e-5
    )
    np.testing.assert_allclose(np.linalg.norm(result.view_dir, axis=2), 1.0, atol=1e-5)


def test_render_mirror_ground_reflects_background(unit_sphere):
    # a perfect mirror with nothing but the background above it shows the background colour
    mesh = plane(width=4, height=4).tessellate(2, 2)
    cam = Camera(eye=(0, -3, 2), target=(0, 0, 0), width=48, height=48)
    scene = _scene(mesh, cam, material=Material(base_color=(1, 1, 1), mirror=1.0), background=(0.2, 0.4, 0.6))
    result = render(scene)
    np.testing.assert_allclose(
        result.image[result.coverage], np.broadcast_to([0.2, 0.4, 0.6], (int(result.coverage.sum()), 3)), atol=1e-6
    )


def test_render_mirror_traces_one_bounce(unit_sphere):
    # a white sphere (ambient light only) above a black mirror floor: floor pixels show either the sphere's
    # ambient radiance (0.7) or the black background, nothing in between
    sphere = unit_sphere.replace(vertices=unit_sphere.vertices + [0.0, 0.0, 1.5])
    mesh = plane(width=8, height=8).tessellate(2, 2)
    cam = Camera(eye=(0, -6, 1.0), target=(0, 0, 0.5), width=64, height=64)
    scene = Scene(
        objects=(
            SceneObject(mesh=sphere, material=Material(base_color=(1, 1, 1))),
            SceneObject(mesh=mesh, material=Material(base_color=(0, 0, 0), mirror=1.0)),
        ),
        camera=cam,
        ambient=0.7,
    )
    result = render(scene)
    floor = result.image[result.object_id == 1][:, 0]
    assert np.isclose(floor, 0.7).sum() > 20
    assert np.isclose(floor, 0.7).sum() + (floor == 0.0).sum() == len(floor)


def test_render_supersample_image_is_subpixel_mean(unit_sphere):
    cam = Camera(eye=(0, -4, 0), target=(0, 0, 0), width=24, height=24)
    one = render(_scene(unit_sphere, cam, background=(1.0, 1.0, 1.0)), supersample=1)
    four = render(_scene(unit_sphere, cam, background=(1.0, 1.0, 1.0)), supersample=4)
    from scipy.ndimage import binary_dilation, binary_erosion

    far = binary_erosion(one.coverage) | ~binary_dilation(one.coverage)
    edge = ~far
    # away from the silhouette the sub-pixel samples agree; on it they mix the black object and white background
    np.testing.assert_array_equal(four.image[far], one.image[far])
    assert ((four.image[edge][:, 0] > 0.0) & (four.image[edge][:, 0] < 1.0)).mean() > 0.5
    np.testing.assert_array_equal(four.coverage, one.coverage)


def test_render_result_buffers_have_contract_shapes(unit_sphere):
    cam = Camera(eye=(0, -4, 0), target=(0, 0, 0), width=20, height=10)
    lights = (DirectionalLight(), PointLight(position=(0, -3, 3)))
    r = render(_scene(unit_sphere, cam, lights))
    shapes = {
        "image": (10, 20, 3),
        "coverage": (10, 20),
        "object_id": (10, 20),
        "depth": (10, 20),
        "position": (10, 20, 3),
        "uv": (10, 20, 2),
        "geometric_normal": (10, 20, 3),
        "shading_normal": (10, 20, 3),
        "view_dir": (10, 20, 3),
        "shadow": (10, 20, 2),
        "n_dot_l_geometric": (10, 20, 2),
        "n_dot_l_shading": (10, 20, 2),
    }
    for name, shape in shapes.items():
        assert getattr(r, name).shape == shape, name
    assert r.image.dtype == np.float32 and r.object_id.dtype == np.int32 and r.shadow.dtype == bool
    assert np.isnan(r.uv).all()  # the icosphere has no UVs
    assert set(r.to_dict()) == set(shapes) | {"info"}


def test_render_camera_inside_mesh_raises(unit_sphere):
    cam = Camera(eye=(0, 0, 0.2), target=(0, 1, 0), width=16, height=16)
    with pytest.raises(InputError, match="inside object"):
        render(_scene(unit_sphere, cam))


def test_render_camera_seeing_nothing_raises(unit_sphere):
    cam = Camera(eye=(0, -4, 0), target=(0, -8, 0), width=16, height=16)
    with pytest.raises(InputError, match="sees nothing"):
        render(_scene(unit_sphere, cam))


def test_render_open_mesh_from_behind_is_not_inside():
    mesh = plane(width=2, height=2).tessellate(1, 1)
    cam = Camera(eye=(0, 0, -3), target=(0, 0, 0), up=(0, 1, 0), width=16, height=16)
    result = render(_scene(mesh, cam, (DirectionalLight(direction_to_light=(0, 0, -1)),)))
    # two-sided: the back face is shaded with the flipped normal
    assert result.coverage.any()
    np.testing.assert_allclose(result.geometric_normal[result.coverage], [[0, 0, -1]] * int(result.coverage.sum()))
    assert result.info["backface_pixels"] == int(result.coverage.sum())


@pytest.mark.parametrize("value", [0, 2.5, 65])
def test_render_bad_supersample_raises(unit_sphere, value):
    cam = Camera(eye=(0, -4, 0), target=(0, 0, 0), width=8, height=8)
    with pytest.raises(InputError, match="supersample"):
        render(_scene(unit_sphere, cam), supersample=value)


def test_render_progress_reports_every_band_up_to_all_rows(unit_sphere):
    cam = Camera(eye=(0, -4, 0), target=(0, 0, 0), width=4096, height=130)  # 64 rows per band of 2^18 rays
    calls = []
    render(_scene(unit_sphere, cam), progress=lambda done, total, label: calls.append((done, total)))
    assert calls == [(64, 130), (128, 130), (130, 130)]


def test_render_mesh_normals_option_uses_corner_normals():
    """normals='mesh' shades with Mesh.corner_normals: constant +z normals make a Lambert sphere flat."""
    import trimesh

    from reliefkit.mesh import Mesh
    from reliefkit.render import Camera, DirectionalLight, Scene, SceneObject, render

    ico = trimesh.creation.icosphere(3)
    m = Mesh(ico.vertices, ico.faces)
    up = np.zeros((m.n_faces, 3, 3), np.float32)
    up[..., 2] = 1.0
    cam = Camera(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov=30, width=64, height=64)
    light = DirectionalLight(direction_to_light=(0, 0, 1), cast_shadows=False)
    res = render(
        Scene(
            objects=(SceneObject(mesh=m.replace(corner_normals=up), normals="mesh"),),
            camera=cam,
            lights=(light,),
            ambient=0.0,
        )
    )
    obj = res.object_id >= 0
    np.testing.assert_allclose(res.shading_normal[obj], np.tile([0, 0, 1], (obj.sum(), 1)), atol=1e-6)
    smooth = render(Scene(objects=(SceneObject(mesh=m),), camera=cam, lights=(light,), ambient=0.0))
    assert np.abs(smooth.image[obj] - res.image[obj]).max() > 0.1


def test_render_invisible_shadow_caster_and_unshadowed_receiver(unit_sphere):
    # a sphere above a ground plane under a sun at 45 degrees: the ellipse shadow of test above
    sphere = unit_sphere.replace(vertices=unit_sphere.vertices + [0.0, 0.0, 3.0])
    light = DirectionalLight.from_angles(0.0, 45.0)
    cx = -3.0
    cam = Camera(eye=(cx, 0, 20), target=(cx, 0, 0), up=(0, 1, 0), fov=40, width=96, height=96)
    ground = GroundPlane(height=0.0, size=40.0, normal=(0, 0, 1))

    def shadowed_ground(*objects):
        result = render(Scene(objects=objects, camera=cam, lights=(light,), ground=ground))
        return result, (result.object_id == GROUND_ID) & result.shadow[:, :, 0]

    seen, shadow = shadowed_ground(SceneObject(mesh=sphere))
    proxy, proxy_shadow = shadowed_ground(SceneObject(mesh=sphere, visible=False))
    assert shadow.sum() > 100 and (proxy.object_id >= 0).sum() == 0  # not seen ...
    assert (proxy_shadow & ~shadow).sum() == 0 and (shadow & ~proxy_shadow & (seen.object_id == GROUND_ID)).sum() == 0
    _, none = shadowed_ground(SceneObject(mesh=sphere, casts_shadows=False))
    assert none.sum() == 0  # ... and one that casts none


def test_render_an_object_that_receives_no_shadows_is_lit_wherever_it_faces_the_light(unit_sphere):
    # two spheres, one behind the other along the light: the back one receives the front one's shadow
    light = DirectionalLight.from_angles(0.0, 0.0)
    front = unit_sphere.replace(vertices=unit_sphere.vertices + [3.0, 0.0, 0.0])
    cam = Camera(eye=(0, -8, 0), target=(1.5, 0, 0), fov=50, width=96, height=96)
    for receives, expect_shadow in ((True, True), (False, False)):
        scene = Scene(
            objects=(SceneObject(mesh=unit_sphere, receives_shadows=receives), SceneObject(mesh=front)),
            camera=cam,
            lights=(light,),
        )
        result = render(scene)
        back = result.object_id == 0
        assert bool((result.shadow[:, :, 0] & back).any()) is expect_shadow
