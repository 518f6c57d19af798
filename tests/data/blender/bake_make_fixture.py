"""Make the Blender Cycles reference bake ``bake_bunny_blender_normal.png`` (and time Blender's bake).

Two halves in one file, because Debian's Blender runs the system Python 3.11
without numpy or reliefkit (as ``make_tangent_fixtures.py``):

1. Run by the project's Python::

       python tests/data/blender/bake_make_fixture.py            # the test fixture
       python tests/data/blender/bake_make_fixture.py --time HIGH LOW SIZE FRONT REAR

   The fixture: HIGH is pymeshlab's ``bunny.obj`` (56,172 triangles, bounding-box
   diagonal 1.0), LOW is HIGH decimated to 3,000 faces with
   :func:`reliefkit.mesh.simplify` and unwrapped with :func:`reliefkit.mesh.unwrap`,
   written to ``bake_bunny_low.obj``. Both are handed to Blender as raw
   little-endian arrays (so Blender sees exactly our triangles and corner order),
   Blender bakes a tangent-space normal map, and its pixels are written as a
   16-bit RGBA PNG (alpha = the texels Blender baked) plus
   ``bake_bunny_blender.json`` (settings and Blender's bake seconds).
2. Run by Blender (``blender -b --factory-startup -P bake_make_fixture.py -- IN OUT SIZE FRONT REAR``):
   builds HIGH and LOW (smooth shaded: angle-weighted vertex normals), gives LOW a
   float, non-colour image, and runs Cycles' "selected to active" NORMAL bake in
   TANGENT space with ``cage_extrusion = FRONT``, ``max_ray_distance = FRONT + REAR``,
   1 sample, no denoising, margin 0 and no clearing (so unbaked texels keep alpha 0).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
SIZE, FRONT, REAR = 256, 0.02, 0.02  # bunny's diagonal is 1.0, so 2% each way
LOW_FACES = 3000


def _read(path: str, code: str) -> array:
    data = array(code)
    with open(path, "rb") as fh:
        data.frombytes(fh.read())
    if sys.byteorder != "little":
        data.byteswap()
    return data


def _build(bpy, name: str, in_dir: str, with_uv: bool):
    positions = _read(os.path.join(in_dir, f"{name}_positions.f32"), "f")
    faces = _read(os.path.join(in_dir, f"{name}_faces.i32"), "i")
    n_faces = len(faces) // 3
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(positions) // 3)
    mesh.vertices.foreach_set("co", positions)
    mesh.loops.add(len(faces))
    mesh.loops.foreach_set("vertex_index", faces)
    mesh.polygons.add(n_faces)
    mesh.polygons.foreach_set("loop_start", array("i", range(0, 3 * n_faces, 3)))
    mesh.polygons.foreach_set("loop_total", array("i", [3]) * n_faces)
    mesh.polygons.foreach_set("use_smooth", array("b", [1]) * n_faces)
    if with_uv:
        layer = mesh.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", _read(os.path.join(in_dir, f"{name}_uvs.f32"), "f"))
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def blender_main(in_dir: str, out_dir: str, size: int, front: float, rear: float) -> None:
    """The half that runs inside Blender."""
    import bpy

    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    high = _build(bpy, "high", in_dir, with_uv=False)
    low = _build(bpy, "low", in_dir, with_uv=True)
    image = bpy.data.images.new("baked", width=size, height=size, alpha=True, float_buffer=True, is_data=True)
    image.generated_color = (0.0, 0.0, 0.0, 0.0)
    mat = bpy.data.materials.new("bake")
    mat.use_nodes = True
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    mat.node_tree.nodes.active = node
    low.data.materials.append(mat)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    bpy.ops.object.select_all(action="DESELECT")
    high.select_set(True)
    low.select_set(True)
    bpy.context.view_layer.objects.active = low
    t0 = time.perf_counter()
    bpy.ops.object.bake(
        type="NORMAL",
        normal_space="TANGENT",
        normal_r="POS_X",
        normal_g="POS_Y",
        normal_b="POS_Z",
        use_selected_to_active=True,
        cage_extrusion=front,
        max_ray_distance=front + rear,
        margin=0,
        use_clear=False,
        target="IMAGE_TEXTURES",
    )
    seconds = time.perf_counter() - t0
    pixels = array("f", [0.0]) * (size * size * 4)
    image.pixels.foreach_get(pixels)
    with open(os.path.join(out_dir, "pixels.f32"), "wb") as fh:
        fh.write(pixels.tobytes())
    with open(os.path.join(out_dir, "info.json"), "w") as fh:
        json.dump({"blender": bpy.app.version_string, "bake_seconds": seconds}, fh)


def _dump(mesh, name: str, tmp: str) -> None:
    mesh.vertices.astype("<f4").tofile(os.path.join(tmp, f"{name}_positions.f32"))
    mesh.faces.astype("<i4").tofile(os.path.join(tmp, f"{name}_faces.i32"))
    if mesh.uvs is not None:
        mesh.corner_uvs().reshape(-1, 2).astype("<f4").tofile(os.path.join(tmp, f"{name}_uvs.f32"))


def run_blender(high, low, size: int, front: float, rear: float, *, timeout: float | None = None):
    """Bake HIGH onto LOW with Blender; returns (RGBA float32 image, row 0 at the top, info dict)."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        _dump(high, "high", tmp)
        _dump(low, "low", tmp)
        cmd = [
            "blender",
            "-b",
            "--factory-startup",
            "-noaudio",
            "-P",
            os.path.abspath(__file__),
            "--",
            tmp,
            tmp,
            str(size),
            repr(front),
            repr(rear),
        ]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, timeout=timeout)
        info = json.load(open(os.path.join(tmp, "info.json")))
        info["wall_seconds"] = time.perf_counter() - t0
        px = np.fromfile(os.path.join(tmp, "pixels.f32"), dtype="<f4").reshape(size, size, 4)
    return px[::-1].copy(), info  # Blender's rows start at the bottom


