"""Surface records: what a batch of ray hits is, built once per batch by the geometry code.

For each mesh (and so each material) a batch of rays meets, :func:`find_hits`
interpolates the hits (``_shading.surface_at``), lets the material's technique
say where the ray really meets the surface (``Technique.resolve``; a discarded
hit's ray goes on from behind the face), makes the shading normal
(``Technique.shade_normal``), turns every normal to the viewer's side (surfaces
are two-sided: a ray that meets a face's back sees it flipped), finds the
texture footprints from the ray differentials and reads the albedo. The result
is one frozen :class:`SurfaceRecord` per mesh and a :class:`HitBatch` that
gathers them over the batch for the integrator.

Shadow and reflection rays start at P + eps n_f (the face normal on the viewer's
side), with eps a bound on the float32 rounding of the hit point P (as pbrt-v4
offsets its spawned rays): ``SHADOW_OFFSET_ULPS`` float32 units in the last place
of max_i max|p_i| over the hit triangle's corners p_i (its largest coordinate: Embree's
test of the spawned ray reads every corner).
That is far enough for Embree never to find the ray's own triangle again (no
acne), and close enough that shadows start where the geometry says: a fixed
offset of 1e-4 of the scene diagonal missed ~6% of the self-shadow of a plane
rippled by a 0.01-high sine lit at 10 degrees, and let light ~1.5 degrees past
the terminator of a finely tessellated cylinder (a ray from r + eps clears a
cylinder of radius r up to acos(r / (r + eps)) past it). A ray whose hit a
technique discards goes on from P - eps n_f, behind the face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._shading import PreparedMesh, Surface, barycentric_steps, surface_at, uv_footprints
from ._techniques import Technique
from ._world import Entry, World

__all__ = ["Rays", "SurfaceRecord", "HitBatch", "find_hits", "SHADOW_OFFSET_ULPS", "MAX_CONTINUATIONS"]

# shadow and reflection rays start this many float32 ulps of the hit point's magnitude off its face (see above)
SHADOW_OFFSET_ULPS = 64
# how many times a ray whose hit a technique discarded goes on (each time one more ray cast)
MAX_CONTINUATIONS = 8


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("kc,kc->k", a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class Rays:
    """A batch of n rays: origins (n, 3), unit float32 directions (n, 3) and their differentials per pixel step."""

    origins: np.ndarray
    directions: np.ndarray
    ddx: np.ndarray | None = None
    ddy: np.ndarray | None = None


@dataclass(frozen=True, kw_only=True, eq=False)
class SurfaceRecord:
    """k hits of a batch of rays on one mesh, with one technique: arrays of k rows, float32 unless noted.

    Normals are unit and on the viewer's side; ``surface`` keeps the hits on
    the mesh's outward side, as techniques read them.

    Attributes
    ----------
    technique : Technique
        How these hits shade.
    object_id : int
        Index into ``scene.objects``, or ``GROUND_ID``.
    mesh : PreparedMesh
    surface : Surface
        The interpolated hits after ``Technique.resolve`` (mesh side).
    rays : Rays
        The batch of rays; ``ray`` (k,) int64 are the rows of these hits' rays in it.
    t : (k,)
        Distance from the ray's origin to the hit.
    direction : (k, 3)
        Unit ray directions (towards the surface).
    flip : (k, 1)
        +1, or -1 where the ray meets the face's back: mesh side to viewer side.
    position, normal, shading_normal, face_normal : (k, 3)
        Hit point; interpolated smooth normal; shading normal; face normal.
    uv : (k, 2) or None
        Texture coordinates (None: the mesh has none).
    spawn_offset : (k,)
        How far off the face spawned rays start (see the module notes).
    duv_dx, duv_dy : (k, 2) float64 or None
        Texture footprint per pixel step, where the technique filters textures over one.
    steps : list or None
        The neighbouring rays on the hit faces (``_shading.barycentric_steps``) where footprints were found.
    albedo : (k, 3)
        Base colour after the layers, filtered over the footprint.
    receives_shadows : bool
        Its points test shadow rays.
    """

    technique: Technique
    object_id: int
    mesh: PreparedMesh
    surface: Surface
    rays: Rays
    ray: np.ndarray
    t: np.ndarray
    direction: np.ndarray
    flip: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    shading_normal: np.ndarray
    face_normal: np.ndarray
    uv: np.ndarray | None
    spawn_offset: np.ndarray
    duv_dx: np.ndarray | None
    duv_dy: np.ndarray | None
    steps: list | None
    albedo: np.ndarray
    receives_shadows: bool

    @property
    def backface(self) -> np.ndarray:
        """(k,) bool: the ray meets the face's back."""
        return self.flip[:, 0] < 0

    @property
    def origin(self) -> np.ndarray:
        """(k, 3) the rays' origins."""
        return self.rays.origins[self.ray]

    @property
    def ray_differentials(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(ddx, ddy) of the rays' directions per pixel step, each (k, 3), or None."""
        if self.rays.ddx is None:
            return None
        return self.rays.ddx[self.ray], self.rays.ddy[self.ray]


@dataclass(frozen=True, kw_only=True, eq=False)
class HitBatch:
    """The hits of a batch of rays, in ray order: the records' arrays gathered over all k hits.

    ``records`` pairs each record with its rows in these arrays (a slice when
    one record holds every hit). Arrays as in :class:`SurfaceRecord`; ``uv`` is
    NaN where a mesh has none, ``spawn_origin`` the start of shadow and
    reflection rays, ``receives`` (k,) bool where shadow rays are tested.
    """

    index: np.ndarray  # (k,) rows of the rays that hit
    records: tuple[tuple[slice | np.ndarray, SurfaceRecord], ...]
    object_id: np.ndarray
    t: np.ndarray
    direction: np.ndarray
    position: np.ndarray
    uv: np.ndarray
    normal: np.ndarray
    shading: np.ndarray
    backface: np.ndarray
    spawn_origin: np.ndarray
    receives: np.ndarray
    albedo: np.ndarray


def _groups(entry: np.ndarray, n_entries: int):
    """(entry, rows) per geometry present; a whole-batch slice when only one is (no copies)."""
    counts = np.bincount(entry, minlength=n_entries)
    present = np.nonzero(counts)[0]
    if len(present) == 1:
        return [(int(present[0]), slice(None))]
    return [(int(e), np.nonzero(entry == e)[0]) for e in present]


def _spawn_offset(s: Surface) -> np.ndarray:
    return s.position_scale * np.float32(SHADOW_OFFSET_ULPS * np.finfo(np.float32).eps)


def _subset(s: Surface, keep: np.ndarray) -> Surface:
    """The hits of ``s`` where ``keep``."""
    return Surface(
        faces=s.faces[keep],
        weights=s.weights[keep],
        position=s.position[keep],
        normal=s.normal[keep],
        normal_raw=s.normal_raw[keep],
        face_normal=s.face_normal[keep],
        uv=None if s.uv is None else s.uv[keep],
        position_scale=s.position_scale[keep],
    )


def _record(
    entry: Entry, s: Surface, rays: Rays, ray: np.ndarray, t: np.ndarray, filter_override: str | None
) -> SurfaceRecord:
    """The record of hits ``s`` of the rays ``ray`` (rows of ``rays``) on ``entry``'s mesh."""
    f32 = np.float32
    technique, pm = entry.technique, entry.mesh
    d = rays.directions[ray]
    ns = technique.shade_normal(pm, s)
    flip = np.where(_dot(d, s.face_normal) > 0, f32(-1.0), f32(1.0))[:, None]
    duv_dx = duv_dy = steps = None  # the neighbouring rays on the hit faces: footprints and mirror spread share them
    if s.uv is not None and rays.ddx is not None and technique.needs_footprints and filter_override is None:
        o, dx, dy = rays.origins[ray], rays.ddx[ray], rays.ddy[ray]
        steps = barycentric_steps(pm, s, o, dx, dy, d)
        duv_dx, duv_dy = uv_footprints(pm, s, o, dx, dy, d, steps=steps)
    return SurfaceRecord(
        technique=technique,
        object_id=entry.object_id,
        mesh=pm,
        surface=s,
        rays=rays,
        ray=ray,
        t=t,
        direction=d,
        flip=flip,
        position=s.position,
        normal=s.normal * flip,
        shading_normal=ns * flip,
        face_normal=s.face_normal * flip,
        uv=s.uv,
        spawn_offset=_spawn_offset(s),
        duv_dx=duv_dx,
        duv_dy=duv_dy,
        steps=steps,
        albedo=technique.albedo(s, duv_dx, duv_dy, filter_override),
        receives_shadows=entry.receives_shadows,
    )


def _round(
    world: World, rays: Rays, ray: np.ndarray, origins: np.ndarray, t0: np.ndarray | None, filter_override: str | None
):
    """Cast the rays ``ray`` (rows of ``rays``) from ``origins``, ``t0`` (float32) along them already (None: 0).

    Returns the records (each with its rows among this round's hits), the rows
    of this round's hits, and the rays to go on: a list of (rows of ``rays``,
    origins, distance so far) per mesh that discarded hits.
    """
    cast = world.cast(origins, rays.directions if t0 is None else rays.directions[ray])
    t_hit = cast["t_hit"]
    rows = np.nonzero(np.isfinite(t_hit))[0]
    records, going_on = [], []
    if not len(rows):
        return records, rows, going_on
    entry = world.gid_to_entry[cast["geometry_ids"][rows]]
    prim = cast["primitive_ids"][rows].astype(np.int64)
    bary = cast["primitive_uvs"][rows]
    face_n = cast["primitive_normals"][rows]
    t = t_hit[rows] if t0 is None else t0[rows] + t_hit[rows]
    for e, sel in _groups(entry, len(world.entries)):
        ent = world.entries[e]
        s = surface_at(ent.mesh, prim[sel], bary[sel], face_n[sel])
        hit_rays, hit_t = ray[rows[sel]], t[sel]
        if ent.technique.moves_hits:
            resolved, keep = ent.technique.resolve(ent.mesh, s, rays.directions[hit_rays])
            if keep is not None and not keep.all():
                gone = ~keep
                behind = np.where(_dot(rays.directions[hit_rays[gone]], s.face_normal[gone]) > 0, 1.0, -1.0)
                start = s.position[gone] + (_spawn_offset(s)[gone] * behind)[:, None] * s.face_normal[gone]
                going_on.append((hit_rays[gone], start.astype(np.float32), hit_t[gone]))
                # the rows among this round's hits no longer hold: find_hits gathers these records by ray
                resolved, hit_rays, hit_t = _subset(resolved, keep), hit_rays[keep], hit_t[keep]
            s = resolved
        if len(hit_rays):
            records.append((sel, _record(ent, s, rays, hit_rays, hit_t, filter_override)))
    return records, rows, going_on


def find_hits(world: World, rays: Rays, *, filter_override: str | None = None) -> HitBatch:
    """The surface records of a batch of rays, gathered (see the module notes).

    ``filter_override`` reads every texture with that filter and no footprint
    (a mirror bounce's surfaces). A ray whose hits are still discarded after
    ``MAX_CONTINUATIONS`` continuations counts as a miss (it sees the background).
    """
    n = len(rays.directions)
    records, rows, going_on = _round(world, rays, np.arange(n), rays.origins, None, filter_override)
    if going_on:  # a technique discarded hits: those rays go on, and the hits are gathered by ray
        parts = [record for _, record in records]
        for _ in range(MAX_CONTINUATIONS):
            if not going_on:
                break
            ray, origins, t0 = (np.concatenate(column) for column in zip(*going_on))
            more, _, going_on = _round(world, rays, ray, origins, t0, filter_override)
            parts.extend(record for _, record in more)
        rows = np.sort(np.concatenate([r.ray for r in parts])) if parts else np.zeros(0, np.int64)
        records = [(np.searchsorted(rows, r.ray), r) for r in parts]
    return _gather(rows, records)


def _gather(index: np.ndarray, records: list) -> HitBatch:
    """The records' arrays over all ``len(index)`` hits (the record's own arrays when it is the only one)."""
    f32 = np.float32
    k = len(index)
    if len(records) == 1 and isinstance(records[0][0], slice):
        r = records[0][1]
        uv = r.uv if r.uv is not None else np.full((k, 2), np.nan, f32)
        return HitBatch(
            index=index,
            records=tuple(records),
            object_id=np.full(k, r.object_id, np.int32),
            t=r.t,
            direction=r.direction,
            position=r.position,
            uv=uv,
            normal=r.normal,
            shading=r.shading_normal,
            backface=r.backface,
            spawn_origin=r.position + r.spawn_offset[:, None] * r.face_normal,
            receives=np.full(k, r.receives_shadows),
            albedo=r.albedo,
        )
    out = {name: np.empty((k, 3), f32) for name in ("direction", "position", "normal", "shading", "albedo")}
    out.update(
        uv=np.full((k, 2), np.nan, f32),
        object_id=np.empty(k, np.int32),
        t=np.empty(k, f32),
        backface=np.zeros(k, bool),
        receives=np.zeros(k, bool),
        offset=np.empty(k, f32),
        face_normal=np.empty((k, 3), f32),
    )
    for sel, r in records:
        out["object_id"][sel] = r.object_id
        out["t"][sel] = r.t
        out["direction"][sel] = r.direction
        out["position"][sel] = r.position
        out["normal"][sel] = r.normal
        out["shading"][sel] = r.shading_normal
        out["face_normal"][sel] = r.face_normal
        out["backface"][sel] = r.backface
        out["offset"][sel] = r.spawn_offset
        out["albedo"][sel] = r.albedo
        out["receives"][sel] = r.receives_shadows
        if r.uv is not None:
            out["uv"][sel] = r.uv
    offset, face_normal = out.pop("offset"), out.pop("face_normal")
    return HitBatch(
        index=index, records=tuple(records), spawn_origin=out["position"] + offset[:, None] * face_normal, **out
    )
