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
    code, err = relief(["displace", str(spot_path), "--height", str(brick_png), "--level", "2", "--scale", "0.02",
                        "--scheme", "midpoint", "-o", str(out)])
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


def test_demo_writes_displaced_mesh(tmp_path, relief):
    code, err = relief(["demo", "-o", str(tmp_path / "demo"), "--level", "2", "--size", "128", "--image", "96"])
    assert code == 0
    m = load_mesh(tmp_path / "demo" / "spot_displaced.ply")
    assert m.n_faces == 5856 * 16 and is_watertight(m.faces)
    assert "demo outputs" in err
    for name in ("bake/normal.png", "bake/height.exr", "bake/bump.png", "bake/bake.json", "spot_normal_mapped.glb",
                 "render_displaced.png", "render_normal_map.png", "compare/report.html", "compare/metrics.json"):
        assert (tmp_path / "demo" / name).is_file(), name


def test_displace_cli_preview_is_decimated(tmp_path, spot_path, brick_png, relief):
    out = tmp_path / "d.ply"
    code, _ = relief(["displace", str(spot_path), "--height", str(brick_png), "--level", "2", "--preview", "2000",
                      "-o", str(out)])
    assert code == 0
    preview = load_mesh(tmp_path / "d.preview.ply")
    assert 1000 < preview.n_faces <= 2500 < load_mesh(out).n_faces


def test_displace_cli_solid_texture_without_uvs(tmp_path, relief):
    import trimesh

    src = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(src)
    out = tmp_path / "ball_d.obj"
    code, err = relief(["displace", str(src), "--solid", "marble", "--frequency", "2", "--level", "1",
                        "--scale", "0.05", "-o", str(out)])
    assert code == 0 and "watertight yes" in " ".join(err.split())
    assert load_mesh(out).n_faces == 320 * 4


def test_displace_cli_unknown_solid_lists_names(tmp_path, spot_path, relief):
    out = tmp_path / "o.obj"
    code, err = relief(["displace", str(spot_path), "--solid", "lava", "-o", str(out)])
    _assert_clean_failure(code, err, out, "marble")
