"""Self-shadowing, light-averted normals and the shadow-terminator fix on analytic reliefs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _compare_shapes import grid_plane

from reliefkit.compare import CompareSettings, compare, evaluate, terminator_factor
from reliefkit.render import Camera, DirectionalLight, Material, Scene, SceneObject, render

H_BUMP, SIGMA = 0.5, 0.12  # Gaussian bump: height and width, mesh units
PLANE = 3.0  # side of the plane
ELEVATION = 30.0  # light elevation, from +x


def _gauss(x, y):
    return H_BUMP * np.exp(-(x**2 + y**2) / (2 * SIGMA**2))


@pytest.fixture(scope="module")
def gaussian_pair():
    """Bump path: flat plane + Gaussian height map; displacement path: the plane really bumped."""
    n_tex = 256
    t = (np.arange(n_tex) + 0.5) / n_tex
    # texel (r, c): u = (c + 0.5) / W, v = 1 - (r + 0.5) / H (docs/conventions.md)
    x = (t[None, :] - 0.5) * PLANE
    y = (0.5 - t[:, None]) * PLANE
    height = (_gauss(x, y) / H_BUMP).astype(np.float32)
    flat = grid_plane(8, PLANE)
    bumped = grid_plane(128, PLANE, z=_gauss)
    cam = Camera(eye=(0.0, 0.0, 8.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=24.0, width=128, height=128)
    light = DirectionalLight.from_angles(0.0, ELEVATION)
    bump_mat = Material(shading="bump", height_map=height, bump_scale=H_BUMP, midlevel=0.0, address_mode="clamp")
    rb = render(Scene(objects=(SceneObject(mesh=flat, material=bump_mat),), camera=cam, lights=(light,), ambient=0.05))
    rd = render(Scene(objects=(SceneObject(mesh=bumped),), camera=cam, lights=(light,), ambient=0.05))
    return rb, rd, height


def test_self_shadow_metric_gaussian_bump_shadow_length(gaussian_pair):
    rb, rd, height = gaussian_pair
    res = evaluate(rb, rd, height=height, scale=H_BUMP, midlevel=0.0)
    m = res.metrics["self_shadow"]
    assert m["pixels"] > 0 and 0 < m["rate"] < 0.2
    mask = res.context.self_shadow_mask
    x = rd.position[..., 0][mask]
    # the shadow falls away from the light (-x); its tip is where the ray grazing the bump meets the
    # plane: x_tip = min over the bump's points s of (s - f(s) / tan e), close to -h / tan(e) for a
    # narrow bump
    s = np.linspace(-4 * SIGMA, 4 * SIGMA, 20001)
    x_tip = float(np.min(s - _gauss(s, 0.0) / math.tan(math.radians(ELEVATION))))
    assert x.max() < 0.1 and x.min() == pytest.approx(x_tip, abs=0.05)
    assert -x.min() == pytest.approx(H_BUMP / math.tan(math.radians(ELEVATION)), rel=0.15)
    # in the missed shadow the bump path is brighter than the truth
    assert m["luminance_excess"] > 0 and m["energy_share"] > 0


def test_averted_metric_gaussian_bump_has_none_on_a_lit_plane(gaussian_pair):
    rb, rd, _ = gaussian_pair
    m = evaluate(rb, rd).metrics["averted"]
    # the coarse plane faces the light everywhere: no bump normal is averted from it
    assert m["coarse_pixels"] == 0
    # the bump's back slope faces away in both paths (bump mapping gets attached shadows right)
    back_b = (rb.object_id >= 0) & (rb.n_dot_l_shading[..., 0] <= 0)
    back_d = (rd.object_id >= 0) & (rd.n_dot_l_shading[..., 0] <= 0)
    assert back_b.sum() > 0 and back_d.sum() > 0
    assert m["true_pixels"] <= 0.2 * back_d.sum()


def test_averted_metric_bumpy_sphere_only_near_terminator(bumpy_sphere):
    low, height = bumpy_sphere
    res = compare(
        low,
        height,
        settings=CompareSettings(
            amplitude=0.08,
            width=112,
            height_px=112,
            camera_azimuth=-90.0,
            camera_elevation=0.0,
            light_azimuth=0.0,
            light_elevation=0.0,
            ground=False,
            level=2,
            max_edge=None,
        ),
        metrics=["averted"],
    )
    m = res.metrics["averted"]
    assert m["coarse_pixels"] > 0
    ctx = res.context
    ng = ctx.bump.geometric_normal
    ns = ctx.bump.shading_normal
    tilt = np.degrees(np.arccos(np.clip(np.sum(ng * ns, axis=-1), -1, 1)))[ctx.obj_b]
    # every light-averted pixel lies past the coarse terminator by at most the largest bump tilt,
    # and the bumps tilt far less than 90 degrees (most by under 25, at most ~50 near the poles where the
    # UVs are squeezed): a band along the terminator
    assert 0 < m["max_beyond_terminator_deg"] <= tilt.max() + 0.5
    assert tilt.max() < 60.0 and np.percentile(tilt, 90) < 25.0
    band = ctx.ndl_coarse[ctx.averted_coarse_mask]
    assert band.min() >= -math.sin(math.radians(tilt.max())) - 1e-3 and band.max() <= 0
    # a few percent of the facing pixels at most
    assert m["coarse_rate"] < 0.15


def test_terminator_fix_removes_leaked_energy(bumpy_sphere):
    low, height = bumpy_sphere
    kw = dict(
        amplitude=0.08,
        width=96,
        height_px=96,
        camera_azimuth=-90.0,
        camera_elevation=0.0,
        light_azimuth=0.0,
        light_elevation=0.0,
        ground=False,
        level=2,
        max_edge=None,
    )
    fixed = compare(
        low, height, settings=CompareSettings(terminator_fix=True, **kw), metrics=["averted", "image"]
    ).metrics["averted"]
    assert fixed["leaked_energy_unfixed"] > 0
    assert fixed["leaked_energy"] < fixed["leaked_energy_unfixed"]
    assert 0 < fixed["fix_removed_share"] <= 1


def test_terminator_factor_is_one_when_normals_agree(gaussian_pair):
    _, rd, _ = gaussian_pair
    g = terminator_factor(rd, 0)
    lit = (rd.object_id >= 0) & (rd.n_dot_l_shading[..., 0] > 0)
    # geometric shading: N_s = N_g, so g = 1 / (N_g.N_s) = 1 and G = 1
    assert np.allclose(g[lit], 1.0, atol=1e-4)
