"""The baker: rasterise LOW in UV space, cast rays at HIGH, accumulate the maps.

For each texel sample (the texel centre, or stratified jitter with ``samples > 1``)
the covering LOW face gives, by barycentric interpolation, the point P, LOW's
smooth normal N (angle-weighted vertex normals of the welded mesh, unnormalised for
the tangent frame, normalised as n for the ray) and the MikkTSpace tangent T with
its sign s. The ray starts at P + front n and runs along -n for front + rear (or,
with a cage, from the cage's point towards P and rear beyond it); the first HIGH
surface inside that window is the hit, as in Blender's "selected to active" bake
from its cage. With ``settings.hit = "nearest"`` the hit is instead, of the fronts of
HIGH's faces inside the window (facing the way LOW does), the one nearest P (smallest
|height|): in concave regions the pushed-out origin can lie inside HIGH, and the first
hit (at t ~ 0) would read the full front distance; the back of a thin part nearer P
than its front would read that side's normal, pointing into LOW. The height is the signed distance from P to
the hit along the ray, positive outwards (along n without a cage). With ``"first"``
the bake counts the texels whose first hit is the back of a HIGH face at the very
start of the window (the origin pushed out by front lies inside HIGH, behind another
part of it: e.g. spot's snout, 5 texels at 256^2) and warns, suggesting ``--hit
nearest`` or a smaller ``--front`` (``stats["early_hit_texels"]``).

Tangent space (docs/conventions.md): a renderer decodes n' = normalize(x T + y B + z N)
with B = s cross(N, T) from the interpolated, unnormalised T and N; the baker stores
its exact inverse, (x, y, z) = normalize([T B N]^-1 n_high), as Blender does.

Work is done per band of rows (at most ``settings.tile`` texels) and, inside a
band, in cache-sized chunks of fragments: interpolate LOW (float32), cast the
chunk's rays, shade and accumulate. Nothing depends on where bands or chunks begin
(random numbers are hashed per texel, :mod:`._sampling`), so any split of the rows
-- bands here, tiles in separate processes (:mod:`._tiles`) -- gives the same sums.

Speed: Open3D builds HIGH's BVH on one core while holding the GIL, then casts on
all cores. The per-item loops are compiled kernels without the GIL
(:mod:`._kernels`), so HIGH's vertex normals and the first band's rasterisation
run on the idle core during the build (:class:`_Prefetch`), and everything else
is a few kernel calls per chunk around ``cast_rays``.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
import threading
from dataclasses import dataclass, field

import numpy as np

from .._progress import ProgressCallback, report
from .._units import parse_length
from ..errors import InputError
from ..mesh import SINGULAR_FRAME, Mesh, check_float32_range, check_mesh, signed_uv_areas, tangents, vertex_normals
from ._accumulate import Accumulation, finish
from ._high import HighSurface
from ._maps import UVLayout, uv_charts, uv_layout
from . import _kernels
from ._raster import _INSIDE_EPS, _OVERLAP_EPS, _REACH, Fragments, Triangles, rasterize, texel_triangles
from ._sampling import jitter_offsets
from ._result import BakeResult
from ._settings import BakeSettings

__all__ = ["bake", "BakeWarning", "encode_tangent"]

# A probe bake at this resolution runs first, so that HIGH out of reach fails in a second.
_PROBE_SIZE = 96
# Fragments cast and shaded at once: with the shading in kernels (no big temporaries), 128K was
# measured 3% faster in all than 32K at 2048^2 (fewer calls); a chunk's arrays take ~13 MB
_CHUNK = 1 << 17


# A first hit within this fraction of the ray's front part from its origin, on the back of a HIGH
# face, means the ray started inside HIGH: the pushed-out origin crossed another part of the surface
# (a fold, spot's snout), and the texel reads height ~ front with the normal of that other part.
_EARLY_HIT = 0.05
# A hit within this fraction of the front part from the window's start, or of the rear part from
# its end, lies at an end of the window: HIGH may reach beyond it there (the relief is deeper than
# the window), or the window reaches another part of HIGH (a height of ~ front or ~ -rear that is
# no relief at all); either way the texel's height is suspect and sets the map's range.
_WINDOW_END = 0.05


class BakeWarning(UserWarning):
    """Something about the input that makes the bake questionable (UVs out of range, overlapping)."""


def _corner_tangents(low: Mesh, normals: np.ndarray) -> np.ndarray:
    """MikkTSpace (tangent xyz, sign) per face corner of LOW, shape (m, 3, 4), float32."""
    return np.asarray(tangents(low, normals=normals), dtype=np.float32)


def encode_tangent(n_world: np.ndarray, tangent: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Unit tangent-space coordinates of world normals: the inverse of the MikkTSpace decode.

    Solves ``x T + y B + z N = n`` with ``B = s cross(N, T)`` in closed form
    (:func:`reliefkit.mesh.world_to_tangent` with the bitangent substituted):
    ``(x, y, z) ~ ((n.T)|N|^2 - (n.N)(N.T), s n.(N x T), (n.N)|T|^2 - (n.T)(N.T))``,
    normalised; a singular frame (``|N x T| <= 1e-6 |N| |T|``) gives (0, 0, 1).

    Parameters
    ----------
    n_world : ndarray of shape (k, 3)
        HIGH's unit normals.
    tangent : ndarray of shape (k, 4)
        Interpolated (unnormalised) MikkTSpace tangent and sign.
    normal : ndarray of shape (k, 3)
        Interpolated, unnormalised LOW normal.

    Returns
    -------
    ndarray of shape (k, 3), float32
    """
    return _kernels.encode_tangents(n_world, tangent, normal, SINGULAR_FRAME)


