"""The baker: rasterise LOW in UV space, cast rays at HIGH, accumulate the maps.

For each texel sample (the texel centre, or stratified jitter with ``samples > 1``)
the covering LOW face gives, by barycentric interpolation, the point P, LOW's
smooth normal N (angle-weighted vertex normals of the welded mesh, unnormalised for
the tangent frame, normalised as n for the ray) and the MikkTSpace tangent T with
its sign s. The ray starts at P + front n and runs along -n for front + rear (or,
with a cage, from the cage's point towards P and rear beyond it); the first HIGH
surface inside that window is the hit, as in Blender's "selected to active" bake
from its cage. The height is the signed distance from P to the hit along the ray,
positive outwards (along n without a cage).

Tangent space (CONVENTIONS.md): a renderer decodes n' = normalize(x T + y B + z N)
with B = s cross(N, T) from the interpolated, unnormalised T and N; the baker stores
its exact inverse, (x, y, z) = normalize([T B N]^-1 n_high), as Blender does.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from .._progress import ProgressCallback, report
from .._units import parse_length
from ..errors import InputError, ProcessingError
from ..mesh import Mesh, check_mesh, vertex_normals
from ._high import HighSurface
from ._maps import height_gradient, pad, uv_charts
from ._raster import rasterize, texel_triangles
from ._settings import BakeResult, BakeSettings

__all__ = ["bake", "BakeWarning"]

# A probe bake at this resolution runs first, so that HIGH out of reach fails in a second.
_PROBE_SIZE = 96


class BakeWarning(UserWarning):
    """Something about the input that makes the bake questionable (UVs out of range, overlapping)."""


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def _tangent_api():
    """reliefkit.mesh's MikkTSpace functions (tangents, bitangents, world_to_tangent)."""
    try:
        from ..mesh import bitangents, tangents, world_to_tangent
    except ImportError:
        raise ProcessingError(
            "tangent-space normal maps need reliefkit.mesh.tangents (MikkTSpace), which this install lacks: "
            "bake with --normal-space object") from None
    return tangents, bitangents, world_to_tangent


def _corner_tangents(low: Mesh, normals: np.ndarray) -> np.ndarray:
    """MikkTSpace (tangent xyz, sign) per face corner of LOW, shape (m, 3, 4)."""
    tangents, _, _ = _tangent_api()
    return np.asarray(tangents(low, normals=normals), dtype=np.float32)


