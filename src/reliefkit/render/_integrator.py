"""The integrator: radiance of a batch of rays from their surface records, lights, shadows and one mirror bounce.

Local model (linear radiance), per light l with unit direction L, visibility
V (shadow ray, and the technique's own self-shadow), intensity I and colour c:
``(1 - mirror) [ambient A + sum_l V I c T f_l] + mirror R`` where f_l is the
technique's reflected radiance factor (``Technique.eval``: for
:class:`~reliefkit.render._bsdf.BlinnPhong`, ``diffuse A max(0, N.L) +
specular max(0, N.H)^shininess``), dropped where N.L <= 0 for the shading
normal N; T is 1, or where the technique asks for it, Chiang, Li & Burley's
(2019) shadow-terminator term G = -g^3 + g^2 + g with
g = min(1, (N_g.L) / ((N.L) (N_g.N))) and the smooth normal N_g. R is the
radiance along the mirror direction: one traced bounce, shaded without a
further bounce, or the technique's environment map, mip-filtered by default
over the spread of the reflected directions across the pixel (finite
differences of the reflection through the shading normal at the neighbouring
rays' hits, see ``_shading.reflection_differentials`` and ``_envmap``).

Shadow rays are cast once per light for every hit that is lit (N.L > 0) and
receives shadows, into the geometry each technique names
(``Technique.shadow_geometry``; one ray cast per distinct name).

:func:`shade` also fills the per-hit buffers (AOVs) of
:class:`~reliefkit.render.RenderResult`: shadow flags and both cosines per
light; :func:`write_buffers` copies a band's buffers into the image-sized ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._bsdf import mirror_directions
from ._shading import reflection_differentials
from ._surface import HitBatch, Rays, find_hits
from ._world import World, filtered_environment

__all__ = ["Shaded", "shade", "write_buffers"]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("kc,kc->k", a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class Shaded:
    """A shaded batch of n rays with k hits: radiance (n, 3) float32, the hits, and per light l (k, L) buffers."""

    radiance: np.ndarray
    hits: HitBatch
    shadow: np.ndarray  # (k, L) bool, the light is blocked
    n_dot_l_geometric: np.ndarray  # (k, L) float32, smooth normal . L
    n_dot_l_shading: np.ndarray  # (k, L) float32, shading normal . L


def shade(world: World, rays: Rays, *, bounce: bool, filter_override: str | None = None) -> Shaded:
    """Radiance of a batch of rays and their hits' buffers.

    Parameters
    ----------
    world : World
    rays : Rays
        Unit directions; with differentials where textures or environment maps are filtered.
    bounce : bool
        Trace (or look up) the mirror term; a bounce's own rays do not bounce again.
    filter_override : str, optional
        Read every texture with this filter and no footprint (the surfaces a bounce meets).
    """
    f32 = np.float32
    n = len(rays.directions)
    hits = find_hits(world, rays, filter_override=filter_override)
    k, n_lights = len(hits.index), len(world.scene.lights)
    radiance = np.empty((n, 3), dtype=f32)
    if k < n:
        miss = np.ones(n, dtype=bool)
        miss[hits.index] = False
        radiance[miss] = world.background(
            rays.directions[miss],
            None if rays.ddx is None else rays.ddx[miss],
            None if rays.ddy is None else rays.ddy[miss],
        )
    shaded = Shaded(
        radiance=radiance,
        hits=hits,
        shadow=np.zeros((k, n_lights), bool),
        n_dot_l_geometric=np.empty((k, n_lights), f32),
        n_dot_l_shading=np.empty((k, n_lights), f32),
    )
    if k:
        local = _direct(world, shaded)
        if bounce:
            _mirror(world, hits, local)
        radiance[hits.index] = local
    return shaded


def _direct(world: World, shaded: Shaded) -> np.ndarray:
    """Ambient plus every light's reflected radiance at the hits, (k, 3) float32; fills the light buffers."""
    f32 = np.float32
    hits = shaded.hits
    k = len(hits.index)
    local = hits.albedo * f32(world.scene.ambient)
    fix_mask = np.zeros(k, dtype=bool)
    for sel, record in hits.records:
        if record.technique.terminator_fix:
            fix_mask[sel] = True
    fix = np.nonzero(fix_mask)[0]
    ng_dot_ns = _dot(hits.normal[fix], hits.shading[fix]) if len(fix) else None
    for li, light in enumerate(world.scene.lights):
        L, scale = light.towards(hits.position)
        L = L.astype(f32, copy=False)
        shaded.n_dot_l_geometric[:, li] = _dot(hits.normal, L)
        ndl = _dot(hits.shading, L)
        shaded.n_dot_l_shading[:, li] = ndl
        lit = ndl > 0
        if light.cast_shadows:
            _shadows(world, hits, light, L, lit, shaded.shadow[:, li])
        vis = lit & ~shaded.shadow[:, li]
        term = _eval(hits, L, ndl)
        weight = np.where(vis, np.asarray(scale, f32), f32(0.0))
        if len(fix):  # Chiang, Li & Burley 2019, with g clamped to [0, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                g = shaded.n_dot_l_geometric[fix, li] / (ndl[fix] * ng_dot_ns)
            g = np.clip(np.nan_to_num(g, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
            weight[fix] *= -(g**3) + g**2 + g
        local += weight[:, None] * np.asarray(light.color, f32) * term
    return local


def _eval(hits: HitBatch, L: np.ndarray, ndl: np.ndarray) -> np.ndarray:
    """Each record's reflected radiance factor of one light, over the batch (k, 3) float32."""
    if len(hits.records) == 1 and isinstance(hits.records[0][0], slice):
        record = hits.records[0][1]
        return record.technique.eval(record, L, ndl)
    term = np.empty((len(hits.index), 3), dtype=np.float32)
    for sel, record in hits.records:
        term[sel] = record.technique.eval(record, L[sel], ndl[sel])
    return term


def _shadows(world: World, hits: HitBatch, light, L: np.ndarray, lit: np.ndarray, blocked: np.ndarray) -> None:
    """Set ``blocked`` (k,) where ``light`` is blocked: shadow rays from the lit hits that receive shadows,
    into each technique's shadow geometry, and the techniques' own self-shadows."""
    test = lit & hits.receives
    rows = np.nonzero(test)[0]
    if not len(rows):
        return
    geometries = [record.technique.shadow_geometry for _, record in hits.records]
    if len(set(geometries)) == 1:
        per_geometry = [(geometries[0], rows)]
    else:  # one ray cast per geometry that the techniques of this batch name
        which = np.empty(len(hits.index), dtype=object)
        for (sel, _), g in zip(hits.records, geometries):
            which[sel] = g
        per_geometry = [(g, rows[which[rows] == g]) for g in dict.fromkeys(geometries) if g is not None]
    for geometry, r in per_geometry:
        if geometry is not None and len(r):
            origin = hits.spawn_origin[r]
            blocked[r] = world.occluded(origin, *light.shadow_rays(origin), geometry=geometry)
    for sel, record in hits.records:
        if record.technique.self_shadowing:
            own = record.technique.self_shadow(record, L[sel])
            if own is not None:
                blocked[sel] |= own & test[sel]


def _mirror(world: World, hits: HitBatch, local: np.ndarray) -> None:
    """Mix, in place, each mirror hit's ``local`` radiance with the radiance from its mirror direction."""
    f32 = np.float32
    k = len(hits.index)
    mirror = np.zeros(k, dtype=f32)
    mirror_env = np.full(k, -1, dtype=np.int64)
    env_maps = []
    # change of the mirror direction per pixel step, where a filtered environment map reads it
    refl_dx = refl_dy = None
    for sel, record in hits.records:
        technique = record.technique
        if technique.bsdf.mirror <= 0:
            continue
        mirror[sel] = technique.bsdf.mirror
        if technique.environment is not None:
            env_maps.append(technique.environment)
            mirror_env[sel] = len(env_maps) - 1
        # the reflections read a filtered map either from the technique's environment or, for a traced
        # bounce that escapes, from the background: both need the spread of the reflected directions
        reads = technique.environment if technique.environment is not None else world.scene.background
        differentials = record.ray_differentials
        if filtered_environment(reads) and differentials is not None:
            if refl_dx is None:
                refl_dx, refl_dy = np.zeros((k, 3)), np.zeros((k, 3))
            refl_dx[sel], refl_dy[sel] = reflection_differentials(
                record.mesh,
                record.surface,
                technique,
                record.shading_normal,
                record.flip,
                record.origin,
                *differentials,
                record.direction,
                steps=record.steps,
            )
    if not (mirror > 0).any():
        return
    m = np.nonzero(mirror > 0)[0]
    r = mirror_directions(hits.direction[m], hits.shading[m])
    reflected = np.empty((len(m), 3), dtype=f32)
    env = mirror_env[m]
    for ei, em in enumerate(env_maps):
        sel = env == ei
        if refl_dx is not None and filtered_environment(em):
            reflected[sel] = em.lookup(r[sel], refl_dx[m[sel]], refl_dy[m[sel]])
        else:
            reflected[sel] = em.lookup(r[sel])
    traced = env < 0
    if traced.any():
        # the bounce's escaping rays look the background up over the reflections' footprint; the
        # surfaces it hits are read bilinearly (their footprint after a bounce is not tracked)
        tm = m[traced]
        rdx, rdy = (None, None) if refl_dx is None else (refl_dx[tm], refl_dy[tm])
        bounced = Rays(origins=hits.spawn_origin[tm], directions=r[traced], ddx=rdx, ddy=rdy)
        reflected[traced] = shade(world, bounced, bounce=False, filter_override="bilinear").radiance
    local[m] = local[m] * (1.0 - mirror[m, None]) + reflected * mirror[m, None]


def write_buffers(flat: dict, start: int, shaded: Shaded, eye: np.ndarray) -> None:
    """Copy a band's per-hit buffers into the image's (flattened to (H W, ...)) from pixel ``start`` on.

    ``eye`` (3,) float32: ``view_dir`` at a hit points from it to the eye (the
    band's other pixels keep the reversed ray the caller wrote).
    """
    hits = shaded.hits
    idx = hits.index + start
    flat["object_id"][idx] = hits.object_id
    flat["depth"][idx] = hits.t
    flat["position"][idx] = hits.position
    flat["uv"][idx] = hits.uv
    flat["geometric_normal"][idx] = hits.normal
    flat["shading_normal"][idx] = hits.shading
    vd = eye - hits.position
    flat["view_dir"][idx] = vd / np.sqrt(np.einsum("kc,kc->k", vd, vd))[:, None]
    flat["shadow"][idx] = shaded.shadow
    flat["n_dot_l_geometric"][idx] = shaded.n_dot_l_geometric
    flat["n_dot_l_shading"][idx] = shaded.n_dot_l_shading
