"""Every command refuses outputs that are inputs or the wrong kind of path, with one line and nothing written.

These are the failures a review found (inputs overwritten by unwrap/lowpoly/render, tracebacks
for outputs that are existing files, progress bars printed before the error line).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from reliefkit.textures import save_texture


@pytest.fixture
def spot_copy(tmp_path, spot_path):
    return Path(shutil.copy(spot_path, tmp_path / "spot.obj"))


@pytest.mark.parametrize("command", [["unwrap"], ["lowpoly", "--faces", "2000"]])
def test_mesh_commands_never_overwrite_their_input(command, spot_copy, relief, one_error_line):
    before = spot_copy.read_bytes()
    code, err = relief([command[0], str(spot_copy), *command[1:], "-o", str(spot_copy)])
    assert code == 2
    one_error_line(err, "never overwritten")
    assert spot_copy.read_bytes() == before


def test_render_never_overwrites_its_normal_map(tmp_path, spot_copy, relief, one_error_line):
    nm = save_texture(np.full((8, 8, 3), [0.5, 0.5, 1.0], np.float32), tmp_path / "nm.png")
    before = nm.read_bytes()
    code, err = relief(["render", str(spot_copy), "--normal-map", str(nm), "--up", "y", "-o", str(nm)])
    assert code == 2
    one_error_line(err, "never overwritten")
    assert nm.read_bytes() == before


def test_render_aov_folder_that_is_a_file_fails_before_writing(tmp_path, spot_copy, relief, one_error_line):
    out = tmp_path / "img.png"
    code, err = relief(["render", str(spot_copy), "--aov", str(spot_copy), "-o", str(out)])
    assert code == 2
    one_error_line(err, "existing file")
    assert not out.exists()


def test_compare_output_folder_that_is_a_file(tmp_path, spot_copy, brick, relief, one_error_line):
    h = save_texture(brick, tmp_path / "b.png")
    code, err = relief(["compare", str(spot_copy), "--height", str(h), "-o", str(spot_copy)])
    assert code == 2
    one_error_line(err, "existing file")


def test_displace_bad_input_prints_no_progress_bar(tmp_path, spot_copy, relief, one_error_line):
    code, err = relief(
        ["displace", str(spot_copy), "--height", str(tmp_path / "missing.png"), "-o", str(tmp_path / "o.ply")]
    )
    assert code == 2
    one_error_line(err, "not found")


def test_bake_gltf_never_overwrites_low(tmp_path, spot_copy, relief, one_error_line):
    before = spot_copy.read_bytes()
    code, err = relief(
        [
            "bake",
            "--high",
            str(spot_copy),
            "--low",
            str(spot_copy),
            "--size",
            "32",
            "--gltf",
            str(spot_copy),
            "-o",
            str(tmp_path / "bk"),
        ]
    )
    assert code == 2
    one_error_line(err, ".glb")  # the suffix check comes first for an .obj
    glb_low = tmp_path / "low.glb"
    from reliefkit import load_mesh, save_mesh

    save_mesh(load_mesh(spot_copy), glb_low)
    before = glb_low.read_bytes()
    code, err = relief(
        [
            "bake",
            "--high",
            str(spot_copy),
            "--low",
            str(glb_low),
            "--size",
            "32",
            "--gltf",
            str(glb_low),
            "-o",
            str(tmp_path / "bk"),
        ]
    )
    assert code == 2
    one_error_line(err, "never overwritten")
    assert glb_low.read_bytes() == before and not (tmp_path / "bk").exists()


def test_bake_output_folder_that_is_a_file(tmp_path, spot_copy, relief, one_error_line):
    code, err = relief(
        ["bake", "--high", str(spot_copy), "--low", str(spot_copy), "--size", "32", "-o", str(spot_copy)]
    )
    assert code == 2
    one_error_line(err, "existing file")
