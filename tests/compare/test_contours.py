"""Contour distances and perimeters of binary masks, against discs drawn analytically."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reliefkit.compare import contour_distance, perimeter


def _disc(radius: float, size: int = 128, centre=(64.0, 64.0)) -> np.ndarray:
    r, c = np.mgrid[0:size, 0:size] + 0.5
    return (r - centre[0]) ** 2 + (c - centre[1]) ** 2 <= radius**2


@pytest.mark.parametrize("r1, r2", [(20.0, 24.0), (30.0, 31.0), (10.0, 25.0)])
def test_contour_distance_concentric_discs_is_radius_difference(r1, r2):
    mean, haus = contour_distance(_disc(r1), _disc(r2))
    assert mean == pytest.approx(r2 - r1, abs=0.3)
    assert haus == pytest.approx(r2 - r1, abs=0.8)


def test_contour_distance_identical_masks_is_zero():
    assert contour_distance(_disc(20.0), _disc(20.0)) == (0.0, 0.0)


def test_contour_distance_empty_masks():
    empty = np.zeros((16, 16), bool)
    assert contour_distance(empty, empty) == (0.0, 0.0)
    mean, haus = contour_distance(empty, _disc(4.0, 16, (8.0, 8.0)))
    assert math.isnan(mean) and math.isnan(haus)


def test_contour_distance_shifted_square_hausdorff_is_shift():
    a = np.zeros((64, 64), bool)
    a[10:40, 10:40] = True
    b = np.roll(a, 5, axis=1)
    _, haus = contour_distance(a, b)
    assert haus == pytest.approx(5.0, abs=0.05)


@pytest.mark.parametrize("radius", [10.0, 25.0, 40.0])
def test_perimeter_disc_is_circumference(radius):
    # the 0.5 iso-line of a pixelated disc is a polygon of 45-degree steps, a few percent longer
    # than the circle (about 4% to 7% here); the border-roughness ratio cancels that bias
    assert perimeter(_disc(radius)) == pytest.approx(2 * math.pi * radius, rel=0.08)
    assert perimeter(_disc(radius)) > 2 * math.pi * radius


def test_perimeter_ratio_of_discs_is_radius_ratio():
    assert perimeter(_disc(40.0)) / perimeter(_disc(25.0)) == pytest.approx(40.0 / 25.0, rel=0.02)


def test_perimeter_mask_touching_border_is_closed():
    m = np.zeros((20, 20), bool)
    m[:, :10] = True
    # padded by one pixel: the half-image's outline is a closed 20 x 10 rectangle (corners cut by 0.5 px)
    assert perimeter(m) == pytest.approx(2 * (20 + 10), abs=2.0)
