"""compare with a scene template: its up, its lights (moved, never replaced) and the settings it decides."""

from __future__ import annotations

import math

import numpy as np
import pytest
from skimage.transform import resize

from reliefkit.compare import CompareSettings, compare, compare_sweep, parse_sweep
from reliefkit.errors import InputError

FAST = dict(level=1, max_edge=None)

CAMERA = "[camera]\neye = [2.5, 1.5, 2.5]\ntarget = [0, 0.1, 0.1]\nfov = 35\nwidth = 32\nheight = 24\n"


@pytest.fixture(scope="module")
def height(brick) -> np.ndarray:
    return resize(brick, (64, 64), anti_aliasing=True).astype(np.float32)


@pytest.fixture
def scene_file(tmp_path, spot_path):
    """``scene_file(body)``: a Y-up scene template around spot with ``body`` as its lights (and more)."""

    def make(body: str, up: str = "up = [0, 1, 0]\n"):
        path = tmp_path / "scene.toml"
        path.write_text(f"ambient = 0.07\n{up}{CAMERA}{body}[[objects]]\nmesh = '{spot_path.as_posix()}'\n")
        return path

    return make


TWO_LIGHTS = (
    "[[lights]]\ntype = 'directional'\nazimuth = 30\nelevation = 40\n"
    "[[lights]]\ntype = 'directional'\nazimuth = 200\nelevation = 20\nintensity = 0.6\n"
)


def test_light_sweep_moves_the_key_light_about_the_scene_up(spot, height, scene_file):
    scene = scene_file(TWO_LIGHTS)
    res = compare_sweep(
        spot,
        height,
        scene=scene,
        sweep=[parse_sweep("light_elevation=10,50")],
        metrics=["image"],
        settings=CompareSettings(key_light=1, **FAST),
    )
    for r, el in zip(res, (10.0, 50.0)):
        assert r.params["settings"]["up"] == [0.0, 1.0, 0.0]
        key = r.params["lights"][1]
        # elevation is measured from the plane orthogonal to the scene's up (+Y), not +Z
        assert key["direction_to_light"][1] == pytest.approx(math.sin(math.radians(el)))
        assert key["intensity"] == 0.6 and r.params["settings"]["light_intensity"] == 0.6
        assert r.params["settings"]["light_azimuth"] == pytest.approx(200.0 - 360.0)
        assert r.params["lights"][0] == res[0].params["lights"][0]  # the other light stays


def test_light_sweep_moves_a_point_light_on_its_sphere(spot, height, scene_file):
    scene = scene_file("[[lights]]\ntype = 'point'\nposition = [2, 3, 2]\nintensity = 8\ncolor = [1, 0.9, 0.8]\n")
    res = compare_sweep(
        spot,
        height,
        scene=scene,
        sweep=[parse_sweep("light_elevation=10,40")],
        metrics=["image"],
        settings=CompareSettings(**FAST),
    )
    centre = spot.bounds().mean(axis=0)
    radius = np.linalg.norm(np.subtract((2, 3, 2), centre))
    for r, el in zip(res, (10.0, 40.0)):
        light = r.params["lights"][0]
        assert light["type"] == "point" and light["intensity"] == 8.0 and light["color"] == [1.0, 0.9, 0.8]
        offset = np.subtract(light["position"], centre)
        assert np.linalg.norm(offset) == pytest.approx(radius)
        assert math.degrees(math.asin(offset[1] / radius)) == pytest.approx(el)
        assert r.params["settings"]["light_elevation"] == el


def test_scene_without_lights_is_refused(spot, height, scene_file):
    with pytest.raises(InputError, match=r"no \[\[lights\]\]: add one"):
        compare(spot, height, scene=scene_file(""), settings=CompareSettings(**FAST))


def test_settings_record_what_the_template_decided(spot, height, scene_file):
    res = compare(spot, height, scene=scene_file(TWO_LIGHTS), metrics=["image"], settings=CompareSettings(**FAST))
    s = res.params["settings"]
    assert res.bump.image.shape == (24, 32, 3)
    assert (s["width"], s["height_px"], s["fov"], s["ambient"], s["ground"]) == (32, 24, 35.0, 0.07, False)
    assert s["up"] == [0.0, 1.0, 0.0]
    assert (s["light_azimuth"], s["light_elevation"]) == (pytest.approx(30.0), pytest.approx(40.0))


@pytest.mark.parametrize(
    "option",
    [
        dict(width=64),
        dict(light_azimuth=10.0),
        dict(ambient=0.2),
        dict(up=(0, 0, 1)),
        dict(light_intensity=2.0),
        dict(fov=20.0),
    ],
)
def test_options_the_template_overrides_are_refused(spot, height, scene_file, option):
    with pytest.raises(InputError, match="cannot be combined with --scene"):
        compare(spot, height, scene=scene_file(TWO_LIGHTS), settings=CompareSettings(**option, **FAST))


def test_key_light_out_of_the_template_range_is_refused(spot, height, scene_file):
    with pytest.raises(InputError, match=r"key_light 2 is out of range: the scene has 2 light\(s\), use 0..1"):
        compare(spot, height, scene=scene_file(TWO_LIGHTS), settings=CompareSettings(key_light=2, **FAST))
