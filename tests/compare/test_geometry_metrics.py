"""Silhouette and cast-shadow metrics against analytic spheres (a sphere of radius r + a is r displaced by a)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.compare import evaluate
from reliefkit.render import Camera, DirectionalLight, GroundPlane, Scene, SceneObject, render

R, A = 1.0, 0.2  # coarse radius and constant displacement
CENTRE_Z = 4.0  # sphere centre above the ground z = 0
EYE_Z = 20.0
FOV = 20.0
SIZE = 160
LIGHT_ELEVATION = 35.0  # light from +x, azimuth 0


def _scene(mesh, camera):
    light = DirectionalLight.from_angles(0.0, LIGHT_ELEVATION)
    ground = GroundPlane(height=0.0, size=60.0, normal=(0.0, 0.0, 1.0))
    return Scene(objects=(SceneObject(mesh=mesh),), camera=camera, lights=(light,), ground=ground, ambient=0.05)


def _pair(sphere_mesh, camera):
    small = sphere_mesh(R, (0.0, 0.0, CENTRE_Z))
    big = sphere_mesh(R + A, (0.0, 0.0, CENTRE_Z))
    # outlines located to 1/1331 px, as compare renders them
    return render(_scene(small, camera), refine_outlines=True), render(_scene(big, camera), refine_outlines=True)


def _focal_px() -> float:
    return (SIZE / 2) / math.tan(math.radians(FOV / 2))


@pytest.fixture(scope="module")
def top_view(sphere_mesh):
    """Camera straight above the sphere: its silhouette is a disc."""
    cam = Camera(eye=(0.0, 0.0, EYE_Z), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=FOV, width=SIZE, height=SIZE)
    return _pair(sphere_mesh, cam)


def _shadow_camera() -> Camera:
    """Camera straight above the shadow's centre: the ground is at one depth, so areas scale uniformly."""
    cx = -CENTRE_Z / math.tan(math.radians(LIGHT_ELEVATION))
    return Camera(eye=(cx, 0.0, EYE_Z), target=(cx, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=FOV, width=SIZE, height=SIZE)


@pytest.fixture(scope="module")
def shadow_view(sphere_mesh):
    return _pair(sphere_mesh, _shadow_camera())


def test_silhouette_metric_sphere_ring_equals_projected_area(top_view):
    # a sphere of radius rho at distance d projects to a disc of radius f tan(asin(rho / d)) (f in pixels)
    rb, rd = top_view
    m = evaluate(rb, rd, metrics=["silhouette"]).metrics["silhouette"]
    d = EYE_Z - CENTRE_Z
    disc = [math.pi * (_focal_px() * math.tan(math.asin(rho / d))) ** 2 for rho in (R, R + A)]
    ring = disc[1] - disc[0]
    assert m["pixels"] == pytest.approx(ring, rel=0.02)
    assert m["one_minus_iou"] == pytest.approx(ring / disc[1], rel=0.02)
    # the contours are concentric circles: every distance is the difference of the radii (5.7 px here)
    dr = _focal_px() * (math.tan(math.asin((R + A) / d)) - math.tan(math.asin(R / d)))
    assert m["contour_mean_px"] == pytest.approx(dr, rel=0.02)
    assert m["contour_hausdorff_px"] == pytest.approx(dr, rel=0.02)


@pytest.mark.parametrize("a", [0.035, 0.05, 0.1])
def test_silhouette_contour_distances_agree_with_the_analytic_outline_to_2_percent(sphere_mesh, a):
    # rings of 1.0, 1.4 and 2.9 px: the staircase between pixel centres read 2-6% low (mean) and up to
    # 0.45 px high (Hausdorff) here; through the renderer's located crossings both are within 2%
    cam = Camera(eye=(0.0, 0.0, EYE_Z), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=FOV, width=SIZE, height=SIZE)
    rb, rd = (render(_scene(sphere_mesh(rho, (0.0, 0.0, CENTRE_Z)), cam), refine_outlines=True) for rho in (R, R + a))
    m = evaluate(rb, rd, metrics=["silhouette"]).metrics["silhouette"]
    d = EYE_Z - CENTRE_Z
    dr = _focal_px() * (math.tan(math.asin((R + a) / d)) - math.tan(math.asin(R / d)))
    assert dr >= 0.99
    assert m["contour_mean_px"] == pytest.approx(dr, rel=0.02)
    assert m["contour_hausdorff_px"] == pytest.approx(dr, rel=0.02)


def test_cast_shadow_metric_matches_analytic_ellipse_ring(shadow_view):
    # a directional light at elevation e casts a sphere of radius rho as an ellipse of semi-axes
    # rho and rho / sin(e) on the ground; seen from height EYE_Z, 1 ground unit = f / EYE_Z pixels
    rb, rd = shadow_view
    m = evaluate(rb, rd, metrics=["cast_shadow"]).metrics["cast_shadow"]
    e = math.radians(LIGHT_ELEVATION)
    px_per_unit = _focal_px() / EYE_Z
    area = [math.pi * rho * rho / math.sin(e) * px_per_unit**2 for rho in (R, R + A)]
    assert m["available"]
    assert m["area_bump_px"] == pytest.approx(area[0], rel=0.03)
    assert m["area_disp_px"] == pytest.approx(area[1], rel=0.03)
    assert m["pixels"] == pytest.approx(area[1] - area[0], rel=0.03)
    assert m["one_minus_iou"] == pytest.approx(1 - area[0] / area[1], rel=0.03)
    # both borders are smooth ellipses, of different sizes: neither is rough
    assert m["perimeter_disp_px"] / m["perimeter_bump_px"] == pytest.approx((R + A) / R, rel=0.01)
    assert m["roughness_bump"] == pytest.approx(1.0, abs=0.01)
    assert m["roughness_disp"] == pytest.approx(1.0, abs=0.01)
    assert m["border_roughness"] == pytest.approx(1.0, abs=0.01)


def test_cast_shadow_roughness_grows_with_real_border_detail(sphere_mesh, shadow_view):
    # the displaced sphere's radius varies by 8% with 24 bumps around its equator: a wavy shadow border
    from reliefkit.mesh import Mesh

    base = sphere_mesh(1.0, (0.0, 0.0, 0.0))
    v = base.vertices
    azimuth = np.arctan2(v[:, 1], v[:, 0])
    wavy = Mesh(v * (R + A + 0.08 * np.cos(24 * azimuth))[:, None] + np.array([0.0, 0.0, CENTRE_Z]), base.faces)
    rough = evaluate(
        shadow_view[0], render(_scene(wavy, _shadow_camera()), refine_outlines=True), metrics=["cast_shadow"]
    ).metrics["cast_shadow"]
    assert rough["roughness_bump"] == pytest.approx(1.0, abs=0.01)
    assert rough["border_roughness"] > 1.05 and rough["roughness_excess"] > 0.05


def test_evaluate_identical_renders_gives_zero_errors(top_view):
    rb, _ = top_view
    m = evaluate(rb, rb).metrics
    assert m["silhouette"]["pixels"] == 0 and m["silhouette"]["contour_hausdorff_px"] == 0
    assert m["cast_shadow"]["pixels"] == 0 and m["cast_shadow"]["roughness_excess"] == 0
    assert m["self_shadow"]["pixels"] == 0 and m["averted"]["leaked_energy"] == 0
    assert m["image"]["rmse"] == 0 and m["image"]["flip_mean"] == 0 and m["image"]["ssim"] == 1
    assert m["image"]["psnr_db"] == math.inf
    assert m["grazing"]["curve_area_rmse"] == 0
    assert all(m["attribution"][k]["mse_share"] == 0 for k in m["attribution"]["order"])


def test_evaluate_mismatched_sizes_raises(top_view, sphere_mesh):
    from reliefkit.errors import InputError

    cam = Camera(eye=(0.0, 0.0, EYE_Z), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=FOV, width=32, height=32)
    small = render(_scene(sphere_mesh(R, (0.0, 0.0, CENTRE_Z)), cam))
    with pytest.raises(InputError, match="same camera"):
        evaluate(top_view[0], small)


def test_evaluate_bad_light_index_raises(top_view):
    from reliefkit.errors import InputError

    with pytest.raises(InputError, match="light index 3"):
        evaluate(*top_view, light=3)


def test_attribution_metric_shares_sum_to_100(shadow_view):
    att = evaluate(*shadow_view).metrics["attribution"]
    assert att["total_squared_error"] > 0
    for share in ("mse_share", "flip_share"):
        assert sum(att[k][share] for k in att["order"]) == pytest.approx(100.0, abs=1e-6)
    # in this view only the shadow ring differs
    assert att["cast_shadow"]["mse_share"] > 95.0
    assert np.isclose(sum(att[k]["pixels"] for k in att["order"]), shadow_view[0].object_id.size)
