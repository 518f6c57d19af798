"""Camera rays and framing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.errors import InputError
from reliefkit.render import Camera, angles_from_direction, direction_from_angles, frame_object


def test_directions_centre_pixel_looks_at_target():
    cam = Camera(eye=(1, 2, 3), target=(4, 6, 3), width=101, height=101)
    d = cam.directions(np.array([50.5]), np.array([50.5]))[0]
    np.testing.assert_allclose(d / np.linalg.norm(d), [0.6, 0.8, 0.0], atol=1e-12)


def test_directions_border_rays_span_fov():
    # the top edge of the image (row 0) is at +tan(fov/2) above the axis, by the definition of the vertical fov
    cam = Camera(eye=(0, 0, 0), target=(0, 1, 0), up=(0, 0, 1), fov=60, width=200, height=100)
    top = cam.directions(np.array([0.0]), np.array([100.0]))[0]
    assert math.degrees(math.atan2(top[2], top[1])) == pytest.approx(30.0)
    right = cam.directions(np.array([50.0]), np.array([200.0]))[0]
    assert right[0] == pytest.approx(2 * math.tan(math.radians(30)))  # square pixels: aspect 2


@pytest.mark.parametrize("up", [(0, 0, 1), (0, 1, 0), (1, 0, 0)])
def test_direction_from_angles_elevation_is_angle_to_plane(up):
    d = direction_from_angles(40, 25, up=up)
    assert np.linalg.norm(d) == pytest.approx(1.0)
    assert math.degrees(math.asin(d @ np.asarray(up, float))) == pytest.approx(25.0)


def test_direction_from_angles_z_up_matches_spherical_formula():
    az, el = math.radians(30), math.radians(45)
    np.testing.assert_allclose(
        direction_from_angles(30, 45), [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
    )


@pytest.mark.parametrize("up", [(0, 0, 1), (0, 1, 0), (1, 0, 0), (1, 2, -3)])
def test_angles_from_direction_inverts_direction_from_angles(up):
    for az in (-179.0, -90.0, -30.5, 0.0, 45.0, 135.0, 179.0):  # 180 and -180 are one azimuth
        for el in (-89.0, -45.0, 0.0, 20.0, 89.0):
            got = angles_from_direction(direction_from_angles(az, el, up=up), up=up)
            assert got == pytest.approx((az, el), abs=1e-9)
    # a vector of any length, back and forth
    d = np.array([3.0, -4.0, 12.0])
    np.testing.assert_allclose(direction_from_angles(*angles_from_direction(d, up=up), up=up), d / 13.0, atol=1e-12)


def test_angles_from_direction_rejects_zero_vector():
    with pytest.raises(InputError, match="zero vector"):
        angles_from_direction((0.0, 0.0, 0.0))


def test_frame_object_bounding_sphere_fits(unit_sphere):
    cam = frame_object(unit_sphere, azimuth=10, elevation=70, fov=30, width=64, height=48, margin=1.0)
    dist = np.linalg.norm(np.subtract(cam.eye, cam.target))
    radius = np.linalg.norm(np.ptp(unit_sphere.bounds(), axis=0)) / 2
    # the bounding sphere subtends exactly the narrower (vertical) half-angle
    assert math.degrees(math.asin(radius / dist)) == pytest.approx(15.0)


def test_frame_object_straight_down_has_valid_up(unit_sphere):
    cam = frame_object(unit_sphere, elevation=90)
    assert np.isfinite(cam.frame()[1]).all()


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"eye": (0, 0, 0), "target": (0, 0, 0)}, "coincide"),
        ({"eye": (0, 0, 0), "target": (0, 0, 1)}, "parallel"),
        ({"eye": (0, 0, 0), "target": (1, 0, 0), "fov": 180}, "fov"),
        ({"eye": (0, 0, 0), "target": (1, 0, 0), "width": 0}, "width"),
        ({"eye": (0, 0), "target": (1, 0, 0)}, "three"),
    ],
)
def test_camera_bad_input_raises(kw, message):
    with pytest.raises(InputError, match=message):
        Camera(**kw)


def test_unit_is_idempotent_so_saved_directions_load_unchanged():
    # dividing a unit vector by its computed norm (1 give or take an ulp) moves its last digits; _unit
    # must return a vector that is already unit as it is, or every save/load cycle would move it again
    from reliefkit.render._camera import _unit

    rng = np.random.default_rng(7)
    for scale in (1e-100, 1e-3, 1.0, 1e3, 1e100):
        for v in rng.standard_normal((2000, 3)) * scale:
            u = _unit(v, "v")
            assert abs(np.linalg.norm(u) - 1.0) <= 4 * np.finfo(np.float64).eps
            np.testing.assert_array_equal(_unit(u, "u"), u)
            np.testing.assert_array_equal(_unit([float(x) for x in u], "u"), u)  # as a file holds it
