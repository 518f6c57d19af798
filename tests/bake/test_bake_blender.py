"""Agreement with Blender 3.4 Cycles' "selected to active" tangent-space normal bake.

Reference: tests/data/blender/bake_bunny_blender_normal.png, made by
tests/data/blender/bake_make_fixture.py (HIGH pymeshlab's bunny.obj, LOW
bake_bunny_low.obj, 256^2, cage_extrusion 0.02 = our front, max_ray_distance
0.04 = front + rear, 1 sample, no denoising, margin 0). Its alpha marks the
texels Blender baked (pixel centres inside a UV triangle); the target is a
median angle below 1 degree and a 95th percentile below 5 degrees over the
texels both cover.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reliefkit import load_mesh
from reliefkit.bake import BakeSettings, bake
from reliefkit.textures import load_texture

BLENDER = Path(__file__).parents[1] / "data" / "blender"


def _unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def test_bake_tangent_normals_agree_with_blender_cycles(sample_mesh_path):
    info = json.loads((BLENDER / "bake_bunny_blender.json").read_text())
    reference = load_texture(BLENDER / "bake_bunny_blender_normal.png").data
    high = load_mesh(sample_mesh_path("bunny.obj"))
    low = load_mesh(BLENDER / "bake_bunny_low.obj")
    result = bake(
        high,
        low,
        settings=BakeSettings(maps=("normal",), size=info["size"], front=info["front"], rear=info["rear"], padding=0),
    )
    both = (reference[..., 3] > 0.5) & (result.coverage == 1.0)
    assert both.sum() > 0.95 * (reference[..., 3] > 0.5).sum()
    ours = _unit(2.0 * result.maps["normal"][both] - 1.0)
    theirs = _unit(2.0 * reference[..., :3][both] - 1.0)
    angle = np.degrees(np.arccos(np.clip((ours * theirs).sum(-1), -1.0, 1.0)))
    assert np.median(angle) < 1.0
    assert np.percentile(angle, 95) < 5.0
    # measured when the fixture was made: median 0.0, p95 0.03, max 0.7 degrees
    assert np.percentile(angle, 95) < 0.5
