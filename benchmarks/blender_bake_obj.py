"""Blender's half of ``benchmarks/commands.py``: what a Blender user runs to bake HIGH onto LOW.

Run by Blender, never by reliefkit::

    blender -b --factory-startup -noaudio -P benchmarks/blender_bake_obj.py -- HIGH.obj LOW.obj SIZE FRONT REAR OUT.png

It imports both OBJ files with Blender's own importer, shades them smooth, gives LOW a
non-colour image of SIZE x SIZE, runs Cycles' "selected to active" tangent-space NORMAL
bake (``cage_extrusion = FRONT``, ``max_ray_distance = FRONT + REAR``, 1 sample, no
denoising, Blender's default 16-texel margin) and saves the image as a 16-bit PNG: the
same work as ``relief bake --maps normal``, file to file. It prints one JSON line with
the seconds of each step.
"""

from __future__ import annotations

import json
import sys
import time


def main(high_path: str, low_path: str, size: int, front: float, rear: float, out: str) -> None:
    import bpy

    t0 = time.perf_counter()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.ops.wm.obj_import(filepath=high_path)
    high = bpy.context.selected_objects[0]
    bpy.ops.wm.obj_import(filepath=low_path)
    low = bpy.context.selected_objects[0]
    for obj in (high, low):
        obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
        obj.data.update()
    t_import = time.perf_counter() - t0

    image = bpy.data.images.new("normal", width=size, height=size, float_buffer=True, is_data=True)
    mat = bpy.data.materials.new("bake")
    mat.use_nodes = True
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    mat.node_tree.nodes.active = node
    low.data.materials.clear()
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
        use_selected_to_active=True,
        cage_extrusion=front,
        max_ray_distance=front + rear,
        target="IMAGE_TEXTURES",
    )
    t_bake = time.perf_counter() - t0

    t0 = time.perf_counter()
    image.filepath_raw = out
    image.file_format = "PNG"
    scene.render.image_settings.color_depth = "16"
    image.save_render(out, scene=scene)
    t_save = time.perf_counter() - t0
    info = {"blender": bpy.app.version_string, "import_s": t_import, "bake_s": t_bake, "save_s": t_save}
    print("BENCH " + json.dumps(info), flush=True)


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1 :]
    main(args[0], args[1], int(args[2]), float(args[3]), float(args[4]), args[5])
