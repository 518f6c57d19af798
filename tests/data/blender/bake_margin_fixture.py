"""Make ``bake_bunny_margin.npz``: Blender 3.4's bake margins ("Adjacent Faces" and "Extend") of the bunny pair.

Two halves in one file, as ``bake_make_fixture.py`` (whose mesh helpers it uses):

1. Run by the project's Python::

       python tests/data/blender/bake_margin_fixture.py

   HIGH is pymeshlab's ``bunny.obj``, LOW ``bake_bunny_low.obj`` (both as for
   ``bake_bunny_blender_normal.png``), 256 x 256, ``cage_extrusion`` 0.02,
   ``max_ray_distance`` 0.04, 1 sample, no denoising. Blender bakes the tangent-space
   normal map three times into fresh float images: with margin 0 (the texels it baked:
   alpha 1), then with margin :data:`MARGIN` of ``margin_type`` ``ADJACENT_FACES`` and
   ``EXTEND``. The ``.npz`` holds ``baked`` (the margin-0 alpha > 0.5, bool) and, for each
   margin type, ``adjacent_faces`` / ``extend``: the RGB of every texel that the margin
   filled (alpha > 0 where the margin-0 bake had none) as uint16 ``round(65535 v)``, with
   ``adjacent_faces_mask`` / ``extend_mask`` marking them; ``margin``, ``size``, ``front``,
   ``rear`` and ``blender`` (its version) as scalars.
2. Run by Blender (``blender -b --factory-startup -noaudio -P bake_margin_fixture.py -- IN OUT SIZE FRONT REAR MARGIN``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bake_make_fixture import FRONT, REAR, SIZE, _build, _dump  # noqa: E402

MARGIN = 4
MARGIN_TYPES = ("ADJACENT_FACES", "EXTEND")


def blender_main(in_dir: str, out_dir: str, size: int, front: float, rear: float, margin: int) -> None:
    """The half that runs inside Blender: three bakes, each into a fresh image."""
    import bpy

    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    high = _build(bpy, "high", in_dir, with_uv=False)
    low = _build(bpy, "low", in_dir, with_uv=True)
    # the adjacent-faces margin finds the face beyond a UV seam through the mesh's edges, which
    # a mesh built from loops has only once computed (else it falls back to extend everywhere)
    low.data.update(calc_edges=True)
    mat = bpy.data.materials.new("bake")
    mat.use_nodes = True
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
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
    for name, m, kind in (("none", 0, "EXTEND"),) + tuple((t.lower(), margin, t) for t in MARGIN_TYPES):
        image = bpy.data.images.new(
            f"baked_{name}", width=size, height=size, alpha=True, float_buffer=True, is_data=True
        )
        image.generated_color = (0.0, 0.0, 0.0, 0.0)
        node.image = image
        bpy.ops.object.bake(
            type="NORMAL",
            normal_space="TANGENT",
            normal_r="POS_X",
            normal_g="POS_Y",
            normal_b="POS_Z",
            use_selected_to_active=True,
            cage_extrusion=front,
            max_ray_distance=front + rear,
            margin=m,
            margin_type=kind,
            use_clear=False,
            target="IMAGE_TEXTURES",
        )
        pixels = array("f", [0.0]) * (size * size * 4)
        image.pixels.foreach_get(pixels)
        with open(os.path.join(out_dir, f"pixels_{name}.f32"), "wb") as fh:
            fh.write(pixels.tobytes())
    with open(os.path.join(out_dir, "info.json"), "w") as fh:
        json.dump({"blender": bpy.app.version_string}, fh)


def run_blender(high, low, size: int, front: float, rear: float, margin: int) -> tuple[dict, dict]:
    """Blender's three bakes of HIGH onto LOW: RGBA float32 images (row 0 at the top) by margin type, and info."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        _dump(high, "high", tmp)
        _dump(low, "low", tmp)
        cmd = ["blender", "-b", "--factory-startup", "-noaudio", "-P", os.path.abspath(__file__), "--", tmp, tmp]
        cmd += [str(size), repr(front), repr(rear), str(margin)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        info = json.load(open(os.path.join(tmp, "info.json")))
        images = {}
        for name in ("none",) + tuple(t.lower() for t in MARGIN_TYPES):
            px = np.fromfile(os.path.join(tmp, f"pixels_{name}.f32"), dtype="<f4").reshape(size, size, 4)
            images[name] = px[::-1].copy()  # Blender's rows start at the bottom
    return images, info


def project_main() -> None:
    from pathlib import Path

    import numpy as np
    import pymeshlab

    from reliefkit import load_mesh

    high = load_mesh(Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny.obj")
    low = load_mesh(os.path.join(HERE, "bake_bunny_low.obj"))
    images, info = run_blender(high, low, SIZE, FRONT, REAR, MARGIN)
    baked = images["none"][..., 3] > 0.5
    arrays = {"baked": baked}
    for kind in MARGIN_TYPES:
        name = kind.lower()
        px = images[name]
        filled = (px[..., 3] > 0.0) & ~baked
        arrays[f"{name}_mask"] = filled
        arrays[name] = np.round(np.clip(px[..., :3][filled], 0.0, 1.0) * 65535.0).astype(np.uint16)
        # the margin leaves the baked texels as they were, but for Cycles' noise between runs
        # (float32 rounding; a rare texel whose ray grazes an edge of HIGH hits the other face)
        changed = np.abs(px[baked] - images["none"][baked]).max(axis=-1) > 1e-6
        print(f"{kind}: {int(changed.sum())} of {int(baked.sum())} baked texels differ from the margin-0 bake")
    np.savez_compressed(
        os.path.join(HERE, "bake_bunny_margin.npz"),
        margin=MARGIN,
        size=SIZE,
        front=FRONT,
        rear=REAR,
        blender=info["blender"],
        **arrays,
    )


if __name__ == "__main__":
    if "--" in sys.argv:  # inside Blender
        args = sys.argv[sys.argv.index("--") + 1 :]
        blender_main(args[0], args[1], int(args[2]), float(args[3]), float(args[4]), int(args[5]))
    else:
        project_main()
