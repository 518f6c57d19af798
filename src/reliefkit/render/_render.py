"""The ray-cast renderer: primary rays in bands of rows, supersampling, outline refinement, the buffers.

Every pixel's visible point is found with Open3D's ``RaycastingScene`` (Embree,
multithreaded); everything per hit is vectorised numpy, or, for the scenes
that need none of the techniques' hooks (one colour per surface, smooth
normals, no mirror: ``_plain``), two compiled loops per band that give the
same bits. The image is rendered in bands of rows so that memory stays bounded
(about 2^18 rays per band). Open3D builds its index on one core holding the
GIL; what a render needs before any ray (the meshes' normals, the buffers'
fills) runs on the other meanwhile (``_threads``).

The work is split as Mitsuba 3 splits it: ``_world`` holds the ray-casting
scenes and what each geometry is; ``_surface`` turns a batch of hits into
surface records (position, normals on the viewer's side, uv, footprints,
spawn offsets, albedo); ``_techniques`` says per material how its hits shade
(shading normal, reflectance, and the hooks later techniques use: moved or
discarded hits, self-shadows, another shadow geometry); ``_integrator`` walks
the lights, shadow rays, the terminator fix, ambient and the mirror bounce
(its notes give the local model and the spawned rays' offsets are in
``_surface``); ``_outlines`` refines the outlines. This module drives them over
the image and writes :class:`RenderResult`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._progress import ProgressCallback, report
from ..errors import InputError
from ._envmap import CubeMap, EquirectMap
from ._integrator import shade, write_buffers
from ._outlines import crossings, probe, sees_object
from . import _kernels
from ._plain import PlainPath
from ._scene import Scene
from ._surface import SHADOW_OFFSET_ULPS, Rays
from ._threads import KernelThread
from ._world import BACKGROUND_ID, GROUND_ID, GeometryCache, World

__all__ = ["RenderResult", "render", "GeometryCache", "GROUND_ID", "BACKGROUND_ID"]

_RAYS_PER_BAND = 1 << 18
# uint32 words in a page of memory (4 KiB): the stride at which the plain path's buffers are touched
_PAGE_WORDS = 1024


def _bits(value, dtype) -> int:
    return int(np.asarray(value, dtype).view(np.uint32))


def _buffer_specs(n_lights: int) -> dict:
    """Each buffer's per-pixel shape, dtype and the bits of its value where no ray meets anything (None: zeros)."""
    f32 = np.float32
    nan = _bits(np.nan, f32)
    return {
        "image": ((3,), f32, 0),
        "object_id": ((), np.int32, _bits(BACKGROUND_ID, np.int32)),
        "depth": ((), f32, _bits(np.inf, f32)),
        "position": ((3,), f32, nan),
        "uv": ((2,), f32, nan),
        "geometric_normal": ((3,), f32, nan),
        "shading_normal": ((3,), f32, nan),
        "view_dir": ((3,), f32, 0),
        "shadow": ((n_lights,), bool, None),
        "n_dot_l_geometric": ((n_lights,), f32, nan),
        "n_dot_l_shading": ((n_lights,), f32, nan),
    }


