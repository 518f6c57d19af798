"""Tests for mesh file I/O (reliefkit.mesh._io).

Expected counts for spot.obj come from tests/data/README.md (Keenan Crane's "Spot":
2,930 welded vertices, 5,856 triangles, 3,225 texture coordinates, watertight).
"""

from __future__ import annotations


import numpy as np
import pytest

from reliefkit import load_mesh, save_mesh
from reliefkit.errors import InputError
from reliefkit.mesh import Mesh, is_watertight, vertex_normals, weld


def test_load_mesh_spot_counts(spot):
    assert (spot.n_vertices, spot.n_faces, len(spot.uvs)) == (2930, 5856, 3225)
    assert is_watertight(spot.faces)
    assert spot.vertices.dtype == np.float64 and spot.faces.dtype == np.int64
    # welded: every position once
    assert len(weld(spot.vertices)[0]) == spot.n_vertices


def test_load_mesh_spot_matches_file_indices(spot_path, spot):
    # the OBJ already stores welded v and separate vt: loading keeps the file's own corner UVs
    v, vt, fv, ft = [], [], [], []
    for line in spot_path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "vt":
            vt.append([float(x) for x in parts[1:3]])
        elif parts[0] == "f":
            fv.append([int(c.split("/")[0]) - 1 for c in parts[1:]])
            ft.append([int(c.split("/")[1]) - 1 for c in parts[1:]])
    v, vt, fv, ft = np.array(v), np.array(vt), np.array(fv), np.array(ft)
    np.testing.assert_array_equal(spot.corners(), v[fv])
    np.testing.assert_array_equal(spot.corner_uvs(), vt[ft])


@pytest.mark.parametrize("suffix, atol", [(".obj", 0.0), (".ply", 1e-6), (".glb", 1e-6)])
def test_save_mesh_round_trip_keeps_seams(spot, tmp_path, suffix, atol):
    path = save_mesh(spot, tmp_path / f"spot{suffix}")
    back = load_mesh(path)
    # PLY and GLB split vertices at seams in the file; loading welds them back
    assert (back.n_vertices, back.n_faces, len(back.uvs)) == (2930, 5856, 3225)
    assert is_watertight(back.faces)
    np.testing.assert_allclose(back.corners(), spot.corners(), atol=atol)  # float32 in PLY/GLB
    np.testing.assert_allclose(back.corner_uvs(), spot.corner_uvs(), atol=atol)
    # the file normals are the smooth angle-weighted ones save_mesh writes
    assert back.corner_normals is not None
    np.testing.assert_allclose(back.corner_normals, vertex_normals(spot.vertices, spot.faces)[spot.faces], atol=1e-5)


@pytest.mark.parametrize("suffix", [".off", ".stl"])
def test_save_mesh_round_trip_geometry_only(spot, tmp_path, suffix):
    back = load_mesh(save_mesh(spot, tmp_path / f"spot{suffix}"))
    assert back.n_faces == spot.n_faces and back.uvs is None
    assert is_watertight(back.faces)
    # STL stores triangles, not indices: compare the sets of corner positions
    got = np.sort(back.corners().reshape(-1, 3), axis=0)
    np.testing.assert_allclose(got, np.sort(spot.corners().reshape(-1, 3), axis=0), atol=1e-6)


def test_load_mesh_obj_quads_split_0_2(tmp_path):
    path = tmp_path / "quads.obj"
    path.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
        "f 2/2 5/5 6/3\nf 1/1 2/2 3/3 4/4\nf 2/2 6/3 3/4\n"
    )
    mesh = load_mesh(path)
    assert mesh.n_faces == 4
    # docs/conventions.md: quad (0, 1, 2, 3) -> triangles (0, 1, 2), (0, 2, 3): the diagonal joins corners 0 and 2
    tris = {frozenset(f) for f in mesh.faces.tolist()}
    assert {frozenset({0, 1, 2}), frozenset({0, 2, 3})} <= tris
    # orientation is kept: all faces face +z, as the quad does
    n = np.cross(mesh.corners()[:, 1] - mesh.corners()[:, 0], mesh.corners()[:, 2] - mesh.corners()[:, 0])
    assert (n[:, 2] > 0).all()
    # the UVs follow their corners through the split (the quad's own vt are 1..4)
    quad = (mesh.faces < 4).all(axis=1)
    assert quad.sum() == 2
    expected = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])[mesh.faces[quad]]
    np.testing.assert_array_equal(mesh.corner_uvs()[quad], expected)


