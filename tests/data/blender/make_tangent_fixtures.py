"""Make the Blender MikkTSpace reference fixtures ``blender_tangents_*.npz``.

Two halves in one file, because Debian's Blender runs the system Python 3.11
without numpy or reliefkit:

1. Run by the project's Python (``python tests/data/blender/make_tangent_fixtures.py``),
   it loads each reference mesh with :func:`reliefkit.load_mesh` (so the
   triangulation and corner order are exactly the ones the tests see), writes
   positions, triangles and per-corner UVs as raw little-endian arrays into a
   temporary folder, runs Blender on this same file, and packs what Blender
   wrote into a compressed ``.npz`` beside this script.
2. Run by Blender (``blender -b --factory-startup -P make_tangent_fixtures.py -- IN_DIR OUT_DIR``),
   it builds the mesh from those arrays (one polygon per triangle, loops in
   corner order, so loop ``3 f + j`` is corner ``j`` of face ``f``), shades it
   smooth (loop normals = Blender's angle-weighted vertex normals), calls
   ``mesh.calc_tangents()`` and writes per-loop tangent, bitangent sign, normal
   and vertex index.

Fixtures (see README.md): ``spot`` (tests/data/spot.obj), ``spot_mirrored``
(spot with every face whose UV centroid has u > 0.5 mirrored to u -> 1 - u, so
mirrored and unmirrored charts meet at shared vertices) and ``bunny10k``
(pymeshlab's bunny10k_textured.obj).
"""

from __future__ import annotations

import json
import os
import sys
from array import array

MIRROR_U = 0.5  # faces whose UV centroid lies right of this are mirrored in u


def _read(path: str, code: str) -> array:
    data = array(code)
    with open(path, "rb") as fh:
        data.frombytes(fh.read())
    if sys.byteorder != "little":
        data.byteswap()
    return data


def _write(path: str, data: array) -> None:
    if sys.byteorder != "little":
        data = array(data.typecode, data)
        data.byteswap()
    with open(path, "wb") as fh:
        fh.write(data.tobytes())


