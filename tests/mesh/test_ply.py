"""The vectorised PLY reader (reliefkit.mesh._ply) against trimesh's loader, the general path.

Every file is real data: Spot (tests/data/spot.obj) written as PLY by ``save_mesh``
(binary little-endian, per-vertex ``s, t`` and normals), by trimesh as ASCII, and
by hand in MeshLab's layout (per-corner ``texcoord`` list, big-endian).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reliefkit import load_mesh, save_mesh
from reliefkit.errors import InputError
from reliefkit.mesh._io import _load_trimesh
from reliefkit.mesh._ply import read_ply

FIELDS = ("vertices", "faces", "uvs", "uv_faces", "corner_normals")


def _assert_same_mesh(a, b, fields=FIELDS):
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=name)


def _ascii_copy(binary: Path, path: Path) -> Path:
    import trimesh

    tm = trimesh.load(binary, process=False)
    path.write_bytes(tm.export(file_type="ply", encoding="ascii"))
    return path


@pytest.mark.parametrize("uvs, ascii", [(True, False), (False, False), (True, True)])
def test_load_mesh_ply_fast_path_equals_trimesh(spot, tmp_path, uvs, ascii):
    mesh = spot if uvs else spot.replace(uvs=None, uv_faces=None)
    path = save_mesh(mesh, tmp_path / "spot.ply")
    if ascii:
        path = _ascii_copy(path, tmp_path / "spot_ascii.ply")
        assert path.read_bytes().startswith(b"ply\nformat ascii")
    assert read_ply(path) is not None  # the fast path really reads it
    fast, general = load_mesh(path), _load_trimesh(path)
    _assert_same_mesh(fast, general)
    assert fast.n_faces == spot.n_faces and fast.has_uvs == uvs and fast.corner_normals is not None


def _meshlab_ply(mesh, path: Path, order: str = ">") -> Path:
    """Welded positions and a per-corner ``texcoord`` list, as MeshLab writes textured PLY."""
    header = (
        f"ply\nformat {'binary_big_endian' if order == '>' else 'binary_little_endian'} 1.0\n"
        f"comment TextureFile none.png\nelement vertex {mesh.n_vertices}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {mesh.n_faces}\nproperty list uchar int vertex_indices\n"
        "property list uchar float texcoord\nend_header\n"
    )
    vertex = mesh.vertices.astype(order + "f4")
    face = np.zeros(mesh.n_faces, dtype=[("n", "u1"), ("f", order + "i4", 3), ("k", "u1"), ("t", order + "f4", 6)])
    face["n"], face["f"], face["k"] = 3, mesh.faces, 6
    face["t"] = mesh.corner_uvs().reshape(-1, 6)
    path.write_bytes(header.encode("ascii") + vertex.tobytes() + face.tobytes())
    return path


@pytest.mark.parametrize("order", [">", "<"])
def test_load_mesh_ply_corner_texcoords_equal_trimesh(spot, tmp_path, order):
    path = _meshlab_ply(spot, tmp_path / "meshlab.ply", order)
    assert read_ply(path) is not None
    fast, general = load_mesh(path), _load_trimesh(path)
    # the UV table's order is not defined by the file (trimesh's comes from an unstable sort);
    # welding by value makes uv_faces a function of the corner values, so these fix the rest
    _assert_same_mesh(fast, general, ("vertices", "faces"))
    np.testing.assert_array_equal(fast.corner_uvs(), general.corner_uvs())
    assert len(fast.uvs) == len(general.uvs) == len(spot.uvs)
    np.testing.assert_allclose(fast.corner_uvs(), spot.corner_uvs(), atol=1e-7)  # float32 in the file


def test_load_mesh_ply_quads_and_truncation_fall_back(spot, tmp_path):
    # what the fast path cannot read goes to trimesh, with trimesh's result or error
    quad = tmp_path / "quad.ply"
    quad.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
    )
    assert read_ply(quad) is None and load_mesh(quad).n_faces == 2
    bad = tmp_path / "bad.ply"
    bad.write_text(quad.read_text().replace("1 1 0\n", "1 x 0\n").replace("4 0 1 2 3", "3 0 1 2"))
    assert read_ply(bad) is None
    with pytest.raises(InputError):
        load_mesh(bad)
    data = save_mesh(spot, tmp_path / "spot.ply").read_bytes()
    cut = tmp_path / "cut.ply"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert read_ply(cut) is None
    with pytest.raises(InputError, match="cannot read mesh"):
        load_mesh(cut)


def test_load_mesh_ply_fast_path_rejects_nan(spot, tmp_path):
    path = _meshlab_ply(spot, tmp_path / "nan.ply", "<")
    data = bytearray(path.read_bytes())
    start = data.index(b"end_header\n") + len(b"end_header\n")
    data[start + 4 : start + 8] = np.float32(np.nan).tobytes()  # y of vertex 0
    path.write_bytes(bytes(data))
    assert read_ply(path) is not None
    with pytest.raises(InputError, match="1 vertices with NaN"):
        load_mesh(path)
