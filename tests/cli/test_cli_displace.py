"""`relief displace` end to end: outputs, summary line, bad input -> one line, exit 2, no output."""

from __future__ import annotations

import numpy as np
import pytest

from reliefkit import load_mesh
from reliefkit.mesh import is_watertight
from reliefkit.textures import save_texture


@pytest.fixture
def brick_png(tmp_path, brick):
    return save_texture(brick, tmp_path / "brick.png")


def test_displace_cli_writes_watertight_mesh_and_summary(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "out" / "spot_d.obj"
    code, err = relief(
        [
            "displace",
            str(spot_path),
            "--height",
            str(brick_png),
            "--level",
            "2",
            "--scale",
            "0.02",
            "--scheme",
            "midpoint",
            "-o",
            str(out),
        ]
    )
    assert code == 0
    assert "23,424" in err.replace("\n", " ") or "93,696" in err.replace("\n", " ")
    assert "watertight yes" in " ".join(err.split())
    m = load_mesh(out)
    assert m.n_faces == 5856 * 16 and is_watertight(m.faces) and m.has_uvs
    assert not list(out.parent.glob(".*tmp*"))


def test_displace_cli_adaptive_auto(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "a.ply"
    code, _ = relief(["displace", str(spot_path), "--height", str(brick_png), "--max-edge", "2%", "-o", str(out)])
    assert code == 0 and out.exists()


def _assert_clean_failure(code, err, out_path, pattern):
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("relief: error:")]
    assert len(lines) == 1, err
    assert pattern in lines[0]
    assert "Traceback" not in err
    assert not out_path.exists()
    assert not list(out_path.parent.glob(".*tmp*"))


def test_displace_cli_missing_mesh(tmp_path, brick_png, relief):
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(tmp_path / "nope.obj"), "--height", str(brick_png), "-o", str(out)])
    _assert_clean_failure(code, err, out, "not found")


def test_displace_cli_unreadable_image(tmp_path, spot_path, relief):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(spot_path), "--height", str(bad), "--level", "1", "-o", str(out)])
    _assert_clean_failure(code, err, out, "cannot read image")


def test_displace_cli_mesh_without_uvs(tmp_path, brick_png, relief):
    import trimesh

    src = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(src)
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(src), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    _assert_clean_failure(code, err, out, "--solid")


def test_displace_cli_nan_coordinates(tmp_path, brick_png, relief):
    src = tmp_path / "nan.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(src), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    _assert_clean_failure(code, err, out, "NaN")


def test_displace_cli_zero_area_mesh(tmp_path, brick_png, relief):
    src = tmp_path / "flat.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(src), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    _assert_clean_failure(code, err, out, "zero area")


def test_displace_cli_refuses_to_overwrite_input(tmp_path, spot_path, brick_png, relief):
    import shutil

    src = tmp_path / "spot.obj"
    shutil.copy(spot_path, src)
    before = src.read_bytes()
    code, err = relief(["displace", str(src), "--height", str(brick_png), "--level", "1", "-o", str(src)])
    assert code == 2 and "never overwritten" in err
    assert src.read_bytes() == before


def test_displace_cli_preview_is_decimated(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "d.ply"
    code, _ = relief(
        ["displace", str(spot_path), "--height", str(brick_png), "--level", "2", "--preview", "2000", "-o", str(out)]
    )
    assert code == 0
    preview = load_mesh(tmp_path / "d.preview.ply")
    assert 1000 < preview.n_faces <= 2500 < load_mesh(out).n_faces


def test_displace_cli_solid_texture_without_uvs(tmp_path, relief):
    import trimesh

    src = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(src)
    out = tmp_path / "ball_d.obj"
    code, err = relief(
        [
            "displace",
            str(src),
            "--solid",
            "marble",
            "--frequency",
            "2",
            "--level",
            "1",
            "--scale",
            "0.05",
            "-o",
            str(out),
        ]
    )
    assert code == 0 and "watertight yes" in " ".join(err.split())
    assert load_mesh(out).n_faces == 320 * 4


def test_displace_cli_help_lists_every_solid_texture(relief_exit, capsys):
    from reliefkit.textures import procedural_dims, procedural_names

    assert relief_exit(["displace", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())  # the help wraps its cells
    names = [n for n in procedural_names() if 3 in procedural_dims(n)]
    assert f"one of {', '.join(names)}" in text and "..." not in text.split("--solid", 1)[1].split("--", 1)[0]


def test_displace_cli_unknown_solid_lists_names(tmp_path, spot_path, relief):
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(spot_path), "--solid", "lava", "-o", str(out)])
    _assert_clean_failure(code, err, out, "marble")