def project_main() -> None:
    from reliefkit import load_mesh, save_mesh
    from reliefkit.mesh import simplify, unwrap
    from reliefkit.textures import save_texture

    import pymeshlab
    from pathlib import Path

    high = load_mesh(Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny.obj")
    low = unwrap(simplify(high, faces=LOW_FACES), resolution=SIZE, padding=4)
    save_mesh(low, os.path.join(HERE, "bake_bunny_low.obj"))
    low = load_mesh(os.path.join(HERE, "bake_bunny_low.obj"))  # exactly what the test will load
    image, info = run_blender(high, low, SIZE, FRONT, REAR)
    save_texture(image, os.path.join(HERE, "bake_bunny_blender_normal.png"), bit_depth=16)
    info.update(
        {
            "high": "pymeshlab tests/sample_meshes/bunny.obj",
            "low": "bake_bunny_low.obj",
            "size": SIZE,
            "front": FRONT,
            "rear": REAR,
            "samples": 1,
            "margin": 0,
            "normal_space": "TANGENT",
            "engine": "CYCLES",
        }
    )
    with open(os.path.join(HERE, "bake_bunny_blender.json"), "w") as fh:
        json.dump(info, fh, indent=2)


if __name__ == "__main__":
    if "--" in sys.argv:  # inside Blender
        args = sys.argv[sys.argv.index("--") + 1 :]
        blender_main(args[0], args[1], int(args[2]), float(args[3]), float(args[4]))
    elif len(sys.argv) > 1 and sys.argv[1] == "--time":
        from reliefkit import load_mesh

        _, _, hp, lp, size, front, rear = sys.argv
        _, info = run_blender(load_mesh(hp), load_mesh(lp), int(size), float(front), float(rear))
        print(json.dumps(info))
    else:
        project_main()
