"""The ray-cast renderer: primary rays, shading, shadow rays, one mirror bounce.

Every pixel's visible point is found with Open3D's ``RaycastingScene`` (Embree,
multithreaded); everything per hit is vectorised numpy. The image is rendered
in bands of rows so that memory stays bounded (about 2^18 rays per band).

Local model (linear radiance), per light l with unit direction L, visibility
V (shadow ray), intensity I and colour c:
``(1 - mirror) [ambient A + sum_l V I c (diffuse A max(0, N.L) + specular max(0, N.H)^shininess [N.L > 0])]
+ mirror R`` with the albedo A, the shading normal N, H = normalize(L + view) and R
the radiance along the mirror direction (one traced bounce, shaded without a
further bounce, or the material's environment map, mip-filtered by default over
the spread of the reflected directions across the pixel: finite differences of
the reflection through the shading normal at the neighbouring rays' hits, see
``_shading.reflection_differentials`` and ``_envmap``). Surfaces are two-sided:
normals are flipped towards the viewer where the ray hits a face's back.

Shadow and reflection rays start at P + eps n_f (the face normal on the viewer's
side), with eps a bound on the float32 rounding of the hit point P (as pbrt-v4
offsets its spawned rays): ``SHADOW_OFFSET_ULPS`` float32 units in the last place
of sum_i |b_i| max|p_i| over the hit triangle's corners p_i and barycentrics b_i.
That is far enough for Embree never to find the ray's own triangle again (no
acne), and close enough that shadows start where the geometry says: a fixed
offset of 1e-4 of the scene diagonal missed ~6% of the self-shadow of a plane
rippled by a 0.01-high sine lit at 10 degrees, and let light ~1.5 degrees past
the terminator of a finely tessellated cylinder (a ray from r + eps clears a
cylinder of radius r up to acos(r / (r + eps)) past it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._progress import ProgressCallback, report
from ..errors import InputError
from ._envmap import CubeMap, EquirectMap
from ._scene import Scene
from ._shading import (PreparedMesh, barycentric_steps, prepare_mesh, reflection_differentials, shading_normals,
                       surface_at, uv_footprints)

__all__ = ["RenderResult", "render", "GeometryCache", "GROUND_ID", "BACKGROUND_ID"]

BACKGROUND_ID = -1
# shadow and reflection rays start this many float32 ulps of the hit point's magnitude off its face (see above)
SHADOW_OFFSET_ULPS = 64
GROUND_ID = -2
_RAYS_PER_BAND = 1 << 18
_INVALID = 4294967295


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

    BUFFERS = ("image", "coverage", "object_id", "depth", "position", "uv", "geometric_normal",
               "shading_normal", "view_dir", "shadow", "n_dot_l_geometric", "n_dot_l_shading")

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


class GeometryCache:
    """The ray-casting index and per-mesh arrays of recent renders, reused by renders of the same geometry.

    Building Embree's index of a mesh is most of a render's cost on a
    detailed mesh (0.3-0.6 s for a million triangles here): the points of a
    sweep over view or light angles render the same meshes again and again.
    Given to :func:`render`, a cache reuses what an earlier render built when
    the scene has the very same :class:`~reliefkit.mesh.Mesh` objects (by
    identity: change a mesh and it is a new object) with the same visibility,
    normals and tangent needs, and the same ground plane; the camera, the
    lights and the materials may differ. It keeps the ``size`` most recent
    geometries (and holds their meshes while it does).
    """

    def __init__(self, size: int = 4) -> None:
        self.size = int(size)
        self._items: dict[tuple, dict] = {}

    def get(self, key: tuple) -> dict | None:
        item = self._items.pop(key, None)
        if item is not None:
            self._items[key] = item  # most recent last
        return item

    def put(self, key: tuple, item: dict) -> None:
        self._items[key] = item
        while len(self._items) > self.size:
            self._items.pop(next(iter(self._items)))


def _geometry_key(scene: Scene) -> tuple:
    """What the ray-casting index and the prepared meshes of ``scene`` depend on (see `GeometryCache`)."""
    objects = tuple((id(o.mesh), o.visible, o.casts_shadows, o.receives_shadows, o.normals,
                     o.material.shading == "normal_map") for o in scene.objects)
    g = scene.ground
    ground = None if g is None else (g.height, g.size, tuple(g.normal))
    return objects, ground


class _World:
    """The ray-casting scene and what each geometry id means."""

    def __init__(self, scene: Scene, cache: GeometryCache | None = None) -> None:
        self.scene = scene
        key = _geometry_key(scene) if cache is not None else None
        built = cache.get(key) if cache is not None else None
        if built is None:
            built = self._build(scene)
            if cache is not None:
                cache.put(key, built)
        self.o3d, self.rc, self.shadow_rc = built["o3d"], built["rc"], built["shadow_rc"]
        self.diagonal, self.gid_to_entry, self.receives = built["diagonal"], built["gid_to_entry"], built["receives"]
        # the materials are this scene's: only the geometry came from the cache
        materials = [o.material for o in scene.objects]
        ground = scene.ground.material if scene.ground is not None else None
        self.entries: list[tuple[int, PreparedMesh, object]] = [  # (object id, mesh, material)
            (oid, pm, ground if oid == GROUND_ID else materials[oid]) for oid, pm in built["prepared"]]

    @staticmethod
    def _build(scene: Scene) -> dict:
        import open3d as o3d

        def triangles(rc, mesh) -> int:
            return rc.add_triangles(o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
                                    o3d.core.Tensor(np.ascontiguousarray(mesh.faces, dtype=np.uint32)))

        rc = o3d.t.geometry.RaycastingScene()
        # shadow rays meet what casts shadows; a second scene only when that differs from what is seen
        split = any(not (o.visible and o.casts_shadows) for o in scene.objects)
        shadow_rc = o3d.t.geometry.RaycastingScene() if split else rc
        prepared: list[tuple[int, PreparedMesh]] = []
        receives = []  # per entry: its points test shadow rays
        gid_to_entry = []

        def add(mesh, pm, object_id) -> None:
            gid = triangles(rc, mesh)
            while len(gid_to_entry) <= gid:
                gid_to_entry.append(-1)
            gid_to_entry[gid] = len(prepared)
            prepared.append((object_id, pm))

        for index, obj in enumerate(scene.objects):
            if split and obj.casts_shadows:
                triangles(shadow_rc, obj.mesh)
            if not obj.visible:
                continue
            add(obj.mesh, prepare_mesh(obj.mesh, need_tangents=obj.material.shading == "normal_map",
                                       mesh_normals=obj.normals == "mesh"), index)
            receives.append(obj.receives_shadows)
        bounds = scene.bounds()
        if scene.ground is not None:
            gmesh = scene.ground.mesh(bounds)
            add(gmesh, prepare_mesh(gmesh, flat=True), GROUND_ID)
            receives.append(True)
            if split:
                triangles(shadow_rc, gmesh)
        return {"o3d": o3d, "rc": rc, "shadow_rc": shadow_rc, "prepared": prepared,
                "diagonal": float(np.linalg.norm(bounds[1] - bounds[0])) or 1.0,
                "gid_to_entry": np.asarray(gid_to_entry, dtype=np.int64), "receives": np.asarray(receives, dtype=bool),
                "meshes": [o.mesh for o in scene.objects]}  # held, so that their ids stay theirs

    @staticmethod
    def _rays(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        return rays

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> dict:
        ans = self.rc.cast_rays(self.o3d.core.Tensor.from_numpy(self._rays(origins, directions)))
        return {k: ans[k].numpy() for k in ("t_hit", "geometry_ids", "primitive_ids", "primitive_uvs",
                                            "primitive_normals")}

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: float) -> np.ndarray:
        rays = self.o3d.core.Tensor.from_numpy(self._rays(origins, directions))
        return self.shadow_rc.test_occlusions(rays, tfar=tfar).numpy().view(bool)


def _background(scene: Scene, directions: np.ndarray, ddx=None, ddy=None) -> np.ndarray:
    """Radiance of rays that hit nothing; ``ddx``, ``ddy`` their direction differentials (or None)."""
    bg = scene.background
    if isinstance(bg, (EquirectMap, CubeMap)):
        return bg.lookup(directions, ddx, ddy)
    return np.broadcast_to(np.asarray(bg, dtype=np.float32), (len(directions), 3))


def _filtered_environment(env) -> bool:
    """Whether an environment map (or None, or a colour) reads direction differentials."""
    return isinstance(env, (EquirectMap, CubeMap)) and env.needs_footprints


def _needs_env_footprints(world: "_World") -> bool:
    """Whether the background or a mirror's environment map is mip-filtered (ray differentials needed)."""
    return _filtered_environment(world.scene.background) or any(
        m.mirror > 0 and _filtered_environment(m.environment) for _, _, m in world.entries)


