"""``relief bake`` and ``relief unwrap`` refuse geometry out of float32's range: one line, exit 2, no output.

They used to crash (``IndexError: index 4294967295``: Open3D's miss id used as a face
index) or keep xatlas busy for minutes.
"""

from __future__ import annotations

import pytest

from reliefkit import Mesh, save_mesh


@pytest.fixture(scope="module")
def bad_meshes(spot, tmp_path_factory):
    folder = tmp_path_factory.mktemp("float32")
    return {
        "huge": save_mesh(Mesh(spot.vertices * 1e30, spot.faces, spot.uvs, spot.uv_faces), folder / "huge.obj"),
        "huge_ply": save_mesh(Mesh(spot.vertices * 1e30, spot.faces), folder / "huge.ply"),
        "far": save_mesh(Mesh(spot.vertices + [0, 3e6, 0], spot.faces, spot.uvs, spot.uv_faces), folder / "far.obj"),
    }


MESSAGES = {
    "huge": "beyond 1e+15: float32",
    "huge_ply": "beyond 1e+15: float32",
    "far": "only 2.59 across: float32 cannot resolve it; move it near the origin",
}


@pytest.mark.parametrize("name", ["huge", "huge_ply", "far"])
def test_unwrap_refuses_out_of_float32_range(bad_meshes, tmp_path, relief, one_error_line, name):
    code, err = relief(["unwrap", str(bad_meshes[name]), "-o", str(tmp_path / "out.obj")])
    assert code == 2
    one_error_line(err, MESSAGES[name])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["huge", "far"])
@pytest.mark.parametrize("role", ["--high", "--low"])
def test_bake_refuses_out_of_float32_range(bad_meshes, spot_path, tmp_path, relief, one_error_line, name, role):
    meshes = {"--high": str(spot_path), "--low": str(spot_path), role: str(bad_meshes[name])}
    code, err = relief(
        ["bake", "--high", meshes["--high"], "--low", meshes["--low"], "--size", "64", "-o", str(tmp_path / "maps")]
    )
    assert code == 2
    one_error_line(err, MESSAGES[name])
    assert not (tmp_path / "maps").exists()