@dataclass(frozen=True, kw_only=True, eq=False)
class RenderResult:
    """The image and the per-pixel buffers (AOVs) of one render; every array is (H, W, ...).

    Attributes
    ----------
    image : (H, W, 3) float32
        Linear radiance (the mean of the sub-pixel samples when supersampling).
    coverage : (H, W) bool
        The pixel centre's ray hit an object or the ground.
    object_id : (H, W) int32
        -1 background, -2 ground plane, otherwise the index into ``scene.objects``.
    depth : (H, W) float32
        Distance from the eye along the ray, mesh units; inf on a miss.
    position : (H, W, 3) float32
        Hit point (NaN on a miss).
    uv : (H, W, 2) float32
        Interpolated texture coordinates (NaN where there are none).
    geometric_normal : (H, W, 3) float32
        Unit interpolated smooth normal of the hit mesh, facing the viewer (the
        coarse normal on the bump path); NaN on a miss.
    shading_normal : (H, W, 3) float32
        After normal or bump mapping; NaN on a miss.
    view_dir : (H, W, 3) float32
        Unit vectors from the hit (or along the reversed ray) towards the eye.
    shadow : (H, W, L) bool
        True where light l is blocked (False on a miss, or for lights without shadows).
    n_dot_l_geometric, n_dot_l_shading : (H, W, L) float32
        Unclamped cosines between each normal and the direction to light l (NaN on a miss).
    info : dict
        Settings, counts and timings (JSON-serialisable).
    object_crossings : (ndarray (H, W-1), ndarray (H-1, W)) float32, or None
        With ``render(refine_outlines=True)``: where the outline of the object
        mask (``object_id >= 0``) crosses the segment between two neighbouring
        pixel centres, as the fraction of the way from the first to the second
        (along a row, then along a column), found with sub-pixel rays to
        1/1331 of a pixel; NaN where both centres agree. Contours through
        these points follow the true outline instead of the staircase between
        pixel centres (``reliefkit.compare`` measures outlines with them).
    shadow_crossings : (ndarray (H, W-1, L), ndarray (H-1, W, L)) float32, or None
        The same for each light's shadow mask (``shadow[..., l]``) where it
        falls on the ground plane (both pixels see the ground): the cast
        shadows' outlines; NaN elsewhere.
    """

    image: np.ndarray
    coverage: np.ndarray
    object_id: np.ndarray
    depth: np.ndarray
    position: np.ndarray
    uv: np.ndarray
    geometric_normal: np.ndarray
    shading_normal: np.ndarray
    view_dir: np.ndarray
    shadow: np.ndarray
    n_dot_l_geometric: np.ndarray
    n_dot_l_shading: np.ndarray
    info: dict = field(default_factory=dict)
    object_crossings: tuple[np.ndarray, np.ndarray] | None = None
    shadow_crossings: tuple[np.ndarray, np.ndarray] | None = None

    BUFFERS = (
        "image",
        "coverage",
        "object_id",
        "depth",
        "position",
        "uv",
        "geometric_normal",
        "shading_normal",
        "view_dir",
        "shadow",
        "n_dot_l_geometric",
        "n_dot_l_shading",
    )

    def to_dict(self) -> dict:
        """The buffers by name (arrays, not copies) plus ``info``."""
        d = {name: getattr(self, name) for name in self.BUFFERS}
        d["info"] = self.info
        return d

    def save_aovs(self, folder, *, exposure: float = 1.0) -> dict:
        """Write every buffer to ``folder`` (NPY exact, EXR/PNG views, ``image.png`` scaled by ``exposure``).

        See ``reliefkit.render._output``.
        """
        from ._output import save_aovs

        return save_aovs(self, folder, exposure=exposure)

    @property
    def timings(self) -> dict[str, float]:
        """Seconds per phase: ``build`` (the ray-casting index), ``render`` (rays and shading), ``outlines``
        (with ``refine_outlines``) and ``total``, from ``info``."""
        info = self.info
        total = float(info.get("seconds", 0.0))
        build = float(info.get("seconds_build", 0.0))
        outlines = info.get("seconds_outlines")
        phases = {"build": build, "render": max(0.0, total - build - float(outlines or 0.0))}
        if outlines is not None:
            phases["outlines"] = float(outlines)
        return {**phases, "total": total}

    def summary(self) -> dict:
        """What a user reads (JSON-serialisable): size, samples, counts, ``coverage`` (fraction of pixels) and
        ``timings``."""
        counts = {k: v for k, v in self.info.items() if not k.startswith("seconds")}
        return {**counts, "coverage": float(self.coverage.mean()), "timings": self.timings}


