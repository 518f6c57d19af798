"""``relief unwrap`` and ``relief lowpoly`` through ``reliefkit.cli.main``: outputs, exit codes, no partial files."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit.mesh import load_mesh, uv_summary


def test_unwrap_command_writes_welded_obj(spot_path, spot, tmp_path, capsys, relief_exit):
    out = tmp_path / "spot_uv.obj"
    assert relief_exit(["unwrap", str(spot_path), "-o", str(out), "--resolution", "256"]) == 0
    result = load_mesh(out)
    # the OBJ keeps positions welded: same vertices and faces, new UVs
    np.testing.assert_allclose(result.vertices, spot.vertices, atol=1e-6)
    np.testing.assert_array_equal(result.faces, spot.faces)
    summary = uv_summary(result)
    assert summary.in_unit_square and summary.mirrored_faces == 0
    assert "charts" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spot_uv.obj"]


def test_lowpoly_command_decimates_and_unwraps(spot_path, tmp_path, relief_exit):
    out = tmp_path / "low.obj"
    assert relief_exit(["lowpoly", str(spot_path), "--faces", "800", "-o", str(out), "--resolution", "256"]) == 0
    low = load_mesh(out)
    assert abs(low.n_faces - 800) <= 8
    assert low.has_uvs and uv_summary(low).in_unit_square


def test_lowpoly_command_writes_glb(spot_path, tmp_path, relief_exit):
    out = tmp_path / "low.glb"
    assert relief_exit(["lowpoly", str(spot_path), "--faces", "500", "-o", str(out)]) == 0
    assert load_mesh(out).has_uvs


@pytest.mark.parametrize(
    "argv, message",
    [
        (["unwrap", "{missing}", "-o", "{out}"], "not found"),
        (["lowpoly", "{missing}", "--faces", "100", "-o", "{out}"], "not found"),
        (["lowpoly", "{spot}", "--faces", "2", "-o", "{out}"], "faces must be"),
        (["unwrap", "{spot}", "--resolution", "4", "-o", "{out}"], "resolution must be"),
        (["unwrap", "{spot}", "-o", "{bad_suffix}"], "unsupported output format"),
        (["unwrap", "{spot}", "-o", "{stl}"], "cannot store the result's UVs: use one of obj, ply, glb"),
        (["lowpoly", "{spot}", "--faces", "100", "-o", "{off}"], "cannot store the result's UVs"),
    ],
)
def test_unwrap_commands_bad_input_exit_2_without_output(
    spot_path, tmp_path, capsys, argv, message, relief_exit, one_error_line
):
    paths = {
        "missing": tmp_path / "missing.obj",
        "out": tmp_path / "out.obj",
        "spot": spot_path,
        "bad_suffix": tmp_path / "out.xyz",
        "stl": tmp_path / "out.stl",
        "off": tmp_path / "out.off",
    }
    assert relief_exit([a.format(**paths) for a in argv]) == 2
    one_error_line(capsys.readouterr().err, message)
    assert list(tmp_path.iterdir()) == []


def test_lowpoly_command_missing_faces_option_is_usage_error(spot_path, tmp_path, relief_exit):
    assert relief_exit(["lowpoly", str(spot_path), "-o", str(tmp_path / "low.obj")]) == 2
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [["unwrap"], ["lowpoly", "--faces", "800"]])
def test_unwrap_commands_create_missing_output_folder(spot_path, tmp_path, relief_exit, command):
    # as displace and bake do; they used to refuse "output folder ... does not exist"
    out = tmp_path / "new" / "deeper" / "low.obj"
    assert relief_exit([command[0], str(spot_path), *command[1:], "-o", str(out)]) == 0
    assert load_mesh(out).has_uvs


@pytest.mark.parametrize("command", [["unwrap"], ["lowpoly", "--faces", "800"]])
def test_unwrap_commands_write_gltf(spot_path, tmp_path, relief_exit, command):
    out = tmp_path / "low.gltf"
    assert relief_exit([command[0], str(spot_path), *command[1:], "-o", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["low.gltf"]
    assert load_mesh(out).has_uvs


def test_lowpoly_command_says_when_it_does_not_decimate(spot_path, tmp_path, relief):
    out = tmp_path / "low.obj"
    code, err = relief(["lowpoly", str(spot_path), "--faces", "100000", "-o", str(out)])
    assert code == 0
    text = " ".join(err.split())
    assert "relief: warning: the mesh has 5,856 faces, not more than the 100,000 asked for: it is not decimated" in text
    assert load_mesh(out).n_faces == 5856


def test_lowpoly_command_to_too_few_faces_fails_in_one_line(spot_path, tmp_path, relief, one_error_line):
    # it wrote 4 faces folded onto each other (open and non-manifold) with a warning
    out = tmp_path / "low.obj"
    code, err = relief(["lowpoly", str(spot_path), "--faces", "4", "-o", str(out)])
    assert code == 1
    one_error_line(err, "decimating to 4 faces left only faces folded onto each other")
    assert not out.exists()


def test_lowpoly_of_bunny_scan_is_accepted_by_displace_loop(sample_mesh_path, brick, tmp_path, relief):
    # at 50 faces fast-simplification folds the scan onto itself (face pairs on edges shared by four
    # faces), which Loop subdivision refused as non-manifold
    from reliefkit.textures import save_texture

    low = tmp_path / "low.obj"
    code, err = relief(["lowpoly", str(sample_mesh_path("bunny.obj")), "--faces", "50", "-o", str(low)])
    assert code == 0, err
    height = save_texture(brick, tmp_path / "brick.png")
    code, err = relief(
        [
            "displace",
            str(low),
            "--height",
            str(height),
            "--scheme",
            "loop",
            "--level",
            "1",
            "-o",
            str(tmp_path / "out.ply"),
        ]
    )
    assert code == 0, err
    assert load_mesh(tmp_path / "out.ply").n_faces == 4 * load_mesh(low).n_faces


def test_unwrap_commands_name_the_damaged_obj_line(spot_path, tmp_path, relief, one_error_line):
    lines = spot_path.read_text().split("\n")
    lines[100] = "v 0.25 0.5"  # a vertex line cut in half
    damaged = tmp_path / "damaged.obj"
    damaged.write_text("\n".join(lines))
    for argv in (["unwrap", str(damaged)], ["lowpoly", str(damaged), "--faces", "500"]):
        code, err = relief([*argv, "-o", str(tmp_path / "out.obj")])
        assert code == 2
        one_error_line(err, "line 101: vertex 'v 0.25 0.5' is malformed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["damaged.obj"]


def test_unwrap_command_warns_in_one_line_of_a_cleanly_truncated_obj(spot_path, tmp_path, relief):
    text = spot_path.read_text()
    cut = tmp_path / "cut.obj"
    cut.write_text(
        text[: text.index("\nf ") + 1]
        + "".join(ln + "\n" for ln in text.split("\n") if ln.startswith("f "))[:3000].rsplit("\n", 1)[0]
        + "\n"
    )
    code, err = relief(["unwrap", str(cut), "-o", str(tmp_path / "out.obj")])
    assert code == 0, err
    assert err.count("relief: warning:") == 1  # printed as one line (the console wraps it to its width)
    assert "vertices are used by no face: the file may be truncated" in " ".join(err.split())