def test_load_mesh_ply_quad_split(tmp_path):
    path = tmp_path / "quad.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
    )
    mesh = load_mesh(path)
    assert {frozenset(f) for f in mesh.faces.tolist()} == {frozenset({0, 1, 2}), frozenset({0, 2, 3})}


def test_load_mesh_keeps_obj_normals(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0.6 0.8\nf 1//1 2//2 3//1\n")
    mesh = load_mesh(path)
    np.testing.assert_allclose(mesh.corner_normals[0], [[0, 0, 1], [0, 0.6, 0.8], [0, 0, 1]], atol=1e-6)


def test_load_mesh_pymeshlab_sample_bunny(sample_mesh_path):
    mesh = load_mesh(sample_mesh_path("bunny10k_textured.obj"))
    assert mesh.n_faces == 9999 and mesh.has_uvs
    assert mesh.uvs.min() >= 0 and mesh.uvs.max() <= 1


def test_load_mesh_nan_coordinates_raise(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match="NaN"):
        load_mesh(path)


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("missing.obj", None, "not found"),
        ("mesh.xyz", b"1 2 3\n", "unsupported mesh format"),
        ("empty.obj", b"", "no tri"),
        ("corrupt.ply", b"garbage\x00\x01\x02 not a mesh", "cannot read mesh"),
        ("corrupt.glb", b"glTF\x02\x00\x00\x00garbage", "cannot read mesh"),
        ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no tri"),
    ],
)
def test_load_mesh_bad_file_raises(tmp_path, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=match):
        load_mesh(path)


def test_load_mesh_truncated_obj_raises(spot_path, tmp_path):
    text = spot_path.read_text()
    path = tmp_path / "truncated.obj"
    path.write_text(text[: len(text) // 3])  # cut inside the vertex list: no faces left
    with pytest.raises(InputError):
        load_mesh(path)


def test_save_mesh_bad_suffix_writes_nothing(spot, tmp_path):
    with pytest.raises(InputError, match="unsupported output format"):
        save_mesh(spot, tmp_path / "out.xyz")
    assert list(tmp_path.iterdir()) == []


def test_save_mesh_without_uvs(tmp_path):
    mesh = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]]))
    back = load_mesh(save_mesh(mesh, tmp_path / "tri.obj"))
    np.testing.assert_array_equal(back.vertices, mesh.vertices)
    assert back.uvs is None


def test_weld_first_appearance_order():
    pts = np.array([[1.0, 0, 0], [0, 0, 0], [1.0, 0, 0], [2, 0, 0], [0, 0, 0]])
    unique, inverse = weld(pts)
    np.testing.assert_array_equal(unique, [[1, 0, 0], [0, 0, 0], [2, 0, 0]])
    np.testing.assert_array_equal(unique[inverse], pts)
    u2, i2 = weld(unique)
    np.testing.assert_array_equal(i2, np.arange(3))


def test_weld_equals_a_lexicographic_unique_and_survives_hash_collisions(rng, monkeypatch):
    import reliefkit.mesh._io as mesh_io

    pts = rng.integers(0, 20, (5000, 3)).astype(float)
    pts[::3] *= -1.0  # -0.0 and 0.0 are one coordinate
    unique, inverse = weld(pts)
    ref, first = np.unique(pts + 0.0, axis=0, return_index=True)
    assert len(unique) == len(ref)
    np.testing.assert_array_equal(unique + 0.0, (pts + 0.0)[np.sort(first)])  # order of first appearance
    np.testing.assert_array_equal(unique[inverse] + 0.0, pts + 0.0)
    # every row hashing alike: the lexicographic fallback must give the same answer
    monkeypatch.setattr(mesh_io, "_row_hash", lambda cols: np.zeros(len(cols), np.uint64))
    u2, i2 = weld(pts)
    np.testing.assert_array_equal(u2, unique)
    np.testing.assert_array_equal(i2, inverse)