def check_supersample(supersample, *, name: str = "supersample") -> int:
    """``supersample`` as an int: a whole number of samples per pixel side in 1..64, else `InputError`."""
    # a string or a bool would pass (or crash) int(): a job file's "4" or true is not a sample count
    if (
        isinstance(supersample, bool)
        or not isinstance(supersample, (int, float, np.integer, np.floating))
        or not np.isfinite(supersample)
        or int(supersample) != supersample
        or not 1 <= int(supersample) <= 64
    ):
        raise InputError(f"{name} must be a whole number in 1..64 (samples per pixel side), got {supersample!r}")
    return int(supersample)


def render(
    scene: Scene,
    *,
    supersample: int = 1,
    progress: ProgressCallback | None = None,
    require_hit: bool = True,
    viewpoint: str = "camera eye",
    refine_outlines: bool = False,
    cache: GeometryCache | None = None,
) -> RenderResult:
    """Render a scene by ray casting.

    Parameters
    ----------
    scene : Scene
    supersample : int
        N >= 1: the image is the mean of N x N regularly spaced samples per
        pixel (the ground truth for texture filters); texture footprints shrink
        to the sub-pixel. The other buffers come from the pixel centres.
    progress : callable, optional
        ``progress(done_rows, total_rows, label)``.
    require_hit : bool
        Raise when no ray hits anything (a camera that sees nothing) and the
        background is a plain colour; with an environment-map background such a
        render is a preview of the map and is allowed.
    viewpoint : str
        What the camera's eye is called in messages (``"envmap position"`` for
        the cameras of a cube map).
    refine_outlines : bool
        Also locate, to 1/1331 of a pixel, where the object's outline and each
        shadow's outline cross between neighbouring pixel centres
        (``object_crossings``, ``shadow_crossings``): 30 rays (and shadow rays)
        between the two centres per crossing, in three rounds, so it costs in
        proportion to the outlines' length, not the image's area.
    cache : GeometryCache, optional
        Reuse the ray-casting index of an earlier render of the same meshes
        (see :class:`GeometryCache`); a sweep over angles builds it once.

    Returns
    -------
    RenderResult

    Raises
    ------
    InputError
        The eye is inside an object, or the camera sees nothing but a plain background colour.
    """
    if not isinstance(scene, Scene):
        raise InputError(f"render needs a Scene, got {type(scene).__name__}")
    ss = check_supersample(supersample)
    cam = scene.camera
    H, W, L = cam.height, cam.width, len(scene.lights)
    f32 = np.float32
    t0 = time.perf_counter()
    specs = _buffer_specs(L)
    out = {
        name: (np.zeros if fill is None else np.empty)((H, W, *shape), dtype)
        for name, (shape, dtype, fill) in specs.items()
    }
    # what a pixel holds until a ray meets something there, filled on the other core during the index
    # build; the plain path writes every pixel itself, and only one word per page is touched for it
    fills = [(name, fill) for name, (_, _, fill) in specs.items() if fill is not None]
    plain_scene = PlainPath.applies(scene, ss)
    filling = KernelThread(
        _kernels.fill,
        [out[name].reshape(-1).view(np.uint32) for name, _ in fills],
        [fill for _, fill in fills],
        _PAGE_WORDS if plain_scene else 1,
        name="reliefkit-render-fill",
    )
    filling.start_and_wait()
    try:
        world = World(scene, cache)
        world.check_view(viewpoint)
    finally:
        filling.result()
    t_build = time.perf_counter() - t0
    band = max(1, _RAYS_PER_BAND // (W * ss * ss))
    plain = PlainPath(world, band) if plain_scene else None
    _, right, up = cam.frame()
    step = cam.pixel_size
    eye = np.asarray(cam.eye)
    eye32 = eye.astype(f32)
    footprints = world.needs_ray_differentials()
    flat = {name: a.reshape(H * W, *a.shape[2:]) for name, a in out.items()}
    n_back = n_hits = 0

    def rays(rows, cols):
        """Unit directions and, when textures need them, their differentials per sub-pixel step."""
        dd = cam.directions(rows, cols).reshape(-1, 3)
        norm = np.sqrt(np.einsum("kc,kc->k", dd, dd))[:, None]
        unit = dd / norm
        if not footprints:
            return unit.astype(f32), None, None
        # d(unit)/dx = (I - u u^T) (step right) / |d|; rows grow downwards (-up)
        ddx = (step * right - unit * (unit @ right)[:, None] * step) / (norm * ss)
        ddy = (-step * up + unit * (unit @ up)[:, None] * step) / (norm * ss)
        return unit.astype(f32), ddx, ddy

    try:
        for r0 in range(0, H, band):
            r1 = min(H, r0 + band)
            if plain is not None:
                band_hits, band_back = plain.band(r0, r1, flat)
                n_hits += band_hits
                n_back += band_back
                report(progress, r1, H, "rows")
                continue
            rows, cols = np.meshgrid(np.arange(r0, r1) + 0.5, np.arange(W) + 0.5, indexing="ij")
            unit, ddx, ddy = rays(rows, cols)
            origins = np.broadcast_to(eye32, unit.shape)
            shaded = shade(world, Rays(origins=origins, directions=unit, ddx=ddx, ddy=ddy), bounce=True)
            radiance = shaded.radiance
            if ss > 1:
                offsets = (np.arange(ss) + 0.5) / ss - 0.5
                acc = np.zeros((len(unit), 3), np.float64)
                for oy in offsets:
                    for ox in offsets:  # ss^2 passes over the whole band, each vectorised
                        sub, sdx, sdy = rays(rows + oy, cols + ox)
                        acc += shade(
                            world, Rays(origins=origins, directions=sub, ddx=sdx, ddy=sdy), bounce=True
                        ).radiance
                radiance = (acc / (ss * ss)).astype(f32)
            band_px = slice(r0 * W, r1 * W)
            flat["image"][band_px] = radiance
            flat["view_dir"][band_px] = -unit
            write_buffers(flat, r0 * W, shaded, eye32)
            hits = shaded.hits
            obj = hits.object_id >= 0
            n_hits += int(obj.sum())
            n_back += int((hits.backface & obj).sum())
            report(progress, r1, H, "rows")
    finally:
        if plain is not None:
            plain.close()
    coverage = out["object_id"] != BACKGROUND_ID
    # a camera that sees only an environment map is a background preview, not a mistake
    if require_hit and not coverage.any() and not isinstance(scene.background, (EquirectMap, CubeMap)):
        raise InputError(
            f"the camera sees nothing (eye {cam.eye}, target {cam.target}, fov {cam.fov}): "
            "aim it at the objects, e.g. with frame_object(mesh)"
        )
    refined, refined_info = {}, {}
    if refine_outlines:
        t_refine = time.perf_counter()
        # cast shadows' outlines lie on the ground; the relief's own self-shadow outlines (most of the
        # shadow crossings on a bumpy object) are not measured as outlines, and are left out
        (refined["object_crossings"],), n_obj = crossings(
            (out["object_id"] >= 0,), lambda r, c: (sees_object(world, rays, r, c),)
        )
        (refined["shadow_crossings"],), n_shadow = crossings(
            (out["shadow"],), lambda r, c: (probe(world, rays, r, c)[1],), where=out["object_id"] == GROUND_ID
        )
        count = n_obj + n_shadow
        refined_info = {"outline_crossings": count, "seconds_outlines": round(time.perf_counter() - t_refine, 4)}
    info = {
        "width": W,
        "height": H,
        "supersample": ss,
        "lights": L,
        "objects": len(scene.objects),
        "triangles": int(sum(o.mesh.n_faces for o in scene.objects)),
        "object_pixels": n_hits,
        "backface_pixels": n_back,
        "shadow_offset_ulps": SHADOW_OFFSET_ULPS,
        "seconds_build": round(t_build, 4),
        "seconds": round(time.perf_counter() - t0, 4),
        **refined_info,
    }
    return RenderResult(coverage=coverage, info=info, **out, **refined)
