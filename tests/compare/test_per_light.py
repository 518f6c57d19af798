"""Shadow and N.L metrics per light: a scene with two lights against the same scene with each light alone."""

from __future__ import annotations

import pytest

from reliefkit.compare import CompareSettings, compare, evaluate
from reliefkit.render import Camera, DirectionalLight, GroundPlane, Scene, SceneObject

# metrics computed per light, and their keys that depend only on that light's masks (shadow, N.L),
# not on the image, which every light brightens
PER_LIGHT_MASK_KEYS = {
    "cast_shadow": (
        "pixels",
        "one_minus_iou",
        "area_bump_px",
        "area_disp_px",
        "contour_mean_px",
        "contour_hausdorff_px",
        "perimeter_bump_px",
        "perimeter_disp_px",
        "border_roughness",
    ),
    "self_shadow": ("pixels", "rate"),
    "averted": ("pixels", "rate", "coarse_pixels", "coarse_lit_pixels", "true_pixels", "max_beyond_terminator_deg"),
    "terminator": ("band_pixels", "available"),
}
LIGHTS = (DirectionalLight.from_angles(20.0, 30.0), DirectionalLight.from_angles(200.0, 55.0, intensity=0.6))


@pytest.fixture(scope="module")
def runs(bumpy_sphere):
    """compare() of the bumpy sphere on a floor with both lights and with each light alone."""
    low, height = bumpy_sphere
    camera = Camera(eye=(2.5, -4.0, 3.0), target=(0.0, 0.0, 0.0), fov=45.0, width=64, height=64)

    def run(lights, key_light=0):
        scene = Scene(
            objects=(SceneObject(mesh=low),), camera=camera, lights=lights, ground=GroundPlane(), ambient=0.05
        )
        return compare(
            low,
            height,
            scene=scene,
            metrics=list(PER_LIGHT_MASK_KEYS),
            settings=CompareSettings(amplitude=0.08, level=1, max_edge=None, key_light=key_light),
        )

    return run(LIGHTS), run(LIGHTS[:1]), run(LIGHTS[1:])


def test_per_light_one_record_per_light_key_light_first(runs):
    both, _, _ = runs
    for group in PER_LIGHT_MASK_KEYS:
        m = both.metrics[group]
        assert [r["light"] for r in m["per_light"]] == [0, 1]
        # the top-level keys stay the key light's (light 0), so older reports read the same
        assert {k: v for k, v in m["per_light"][0].items() if k != "light"} == {
            k: v for k, v in m.items() if k != "per_light"
        }


@pytest.mark.parametrize("index", [0, 1])
def test_per_light_record_matches_the_light_alone(runs, index):
    both, *alone = runs
    for group, keys in PER_LIGHT_MASK_KEYS.items():
        rec = both.metrics[group]["per_light"][index]
        single = alone[index].metrics[group]
        assert len(single["per_light"]) == 1
        for key in keys:
            assert rec[key] == single[key], (group, key, index)


def test_per_light_lights_differ_and_key_light_swaps(runs):
    both, _, _ = runs
    first, second = both.metrics["cast_shadow"]["per_light"]
    # two lights from opposite sides cast different shadows: the test compares distinct records
    assert first["area_disp_px"] > 0 and second["area_disp_px"] > 0
    assert first["area_disp_px"] != second["area_disp_px"]
    swapped = evaluate(both.bump, both.disp, light=1, metrics=list(PER_LIGHT_MASK_KEYS)).metrics
    for group in PER_LIGHT_MASK_KEYS:
        top = {k: v for k, v in swapped[group].items() if k != "per_light"}
        assert top == {k: v for k, v in both.metrics[group]["per_light"][1].items() if k != "light"}