@dataclass(kw_only=True, eq=False)
class _Hits:
    """Shaded hits of a batch of rays (rows of the batch where the ray hit), float32."""

    index: np.ndarray         # (k,) rows of the batch
    object_id: np.ndarray     # (k,)
    t: np.ndarray             # (k,)
    position: np.ndarray      # (k, 3)
    uv: np.ndarray            # (k, 2), NaN without UVs
    normal: np.ndarray        # (k, 3) smooth, viewer side
    shading: np.ndarray       # (k, 3) viewer side
    shadow: np.ndarray        # (k, L)
    ndl_geo: np.ndarray       # (k, L)
    ndl_shade: np.ndarray     # (k, L)
    backface: np.ndarray      # (k,) bool
    offset: np.ndarray        # (k,) distance of shadow and reflection ray origins off the hit face


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("kc,kc->k", a, b)


def _groups(entry: np.ndarray, n_entries: int):
    """(entry, rows) per geometry present; a whole-batch slice when only one is (no copies)."""
    counts = np.bincount(entry, minlength=n_entries)
    present = np.nonzero(counts)[0]
    if len(present) == 1:
        return [(int(present[0]), slice(None))]
    return [(int(e), np.nonzero(entry == e)[0]) for e in present]


def _shade(world: _World, origins, unit, *, bounce: bool, ddx=None, ddy=None,
           filter_override=None) -> tuple[np.ndarray, _Hits]:
    """Radiance (n, 3) float32 of a batch of rays with unit directions, and their hits' attributes."""
    scene = world.scene
    f32 = np.float32
    n = len(unit)
    cast = world.cast(origins, unit)
    t_hit = cast["t_hit"]
    hit = np.isfinite(t_hit)
    rows = np.nonzero(hit)[0]
    k = len(rows)
    n_lights = len(scene.lights)
    radiance = np.empty((n, 3), dtype=f32)
    if k < n:
        miss = ~hit
        radiance[miss] = _background(scene, unit[miss], None if ddx is None else ddx[miss],
                                     None if ddy is None else ddy[miss])
    h = _Hits(index=rows, object_id=np.empty(k, np.int32), t=t_hit[rows], position=np.empty((k, 3), f32),
              uv=np.full((k, 2), np.nan, f32), normal=np.empty((k, 3), f32), shading=np.empty((k, 3), f32),
              shadow=np.zeros((k, n_lights), bool), ndl_geo=np.empty((k, n_lights), f32),
              ndl_shade=np.empty((k, n_lights), f32), backface=np.zeros(k, bool), offset=np.empty(k, f32))
    if k == 0:
        return radiance, h
    d = unit[rows]
    entry = world.gid_to_entry[cast["geometry_ids"][rows]]
    prim = cast["primitive_ids"][rows].astype(np.int64)
    bary = cast["primitive_uvs"][rows]
    face_n = cast["primitive_normals"][rows]
    albedo = np.empty((k, 3), dtype=f32)
    params = np.empty((k, 5), dtype=f32)  # diffuse, specular, shininess, mirror, terminator fix
    mirror_env = np.full(k, -1, dtype=np.int64)
    env_maps = []
    # change of the mirror direction per pixel step, where a filtered environment map reads it
    refl_dx = refl_dy = None
    for e, sel in _groups(entry, len(world.entries)):
        object_id, pm, material = world.entries[e]
        s = surface_at(pm, prim[sel], bary[sel], face_n[sel])
        ns = shading_normals(pm, s, material)
        back = _dot(d[sel], s.face_normal) > 0
        flip = np.where(back, f32(-1.0), f32(1.0))[:, None]
        h.object_id[sel] = object_id
        h.position[sel] = s.position
        h.normal[sel] = s.normal * flip
        h.shading[sel] = ns * flip
        face_n[sel] = s.face_normal * flip
        h.backface[sel] = back
        h.offset[sel] = s.position_scale * f32(SHADOW_OFFSET_ULPS * np.finfo(np.float32).eps)
        duv_dx = duv_dy = None
        steps = None  # the neighbouring rays on the hit faces: texture footprints and mirror spread share them
        if s.uv is not None:
            h.uv[sel] = s.uv
            if ddx is not None and material.needs_footprints and filter_override is None:
                rs = rows[sel]
                steps = barycentric_steps(pm, s, origins[rs], ddx[rs], ddy[rs], unit[rs])
                duv_dx, duv_dy = uv_footprints(pm, s, origins[rs], ddx[rs], ddy[rs], unit[rs], steps=steps)
        albedo[sel] = material.albedo(s.uv, duv_dx, duv_dy, len(s.faces), filter_override)
        params[sel] = (material.diffuse, material.specular, material.shininess, material.mirror,
                       float(material.terminator_fix))
        if material.mirror > 0 and material.environment is not None:
            env_maps.append(material.environment)
            mirror_env[sel] = len(env_maps) - 1
        # the mirror's reflections read a filtered map either from its own environment or, for a traced
        # bounce that escapes, from the background: both need the spread of the reflected directions
        reads = material.environment if material.environment is not None else scene.background
        if bounce and material.mirror > 0 and _filtered_environment(reads):
            if ddx is not None:
                if refl_dx is None:
                    refl_dx, refl_dy = np.zeros((k, 3)), np.zeros((k, 3))
                rs = rows[sel]
                refl_dx[sel], refl_dy[sel] = reflection_differentials(pm, s, material, h.shading[sel], flip,
                                                                      origins[rs], ddx[rs], ddy[rs], unit[rs],
                                                                      steps=steps)
    offset_origin = h.position + h.offset[:, None] * face_n
    receives = world.receives[entry]
    local = albedo * f32(scene.ambient)
    any_specular = bool((params[:, 1] > 0).any())
    fix = np.nonzero(params[:, 4] > 0)[0]
    ng_dot_ns = _dot(h.normal[fix], h.shading[fix]) if len(fix) else None
    for li, light in enumerate(scene.lights):
        L, scale = light.towards(h.position)
        L = L.astype(f32, copy=False)
        h.ndl_geo[:, li] = _dot(h.normal, L)
        ndl = _dot(h.shading, L)
        h.ndl_shade[:, li] = ndl
        lit = ndl > 0
        if light.cast_shadows:
            test = np.nonzero(lit & receives)[0]
            if len(test):
                origin = offset_origin[test]
                h.shadow[test, li] = world.occluded(origin, *light.shadow_rays(origin))
        vis = lit & ~h.shadow[:, li]
        term = params[:, 0:1] * albedo * np.maximum(ndl, f32(0.0))[:, None]
        if any_specular:
            half = L - d
            half /= np.maximum(np.sqrt(_dot(half, half)), f32(1e-12))[:, None]
            ndh = np.maximum(_dot(h.shading, half), f32(0.0))
            term += (params[:, 1] * ndh ** params[:, 2])[:, None]
        weight = np.where(vis, np.asarray(scale, f32), f32(0.0))
        if len(fix):  # Chiang, Li & Burley 2019, with g clamped to [0, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                g = h.ndl_geo[fix, li] / (ndl[fix] * ng_dot_ns)
            g = np.clip(np.nan_to_num(g, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
            weight[fix] *= -g ** 3 + g ** 2 + g
        local += weight[:, None] * np.asarray(light.color, f32) * term
    mirror = params[:, 3]
    if bounce and (mirror > 0).any():
        m = np.nonzero(mirror > 0)[0]
        dm = d[m]
        ns = h.shading[m]
        r = dm - 2.0 * _dot(dm, ns)[:, None] * ns
        r /= np.sqrt(_dot(r, r))[:, None]
        reflected = np.empty((len(m), 3), dtype=f32)
        env = mirror_env[m]
        for ei, em in enumerate(env_maps):
            sel = env == ei
            if refl_dx is not None and _filtered_environment(em):
                reflected[sel] = em.lookup(r[sel], refl_dx[m[sel]], refl_dy[m[sel]])
            else:
                reflected[sel] = em.lookup(r[sel])
        traced = env < 0
        if traced.any():
            # the bounce's escaping rays look the background up over the reflections' footprint; the
            # surfaces it hits are read bilinearly (their footprint after a bounce is not tracked)
            tm = m[traced]
            rdx, rdy = (None, None) if refl_dx is None else (refl_dx[tm], refl_dy[tm])
            reflected[traced], _ = _shade(world, offset_origin[tm], r[traced], bounce=False, ddx=rdx, ddy=rdy,
                                          filter_override="bilinear")
        local[m] = local[m] * (1.0 - mirror[m, None]) + reflected * mirror[m, None]
    radiance[rows] = local
    return radiance, h


def _check_view(world: _World, scene: Scene, viewpoint: str = "camera eye") -> None:
    """Raise when the eye is inside an object (26 rays from the eye all meet back faces of it)."""
    g = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)],
                 dtype=np.float64)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    eye = np.broadcast_to(np.asarray(scene.camera.eye), g.shape)
    cast = world.cast(eye, g)
    hit = np.isfinite(cast["t_hit"])
    if hit.sum() < 0.9 * len(g):
        return
    entry = world.gid_to_entry[cast["geometry_ids"][hit].astype(np.int64)]
    back = np.einsum("kc,kc->k", g[hit], cast["primitive_normals"][hit]) > 0
    for e in np.unique(entry):
        object_id = world.entries[e][0]
        if object_id >= 0 and np.sum(back & (entry == e)) >= 0.9 * len(g):
            name = scene.objects[object_id].name
            raise InputError(f"the {viewpoint} {tuple(round(c, 4) for c in scene.camera.eye)} is inside object "
                             f"{name!r}: move it outside (e.g. with frame_object) or flip the mesh's faces")