def blender_main(in_dir: str, out_dir: str) -> None:
    """The half that runs inside Blender: build, calc_tangents, dump per loop."""
    import bpy

    positions = _read(os.path.join(in_dir, "positions.f32"), "f")
    faces = _read(os.path.join(in_dir, "faces.i32"), "i")
    uvs = _read(os.path.join(in_dir, "uvs.f32"), "f")
    n_faces = len(faces) // 3
    mesh = bpy.data.meshes.new("fixture")
    mesh.vertices.add(len(positions) // 3)
    mesh.vertices.foreach_set("co", positions)
    mesh.loops.add(len(faces))
    mesh.loops.foreach_set("vertex_index", faces)
    mesh.polygons.add(n_faces)
    mesh.polygons.foreach_set("loop_start", array("i", range(0, 3 * n_faces, 3)))
    mesh.polygons.foreach_set("loop_total", array("i", [3]) * n_faces)
    mesh.polygons.foreach_set("use_smooth", array("b", [1]) * n_faces)
    layer = mesh.uv_layers.new(name="UVMap")
    layer.data.foreach_set("uv", uvs)
    mesh.update()
    # validate() would drop degenerate or duplicate faces and break the corner mapping
    assert len(mesh.polygons) == n_faces and len(mesh.loops) == 3 * n_faces
    mesh.calc_tangents(uvmap="UVMap")
    n_loops = len(mesh.loops)
    for name, width, code in (
        ("tangent", 3, "f"),
        ("bitangent_sign", 1, "f"),
        ("normal", 3, "f"),
        ("vertex_index", 1, "i"),
    ):
        buf = array(code, [0]) * (width * n_loops)
        mesh.loops.foreach_get(name, buf)
        _write(os.path.join(out_dir, f"{name}.{'f32' if code == 'f' else 'i32'}"), buf)
    with open(os.path.join(out_dir, "info.json"), "w") as fh:
        json.dump({"blender": bpy.app.version_string}, fh)


def mirrored_faces(corner_uvs):
    """Faces of ``spot_mirrored``: UV centroid u > MIRROR_U (numpy input, bool mask)."""
    return corner_uvs[:, :, 0].mean(axis=1) > MIRROR_U


def mirror_uvs(mesh, mask):
    """``mesh`` with u -> 1 - u on the corners of the faces in ``mask``, UVs re-welded."""
    import numpy as np

    from reliefkit.mesh import Mesh, weld

    cu = mesh.corner_uvs().copy()
    cu[mask, :, 0] = 1.0 - cu[mask, :, 0]
    uvs, inverse = weld(cu.reshape(-1, 2))
    return Mesh(mesh.vertices, mesh.faces, uvs, inverse.reshape(-1, 3).astype(np.int64))


def degenerate_variant(mesh):
    """``spot_degenerate``: spot with zero-area faces in UV space and in 3-D.

    Every 97th face gets all three corner UVs at its UV centroid (zero UV area),
    every 97th face from 40 on gets collinear UVs (corner 2 at the midpoint of
    corners 0 and 1), and for every 389th face from 7 on its corner 0 vertex is
    moved onto its corner 1 vertex (an exactly zero-length edge, so this face
    and its neighbour across that edge have zero area in any precision; a
    midpoint would not stay collinear once rounded to float32). UVs are per
    corner, then re-welded.
    """
    import numpy as np

    from reliefkit.mesh import Mesh, weld

    vertices = mesh.vertices.copy()
    cu = mesh.corner_uvs().copy()
    m = len(mesh.faces)
    flat = np.arange(0, m, 97)
    cu[flat] = cu[flat].mean(axis=1, keepdims=True)
    line = np.arange(40, m, 97)
    cu[line, 2] = 0.5 * (cu[line, 0] + cu[line, 1])
    for f in mesh.faces[np.arange(7, m, 389)]:
        vertices[f[0]] = vertices[f[1]]
    uvs, inverse = weld(cu.reshape(-1, 2))
    return Mesh(vertices, mesh.faces, uvs, inverse.reshape(-1, 3).astype(np.int64))


def reference_meshes():
    """(name, Mesh, extra arrays to store) for every fixture."""
    from pathlib import Path

    import pymeshlab

    from reliefkit.mesh import load_mesh

    data = Path(__file__).resolve().parents[1]
    spot = load_mesh(data / "spot.obj")
    bunny = load_mesh(Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny10k_textured.obj")
    mask = mirrored_faces(spot.corner_uvs())
    return [
        ("spot", spot, {}),
        ("spot_mirrored", mirror_uvs(spot, mask), {"mirrored_faces": mask}),
        ("spot_degenerate", degenerate_variant(spot), {}),
        ("bunny10k", bunny, {}),
    ]


def python_main(blender: str = "blender") -> None:
    """The half that runs in the project's Python: dump, run Blender, pack .npz."""
    import subprocess
    import tempfile
    from pathlib import Path

    import numpy as np

    here = Path(__file__).resolve().parent
    for name, mesh, extra in reference_meshes():
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            mesh.vertices.astype("<f4").tofile(tmp / "positions.f32")
            mesh.faces.astype("<i4").tofile(tmp / "faces.i32")
            mesh.corner_uvs().astype("<f4").tofile(tmp / "uvs.f32")
            subprocess.run(
                [blender, "-b", "--factory-startup", "-P", str(Path(__file__).resolve()), "--", str(tmp), str(tmp)],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            m = len(mesh.faces)
            loop_vertex = np.fromfile(tmp / "vertex_index.i32", "<i4").reshape(m, 3)
            assert np.array_equal(loop_vertex, mesh.faces), "Blender reordered the corners"
            info = json.loads((tmp / "info.json").read_text())
            np.savez_compressed(
                here / f"blender_tangents_{name}.npz",
                tangent=np.fromfile(tmp / "tangent.f32", "<f4").reshape(m, 3, 3),
                sign=np.fromfile(tmp / "bitangent_sign.f32", "<f4").reshape(m, 3).astype(np.int8),
                normal=np.fromfile(tmp / "normal.f32", "<f4").reshape(m, 3, 3),
                faces=mesh.faces.astype(np.int32),
                blender_version=np.array(info["blender"]),
                **extra,
            )
        print(f"{name}: {m} faces -> blender_tangents_{name}.npz (Blender {info['blender']})")


if __name__ == "__main__":
    if "--" in sys.argv and "bpy" in sys.modules:
        args = sys.argv[sys.argv.index("--") + 1 :]
        blender_main(args[0], args[1])
    else:
        python_main(*sys.argv[1:2])
