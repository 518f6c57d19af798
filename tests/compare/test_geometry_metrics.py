"""Silhouette and cast-shadow metrics against analytic spheres (a sphere of radius r + a is r displaced by a)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.compare import evaluate
from reliefkit.render import Camera, DirectionalLight, GroundPlane, Scene, SceneObject, render

R, A = 1.0, 0.2          # coarse radius and constant displacement
CENTRE_Z = 4.0           # sphere centre above the ground z = 0
EYE_Z = 20.0
FOV = 20.0
SIZE = 160
LIGHT_ELEVATION = 35.0   # light from +x, azimuth 0


def _scene(mesh, camera):
    light = DirectionalLight.from_angles(0.0, LIGHT_ELEVATION)
    ground = GroundPlane(height=0.0, size=60.0, normal=(0.0, 0.0, 1.0))
    return Scene(objects=(SceneObject(mesh=mesh),), camera=camera, lights=(light,), ground=ground, ambient=0.05)


def _pair(sphere_mesh, camera):
    small = sphere_mesh(R, (0.0, 0.0, CENTRE_Z))
    big = sphere_mesh(R + A, (0.0, 0.0, CENTRE_Z))
    return render(_scene(small, camera)), render(_scene(big, camera))


def _focal_px() -> float:
    return (SIZE / 2) / math.tan(math.radians(FOV / 2))


@pytest.fixture(scope="module")
def top_view(sphere_mesh):
    """Camera straight above the sphere: its silhouette is a disc."""
    cam = Camera(eye=(0.0, 0.0, EYE_Z), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=FOV, width=SIZE, height=SIZE)
    return _pair(sphere_mesh, cam)


@pytest.fixture(scope="module")
def shadow_view(sphere_mesh):
    """Camera straight above the shadow's centre: the ground is at one depth, so areas scale uniformly."""
    cx = -CENTRE_Z / math.tan(math.radians(LIGHT_ELEVATION))
    cam = Camera(eye=(cx, 0.0, EYE_Z), target=(cx, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=FOV, width=SIZE, height=SIZE)
    return _pair(sphere_mesh, cam)


def test_silhouette_metric_sphere_ring_equals_projected_area(top_view):
    # a sphere of radius rho at distance d projects to a disc of radius f tan(asin(rho / d)) (f in pixels)
    rb, rd = top_view
    m = evaluate(rb, rd, metrics=["silhouette"]).metrics["silhouette"]
    d = EYE_Z - CENTRE_Z
    disc = [math.pi * (_focal_px() * math.tan(math.asin(rho / d))) ** 2 for rho in (R, R + A)]
    ring = disc[1] - disc[0]
    assert m["pixels"] == pytest.approx(ring, rel=0.02)
    assert m["one_minus_iou"] == pytest.approx(ring / disc[1], rel=0.02)
    # the contours are concentric circles: every distance is the difference of the radii
    dr = _focal_px() * (math.tan(math.asin((R + A) / d)) - math.tan(math.asin(R / d)))
    assert m["contour_mean_px"] == pytest.approx(dr, abs=0.5)
    assert m["contour_hausdorff_px"] == pytest.approx(dr, abs=1.0)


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
    # both borders are smooth ellipses: the perimeter ratio is the ratio of the sizes, (R + A) / R
    assert m["border_roughness"] == pytest.approx((R + A) / R, rel=0.03)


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
