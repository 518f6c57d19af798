"""The plain path: a band of pixel-centre rays shaded by two compiled loops instead of the numpy stages.

Most renders of a displaced or baked mesh need none of the techniques' hooks:
every surface shades with its smooth normal (``shading = 'geometric'``), has
one colour (no texture, no layers), no mirror, no terminator fix, and the
background is a colour. For such a scene (:meth:`PlainPath.applies`) ``render``
shades each band with ``_kernels.surface`` (the hits' surface records, written
straight into the image's buffers, and the shadow rays) and
``_kernels.radiance`` (the local model after the shadow rays), around Open3D's
``cast_rays`` and ``test_occlusions`` of the very rays the general path casts:
the same image and buffers, bit for bit, as ``_surface.find_hits`` and
``_integrator.shade`` give (tests/render/test_plain.py compares them), at the
cost of two passes over the band instead of some sixty numpy passes and their
temporaries; a big band's passes run in two halves, one per core. Supersampling
and every other scene take the general path, and so do the outline
refinement's probes.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import _kernels
from ._bsdf import BlinnPhong
from ._envmap import CubeMap, EquirectMap
from ._lights import DirectionalLight
from ._surface import SHADOW_OFFSET_ULPS
from ._techniques import CASTERS, GeometricShading, technique_for
from ._world import World

__all__ = ["PlainPath"]

#: False sends every render down the general path (tests compare the two)
ENABLED = True
# a band of fewer rays is shaded in one piece (a hand-over to the worker thread costs ~0.1 ms)
_MIN_SPLIT = 1 << 14


def _plain_technique(technique) -> bool:
    """Whether hits of this technique shade with the plain path's formulas (the general path's defaults)."""
    m = technique.material
    return (
        type(technique) is GeometricShading
        and type(technique.bsdf) is BlinnPhong
        and technique.bsdf.mirror == 0
        and not technique.terminator_fix
        and not technique.needs_footprints
        and technique.shadow_geometry == CASTERS
        and isinstance(m.base_color, tuple)
        and not m.layers
    )


class PlainPath:
    """The plain path's per-render tables (entries, lights, lobes) and its scratch arrays for bands of ``rows``."""

    def __init__(self, world: World, rows: int) -> None:
        scene = world.scene
        cam = scene.camera
        self.world = world
        self.width, self.height = cam.width, cam.height
        self.eye = np.asarray(cam.eye, dtype=np.float32)
        forward, right, up = cam.frame()
        self.frame = tuple(np.ascontiguousarray(v, dtype=np.float64) for v in (forward, right, up))
        self.pixel = float(cam.pixel_size)
        self.meshes, self.lobes = [], []
        for e in world.entries:
            pm = e.mesh
            self.meshes.append(
                (
                    pm.vertices32,
                    pm.faces,
                    pm.vertex_magnitude,
                    pm.vertex_normals,
                    pm.corner_normals,
                    pm.corner_uvs,
                    int(e.object_id),
                    bool(e.receives_shadows),
                )
            )
            bsdf = e.technique.bsdf
            # the albedo the material gives every hit (its colour, in float32)
            albedo = e.technique.material.albedo(None, None, None, 1)[0]
            self.lobes.append((albedo, bsdf.diffuse, bsdf.specular, bsdf.shininess))
        self.lights, self.tfar = [], []
        for light in scene.lights:
            slot = -1
            if light.cast_shadows:
                slot = len(self.tfar)
                self.tfar.append(math.inf if isinstance(light, DirectionalLight) else 1.0)
            sun = isinstance(light, DirectionalLight)
            towards = light.direction_to_light if sun else (0.0, 0.0, 0.0)
            position = (0.0, 0.0, 0.0) if sun else light.position
            kind = _kernels.DIRECTIONAL if sun else _kernels.POINT
            self.lights.append((kind, towards, position, light.color, light.intensity, slot))
        self.background = np.asarray(scene.background, dtype=np.float32)
        self.ambient = float(np.float32(scene.ambient))
        self.offset_scale = float(np.float32(SHADOW_OFFSET_ULPS * np.finfo(np.float32).eps))
        n = rows * self.width
        self.rays = np.empty((n, 6), np.float32)
        self.entry_of = np.empty(n, np.int32)
        # per part of a band (below), room for a shadow ray per ray of the part and slot
        rooms = (n, n - n // 2)
        self.shadow_rays = [np.empty((len(self.tfar), room, 6), np.float32) for room in rooms]
        self.shadow_index = [np.empty((len(self.tfar), room), np.int32) for room in rooms]
        self._worker: ThreadPoolExecutor | None = None

    @staticmethod
    def applies(scene, supersample: int) -> bool:
        """Whether a render of ``scene`` takes the plain path: every surface rays can see is plain, the
        background is a colour and there is one sample per pixel."""
        if not ENABLED or supersample != 1 or isinstance(scene.background, (EquirectMap, CubeMap)):
            return False
        materials = [o.material for o in scene.objects if o.visible]
        if scene.ground is not None:
            materials.append(scene.ground.material)
        return bool(materials) and all(_plain_technique(technique_for(m)) for m in materials)

    def band(self, r0: int, r1: int, flat: dict) -> tuple[int, int]:
        """Shade rows ``r0`` .. ``r1`` - 1 into the image's flattened buffers; (object hits, on a face's back)."""
        W = self.width
        start, n = r0 * W, (r1 - r0) * W
        rays = self.rays[:n]
        forward, right, up = self.frame
        _kernels.primary_rays(rays, r0, r1, W, self.eye, forward, right, up, self.pixel, W / 2.0, self.height / 2.0)
        world = self.world
        cast = world.cast_rays(rays)
        # the loops hold no GIL: the band's halves run on both cores (Open3D's casts use both already)
        half = n // 2 if n >= _MIN_SPLIT else 0
        parts = [(0, half), (half, n)] if half else [(0, n)]

        def surface(k):
            i0, i1 = parts[k]
            px = slice(start + i0, start + i1)
            return _kernels.surface(
                rays[i0:i1],
                cast["t_hit"][i0:i1],
                cast["geometry_ids"][i0:i1],
                cast["primitive_ids"][i0:i1],
                cast["primitive_uvs"][i0:i1],
                cast["primitive_normals"][i0:i1],
                world.gid_to_entry,
                self.meshes,
                self.lights,
                self.eye,
                self.offset_scale,
                self.entry_of[i0:i1],
                flat["object_id"][px],
                flat["depth"][px],
                flat["position"][px],
                flat["uv"][px],
                flat["geometric_normal"][px],
                flat["shading_normal"][px],
                flat["view_dir"][px],
                flat["n_dot_l_geometric"][px],
                flat["n_dot_l_shading"][px],
                self.shadow_rays[k],
                self.shadow_index[k],
            )

        surfaces = self._both(surface, range(len(parts)))
        # each part's shadow rays, cast one part after the other (Open3D's casts use both cores), then its
        # radiance; the rows in a part's shadow_index are the part's own
        blocked = []
        for k, (counts, _, _) in enumerate(surfaces):
            answers = []
            for s, count in enumerate(counts):
                if count:
                    answer = world.occluded_rays(self.shadow_rays[k][s, :count], self.tfar[s])
                    answers.append((self.shadow_index[k][s, :count], answer.view(np.uint8)))
                else:
                    answers.append(None)
            blocked.append(answers)

        def radiance(k):
            i0, i1 = parts[k]
            px = slice(start + i0, start + i1)
            _kernels.radiance(
                rays[i0:i1],
                self.entry_of[i0:i1],
                self.lobes,
                self.lights,
                flat["position"][px],
                flat["shading_normal"][px],
                flat["n_dot_l_shading"][px],
                blocked[k],
                self.background,
                self.ambient,
                flat["shadow"][px].view(np.uint8),
                flat["image"][px],
            )

        self._both(radiance, range(len(parts)))
        return sum(s[1] for s in surfaces), sum(s[2] for s in surfaces)

    def _both(self, work, parts) -> list:
        """``work(part)`` of every part, the first in the worker thread and the others here, in order."""
        parts = list(parts)
        if len(parts) == 1:
            return [work(parts[0])]
        if self._worker is None:
            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="reliefkit-render-plain")
        first = self._worker.submit(work, parts[0])
        try:
            rest = [work(part) for part in parts[1:]]
        finally:
            result = first.result()
        return [result, *rest]

    def close(self) -> None:
        """Let the worker thread go."""
        if self._worker is not None:
            self._worker.shutdown()
            self._worker = None