def encode_tangent(n_world: np.ndarray, tangent: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Unit tangent-space coordinates of world normals: the inverse of the MikkTSpace decode.

    Parameters
    ----------
    n_world : ndarray of shape (k, 3)
        HIGH's unit normals.
    tangent : ndarray of shape (k, 4)
        Interpolated (unnormalised) MikkTSpace tangent and sign.
    normal : ndarray of shape (k, 3)
        Interpolated, unnormalised LOW normal.
    """
    _, bitangents, world_to_tangent = _tangent_api()
    # float32 throughout: unit vectors lose nothing an 16-bit map could show, and it is 2x faster
    n_world, tangent, normal = (np.asarray(a, dtype=np.float32) for a in (n_world, tangent, normal))
    b = bitangents(normal, tangent)
    return world_to_tangent(n_world, tangent[:, :3], b, normal)


class _Sampler:
    """LOW's per-corner data, ready for interpolation at fragments."""

    def __init__(self, low: Mesh, cage: Mesh | None, tangent: bool) -> None:
        self.faces = low.faces
        self.vertices = low.vertices
        self.normals = vertex_normals(low.vertices, low.faces)
        self.cage = cage.vertices if cage is not None else None
        self.tangents = _corner_tangents(low, self.normals) if tangent else None
        # position | normal | cage per vertex, so one gather per corner serves all
        self.stacked = np.concatenate([self.vertices, self.normals] + ([self.cage] if cage is not None else []), axis=1)

    def interpolate(self, face: np.ndarray, bary: np.ndarray, values: np.ndarray) -> np.ndarray:
        f = self.faces[face]
        return (values[f[:, 0]] * bary[:, :1] + values[f[:, 1]] * bary[:, 1:2] + values[f[:, 2]] * bary[:, 2:3])

    def corner(self, face: np.ndarray, bary: np.ndarray, per_corner: np.ndarray) -> np.ndarray:
        c = per_corner[face]
        return c[:, 0] * bary[:, :1] + c[:, 1] * bary[:, 1:2] + c[:, 2] * bary[:, 2:3]


def _check_inputs(high: Mesh, low: Mesh, cage: Mesh | None) -> None:
    if low.uvs is None:
        raise InputError("LOW has no UV coordinates, which baking needs: unwrap it first with "
                         "`relief unwrap LOW -o LOW_uv.obj` (xatlas)")
    check_mesh(low, allow_degenerate=True)
    # HIGH can have millions of faces: only what ray casting needs (check_mesh's edge sort takes seconds)
    if high.n_faces == 0:
        raise InputError("HIGH has no faces: give the detailed mesh as --high")
    if not np.isfinite(high.vertices).all():
        raise InputError("HIGH has NaN or infinite vertex coordinates: fix or remove them")
    if cage is not None and (cage.n_vertices != low.n_vertices or cage.faces.shape != low.faces.shape
                             or not np.array_equal(cage.faces, low.faces)):
        raise InputError(f"the cage must have LOW's topology ({low.n_vertices} vertices, {low.n_faces} faces "
                         f"in the same order), got {cage.n_vertices} vertices, {cage.n_faces} faces: "
                         "make it by moving LOW's vertices only")


def _uv_outside(low: Mesh) -> tuple[dict, list[str]]:
    """Faces of LOW reaching outside the unit UV square: stats, and a warning if there are any."""
    uv = low.corner_uvs()
    bad = ((uv < 0.0) | (uv > 1.0)).any(axis=(1, 2))
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    fraction = float(area[bad].sum() / max(area.sum(), 1e-300))
    stats = {"faces": int(bad.sum()), "area_fraction": fraction}
    msgs = []
    if bad.any():
        msgs.append(f"{int(bad.sum())} of {low.n_faces} LOW faces ({100 * fraction:.2f}% of the UV area) reach "
                    "outside the [0, 1] UV square; texels outside it are not baked: re-pack the UVs (`relief unwrap`)")
    return stats, msgs


def _offsets(rng: np.random.Generator, cell: int, k: int, shape: tuple[int, int]) -> np.ndarray:
    """Jittered sub-texel offsets inside stratum ``cell`` of a k x k grid, texels in [-0.5, 0.5)."""
    i, j = divmod(cell, k)
    u = rng.random(shape + (2,))
    return np.stack([(j + u[..., 0]) / k - 0.5, (i + u[..., 1]) / k - 0.5], axis=-1)


def _shoot(low: _Sampler, high: HighSurface, face, bary, *, front: float, rear: float, miss: str,
           need_point: bool = True):
    """Rays for fragments; returns (valid, hit, height, hit point or None, HIGH face, HIGH bary, N raw)."""
    values = low.interpolate(face, bary, low.stacked)
    p, n_raw = values[:, :3], values[:, 3:6]
    n = _unit(n_raw)
    if low.cage is not None:
        c = values[:, 6:9]
        d = p - c
        length = np.linalg.norm(d, axis=1)
        flat = length <= 1e-12
        direction = np.where(flat[:, None], -n, d / np.where(flat, 1.0, length)[:, None])
        origin, reach = c, length
    else:
        origin, direction, reach = p + front * n, -n, front
    hits = high.first_hits(origin, direction, reach + rear)
    hface, hbary, valid = hits.face, hits.bary, hits.hit
    height = np.where(valid, reach - np.where(valid, hits.t, 0.0), 0.0)
    point = origin + np.where(valid, hits.t, 0.0)[:, None] * direction if need_point else None
    missed = ~hits.hit
    if miss == "closest" and missed.any():
        hface, hbary, valid = hface.copy(), hbary.copy(), valid.copy()
        q, qf, qb = high.closest(p[missed])
        if point is not None:
            point[missed] = q
        hface[missed], hbary[missed] = qf, qb
        height[missed] = np.einsum("ij,ij->i", q - p[missed], n[missed])
        valid[missed] = True
    return valid, hits.hit, height, point, hface, hbary, n_raw


def _probe(low: Mesh, high: HighSurface, *, front: float, rear: float, cage: Mesh | None) -> tuple[float, float]:
    """Miss rate of a coarse bake, and a window that would reach HIGH (p99 of the distance)."""
    shape = (_PROBE_SIZE, _PROBE_SIZE)
    frags = rasterize(texel_triangles(low.corner_uvs(), shape), shape, (0, _PROBE_SIZE))
    if len(frags.index) == 0:
        return 0.0, 0.0
    sampler = _Sampler(low, cage, tangent=False)
    _, hit, *_ = _shoot(sampler, high, frags.face, frags.bary, front=front, rear=rear, miss="mark",
                        need_point=False)
    miss_rate = 1.0 - float(hit.mean())
    if miss_rate <= 0.5:
        return miss_rate, 0.0
    p = sampler.interpolate(frags.face, frags.bary, low.vertices)
    q, _, _ = high.closest(p)
    return miss_rate, float(np.percentile(np.linalg.norm(q - p, axis=1), 99))


def _finish_maps(acc: dict, n_valid: np.ndarray, chart: np.ndarray, *, settings: BakeSettings,
                 tangent: bool) -> dict[str, np.ndarray]:
    """Sample sums to maps (H, W, C): means, unit normals colour-encoded, bump from height.

    ``acc`` is consumed (its arrays are reused in place where possible).
    """
    s = settings
    h, w = s.shape
    n_tex = h * w
    want = set(s.maps)
    valid = n_valid > 0
    # uint8 counts, divisions in place: at 8192^2 every float32 copy is 268 MB per channel
    count = np.maximum(n_valid, 1)
    maps: dict[str, np.ndarray] = {}
    height = acc.pop("height")
    height /= count
    height = height.reshape(h, w)
    if "height" in want:
        maps["height"] = height[..., None]
    if "bump" in want:
        maps["bump"] = height_gradient(height, chart.reshape(h, w))
    if "normal" in want:
        nrm = acc.pop("normal")
        for s0 in range(0, n_tex, 1 << 22):  # in place, in slices: an 8192^2 map is 800 MB
            chunk = nrm[s0 : s0 + (1 << 22)]
            length = np.linalg.norm(chunk, axis=1, keepdims=True)
            chunk /= np.where(length > 0, length, 1.0)
        background = np.array([0.0, 0.0, 1.0] if tangent else [0.0, 0.0, 0.0], np.float32)
        nrm[~valid] = background
        if s.y == "directx":
            nrm[:, 1] *= -1.0
        nrm += 1.0
        nrm *= 0.5
        maps["normal"] = nrm.reshape(h, w, 3)
    if "ao" in want:
        ao = acc.pop("ao")
        ao /= count
        ao[~valid] = 1.0
        maps["ao"] = ao.reshape(h, w, 1)
    if "position" in want:
        position = acc.pop("position")
        position /= count[:, None]
        maps["position"] = position.reshape(h, w, 3)
    if "curvature" in want:
        curvature = acc.pop("curvature")
        curvature /= count
        maps["curvature"] = curvature.reshape(h, w, 1)
    return {name: maps[name] for name in s.maps}


def bake(high: Mesh, low: Mesh, *, settings: BakeSettings, cage: Mesh | None = None,
         progress: ProgressCallback | None = None) -> BakeResult:
    """Bake HIGH's detail into maps on LOW's UV layout.

    Parameters
    ----------
    high : Mesh
        The detailed mesh (e.g. the output of ``relief displace``, or a scan).
    low : Mesh
        The coarse mesh with UVs; its triangulation is the one the tangent-space
        map is valid for.
    settings : BakeSettings
        Maps, size, samples, ray window, padding, conventions.
    cage : Mesh, optional
        LOW with moved vertices: rays start on it and run towards LOW (then
        ``settings.front`` is not used).
    progress : callable, optional
        ``progress(done_rows, total_rows, label)``.

    Returns
    -------
    BakeResult

    Raises
    ------
    InputError
        LOW without UVs, a cage of another topology, lengths that are not
        lengths, HIGH out of reach of the rays (the message suggests a window).
    ProcessingError
        Tangent frames unavailable, or more than half of the rays missed.

    Notes
    -----
    Memory: the maps themselves (about 40 bytes per texel for normal + height
    + bump) plus one tile of ``settings.tile`` texels of working arrays.
    """
    t_start = time.perf_counter()
    _check_inputs(high, low, cage)
    s = settings
    h, w = s.shape
    diag = low.diagonal()
    front = parse_length(s.front, diag, name="front")
    rear = parse_length(s.rear, diag, name="rear")
    ao_distance = parse_length(s.ao_distance, diag, name="ao_distance")
    if cage is None and front + rear <= 0:
        raise InputError("front + rear is 0, so the rays have no length: give e.g. --front 1% --rear 1%")
    uv_outside, messages = _uv_outside(low)

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    surface = HighSurface(high)
    timings["scene"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the first query also builds Embree's BVH, so this includes it
    miss_probe, need = _probe(low, surface, front=front, rear=rear, cage=cage)
    timings["probe"] = time.perf_counter() - t0
    if miss_probe > 0.5:
        suggestion = max(need * 1.25, 1e-6 * diag)
        raise InputError(
            f"{100 * miss_probe:.1f}% of LOW's rays miss HIGH inside the window (front {front:.4g}, rear {rear:.4g} "
            f"mesh units): HIGH lies up to {need:.4g} from LOW (99th percentile), so try "
            f"--front {suggestion:.3g} --rear {suggestion:.3g} (are both meshes in the same place and units?)")

    tangent = "normal" in s.maps and s.normal_space == "tangent"
    t0 = time.perf_counter()
    sampler = _Sampler(low, cage, tangent=tangent)
    timings["frames"] = time.perf_counter() - t0
    tri = texel_triangles(low.corner_uvs(), (h, w))
    face_chart = uv_charts(low.uv_faces, len(low.uvs))

    want = set(s.maps)
    n_tex = h * w
    acc = {"height": np.zeros(n_tex, np.float32)}
    if "normal" in want:
        acc["normal"] = np.zeros((n_tex, 3), np.float32)
    if "ao" in want:
        acc["ao"] = np.zeros(n_tex, np.float32)
    if "position" in want:
        acc["position"] = np.zeros((n_tex, 3), np.float32)
    if "curvature" in want:
        acc["curvature"] = np.zeros(n_tex, np.float32)
    n_valid = np.zeros(n_tex, np.uint8)
    n_hit = np.zeros(n_tex, np.uint8)
    n_cov = np.zeros(n_tex, np.uint8)
    chart = np.full(n_tex, -1, np.int32)
    overlap = 0

    k = math.ceil(math.sqrt(s.samples))
    cells = np.random.default_rng(s.seed).permutation(k * k)[: s.samples] if s.samples > 1 else [0]
    band = max(1, min(h, s.tile // w))
    for t_key in ("raster", "rays", "shade", "ao"):
        timings[t_key] = 0.0
    for r0 in range(0, h, band):
        r1 = min(h, r0 + band)
        for si, cell in enumerate(cells):
            rng = np.random.default_rng([s.seed, r0, si])
            t0 = time.perf_counter()
            offsets = _offsets(rng, int(cell), k, (r1 - r0, w)) if s.samples > 1 else None
            frags = rasterize(tri, (h, w), (r0, r1), offsets=offsets)
            overlap += frags.overlap if si == 0 else 0
            idx = frags.index + r0 * w
            n_cov[idx] += 1
            chart[idx] = face_chart[frags.face]
            timings["raster"] += time.perf_counter() - t0
            if len(idx) == 0:
                continue
            t0 = time.perf_counter()
            valid, hit, height, point, hface, hbary, n_raw = _shoot(
                sampler, surface, frags.face, frags.bary, front=front, rear=rear, miss=s.miss,
                need_point=bool(want & {"position", "ao"}))
            timings["rays"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            n_hit[idx[hit]] += 1
            if valid.all():  # the common case: no masking copies
                vi, face, bary = idx, frags.face, frags.bary
            else:
                vi, face, bary = idx[valid], frags.face[valid], frags.bary[valid]
                height, hface, hbary, n_raw = height[valid], hface[valid], hbary[valid], n_raw[valid]
                point = point[valid] if point is not None else None
            n_valid[vi] += 1
            acc["height"][vi] += height
            n_high = surface.smooth_normals(hface, hbary) if want & {"normal", "ao"} else None
            if "normal" in want:
                if tangent:
                    tan = sampler.corner(face, bary, sampler.tangents)
                    acc["normal"][vi] += encode_tangent(n_high, tan, n_raw)
                else:
                    acc["normal"][vi] += n_high
            if "position" in want:
                acc["position"][vi] += point
            if "curvature" in want:
                acc["curvature"][vi] += surface.curvature(hface, hbary)
            timings["shade"] += time.perf_counter() - t0
            if "ao" in want:
                t0 = time.perf_counter()
                acc["ao"][vi] += surface.unoccluded(point, n_high, n_rays=s.ao_rays, distance=ao_distance, rng=rng)
                timings["ao"] += time.perf_counter() - t0
        report(progress, r1, h, "baking")

    t0 = time.perf_counter()
    covered_samples = int(n_cov.sum(dtype=np.int64))
    hit_samples = int(n_hit.sum(dtype=np.int64))
    miss_rate = 1.0 - hit_samples / covered_samples if covered_samples else 1.0
    if covered_samples == 0:
        raise InputError("LOW's UVs cover no texel of the map: check that the UVs lie in [0, 1] (`relief unwrap`)")
    if miss_rate > 0.5:
        raise ProcessingError(f"{100 * miss_rate:.1f}% of the rays missed HIGH: widen the window "
                              f"(e.g. --front {2 * front:.3g} --rear {2 * rear:.3g})")
    valid = n_valid > 0
    chart[~valid] = -1
    maps = _finish_maps(acc, n_valid, chart, settings=s, tangent=tangent)
    where = valid.reshape(h, w, 1)
    ranges = {name: [float(np.min(m, where=where, initial=np.inf)), float(np.max(m, where=where, initial=-np.inf))]
              for name, m in maps.items() if valid.any()}
    timings["maps"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pad(list(maps.values()), valid.reshape(h, w), s.padding)
    timings["padding"] = time.perf_counter() - t0

    if overlap:
        messages.append(f"LOW's UVs overlap on {overlap} texels ({100 * overlap / n_tex:.3f}% of the UV square): "
                        "overlapping texels hold one face's bake only; re-pack the UVs (`relief unwrap`)")
    for msg in messages:
        warnings.warn(msg, BakeWarning, stacklevel=2)
    timings["total"] = time.perf_counter() - t_start
    stats = {
        "size": [h, w],
        "front": front,
        "rear": rear,
        "ao_distance": ao_distance if "ao" in want else None,
        "samples": s.samples,
        "rays": covered_samples,
        "covered_texels": int((n_cov > 0).sum()),
        "covered_fraction": float((n_cov > 0).mean()),
        "miss_rate": miss_rate,
        "misses": covered_samples - hit_samples,
        "uv_overlap_texels": overlap,
        "uv_outside": uv_outside,
        "ranges": ranges,
        "warnings": messages,
        "timings": timings,
        "high": {"vertices": high.n_vertices, "faces": high.n_faces},
        "low": {"vertices": low.n_vertices, "faces": low.n_faces},
    }
    return BakeResult(
        maps=maps,
        uv_coverage=np.divide(n_cov, s.samples, dtype=np.float32).reshape(h, w),
        coverage=np.divide(n_hit, s.samples, dtype=np.float32).reshape(h, w),
        stats=stats,
        settings=s,
    )
