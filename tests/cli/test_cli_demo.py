"""``relief demo``: every option is checked before anything is written."""

from __future__ import annotations

import pytest

from reliefkit import load_mesh
from reliefkit.mesh import is_watertight


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        (["--size", "0"], "--size: size must be between 8"),
        (["--level", "11"], "--level: level must be between 0 and 10"),
        (["--image", "0"], "--image 0: the comparison renders at half of it"),
        (["--image", "12"], "use --image 14 or more"),
    ],
)
def test_demo_bad_option_writes_nothing(tmp_path, relief, one_error_line, options, fragment):
    out = tmp_path / "demo"
    code, err = relief(["demo", "-o", str(out), *options])
    assert code == 2
    one_error_line(err, fragment)
    assert not out.exists()


def test_demo_output_that_is_an_existing_file_is_refused(tmp_path, relief, one_error_line):
    taken = tmp_path / "spot.obj"
    taken.write_text("v 0 0 0\n")
    code, err = relief(["demo", "-o", str(taken), "--quick"])
    assert code == 2
    one_error_line(err, "is an existing file; the demo writes a folder")
    assert taken.read_text() == "v 0 0 0\n"


def test_demo_quick_does_not_check_the_bake_options(tmp_path, relief):
    # --quick skips the bake and the comparison, so their options do not matter
    code, err = relief(["demo", "-o", str(tmp_path / "q"), "--quick", "--level", "0", "--size", "0"])
    assert code == 0, err
    assert (tmp_path / "q" / "spot_displaced.ply").is_file()


@pytest.mark.slow
def test_demo_compares_the_baked_normal_map_with_its_displaced_mesh(demo_run):
    import json

    out, code, err = demo_run
    assert code == 0, err
    inputs = json.loads((out / "compare_normal_map" / "metrics.json").read_text())["inputs"]
    assert inputs["height"] is None
    assert inputs["normal_map"].endswith("normal.png") and inputs["high"].endswith("spot_displaced.ply")
    assert (out / "compare" / "report.html").is_file()  # the amplitude sweep as before
    swept = json.loads((out / "compare" / "metrics.json").read_text())
    assert swept["inputs"]["height"].endswith("brick_height.png")
    assert [r["params"]["settings"]["amplitude"] for r in swept["records"]] == [0.0, 0.04, 0.08]


@pytest.mark.slow
def test_demo_writes_displaced_mesh(demo_run):
    out, code, err = demo_run
    assert code == 0, err
    m = load_mesh(out / "spot_displaced.ply")
    assert m.n_faces == 5856 * 16 and is_watertight(m.faces)
    assert "demo outputs" in err
    for name in (
        "bake/normal.png",
        "bake/height.exr",
        "bake/bump.png",
        "bake/bake.json",
        "spot_normal_mapped.glb",
        "render_displaced.png",
        "render_normal_map.png",
        "compare/report.html",
        "compare/metrics.json",
    ):
        assert (out / name).is_file(), name


def test_demo_too_large_image_says_use_a_smaller_one(tmp_path, relief, one_error_line):
    code, err = relief(["demo", "--image", "100000", "-o", str(tmp_path / "d")])
    assert code == 2
    one_error_line(err, "use a smaller --image")
    assert not (tmp_path / "d").exists()


def test_demo_height_map_raises_the_bricks_not_the_mortar():
    import numpy as np
    import skimage.data

    from reliefkit.cli._demo import BRICK_TILES, brick_height

    photo = skimage.data.brick()
    height = brick_height()
    assert height.shape == (photo.shape[0] * BRICK_TILES, photo.shape[1] * BRICK_TILES)
    tile = height[: photo.shape[0], : photo.shape[1]]
    np.testing.assert_array_equal(tile, 255 - photo)  # height = 1 - luminance
    # the photograph's mortar is its brightest tenth: as height it is the lowest
    mortar = photo >= np.percentile(photo, 90)
    assert tile[mortar].mean() < np.percentile(tile, 10) < tile[~mortar].mean()


@pytest.mark.slow
def test_the_demo_writes_every_file_the_readme_examples_read(demo_run):
    import importlib.util
    from pathlib import Path

    out, code, err = demo_run
    assert code == 0, err
    spec = importlib.util.spec_from_file_location("test_readme", Path(__file__).parents[1] / "test_readme.py")
    readme = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(readme)
    read = sorted(p[len(readme.DEMO) :] for p in readme.example_inputs() if p.startswith(readme.DEMO))
    assert "brick_height.png" in read
    for name in read:
        assert list(out.glob(name)), f"README reads relief-demo/{name}, which relief demo does not write"
