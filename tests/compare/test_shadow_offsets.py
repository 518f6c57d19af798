"""Shadow rays start where the geometry says: exact answers from analytic surfaces, ray-traced here.

The oracle of each test is computed in the test itself from the surface's
formula (a march along the ray and bisection), not with reliefkit's renderer:
the renders' masks must agree with it up to the pixels the outline passes
through (pixel discretisation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from reliefkit.compare import CompareSettings, compare
from reliefkit.mesh import Cylinder, Plane
from reliefkit.render import Camera, direction_from_angles

# the displaced plane: z = A sin(K (x + 1)), 8 periods over |x| <= 1 (a 1D sine relief of height A)
A = 0.01
PERIODS = 8
K = PERIODS * 2 * math.pi / 2.0


def _f(x):
    return A * np.sin(K * (x + 1.0))


def _df(x):
    return A * K * np.cos(K * (x + 1.0))


def _sine_height(n: int = 1024) -> np.ndarray:
    """The height map whose displacement by ``2 A (h - 0.5)`` is the surface above (u along columns)."""
    s = (np.arange(n) + 0.5) / n
    return np.tile((0.5 + 0.5 * np.sin(2 * np.pi * PERIODS * s))[None, :], (n, 1)).astype(np.float32)


def _hit_height_field(eye: np.ndarray, d: np.ndarray) -> np.ndarray:
    """First points where rays ``eye + t d`` meet z = f(x): a march between z = +-A, then bisection."""
    t0 = (1.01 * A - eye[2]) / d[:, 2]
    t1 = (-1.01 * A - eye[2]) / d[:, 2]
    ts = t0[:, None] + (t1 - t0)[:, None] * np.linspace(0.0, 1.0, 400)[None, :]
    below = eye[2] + ts * d[:, 2:3] - _f(eye[0] + ts * d[:, 0:1]) <= 0
    first = np.argmax(below, axis=1)
    rows = np.arange(len(d))
    lo, hi = ts[rows, first - 1], ts[rows, first]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        above = eye[2] + mid * d[:, 2] - _f(eye[0] + mid * d[:, 0]) > 0
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    return eye[None, :] + (0.5 * (lo + hi))[:, None] * d


def _occluded(p: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Whether the surface rises above the ray from ``p`` towards the (directional) light, within |x| <= 1."""
    # a ridge shadows at most 2 A / tan(elevation) ahead (0.11 at 10 degrees): one period (0.25) is plenty
    s = np.linspace(0.0, 2 * math.pi / K, 1000)[1:]
    x = p[:, 0:1] + s[None, :] * light[0]
    z = p[:, 2:3] + s[None, :] * light[2]
    return ((_f(x) > z + 1e-12) & (np.abs(x) <= 1.0)).any(axis=1)


def _pixel_rays(result) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    cam = Camera.from_dict(result.params["camera"])
    h, w = result.context.shape
    rows, cols = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    d = cam.directions(rows, cols).reshape(-1, 3)
    return np.asarray(cam.eye, float), d / np.linalg.norm(d, axis=1)[:, None], (h, w)


def _near_outline(mask: np.ndarray) -> np.ndarray:
    """Pixels on either side of the mask's outline (where pixel discretisation decides)."""
    return ndimage.binary_dilation(mask) & ndimage.binary_dilation(~mask)


@pytest.mark.slow
@pytest.mark.parametrize("elevation", [10.0])
def test_self_shadow_of_a_sine_plane_agrees_with_the_exact_answer(elevation):
    # max slope 2 pi A / lambda = 0.251 (14.1 degrees): lit at 10-12 degrees, the ridges shadow the troughs
    settings = CompareSettings(
        amplitude=2 * A,
        width=256,
        height_px=256,
        light_elevation=elevation,
        light_azimuth=0.0,
        camera_azimuth=-90.0,
        camera_elevation=60.0,
        ground=False,
        max_edge=None,
        level=6,
    )
    result = compare(Plane(width=2, height=2).tessellate(8, 8), _sine_height(), settings=settings)
    eye, d, shape = _pixel_rays(result)
    p = _hit_height_field(eye, d)
    light = direction_from_angles(0.0, elevation)
    facing = np.stack([-_df(p[:, 0]), np.zeros(len(p)), np.ones(len(p))], axis=1) @ light > 0
    on_plane = (np.abs(p[:, 0]) <= 1.0) & (np.abs(p[:, 1]) <= 1.0)
    candidates = on_plane & facing
    occluded = np.zeros(len(p), bool)
    occluded[candidates] = _occluded(p[candidates], light)
    exact = occluded.reshape(shape)
    ctx = result.context
    rendered = ctx.obj_both & ctx.shadow_d & (ctx.ndl_d > 0)
    assert exact.sum() > 1000
    # a fixed offset of 1e-4 of the diagonal missed 6% of these pixels
    assert abs(int(rendered.sum()) - int(exact.sum())) <= 0.01 * exact.sum()
    wrong = rendered ^ exact
    assert not (wrong & ~_near_outline(exact)).any(), "pixels off the exact shadow's outline disagree"


def test_no_light_reaches_past_the_terminator_of_a_fine_cylinder():
    # a 512-sided cylinder lit from the side: past the terminator every shadow ray enters the surface
    low = Cylinder(radius=1.0, height=2.0, angle=2 * math.pi).tessellate(512, 8)
    n = 256
    s = (np.arange(n) + 0.5) / n
    height = np.tile((0.5 + 0.5 * np.sin(2 * np.pi * 16 * s))[None, :], (n, 1)).astype(np.float32)
    settings = CompareSettings(
        amplitude=0.02,
        width=256,
        height_px=256,
        light_elevation=0.0,
        light_azimuth=0.0,
        camera_azimuth=90.0,
        camera_elevation=0.0,
        ground=False,
        max_edge=None,
        level=1,
    )
    averted = compare(low, height, settings=settings).metrics["averted"]
    assert averted["coarse_pixels"] > 300  # the bump normals do face the light beyond the terminator ...
    assert averted["coarse_lit_pixels"] == 0  # ... but no shadow ray from there reaches it (was ~500)