def test_displace_cli_refuses_preview_path_that_is_an_input(tmp_path, spot_path, brick_png, relief):
    # --preview writes OUT.preview.obj: that file being the (read-only) input used to be replaced
    import shutil

    src = tmp_path / "a.preview.obj"
    shutil.copy(spot_path, src)
    src.chmod(0o444)
    before = src.read_bytes()
    out = tmp_path / "a.obj"
    code, err = relief(
        ["displace", str(src), "--height", str(brick_png), "--level", "1", "--preview", "500", "-o", str(out)]
    )
    _assert_clean_failure(code, err, out, "is an input")
    assert src.read_bytes() == before


def test_displace_cli_preview_zero_is_refused(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "a.obj"
    code, err = relief(
        ["displace", str(spot_path), "--height", str(brick_png), "--level", "1", "--preview", "0", "-o", str(out)]
    )
    _assert_clean_failure(code, err, out, "faces must be an integer of at least 4")


@pytest.mark.parametrize("suffix", [".stl", ".off"])
def test_displace_cli_refuses_uv_less_format_for_a_mesh_with_uvs(tmp_path, spot_path, brick_png, relief, suffix):
    out = tmp_path / f"a{suffix}"
    code, err = relief(["displace", str(spot_path), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    _assert_clean_failure(code, err, out, "cannot store the result's UVs: use one of obj, ply, glb")


def test_displace_cli_writes_gltf_into_a_new_folder(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "new" / "deeper" / "a.gltf"
    code, err = relief(["displace", str(spot_path), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    assert code == 0, err
    assert sorted(p.name for p in out.parent.iterdir()) == ["a.gltf"]
    m = load_mesh(out)
    assert m.n_faces == 5856 * 4 and is_watertight(m.faces) and m.has_uvs


def test_displace_cli_ply_is_welded_as_the_summary_says(tmp_path, spot_path, brick_png, relief):
    import trimesh

    out = tmp_path / "a.ply"
    code, err = relief(["displace", str(spot_path), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    assert code == 0 and "watertight yes" in " ".join(err.split())
    m = load_mesh(out)
    # one vertex per position in the file (it used to be split at UV seams)
    assert f"element vertex {m.n_vertices}\n".encode() in out.read_bytes()[:400]
    tm = trimesh.load(out, process=False, force="mesh")
    tm.merge_vertices(merge_tex=True, merge_norm=True)
    assert len(tm.vertices) == m.n_vertices and tm.is_watertight


@pytest.mark.parametrize("value", ["0", "-1"])
def test_displace_cli_max_edge_zero_and_negative_one_message(tmp_path, spot_path, brick_png, relief, value):
    out = tmp_path / "a.obj"
    code, err = relief(["displace", str(spot_path), "--height", str(brick_png), f"--max-edge={value}", "-o", str(out)])
    _assert_clean_failure(code, err, out, "max_edge must be a length > 0")


def test_displace_cli_max_edge_too_fine_is_refused_with_an_estimate(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "a.obj"
    code, err = relief(
        ["displace", str(spot_path), "--height", str(brick_png), "--max-edge", "0.0001%", "-o", str(out)]
    )
    _assert_clean_failure(code, err, out, "it makes at least")


def test_displace_cli_warns_about_a_face_wound_the_wrong_way(tmp_path, spot_path, brick_png, relief):
    src = tmp_path / "flip.obj"
    lines = spot_path.read_text().splitlines()
    first = next(i for i, ln in enumerate(lines) if ln.startswith("f "))
    corners = lines[first].split()[1:]
    lines[first] = "f " + " ".join(corners[::-1])
    src.write_text("\n".join(lines) + "\n")
    out = tmp_path / "a.obj"
    code, err = relief(["displace", str(src), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    assert code == 0 and out.exists()
    text = " ".join(err.split())
    assert "relief: warning: the coarse mesh has 3 edges whose two faces are wound the same way" in text


def test_displace_cli_says_when_the_preview_is_not_watertight(tmp_path, spot_path, brick_png, relief):
    # fast-simplification pinches 2 edges of this result at 2,000 faces; the summary's "watertight yes"
    # is the main output's, and the preview's defect is said, not hidden
    out = tmp_path / "d.ply"
    code, err = relief(
        ["displace", str(spot_path), "--height", str(brick_png), "--level", "2", "--preview", "2000", "-o", str(out)]
    )
    assert code == 0
    assert not is_watertight(load_mesh(tmp_path / "d.preview.ply").faces)
    assert "relief: warning: the preview d.preview.ply (2,000 faces) is not watertight" in " ".join(err.split())


def test_displace_cli_vector_map_is_in_mesh_units_by_default(tmp_path, spot_path, relief):
    # as Blender's Vector Displacement node: scale 1, midlevel 0, so zero moves nothing
    from reliefkit.mesh import vertex_normals

    zero = np.zeros((16, 16, 3), np.float32)
    save_texture(zero, tmp_path / "zero.exr")
    up = zero.copy()
    up[..., 2] = 0.01  # tangent space: 0.01 mesh units along the normal
    save_texture(up, tmp_path / "up.exr")
    for name, expected in (("zero", 0.0), ("up", 0.01)):
        code, err = relief(
            [
                "displace",
                str(spot_path),
                "--vector",
                str(tmp_path / f"{name}.exr"),
                "--level",
                "0",
                "-o",
                str(tmp_path / f"{name}.obj"),
            ]
        )
        assert code == 0, err
        moved = load_mesh(tmp_path / f"{name}.obj").vertices - load_mesh(spot_path).vertices
        assert np.abs(np.linalg.norm(moved, axis=1) - expected).max() < 1e-6
    spot = load_mesh(spot_path)
    n = vertex_normals(spot.vertices, spot.faces)
    assert np.allclose((moved * n).sum(axis=1), 0.01, atol=1e-6)  # along the normal


def test_displace_cli_refuses_an_image_above_the_pixel_limit_in_one_line(
    tmp_path, spot_path, brick_png, relief, one_error_line, monkeypatch
):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parents[1] / "textures"))
    from _big_images import big_png

    monkeypatch.delenv("RELIEFKIT_MAX_PIXELS", raising=False)
    big = tmp_path / "big.png"
    big.write_bytes(big_png(30000, 30000))
    out = tmp_path / "x.ply"
    code, err = relief(["displace", str(spot_path), "--height", str(big), "-o", str(out)])
    assert code == 2
    one_error_line(
        err,
        f"image {big} is 30000 x 30000 = 900.0 Mpx, above the limit of 268.4 Mpx; "
        "set RELIEFKIT_MAX_PIXELS=900000000 to allow it",
    )
    # the environment sets the limit of every command: brick (512 x 512) under a limit of 1,000 pixels
    monkeypatch.setenv("RELIEFKIT_MAX_PIXELS", "1000")
    code, err = relief(["displace", str(spot_path), "--height", str(brick_png), "--level", "1", "-o", str(out)])
    assert code == 2
    one_error_line(err, "is 512 x 512 = 0.3 Mpx, above the limit of 1,000 px; set RELIEFKIT_MAX_PIXELS=262144")
    assert not out.exists()