class _Low:
    """LOW's per-corner data in one float32 table for barycentric interpolation.

    Columns: position relative to HIGH's centre (3), smooth normal (3), then
    MikkTSpace tangent and sign (4, tangent space only), then the cage's
    position (3, with a cage).
    """

    def __init__(self, low: Mesh, cage: Mesh | None, *, center: np.ndarray, tangent: bool) -> None:
        normals = vertex_normals(low.vertices, low.faces)
        per_vertex = [low.vertices - center, normals]
        if cage is not None:
            per_vertex.append(cage.vertices - center)
        table = np.concatenate(per_vertex, axis=1)[low.faces]
        if tangent:
            table = np.concatenate([table[..., :6], _corner_tangents(low, normals), table[..., 6:]], axis=2)
        self.table = np.ascontiguousarray(table, dtype=np.float32)
        self.tangent = slice(6, 10) if tangent else None
        self.cage = slice(self.table.shape[2] - 3, self.table.shape[2]) if cage is not None else None

    def rays(self, face: np.ndarray, bary: np.ndarray, front: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All columns at (face, barycentrics), and the rays from there.

        Returns
        -------
        values : ndarray of shape (k, C), float32
            The table's columns interpolated.
        rays : ndarray of shape (k, 6), float32
            Origin (relative to HIGH's centre) and unit direction: from P + front n
            along -n, or with a cage from the cage's point towards P (along -n
            where the two coincide).
        reach : ndarray of shape (k,), float32
            The distance from the origin to P (``front``, or the cage's distance).
        """
        return _kernels.low_rays(self.table, face, bary, front, -1 if self.cage is None else self.cage.start)


def _point_normal(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LOW's point and unit normal from interpolated table rows (for the few rays that need them)."""
    p, n_raw = values[:, 0:3], values[:, 3:6]
    length = np.sqrt(np.einsum("ij,ij->i", n_raw, n_raw))[:, None]
    return p, n_raw / np.where(length > 0, length, 1.0)


def _add_rows(acc: np.ndarray, idx: np.ndarray, values: np.ndarray) -> None:
    """``acc[idx] += values`` for unique ``idx``; np.take for rows is ~2x faster than fancy indexing."""
    rows = np.take(acc, idx, axis=0)
    rows += values
    acc[idx] = rows


@dataclass(frozen=True, kw_only=True)
class _Prepared:
    """Everything a band of rows needs: HIGH's scene, LOW's tables, resolved lengths."""

    settings: BakeSettings
    surface: HighSurface
    low: _Low
    triangles: Triangles
    face_chart: np.ndarray
    front: float
    rear: float
    ao_distance: float
    tangent: bool
    cells: tuple[int, ...]
    k: int
    info: dict
    # fragments already rasterised, by ((row0, row1), sample); taken (popped) by _bake_rows
    prefetched: dict = field(default_factory=dict)


def _check_inputs(high: Mesh, low: Mesh, cage: Mesh | None) -> None:
    if low.uvs is None:
        raise InputError(
            "LOW has no UV coordinates, which baking needs: unwrap it first with "
            "`relief unwrap LOW -o LOW_uv.obj` (xatlas)"
        )
    check_mesh(low, allow_degenerate=True)
    # HIGH can have millions of faces: only what ray casting needs (check_mesh's edge sort takes seconds)
    if high.n_faces == 0:
        raise InputError("HIGH has no faces: give the detailed mesh as --high")
    if not np.isfinite(high.vertices).all():
        raise InputError("HIGH has NaN or infinite vertex coordinates: fix or remove them")
    check_float32_range(high, "HIGH")  # a mesh built in memory did not pass load_mesh's check
    if cage is not None and (
        cage.n_vertices != low.n_vertices
        or cage.faces.shape != low.faces.shape
        or not np.array_equal(cage.faces, low.faces)
    ):
        raise InputError(
            f"the cage must have LOW's topology ({low.n_vertices} vertices, {low.n_faces} faces "
            f"in the same order), got {cage.n_vertices} vertices, {cage.n_faces} faces: "
            "make it by moving LOW's vertices only"
        )


def _uv_outside(low: Mesh) -> tuple[dict, list[str]]:
    """Faces of LOW reaching outside the unit UV square: stats, and a warning if there are any."""
    uv = low.corner_uvs()
    bad = ((uv < 0.0) | (uv > 1.0)).any(axis=(1, 2))
    area = np.abs(signed_uv_areas(uv))
    fraction = float(area[bad].sum() / max(area.sum(), 1e-300))
    stats = {"faces": int(bad.sum()), "area_fraction": fraction}
    msgs = []
    if bad.any():
        msgs.append(
            f"{int(bad.sum())} of {low.n_faces} LOW faces ({100 * fraction:.2f}% of the UV area) reach "
            "outside the [0, 1] UV square; texels outside it are not baked: re-pack the UVs (`relief unwrap`)"
        )
    return stats, msgs


def _probe(low: Mesh, table: _Low, high: HighSurface, *, front: float, rear: float) -> tuple[float, float, float]:
    """Miss rate of a coarse bake, a window that would reach HIGH (p99 of the distance), and the
    fraction of its hits on the front of HIGH's faces (below one half: HIGH is wound inside out)."""
    shape = (_PROBE_SIZE, _PROBE_SIZE)
    frags = rasterize(texel_triangles(low.corner_uvs(), shape), shape, (0, _PROBE_SIZE))
    if len(frags.index) == 0:
        return 0.0, 0.0, 1.0
    values, rays, reach = table.rays(frags.face, frags.bary, front)
    t, prim, _ = high.cast(rays)  # the first query also builds Embree's BVH
    hit = (prim != _kernels.MISS) & (t <= reach + rear)
    miss_rate = 1.0 - float(hit.mean())
    sel = np.flatnonzero(hit)
    front_share = (
        float(_kernels.front_facing(high.mesh.vertices, high.faces, prim[sel], sel, rays, 1).mean())
        if len(sel)
        else 1.0
    )
    if miss_rate <= 0.5:
        return miss_rate, 0.0, front_share
    points = values[:, :3].astype(np.float64) + high.center
    q, _, _ = high.closest(points)
    return miss_rate, float(np.percentile(np.linalg.norm(q - points, axis=1), 99)), front_share


def _cage_distances(low: Mesh, cage: Mesh | None) -> dict | None:
    """What the rays' front part was with a cage: its distance from LOW per vertex (None without a cage).

    A ray starts on the cage's interpolated point and runs to LOW's, so these per-vertex
    distances bound the front lengths used (bake.json records them instead of ``front``).
    """
    if cage is None:
        return None
    d = np.linalg.norm(cage.vertices - low.vertices, axis=1)
    return {"front_min": float(d.min()), "front_max": float(d.max()), "front_mean": float(d.mean())}


class _Prefetch(threading.Thread):
    """HIGH's vertex normals and the first band's fragments, computed while Open3D builds the BVH.

    Open3D builds Embree's BVH on one core and holds the GIL meanwhile; the
    kernel here holds no GIL, so it runs on the other core. :meth:`start_and_wait`
    returns once the kernel runs (before that it still needs the GIL).
    """

    def __init__(
        self,
        surface: HighSurface,
        triangles: Triangles,
        shape: tuple[int, int],
        rows: tuple[int, int],
        offsets: np.ndarray | None,
    ) -> None:
        super().__init__(name="reliefkit-bake-prefetch", daemon=True)
        self.args = (surface.mesh.vertices, surface.faces, triangles, shape, rows, offsets)
        self.normals = np.empty((surface.mesh.n_vertices, 3), np.float32)
        self.started = np.zeros(1, np.uint8)
        self.fragments: Fragments | None = None
        self.error: BaseException | None = None

    def run(self) -> None:
        vertices, faces, triangles, shape, rows, offsets = self.args
        try:
            index, face, bary, inside, overlap = _kernels.prefetch(
                self.started,
                vertices,
                faces,
                self.normals,
                *triangles.arrays,
                rows,
                shape[1],
                offsets,
                _REACH,
                _INSIDE_EPS,
                _OVERLAP_EPS,
                True,
            )
            self.fragments = Fragments(index=index, face=face, bary=bary, inside=inside, overlap=int(overlap))
        except BaseException as exc:  # re-raised in the caller's thread by result()
            self.error = exc

    def start_and_wait(self) -> None:
        self.start()
        while not self.started[0] and self.is_alive():
            time.sleep(1e-4)  # gives the thread the GIL it needs to enter the kernel

    def result(self) -> tuple[np.ndarray, Fragments]:
        self.join()
        if self.error is not None:
            raise self.error
        return self.normals, self.fragments


def _prepare(
    high: Mesh, low: Mesh, settings: BakeSettings, cage: Mesh | None, rows: tuple[int, int] | None = None
) -> _Prepared:
    """Check the inputs, build HIGH's scene and LOW's tables, run the probe (raises before any real work).

    ``settings`` get their cage-dependent defaults here (:meth:`BakeSettings.for_cage`;
    the context's ``settings`` are those). ``rows``: the rows :func:`_bake_rows`
    will bake (default all); their first band is rasterised during the BVH build.
    """
    s = settings.for_cage(cage is not None)  # a front given with a cage: refused before reading anything
    _check_inputs(high, low, cage)
    diag = low.diagonal()
    # with a cage the rays start on it: no front part (the kernel does not read it then)
    front = parse_length(s.front, diag, name="front") if s.front is not None else 0.0
    rear = parse_length(s.rear, diag, name="rear")
    ao_distance = parse_length(s.ao_distance, diag, name="ao_distance")
    if cage is None and front + rear <= 0:
        raise InputError("front + rear is 0, so the rays have no length: give e.g. --front 1% --rear 1%")
    uv_outside, messages = _uv_outside(low)
    h, w = s.shape
    r0, r1 = (0, h) if rows is None else rows
    k = math.ceil(math.sqrt(s.samples))
    cells = (
        tuple(int(c) for c in np.random.default_rng(s.seed).permutation(k * k)[: s.samples]) if s.samples > 1 else (0,)
    )
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    surface = HighSurface(high, normals=False)
    triangles = Triangles(texel_triangles(low.corner_uvs(), s.shape))
    first_band = (r0, min(r1, r0 + _band_rows(s)))
    offsets = (
        jitter_offsets(s.seed, first_band, w, sample=0, samples=s.samples, cell=cells[0], k=k)
        if s.samples > 1
        else None
    )
    prefetch = _Prefetch(surface, triangles, s.shape, first_band, offsets)
    prefetch.start_and_wait()
    timings["scene"] = time.perf_counter() - t0
    try:
        t0 = time.perf_counter()
        tangent = "normal" in s.maps and s.normal_space == "tangent"
        table = _Low(low, cage, center=surface.center, tangent=tangent)
        timings["frames"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        miss_probe, need, front_share = _probe(low, table, surface, front=front, rear=rear)
        timings["probe"] = time.perf_counter() - t0
    finally:
        t0 = time.perf_counter()
        normals, fragments = prefetch.result()
        # what the build did not hide (0 when HIGH's normals and the first band took less than the build)
        timings["prefetch_wait"] = time.perf_counter() - t0
    surface.set_normals(normals)
    if miss_probe > 0.5:
        suggestion = max(need * 1.25, 1e-6 * diag)
        if cage is not None:  # --front is not used: the cage is what to move
            raise InputError(
                f"{100 * miss_probe:.1f}% of LOW's rays miss HIGH between the cage and --rear {rear:.4g} mesh units "
                f"behind LOW: HIGH lies up to {need:.4g} from LOW (99th percentile), so push the cage out "
                f"further or try --rear {suggestion:.3g} (are the meshes in the same place and units?)"
            )
        raise InputError(
            f"{100 * miss_probe:.1f}% of LOW's rays miss HIGH inside the window (front {front:.4g}, rear {rear:.4g} "
            f"mesh units): HIGH lies up to {need:.4g} from LOW (99th percentile), so try "
            f"--front {suggestion:.3g} --rear {suggestion:.3g} (are both meshes in the same place and units?)"
        )
    if front_share < 0.5:
        # most rays meet the backs of HIGH's faces: its winding is clockwise seen from outside, so its
        # normals (from the winding) point into it; ``hit="nearest"`` takes the fronts of that winding
        surface.orientation = -1
        messages.append(
            f"{100 * (1 - front_share):.0f}% of the probe's rays meet the back of HIGH's faces: HIGH is wound "
            "inside out (clockwise seen from outside), so its normals point into it and the normal map is "
            "inverted: flip HIGH's faces"
        )
    info = {
        "front": front if cage is None else None,
        "rear": rear,
        "ao_distance": ao_distance,
        "cage": _cage_distances(low, cage),
        "uv_outside": uv_outside,
        "warnings": messages,
        "timings": timings,
        "high": {"vertices": high.n_vertices, "faces": high.n_faces},
        "low": {"vertices": low.n_vertices, "faces": low.n_faces, "diagonal": diag},
    }
    return _Prepared(
        settings=s,
        surface=surface,
        low=table,
        triangles=triangles,
        face_chart=uv_charts(low.uv_faces, len(low.uvs)),
        front=front,
        rear=rear,
        ao_distance=ao_distance,
        tangent=tangent,
        cells=cells,
        k=k,
        info=info,
        prefetched={(first_band, 0): fragments},
    )


def _band_rows(settings: BakeSettings) -> int:
    """Rows rasterised at once: ``settings.tile`` texels, whole rows."""
    h, w = settings.shape
    return max(1, min(h, settings.tile // w))


def _note_early_hits(
    surface: HighSurface,
    acc: Accumulation,
    idx: np.ndarray,
    t: np.ndarray,
    hface: np.ndarray,
    rays: np.ndarray,
    reach: np.ndarray,
) -> None:
    """Add to ``acc.early`` the texels (global flat indices) whose ray started inside HIGH.

    Such a first hit lies at the very start of the window (``t < _EARLY_HIT * reach``; a miss
    has t = inf) on the back of a face: Blender's rule takes it, so it is counted and warned
    about rather than changed. The back-face test keeps HIGH that merely reaches the window's
    front edge out of the count; it runs on the few early rays only.
    """
    early = np.flatnonzero(t < np.float32(_EARLY_HIT) * reach)
    if not len(early):
        return
    v = surface.mesh.vertices
    tri = surface.faces[hface[early].astype(np.int64)]
    normal = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    inside = np.einsum("ij,ij->i", normal, rays[early, 3:]) > 0
    acc.early.extend((idx[early[inside]] + acc.rows[0] * acc.width).tolist())


def _shade(
    ctx: _Prepared,
    acc: Accumulation,
    idx: np.ndarray,
    face: np.ndarray,
    bary: np.ndarray,
    keys: np.ndarray | None,
    timings: dict,
    *,
    first: bool = False,
) -> None:
    """Interpolate, cast, shade and accumulate one chunk of fragments (``idx`` into ``acc``'s rows).

    ``keys``: each sample's global identity (for AO's random numbers; None without AO).
    ``first``: these rows of ``acc`` have had no sample yet (all zero).
    """
    s = ctx.settings
    want = set(s.maps)
    surface = ctx.surface
    t0 = time.perf_counter()
    values, rays, reach = ctx.low.rays(face, bary, ctx.front)
    t1 = time.perf_counter()
    if s.hit == "nearest":
        t, hface, huv = surface.cast_nearest(rays, reach, reach + ctx.rear)
    else:
        t, hface, huv = surface.cast(rays)
    t2 = time.perf_counter()
    hit, misses = _kernels.accumulate_hits(
        idx, t, hface, reach, ctx.rear, acc.sums["height"], acc.n_hit, acc.n_valid, acc.flags, _WINDOW_END
    )
    if s.hit == "first":
        _note_early_hits(surface, acc, idx, t, hface, rays, reach)
    point = None
    if want & {"position", "ao"}:
        point = rays[:, :3] + np.where(hit, t, np.float32(0.0))[:, None] * rays[:, 3:]
    if misses and s.miss == "closest":
        # the closest point of HIGH stands in for the missing hit
        missed = np.flatnonzero(~hit)
        p, n = _point_normal(values[missed])
        q, qf, qb = surface.closest(p.astype(np.float64) + surface.center)
        q = (q - surface.center).astype(np.float32)
        acc.sums["height"][idx[missed]] += np.einsum("ij,ij->i", q - p, n)
        acc.n_valid[idx[missed]] += 1
        hface, huv = hface.copy(), huv.copy()
        hface[missed], huv[missed] = qf, qb[:, 1:]
        if point is not None:
            point[missed] = q
    elif misses:
        sel = np.flatnonzero(hit)
        idx, hface, huv, values = idx[sel], hface[sel], huv[sel], values[sel]
        keys = keys[sel] if keys is not None else None
        point = point[sel] if point is not None else None
    if "normal" in want:
        _kernels.shade_normals(
            acc.sums["normal"],
            idx,
            surface.faces,
            surface.normals,
            hface,
            huv,
            values,
            ctx.low.tangent.start if ctx.tangent else -1,
            SINGULAR_FRAME,
            first,
            acc.flags,
        )
    if "position" in want:
        _add_rows(acc.sums["position"], idx, (point + surface.center).astype(np.float32))
    if "curvature" in want:
        hbary = np.stack([1.0 - huv[:, 0] - huv[:, 1], huv[:, 0], huv[:, 1]], axis=1)
        acc.sums["curvature"][idx] += surface.curvature(hface.astype(np.int64), hbary)
    t3 = time.perf_counter()
    timings["shade"] += (t1 - t0) + (t3 - t2)
    timings["rays"] += t2 - t1
    if "ao" in want:
        n_high = surface.hit_normals(hface, huv, unit=True)
        acc.sums["ao"][idx] += surface.unoccluded(
            point, n_high, n_rays=s.ao_rays, distance=ctx.ao_distance, seed=s.seed, keys=keys
        )
        timings["ao"] += time.perf_counter() - t3


def _bake_rows(ctx: _Prepared, rows: tuple[int, int], progress: ProgressCallback | None) -> Accumulation:
    """Sums and counts of texel rows ``[r0, r1)`` (the same values however the rows are split).

    Bands of :func:`_band_rows` rows are rasterised per sample (the first one,
    if :func:`_prepare` was told these rows, during the BVH build), then
    interpolated, cast and shaded in chunks of :data:`_CHUNK` fragments.
    """
    s = ctx.settings
    h, w = s.shape
    r0, r1 = rows
    acc = Accumulation.zeros(s, rows)
    timings = dict(ctx.info["timings"])
    for key in ("raster", "rays", "shade", "ao"):
        timings[key] = 0.0
    band = _band_rows(s)
    n_samples = len(ctx.cells)
    for b0 in range(r0, r1, band):
        b1 = min(r1, b0 + band)
        for si, cell in enumerate(ctx.cells):
            t0 = time.perf_counter()
            frags = ctx.prefetched.pop(((b0, b1), si), None)
            if frags is None:
                offsets = (
                    jitter_offsets(s.seed, (b0, b1), w, sample=si, samples=s.samples, cell=cell, k=ctx.k)
                    if s.samples > 1
                    else None
                )
                frags = rasterize(ctx.triangles, (h, w), (b0, b1), offsets=offsets, count_overlap=si == 0)
            acc.overlap += frags.overlap
            idx = frags.index + (b0 - r0) * w
            acc.n_cov[idx] += 1
            acc.chart[idx] = ctx.face_chart[frags.face]
            acc.face[idx] = frags.face
            # the sample's global identity: AO's random numbers are hashed from it
            keys = (frags.index + b0 * w) * s.samples + si if "ao" in s.maps else None
            timings["raster"] += time.perf_counter() - t0
            for c0 in range(0, len(idx), _CHUNK):
                c = slice(c0, c0 + _CHUNK)
                _shade(
                    ctx,
                    acc,
                    idx[c],
                    frags.face[c],
                    frags.bary[c],
                    None if keys is None else keys[c],
                    timings,
                    first=si == 0,
                )
                # in rows x samples, so that a bake of one band still moves the bar
                done = (
                    (b0 - r0) * n_samples + si * (b1 - b0) + (b1 - b0) * min(len(idx), c0 + _CHUNK) / max(len(idx), 1)
                )
                report(progress, done, (r1 - r0) * n_samples, "baking")
            del frags
        report(progress, (b1 - r0) * n_samples, (r1 - r0) * n_samples, "baking")
    acc.info = ctx.info | {"timings": timings, "early_hits": sorted(set(acc.early))}
    return acc


def padding_layout(low: Mesh, settings: BakeSettings, *, tangent: bool, table: _Low | None = None) -> UVLayout | None:
    """LOW's UV layout for padding by adjacent faces (None when the settings pad otherwise).

    With ``tangent`` (a tangent-space normal map) it carries LOW's per-corner frame, from
    ``table`` when the bake has it, else computed as the bake computes it.
    """
    if settings.padding <= 0 or settings.padding_mode != "adjacent":
        return None
    normal = frame = None
    if tangent:
        if table is not None and table.tangent is not None:
            normal, frame = table.table[..., 3:6], table.table[..., table.tangent]
        else:
            n = vertex_normals(low.vertices, low.faces)
            normal, frame = n[low.faces], _corner_tangents(low, n)
    return uv_layout(low.faces, low.corner_uvs(), settings.shape, normal=normal, tangent=frame)


def bake(
    high: Mesh,
    low: Mesh,
    *,
    settings: BakeSettings = BakeSettings(),
    cage: Mesh | None = None,
    progress: ProgressCallback | None = None,
) -> BakeResult:
    """Bake HIGH's detail into maps on LOW's UV layout.

    Parameters
    ----------
    high : Mesh
        The detailed mesh (e.g. the output of ``relief displace``, or a scan).
    low : Mesh
        The coarse mesh with UVs; its triangulation is the one the tangent-space
        map is valid for.
    settings : BakeSettings
        Maps, size, samples, ray window, padding, conventions (default
        ``BakeSettings()``: normal, height and bump at 2048^2).
    cage : Mesh, optional
        LOW with moved vertices: rays start on it and run towards LOW (then
        ``settings.front`` must be None).
    progress : callable, optional
        ``progress(done_rows, total_rows, label)``.

    Returns
    -------
    BakeResult
        The maps, ``settings`` (with ``front`` filled in, or None with a cage),
        ``timings`` (seconds per phase and ``total``) and :meth:`~BakeResult.summary`.

    Raises
    ------
    InputError
        LOW without UVs, a cage of another topology or with a ``front``, lengths
        that are not lengths, HIGH out of reach of the rays (the message suggests
        a window).
    ProcessingError
        More than half of the rays missed.

    Notes
    -----
    Memory: the maps themselves (about 40 bytes per texel for normal + height
    + bump) plus one tile of ``settings.tile`` texels of working arrays.
    """
    t_start = time.perf_counter()
    ctx = _prepare(high, low, settings, cage)
    acc = _bake_rows(ctx, (0, ctx.settings.shape[0]), progress)
    layout = padding_layout(low, ctx.settings, tangent=ctx.tangent, table=ctx.low)
    result = finish(acc, settings=ctx.settings, tangent=ctx.tangent, layout=layout)
    for msg in result.stats["warnings"]:
        warnings.warn(msg, BakeWarning, stacklevel=2)
    return dataclasses.replace(result, timings={**result.timings, "total": time.perf_counter() - t_start})
