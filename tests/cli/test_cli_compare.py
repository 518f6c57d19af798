"""``relief compare`` through ``reliefkit.cli.main``: outputs, both input forms, exit codes and messages."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from skimage.transform import resize

from reliefkit import save_mesh
from reliefkit.textures import save_texture

sys.path.insert(0, str(Path(__file__).parents[1] / "compare"))
from _compare_shapes import grid_plane  # noqa: E402

SMALL = ["--width", "48", "--height-px", "48", "--level", "1"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, brick):
    d = tmp_path_factory.mktemp("cli_inputs")
    save_mesh(grid_plane(6), d / "plane.obj")
    save_texture(resize(brick, (48, 48), anti_aliasing=True).astype(np.float32), d / "brick.png", bit_depth=16)
    return d / "plane.obj", d / "brick.png"


def test_compare_command_writes_report(inputs, tmp_path, capsys, relief_exit):
    low, height = inputs
    out = tmp_path / "rep"
    argv = [
        "compare",
        str(low),
        "--height",
        str(height),
        "--sweep",
        "amplitude=0:0.08:2",
        "--light",
        "30,40",
        "--camera",
        "10,50",
        "-o",
        str(out),
        *SMALL,
    ]
    assert relief_exit(argv) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert len(doc["records"]) == 2
    s = doc["records"][1]["params"]["settings"]
    assert (s["light_azimuth"], s["light_elevation"], s["camera_azimuth"], s["camera_elevation"]) == (30, 40, 10, 50)
    assert (out / "report.html").exists() and (out / "sweep_amplitude.png").exists()
    assert "report.html" in capsys.readouterr().err


def test_compare_command_bump_from_and_disp_from(inputs, tmp_path, relief_exit):
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import load_texture

    low, height = inputs
    high = displace(
        grid_plane(6), height=load_texture(height), settings=DisplaceSettings(scale=0.08, scheme="midpoint", level=1)
    ).mesh
    save_mesh(high, tmp_path / "high.obj")
    out = tmp_path / "rep2"
    argv = [
        "compare",
        "--bump-from",
        str(low),
        "--height",
        str(height),
        "--disp-from",
        str(tmp_path / "high.obj"),
        "--scale",
        "0.08",
        "-o",
        str(out),
        *SMALL,
    ]
    assert relief_exit(argv) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["records"][0]["params"]["disp_path"]["source"] == "given mesh"
    assert doc["inputs"]["high"].endswith("high.obj")


@pytest.mark.parametrize(
    "extra, message",
    [
        ([], "needs a height map"),
        (["--height", "missing.png"], "does not exist"),
        (["--height", "{height}", "--sweep", "amplitude=0:1:0"], "no points"),
        (["--height", "{height}", "--sweep", "tilt=0:1:3"], "cannot sweep 'tilt'"),
        (
            ["--height", "{height}", "--sweep", "amplitude=0:0.1:100000"],
            "has 100,000 points, 200,000 renders (bump and displacement path each), above the limit of 10,000",
        ),
        (
            ["--height", "{height}", "--sweep", "amplitude=0:0.1:100", "--sweep", "view_angle=0:80:60"],
            "the sweep would make 12,000 renders (100 amplitude x 60 view_angle points x 2 paths), above the limit",
        ),
        (["--height", "{height}", "--light", "45"], "AZIMUTH,ELEVATION"),
    ],
)
def test_compare_command_bad_input_exits_2_with_one_line(inputs, tmp_path, capsys, extra, message, relief_exit):
    low, height = inputs
    out = tmp_path / "bad"
    argv = ["compare", str(low), "-o", str(out), *[e.format(height=height) for e in extra], *SMALL]
    assert relief_exit(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_compare_command_without_mesh_exits_2(capsys, relief_exit):
    assert relief_exit(["compare", "--height", "x.png", "-o", "never"]) == 2
    assert "no coarse mesh" in capsys.readouterr().err


def test_compare_command_without_out_is_a_usage_error(inputs, relief_exit):
    low, height = inputs
    assert relief_exit(["compare", str(low), "--height", str(height)]) == 2


def test_compare_command_terminator_band_and_fix_reach_metrics(inputs, tmp_path, capsys, relief_exit):
    low, height = inputs
    out = tmp_path / "term"
    argv = [
        "compare",
        str(low),
        "--height",
        str(height),
        "--scale",
        "0.08",
        "--terminator-band",
        "2",
        "--terminator-fix",
        "--light",
        "30,40",
        "-o",
        str(out),
        *SMALL,
    ]
    assert relief_exit(argv) == 0
    term = json.loads((out / "metrics.json").read_text())["records"][0]["metrics"]["terminator"]
    assert term["band_width_px"] == 2
    assert term["step_fixed"] is not None and term["fix_reduction_step"] is not None
    capsys.readouterr()
    bad = ["compare", str(low), "--height", str(height), "--terminator-band", "-1", "-o", str(tmp_path / "bad"), *SMALL]
    assert relief_exit(bad) == 2
    err = capsys.readouterr().err
    assert "terminator_band must be a whole number of pixels in 0..64, got -1" in err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--terminator-band", "99"], "terminator_band must be a whole number of pixels in 0..64"),
        (["--key-light", "1"], "only light is the key light"),
        (["--angle-bins", "0"], "angle_bins must be a whole number in 1..90"),
        (["--grazing-angle", "95"], "grazing_angle must be in (0, 90)"),
        (["--ambient", "-1"], "ambient must be >= 0"),
        (["--light-intensity", "-2"], "light_intensity must be >= 0"),
        (["--fov", "0"], "fov is the vertical field of view"),
        (["--envelope-metric", "image.flipmean"], "unknown metric key 'image.flipmean'"),
        (["-o", "{height}/x"], "cannot write the report folder"),
        (
            ["--scale", "0.06", "--sweep", "amplitude=0:0.08:5"],
            "--scale 0.06 and --sweep amplitude=0,0.02,0.04,... both set the amplitude: the sweep replaces --scale",
        ),
    ],
)
def test_compare_command_checks_options_before_any_work(inputs, tmp_path, relief, one_error_line, extra, message):
    low, height = inputs
    out = tmp_path / "never"
    code, err = relief(
        [
            "compare",
            str(low),
            "--height",
            str(height),
            "-o",
            str(out),
            *[e.format(height=height) for e in extra],
            *SMALL,
        ]
    )
    assert code == 2
    one_error_line(err, message)  # also: no progress bar, so nothing was rendered
    assert not out.exists()


def test_compare_command_refuses_options_the_scene_sets(inputs, tmp_path, relief, one_error_line):
    low, height = inputs
    scene = tmp_path / "s.toml"
    scene.write_text(
        f"[camera]\neye = [0, -3, 3]\ntarget = [0, 0, 0]\nwidth = 40\nheight = 24\n"
        f"[[lights]]\nelevation = 45\n[[objects]]\nmesh = '{low.as_posix()}'\n"
    )
    code, err = relief(
        [
            "compare",
            str(low),
            "--height",
            str(height),
            "--scene",
            str(scene),
            "--width",
            "64",
            "--light",
            "10,20",
            "-o",
            str(tmp_path / "r"),
        ]
    )
    assert code == 2
    one_error_line(err, "--light, --width cannot be combined with --scene")
    assert not (tmp_path / "r").exists()


def test_compare_command_grey_normal_map_is_one_line(inputs, tmp_path, capsys, relief_exit):
    low, height = inputs  # brick.png is grey: a height map, not a normal map
    argv = [
        "compare",
        "--bump-from",
        str(low),
        "--normal-map",
        str(height),
        "--disp-from",
        str(low),
        "-o",
        str(tmp_path / "rep"),
        *SMALL,
    ]
    assert relief_exit(argv) == 2
    err = capsys.readouterr().err
    assert f"{height}: normal map has 1 channel" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "rep").exists()
