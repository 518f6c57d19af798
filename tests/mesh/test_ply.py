"""The vectorised PLY reader (reliefkit.mesh._ply) against trimesh's loader, the general path.

Every file is real data: Spot (tests/data/spot.obj) written as PLY by ``save_mesh``
(binary little-endian, welded with per-corner ``texcoord`` by default or split with
per-vertex ``s, t``, and normals), by trimesh as ASCII, and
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


@pytest.mark.parametrize(
    "uvs, ascii, layout",
    [
        (True, False, "vertex"),
        (False, False, "vertex"),
        (True, True, "vertex"),
        (True, False, "corner"),
        (False, False, "corner"),
    ],
)
def test_load_mesh_ply_fast_path_equals_trimesh(spot, tmp_path, uvs, ascii, layout):
    mesh = spot if uvs else spot.replace(uvs=None, uv_faces=None)
    path = save_mesh(mesh, tmp_path / "spot.ply", ply_uvs=layout)
    if ascii:
        path = _ascii_copy(path, tmp_path / "spot_ascii.ply")
        assert path.read_bytes().startswith(b"ply\nformat ascii")
    assert read_ply(path) is not None  # the fast path really reads it
    fast, general = load_mesh(path), _load_trimesh(path)
    if layout == "corner" and uvs:
        # per-corner texcoord: trimesh's UV table order is not defined (see the MeshLab test),
        # and trimesh drops the file normals when it splits vertices by UV
        _assert_same_mesh(fast, general, ("vertices", "faces"))
        np.testing.assert_array_equal(fast.corner_uvs(), general.corner_uvs())
    else:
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


_CUBE_HEADER = (
    "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
    "element face {n}\nproperty list uchar int vertex_indices\nend_header\n"
)


def _cube_ascii(path: Path, faces: list[list[int]], declared: int | None = None, corners: int = 3) -> Path:
    """An ASCII PLY of the unit cube's 8 corners and the given faces (header count ``declared``)."""
    v = "".join(f"{x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1))
    f = "".join(f"{len(face)} {' '.join(map(str, face))}\n" for face in faces)
    header = _CUBE_HEADER.format(n=len(faces) if declared is None else declared)
    path.write_text(header + v + f)
    return path


@pytest.mark.parametrize("index, encoding", [(-1, "ascii"), (8, "ascii"), (-2, "binary"), (2930, "binary")])
def test_load_mesh_ply_bad_face_index_names_face_and_vertex_count(spot, tmp_path, index, encoding):
    # numpy would wrap -1 to the last vertex (face (0, 1, 7)) and 8 used to raise an IndexError traceback
    if encoding == "ascii":
        path = _cube_ascii(tmp_path / "bad.ply", [[0, 2, 1], [0, 1, index], [1, 2, 3]])
        expected, n = 1, 8
    else:
        path = _meshlab_ply(spot, tmp_path / "bad.ply", "<")
        data = bytearray(path.read_bytes())
        start = data.index(b"end_header\n") + len(b"end_header\n") + 12 * spot.n_vertices
        record = 1 + 12 + 1 + 24
        data[start + 3 * record + 1 + 8 : start + 3 * record + 13] = np.int32(index).tobytes()  # face 3, corner 2
        path.write_bytes(bytes(data))
        expected, n = 3, spot.n_vertices
    with pytest.raises(InputError, match=rf"face {expected} refers to vertex {index}, but the file has {n} vertices"):
        load_mesh(path)


def test_load_mesh_ply_bad_index_in_quads_general_path(tmp_path):
    # quads are trimesh's (general) path: the same check applies after it
    path = _cube_ascii(tmp_path / "quad.ply", [[0, 1, 3, 2], [4, 5, 7, -1]])
    assert read_ply(path) is None
    with pytest.raises(InputError, match=r"refers to vertex -1, but the file has 8 vertices"):
        load_mesh(path)


def test_load_mesh_ply_truncated_ascii_is_refused(tmp_path):
    faces = [[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6]]
    path = _cube_ascii(tmp_path / "short.ply", faces, declared=7)
    with pytest.raises(InputError, match="has 4 of the 7 faces its header declares: is the file complete"):
        load_mesh(path)
    # a complete file of the same faces still loads
    assert load_mesh(_cube_ascii(tmp_path / "full.ply", faces)).n_faces == 4
