"""The strict OBJ reader (reliefkit.mesh._obj) behind ``load_mesh`` for .obj.

Reference arrays come from trimesh, which ``load_mesh`` used for OBJ before
(``reliefkit.mesh._io._load_trimesh`` still reads any format through it), and
from the files' own text parsed line by line in Python.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from reliefkit import load_mesh
from reliefkit.errors import InputError
from reliefkit.mesh import MeshWarning, weld
from reliefkit.mesh import _io, _obj


def _same_as_trimesh(path: Path) -> None:
    ours, theirs = load_mesh(path), _io._load_trimesh(path)
    np.testing.assert_array_equal(ours.vertices, theirs.vertices)
    np.testing.assert_array_equal(ours.faces, theirs.faces)
    assert (ours.uvs is None) == (theirs.uvs is None)
    if ours.uvs is not None:
        # the same welded UV table up to its order (ours keeps the file's; trimesh's comes from an unstable
        # sort): one relabelling maps our uv_faces onto trimesh's and our table onto its table
        assert len(ours.uvs) == len(theirs.uvs) == len(weld(ours.uvs)[0])
        relabel = np.full(len(ours.uvs), -1)
        relabel[ours.uv_faces.ravel()] = theirs.uv_faces.ravel()
        np.testing.assert_array_equal(relabel[ours.uv_faces], theirs.uv_faces)
        assert sorted(relabel) == list(range(len(ours.uvs)))  # a permutation
        np.testing.assert_array_equal(ours.uvs, theirs.uvs[relabel])
        np.testing.assert_array_equal(ours.corner_uvs(), theirs.corner_uvs())
    assert (ours.corner_normals is None) == (theirs.corner_normals is None)
    if ours.corner_normals is not None:
        np.testing.assert_array_equal(ours.corner_normals, theirs.corner_normals)


@pytest.mark.parametrize("name", ["spot", "bunny10k_textured.obj", "bunny.obj"])
def test_obj_reader_gives_trimesh_arrays(name, spot_path, sample_mesh_path):
    # spot: v/vt corners; bunny10k_textured: negative (relative) v/vt indices, g/s/usemtl/mtllib;
    # bunny: v//vn corners (a scan with normals)
    _same_as_trimesh(spot_path if name == "spot" else sample_mesh_path(name))


def _interleaved_negative(spot_path: Path) -> str:
    """spot.obj rewritten as a streaming writer would: each record just before its first face, indices relative."""
    lines = spot_path.read_text().splitlines()
    v = [ln for ln in lines if ln.startswith("v ")]
    vt = [ln for ln in lines if ln.startswith("vt ")]
    out, seen_v, seen_t = [], {}, {}
    for ln in lines:
        if not ln.startswith("f "):
            continue
        corners = [tuple(int(x) for x in c.split("/")) for c in ln.split()[1:]]
        for iv, it in corners:
            if iv not in seen_v:
                out.append(v[iv - 1])
                seen_v[iv] = len(seen_v) + 1
            if it not in seen_t:
                out.append(vt[it - 1])
                seen_t[it] = len(seen_t) + 1
        out.append(
            "f " + " ".join(f"{seen_v[iv] - len(seen_v) - 1}/{seen_t[it] - len(seen_t) - 1}" for iv, it in corners)
        )
    return "\n".join(out) + "\n"


def test_obj_negative_indices_interleaved_records(spot_path, spot, tmp_path):
    path = tmp_path / "streamed.obj"
    path.write_text(_interleaved_negative(spot_path))
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.corners(), spot.corners())
    np.testing.assert_array_equal(mesh.corner_uvs(), spot.corner_uvs())
    # (trimesh counts a relative index back from the end of the file, not from the face: 2,360 vertices here)


def test_obj_polygons_forms_and_skipped_statements(tmp_path):
    path = tmp_path / "mixed.obj"
    path.write_bytes(
        b"\xef\xbb\xbf# a comment\r\n"
        b"mtllib x.mtl\r\no thing\r\n"
        b"v 0 0 0 1\r\n"  # w: ignored
        b"v 1 0 0 0.5 0.5 0.5\r\n"  # r g b: ignored
        b"v 1 1 0\r\n  v 0 1 0  # a trailing comment\r\n"
        b"v 2 0.5 0\r\n\r\n"
        b"vt 0 0\r\nvt 1 0 0\r\nvt 1 1\r\nvt 0 1\r\nvt 0.5 0.5\r\n"
        b"vn 0 0 1\r\ng group\r\nusemtl m\r\ns 1\r\n"
        b"f 1/1/1 2/2/1 3/3/1 4/4/1\r\n"  # a quad
        b"l 1 2\r\np 3\r\n"
        b"f -4/-4/-1 -1/-1/-1\t-3/-3/-1\r\n"  # relative: vertices 2, 5, 3
        b"f 2/2/1 5/5/1 \\\r\n  3/3/1 4/4/1 1/1/1"  # a pentagon continued on the next line, no final newline
    )
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]])
    # fans (0, 1, 2), (0, 2, 3), ... in file order
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2], [1, 4, 2], [1, 2, 3], [1, 3, 0]])
    np.testing.assert_array_equal(mesh.uv_faces, mesh.faces)  # vt i belongs to v i here
    np.testing.assert_array_equal(mesh.uvs, [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]])
    np.testing.assert_array_equal(mesh.corner_normals, np.broadcast_to([0, 0, 1], (6, 3, 3)))


@pytest.mark.parametrize(
    "corner, uvs, normals",
    [("{v}", False, False), ("{v}/{v}", True, False), ("{v}//{v}", False, True), ("{v}/{v}/{v}", True, True)],
)
def test_obj_corner_forms(tmp_path, corner, uvs, normals):
    path = tmp_path / "tri.obj"
    face = " ".join(corner.format(v=i) for i in (1, 2, 3))
    path.write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nf {face}\n")
    mesh = load_mesh(path)
    assert mesh.has_uvs == uvs and (mesh.corner_normals is not None) == normals
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])


def test_obj_numbers_equal_float_of_their_text(tmp_path, rng):
    # the scanner's exact fast path and the slow one (many digits, big exponents) both give float(text)
    values = rng.normal(size=600) * 10.0 ** rng.integers(-30, 30, 600)
    formats = ["%.17g", "%.9g", "%.6f", "%e", "%+.3E", "%.0f.", "%r"]
    tokens = [(fmt % x if fmt != "%r" else repr(float(x))) for x, fmt in zip(values, formats * 100)]
    tokens[:4] = ["0.5", ".5", "-0", "1e-300"]
    rows = np.array(tokens).reshape(-1, 3)
    faces = np.arange(1, len(rows) + 1).reshape(-1, 2)
    text = "".join(f"v {a} {b} {c}\n" for a, b, c in rows) + "".join(f"f {a} {b} {a}\n" for a, b in faces)
    path = tmp_path / "numbers.obj"
    path.write_text(text)
    expected = np.array([[float(t) for t in row] for row in rows])
    got = _obj.read_obj(path).vertices
    np.testing.assert_array_equal(got, expected)
    assert np.signbit(got[0, 2])  # -0 stays negative zero, as float("-0")


def _face_lines(text: str) -> list[int]:
    """0-based line numbers of the f records."""
    return [i for i, ln in enumerate(text.split("\n")) if ln.startswith("f ")]


def _edit_line(text: str, number: int, new: str) -> str:
    lines = text.split("\n")
    lines[number] = new
    return "\n".join(lines)


@pytest.mark.parametrize(
    "record, message",
    [
        ("f 1/1 2/2", r"line {line}: face 'f 1/1 2/2' has 2 corners, a face needs at least 3"),
        ("v 0.1 0.2", r"line {line}: vertex 'v 0.1 0.2' is malformed: a vertex needs 3 numbers"),
        ("v 0.1 0.2 x", r"line {line}: vertex 'v 0.1 0.2 x' is malformed"),
        ("v 0.1 0.2 0.3.4", r"line {line}: vertex 'v 0.1 0.2 0.3.4' is malformed"),
        ("vt 0.25", r"line {line}: texture coordinate 'vt 0.25' is malformed: a texture coordinate needs 2 or 3"),
        ("vn 0 0", r"line {line}: normal 'vn 0 0' is malformed"),
        ("f 1/1 2/2 3/", r"line {line}: face 'f 1/1 2/2 3/' is malformed"),
        ("f 1/1 2/2 3/x", r"line {line}: face 'f 1/1 2/2 3/x' is malformed"),
        ("f 1/1 2/2 1.5/3", r"line {line}: face 'f 1/1 2/2 1.5/3' is malformed"),
        ("f 0/1 2/2 3/3", r"uses index 0, but OBJ indices start at 1"),
        ("f 1/1 2 3/3", r"mixes corners with and without a texture coordinate or normal"),
        ("f 1/1/1 2/2 3/3", r"mixes corners with and without"),
        ("xyz 1 2 3", r"line {line}: 'xyz 1 2 3' is not an OBJ statement"),
        ("0.25 0.5 f 1/1 2/2 3/3", r"is not an OBJ statement"),
    ],
)
def test_obj_malformed_record_names_file_line_and_record(spot_path, tmp_path, record, message):
    text = spot_path.read_text()
    number = _face_lines(text)[40]  # a record in the middle of the file
    path = tmp_path / "damaged.obj"
    path.write_text(_edit_line(text, number, record))
    with pytest.raises(InputError, match=re.escape(str(path)) + ".*" + message.format(line=number + 1)) as info:
        load_mesh(path)
    assert "\n" not in str(info.value)
    if "mixes" not in message:
        assert "truncated or damaged" in str(info.value)


def test_obj_line_cut_in_half_mid_file(spot_path, tmp_path):
    # a chunk lost from the middle of a vertex line to the middle of a face line
    text = spot_path.read_text()
    start = text.index("\nv ", 1000) + 12
    end = text.index("\nf ", len(text) // 2) + 9
    path = tmp_path / "holed.obj"
    path.write_text(text[:start] + text[end:])
    line = text[:start].count("\n") + 1
    with pytest.raises(InputError, match=rf"line {line}: vertex .* is malformed.*truncated or damaged"):
        load_mesh(path)


@pytest.mark.parametrize(
    "cut", ["f 5852/3221 2929/3224 2930/", "f 5852/3221 2929/3224 29", "f 5852/3221 29", "v", "vt 0.1"]
)
def test_obj_incomplete_last_line_without_newline_is_truncated(spot_path, tmp_path, cut):
    text = spot_path.read_text().rstrip("\n")
    path = tmp_path / "cut.obj"
    path.write_text(text[: text.rindex("\n") + 1] + cut)
    line = text.count("\n") + 1
    with pytest.raises(InputError, match=rf"line {line}: .* is incomplete and the file ends there without a newline"):
        load_mesh(path)


def test_obj_last_line_without_newline_is_fine_when_complete(spot_path, spot, tmp_path):
    path = tmp_path / "no_newline.obj"
    path.write_text(spot_path.read_text().rstrip("\n"))
    np.testing.assert_array_equal(load_mesh(path).faces, spot.faces)


@pytest.mark.parametrize("column, what, count", [(0, "vertex", 2930), (1, "texture coordinate", 3225)])
def test_obj_index_out_of_range_names_face_line_and_count(spot_path, tmp_path, column, what, count):
    text = spot_path.read_text()
    number = _face_lines(text)[11]
    corners = [c.split("/") for c in text.split("\n")[number].split()[1:]]
    corners[1][column] = "4000"
    path = tmp_path / "bad_index.obj"
    path.write_text(_edit_line(text, number, "f " + " ".join("/".join(c) for c in corners)))
    # before, an out-of-range vt made trimesh drop the UVs: "the mesh has no UV coordinates" later
    with pytest.raises(InputError, match=rf"face 12 \(line {number + 1}\) uses {what} 4000 but the file has {count}:"):
        load_mesh(path)


def test_obj_normal_and_relative_index_out_of_range(tmp_path):
    path = tmp_path / "n.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 1//1 2//1 3//2\n")
    with pytest.raises(InputError, match=r"face 2 \(line 6\) uses normal 2 but the file has 1:"):
        load_mesh(path)
    path.write_text("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n")
    with pytest.raises(InputError, match=r"face 1 \(line 3\) uses vertex -3, 3 back, but only 2 vertices precede it"):
        load_mesh(path)


def test_obj_cleanly_truncated_file_warns_of_unused_vertices(spot_path, tmp_path):
    # spot.obj cut at the end of its 369th face line: a complete-looking file that used to load silently
    text = spot_path.read_text()
    end = [m.end() for m in re.finditer(r"^f .*\n", text, flags=re.MULTILINE)][368]
    path = tmp_path / "cut_at_line.obj"
    path.write_text(text[:end])
    faces = np.array(
        [[int(c.split("/")[0]) for c in ln.split()[1:]] for ln in text[:end].splitlines() if ln.startswith("f ")]
    )
    unused = 2930 - len(np.unique(faces))
    with pytest.warns(
        MeshWarning,
        match=rf"{unused:,} of its 2,930 vertices are used by no face: the file may be "
        "truncated",
    ):
        mesh = load_mesh(path)
    assert mesh.n_faces == 369


def test_obj_uvs_on_only_some_faces_are_dropped_with_a_warning(spot_path, tmp_path):
    text = spot_path.read_text()
    number = _face_lines(text)[6]
    bare = " ".join(c.split("/")[0] for c in text.split("\n")[number].split()[1:])
    path = tmp_path / "some_uvs.obj"
    path.write_text(_edit_line(text, number, f"f {bare}"))
    with pytest.warns(
        MeshWarning,
        match=rf"5,855 of its 5,856 faces have texture coordinates \(vt\) and the rest do "
        rf"not \(first without: face 7, line {number + 1}\)",
    ):
        mesh = load_mesh(path)
    assert mesh.n_faces == 5856 and mesh.uvs is None


@pytest.mark.parametrize("content", ["", "# only a comment\n\n", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\n"])
def test_obj_without_faces(tmp_path, content):
    path = tmp_path / "none.obj"
    path.write_text(content)
    with pytest.raises(InputError, match="contains no triangles"):
        load_mesh(path)


def test_obj_scanner_grows_its_arrays(spot, tmp_path):
    # more skipped statements and slow-path numbers (17 digits) than the scanner's first guesses hold
    vertices = spot.vertices * (1 + 2.0**-30)
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"vt {u!r} {v!r}" for u, v in spot.uvs.tolist()]
    for f, t in zip(spot.faces + 1, spot.uv_faces + 1):
        lines += [f"f {f[0]}/{t[0]} {f[1]}/{t[1]} {f[2]}/{t[2]}", "s off"]
    path = tmp_path / "grown.obj"
    path.write_text("\n".join(lines) + "\n")
    assert len(max(lines[0].split(), key=len)) >= 17
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, spot.faces)
    np.testing.assert_array_equal(mesh.corner_uvs(), spot.corner_uvs())