def check_supersample(supersample, *, name: str = "supersample") -> int:
    """``supersample`` as an int: a whole number of samples per pixel side in 1..64, else `InputError`."""
    # a string or a bool would pass (or crash) int(): a job file's "4" or true is not a sample count
    if (isinstance(supersample, bool) or not isinstance(supersample, (int, float, np.integer, np.floating))
            or not np.isfinite(supersample) or int(supersample) != supersample or not 1 <= int(supersample) <= 64):
        raise InputError(f"{name} must be a whole number in 1..64 (samples per pixel side), got {supersample!r}")
    return int(supersample)


def render(scene: Scene, *, supersample: int = 1, progress: ProgressCallback | None = None,
           require_hit: bool = True, viewpoint: str = "camera eye", refine_outlines: bool = False,
           cache: GeometryCache | None = None) -> RenderResult:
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
    t0 = time.perf_counter()
    world = _World(scene, cache)
    _check_view(world, scene, viewpoint)
    t_build = time.perf_counter() - t0
    cam = scene.camera
    H, W, L = cam.height, cam.width, len(scene.lights)
    f32 = np.float32
    out = {
        "image": np.zeros((H, W, 3), f32), "object_id": np.full((H, W), BACKGROUND_ID, np.int32),
        "depth": np.full((H, W), np.inf, f32), "position": np.full((H, W, 3), np.nan, f32),
        "uv": np.full((H, W, 2), np.nan, f32), "geometric_normal": np.full((H, W, 3), np.nan, f32),
        "shading_normal": np.full((H, W, 3), np.nan, f32), "view_dir": np.zeros((H, W, 3), f32),
        "shadow": np.zeros((H, W, L), bool), "n_dot_l_geometric": np.full((H, W, L), np.nan, f32),
        "n_dot_l_shading": np.full((H, W, L), np.nan, f32),
    }
    _, right, up = cam.frame()
    step = cam.pixel_size
    band = max(1, _RAYS_PER_BAND // (W * ss * ss))
    eye = np.asarray(cam.eye)
    footprints = any(m.needs_footprints for _, _, m in world.entries) or _needs_env_footprints(world)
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

    for r0 in range(0, H, band):
        r1 = min(H, r0 + band)
        rows, cols = np.meshgrid(np.arange(r0, r1) + 0.5, np.arange(W) + 0.5, indexing="ij")
        unit, ddx, ddy = rays(rows, cols)
        origins = np.broadcast_to(eye.astype(f32), unit.shape)
        radiance, hits = _shade(world, origins, unit, bounce=True, ddx=ddx, ddy=ddy)
        if ss > 1:
            offsets = (np.arange(ss) + 0.5) / ss - 0.5
            acc = np.zeros((len(unit), 3), np.float64)
            for oy in offsets:
                for ox in offsets:  # ss^2 passes over the whole band, each vectorised
                    sub, sdx, sdy = rays(rows + oy, cols + ox)
                    acc += _shade(world, origins, sub, bounce=True, ddx=sdx, ddy=sdy)[0]
            radiance = (acc / (ss * ss)).astype(f32)
        band_px = slice(r0 * W, r1 * W)
        flat["image"][band_px] = radiance
        flat["view_dir"][band_px] = -unit
        idx = hits.index + r0 * W
        flat["object_id"][idx] = hits.object_id
        flat["depth"][idx] = hits.t
        flat["position"][idx] = hits.position
        flat["uv"][idx] = hits.uv
        flat["geometric_normal"][idx] = hits.normal
        flat["shading_normal"][idx] = hits.shading
        vd = eye.astype(f32) - hits.position
        flat["view_dir"][idx] = vd / np.sqrt(np.einsum("kc,kc->k", vd, vd))[:, None]
        flat["shadow"][idx] = hits.shadow
        flat["n_dot_l_geometric"][idx] = hits.ndl_geo
        flat["n_dot_l_shading"][idx] = hits.ndl_shade
        obj = hits.object_id >= 0
        n_hits += int(obj.sum())
        n_back += int((hits.backface & obj).sum())
        report(progress, r1, H, "rows")
    coverage = out["object_id"] != BACKGROUND_ID
    # a camera that sees only an environment map is a background preview, not a mistake
    if require_hit and not coverage.any() and not isinstance(scene.background, (EquirectMap, CubeMap)):
        raise InputError(f"the camera sees nothing (eye {cam.eye}, target {cam.target}, fov {cam.fov}): "
                         "aim it at the objects, e.g. with frame_object(mesh)")
    refined, refined_info = {}, {}
    if refine_outlines:
        t_refine = time.perf_counter()
        # cast shadows' outlines lie on the ground; the relief's own self-shadow outlines (most of the
        # shadow crossings on a bumpy object) are not measured as outlines, and are left out
        (refined["object_crossings"],), n_obj = _crossings(
            (out["object_id"] >= 0,), lambda r, c: (_sees_object(world, rays, r, c),))
        (refined["shadow_crossings"],), n_shadow = _crossings(
            (out["shadow"],), lambda r, c: (_probe(world, rays, r, c)[1],), where=out["object_id"] == GROUND_ID)
        count = n_obj + n_shadow
        refined_info = {"outline_crossings": count,
                        "seconds_outlines": round(time.perf_counter() - t_refine, 4)}
    info = {"width": W, "height": H, "supersample": ss, "lights": L, "objects": len(scene.objects),
            "triangles": int(sum(o.mesh.n_faces for o in scene.objects)), "object_pixels": n_hits,
            "backface_pixels": n_back, "shadow_offset_ulps": SHADOW_OFFSET_ULPS,
            "seconds_build": round(t_build, 4), "seconds": round(time.perf_counter() - t0, 4), **refined_info}
    return RenderResult(coverage=coverage, info=info, **out, **refined)


# an outline crossing is found in rounds of this many samples along its segment (or its bracket of the
# round before): three rounds locate it to 1/1331 of a pixel with 30 rays, in three ray casts for every
# crossing at once (a bisection took ten, each a call with its own fixed cost)
_CROSSING_SAMPLES = 10
_CROSSING_ROUNDS = 3


def _probe(world: _World, rays, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What the rays through sub-pixel points (``rows``, ``cols``: pixel units, 0 at the image's top-left
    corner) see: (sees an object (k,), in each light's shadow (k, L))."""
    unit = rays(rows[:, None], cols[:, None])[0]
    eye = np.asarray(world.scene.camera.eye, dtype=np.float32)
    _, hits = _shade(world, np.broadcast_to(eye, unit.shape), unit, bounce=False)
    obj = np.zeros(len(unit), bool)
    shadow = np.zeros((len(unit), len(world.scene.lights)), bool)
    obj[hits.index] = hits.object_id >= 0
    shadow[hits.index] = hits.shadow
    return obj, shadow


def _sees_object(world: _World, rays, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Whether the rays through sub-pixel points (see `_probe`) hit an object (not the ground), cast only."""
    unit = rays(rows[:, None], cols[:, None])[0]
    eye = np.asarray(world.scene.camera.eye, dtype=np.float32)
    cast = world.cast(np.broadcast_to(eye, unit.shape), unit)
    hit = np.isfinite(cast["t_hit"])
    seen = np.zeros(len(unit), bool)
    entry = world.gid_to_entry[cast["geometry_ids"][hit].astype(np.int64)]
    ids = np.array([oid for oid, _, _ in world.entries], dtype=np.int64)
    seen[hit] = ids[entry] >= 0
    return seen


def _crossings(masks: tuple[np.ndarray, ...], probe, *, where: np.ndarray | None = None) -> tuple[tuple, int]:
    """Where the outlines of ``masks`` cross between neighbouring pixel centres, all masks at once.

    Parameters
    ----------
    masks : tuple of ndarray
        Masks at pixel centres, each (H, W) or (H, W, L).
    probe : callable
        ``probe(rows, cols)`` evaluates every mask at sub-pixel points: a tuple
        of one array per mask, (k,) or (k, L).
    where : ndarray of shape (H, W), bool, optional
        Only crossings between two pixels both in ``where`` (the rest stay NaN).

    Returns
    -------
    tables : tuple
        Per mask, its along-row and along-column crossing tables (see
        ``RenderResult.object_crossings``), layered like the mask.
    count : int
        Crossings located.

    Notes
    -----
    Each round samples every crossing's bracket at ``_CROSSING_SAMPLES``
    points in one probe and keeps the sub-interval where the mask changes
    first; the result is the middle of the last bracket. Thin features that
    change twice inside one segment keep the first change.
    """
    f32 = np.float32
    # every crossing: (mask index, axis, row, col, layer, value at the first centre)
    found = []
    tables: list[list[np.ndarray]] = []
    for k, mask in enumerate(masks):
        m = mask if mask.ndim == 3 else mask[..., None]
        pair = []
        for axis in (1, 0):  # along a row (between columns c, c+1), then along a column
            a = m[:, :-1] if axis == 1 else m[:-1, :]
            b = m[:, 1:] if axis == 1 else m[1:, :]
            pair.append(np.full(a.shape, np.nan, f32))
            change = a != b
            if where is not None:
                wa = where[:, :-1] if axis == 1 else where[:-1, :]
                wb = where[:, 1:] if axis == 1 else where[1:, :]
                change &= (wa & wb)[..., None]
            r, c, layer = np.nonzero(change)
            found.append((k, axis, r, c, layer, a[r, c, layer]))
        tables.append(pair)
    total = sum(len(f[2]) for f in found)
    if total:
        lo = [np.zeros(len(f[2])) for f in found]
        width = 1.0
        for _ in range(_CROSSING_ROUNDS):
            t = (np.arange(1, _CROSSING_SAMPLES + 1) / (_CROSSING_SAMPLES + 1))  # interior samples of a bracket
            step = width / (_CROSSING_SAMPLES + 1)
            rows, cols = [], []
            for (_, axis, r, c, _, _), start in zip(found, lo):
                offset = start[:, None] + width * t[None, :]
                along = (offset if axis == 0 else 0.0, offset if axis == 1 else 0.0)
                rows.append(np.broadcast_to(r[:, None] + 0.5 + along[0], offset.shape).ravel())
                cols.append(np.broadcast_to(c[:, None] + 0.5 + along[1], offset.shape).ravel())
            seen = probe(np.concatenate(rows), np.concatenate(cols))
            at = 0
            for i, (k, axis, r, c, layer, first) in enumerate(found):
                n = len(r) * _CROSSING_SAMPLES
                values = np.asarray(seen[k])[at:at + n]
                at += n
                if values.ndim == 2:  # one column per light: each crossing reads its own
                    values = values.reshape(len(r), _CROSSING_SAMPLES, values.shape[1])[np.arange(len(r)), :, layer]
                else:
                    values = values.reshape(len(r), _CROSSING_SAMPLES)
                changed = values != first[:, None]
                # the bracket ends at the first sample past the change (the segment's end when none is)
                j = np.where(changed.any(axis=1), changed.argmax(axis=1), _CROSSING_SAMPLES)
                lo[i] = lo[i] + j * step
            width = step
        for (k, axis, r, c, layer, _), start in zip(found, lo):
            tables[k][0 if axis == 1 else 1][r, c, layer] = start + 0.5 * width
    out = tuple((pair[0], pair[1]) if masks[k].ndim == 3 else (pair[0][..., 0], pair[1][..., 0])
                for k, pair in enumerate(tables))
    return out, total
