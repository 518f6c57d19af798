"""Maps from ``reliefkit.bake`` rendered back: the bump path of LOW baked onto itself is LOW."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from reliefkit.render import DirectionalLight, Material, Scene, SceneObject, frame_object, render
from reliefkit.textures import Texture


@pytest.fixture(scope="module")
def self_bake(spot):
    from reliefkit.bake import BakeSettings, bake

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot has a few faces outside the UV square; bake warns about them
        return bake(spot, spot, settings=BakeSettings(maps=("normal", "bump"), size=256))


@pytest.mark.parametrize("shading", ["normal_map", "bump"])
def test_render_self_baked_maps_reproduce_low(spot, self_bake, shading):
    # baking LOW onto itself gives the flat normal map (0, 0, 1) and zero derivatives, so the bump path must
    # render exactly what the geometric path renders, up to the map's float rounding
    up = (0.0, 1.0, 0.0)
    camera = frame_object(spot, azimuth=30, elevation=20, width=96, height=96, up=up)
    lights = (DirectionalLight.from_angles(60, 45, up=up),)
    geo = render(Scene(objects=(SceneObject(mesh=spot),), camera=camera, lights=lights))
    maps = {
        "normal_map": {"normal_map": Texture(self_bake.maps["normal"])},
        "bump": {"bump_map": Texture(self_bake.maps["bump"])},
    }[shading]
    bumped = render(
        Scene(
            objects=(SceneObject(mesh=spot, material=Material(shading=shading, **maps)),), camera=camera, lights=lights
        )
    )
    cov = geo.coverage
    cosine = np.clip(np.sum(bumped.shading_normal[cov] * geo.shading_normal[cov], axis=1), -1, 1)
    angle = np.degrees(np.arccos(cosine))
    print(f"{shading}: median {np.median(angle):.4f} deg, max {angle.max():.4f} deg")
    assert angle.max() < 0.5
    np.testing.assert_allclose(bumped.image, geo.image, atol=1e-3)