def test_save_mesh_gltf_is_one_valid_file(spot, tmp_path):
    # trimesh exports glTF as a dict of files; it used to crash with "'dict' object has no attribute 'encode'"
    out = save_mesh(spot, tmp_path / "spot.gltf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spot.gltf"]  # buffer embedded, nothing beside it
    import json

    doc = json.loads(out.read_text())
    assert doc["asset"]["version"] == "2.0" and doc["buffers"][0]["uri"].startswith("data:")
    back = load_mesh(out)
    assert (back.n_vertices, back.n_faces, len(back.uvs)) == (2930, 5856, 3225)
    np.testing.assert_allclose(back.corner_uvs(), spot.corner_uvs(), atol=1e-6)


def test_save_mesh_ply_keeps_positions_welded(spot, tmp_path):
    import trimesh

    out = save_mesh(spot, tmp_path / "spot.ply")
    header = out.read_bytes()[:400].decode("ascii", errors="replace")
    assert f"element vertex {spot.n_vertices}\n" in header and "texcoord" in header  # not split at UV seams
    back = load_mesh(out)
    np.testing.assert_array_equal(back.vertices, spot.vertices)  # double in the file: exact
    np.testing.assert_array_equal(back.faces, spot.faces)
    # trimesh reads the per-corner UVs too, and the file is closed once its UV split is merged
    tm = trimesh.load(out, process=False, force="mesh")
    assert tm.visual.uv is not None
    tm.merge_vertices(merge_tex=True, merge_norm=True)
    assert len(tm.vertices) == spot.n_vertices and tm.is_watertight
    # the per-vertex layout splits at seams, for readers without texcoord
    split = save_mesh(spot, tmp_path / "split.ply", ply_uvs="vertex")
    assert f"element vertex {len(spot.uvs)}\n" in split.read_bytes()[:400].decode("ascii", errors="replace")
    np.testing.assert_allclose(load_mesh(split).corner_uvs(), spot.corner_uvs(), atol=1e-7)
    with pytest.raises(InputError, match="unknown PLY UV layout"):
        save_mesh(spot, tmp_path / "x.ply", ply_uvs="face")


def test_check_mesh_output_refuses_formats_without_uvs(tmp_path):
    from reliefkit.mesh import check_mesh_output

    for suffix in (".stl", ".off"):
        with pytest.raises(InputError, match="cannot store the result's UVs: use one of obj, ply, glb, gltf"):
            check_mesh_output(tmp_path / f"x{suffix}", uvs=True)
        assert check_mesh_output(tmp_path / f"x{suffix}", uvs=False).suffix == suffix
    with pytest.raises(InputError, match="unsupported output format"):
        check_mesh_output(tmp_path / "x.xyz", uvs=False)


def test_weld_compiled_and_numpy_paths_agree(monkeypatch):
    # large inputs go through the compiled hash table: same rows, same first-appearance order, -0.0 == 0.0
    from reliefkit.mesh import _io

    rng = np.random.default_rng(3)
    base = rng.integers(0, 50, size=(400, 2)).astype(np.float64) / 7.0
    base[:20] = 0.0
    points = base[rng.integers(0, len(base), 5000)]
    points[::9] *= -1.0  # turns some 0.0 into -0.0
    monkeypatch.setattr(_io, "_COMPILED_WELD_ROWS", 1)
    compiled = _io.weld(points)
    monkeypatch.setattr(_io, "_COMPILED_WELD_ROWS", 10**12)
    sorted_ = _io.weld(points)
    assert all(np.array_equal(a, b) for a, b in zip(compiled, sorted_))
    assert np.array_equal(compiled[0][compiled[1]], points + 0.0)
