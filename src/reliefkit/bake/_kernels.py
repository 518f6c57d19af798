"""The bake's per-texel and per-hit loops, compiled (numba) and free of the GIL.

Why compiled: Open3D builds HIGH's Embree BVH on *one* core and holds the GIL for
the whole build (~0.6 s for 1.5M triangles, measured), and casts on every core.
Everything a bake adds to the rays -- HIGH's vertex normals, rasterising LOW in UV
space, interpolating LOW per sample, shading each hit -- is independent per item
but too fine-grained for numpy to run without Python in between. As ``nogil``
kernels the first three run on the idle core *during* the build (see
``_bake._Prefetch``), and shading costs a third of its numpy form.

Conventions are those of the modules that call these kernels:
:mod:`._raster` (texel coordinates, the conservative edge rule, overlap),
:mod:`._high` (Open3D's barycentrics ``(u, v)``: P = v0 (1 - u - v) + v1 u + v2 v),
:func:`._bake.encode_tangent` (the MikkTSpace inverse). Each kernel is compiled
once per machine (``cache=True``: the first call in a process loads it, ~0.1-0.3 s
for the first kernel, a few ms for the next ones) and called with one set of
argument types only, so that there is one compiled version to load.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# the core's kernel (importing it also loads numba's registries, see reliefkit.mesh._kernels)
from ..mesh import angle_weighted_normals

__all__ = [
    "raster_rows",
    "low_rays",
    "hit_normals",
    "encode_tangents",
    "shade_normals",
    "accumulate_hits",
    "ao_rays",
    "prefetch",
]

_NO_FACE = np.int32(np.iinfo(np.int32).max)
MISS = np.uint32(4294967295)  # Open3D's primitive id of a miss

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


def _check_index(index: np.ndarray, n: int, what: str) -> np.ndarray:
    """``index`` as int64, after checking it lies in [0, n): the kernels do not bounds-check (speed)."""
    index = np.ascontiguousarray(index, np.int64)
    if len(index) and (index.min() < 0 or index.max() >= n):
        raise IndexError(f"{what} index out of range [0, {n}): {index.min()}..{index.max()}")
    return index


def _offsets(offsets: np.ndarray | None, rows, w: int) -> tuple[np.ndarray, bool]:
    """The raster kernels' offsets argument: checked (rows, W, 2) float32, or a dummy without jitter."""
    if offsets is None:
        return np.zeros((1, 1, 2), np.float32), False
    off = np.ascontiguousarray(offsets, np.float32)
    if off.shape != (int(rows[1]) - int(rows[0]), int(w), 2):
        raise ValueError(
            f"offsets must have shape (rows, W, 2) = ({int(rows[1]) - int(rows[0])}, {int(w)}, 2), got {off.shape}"
        )
    return off, True


@_jit
def _segment(px, py, ax, ay, bx, by):
    # distance from p to the segment ab and the parameter in [0, 1] of the nearest point
    ex, ey = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    denom = ex * ex + ey * ey
    t = (wx * ex + wy * ey) / denom if denom > 0.0 else 0.0
    t = min(1.0, max(0.0, t))
    dx, dy = wx - t * ex, wy - t * ey
    return math.sqrt(dx * dx + dy * dy), t


@_jit
def _raster_rows(tri, inverse, altitude, ok, r0, r1, w, offsets, jitter, reach, inside_eps, overlap_eps, count_overlap):
    n = (r1 - r0) * w
    owner = np.full(n, _NO_FACE, np.int32)
    kind = np.zeros(n, np.uint8)  # 0 nothing, 1 within reach of a face, 2 inside a face
    best = np.empty(n, np.float64)
    bary = np.empty((n, 3), np.float32)
    strict = np.zeros(n, np.uint8)
    margin = reach + (0.5 if jitter else 0.0)
    for f in range(tri.shape[0]):
        if not ok[f]:
            continue
        ax, ay = tri[f, 0, 0], tri[f, 0, 1]
        bx, by = tri[f, 1, 0], tri[f, 1, 1]
        cx, cy = tri[f, 2, 0], tri[f, 2, 1]
        row0 = max(int(math.ceil(min(ay, by, cy) - margin)), r0)
        row1 = min(int(math.floor(max(ay, by, cy) + margin)), r1 - 1)
        col0 = max(int(math.ceil(min(ax, bx, cx) - margin)), 0)
        col1 = min(int(math.floor(max(ax, bx, cx) + margin)), w - 1)
        i00, i01, i10, i11 = inverse[f, 0], inverse[f, 1], inverse[f, 2], inverse[f, 3]
        h0, h1, h2 = altitude[f, 0], altitude[f, 1], altitude[f, 2]
        for r in range(row0, row1 + 1):
            base = (r - r0) * w
            for c in range(col0, col1 + 1):
                i = base + c
                px = float(c)
                py = float(r)
                if jitter:
                    px += offsets[r - r0, c, 0]
                    py += offsets[r - r0, c, 1]
                dx, dy = px - ax, py - ay
                l1 = i00 * dx + i01 * dy
                l2 = i10 * dx + i11 * dy
                l0 = 1.0 - l1 - l2
                # a lower bound of the distance to the face (exact off an edge's interior), <= 0 inside
                lower = max(-l0 * h0, -l1 * h1, -l2 * h2)
                if lower <= inside_eps:
                    if count_overlap and lower < -overlap_eps and strict[i] < 255:
                        strict[i] += 1
                    if kind[i] != 2:  # faces run in ascending order: the first inside is the lowest
                        kind[i] = 2
                        owner[i] = f
                        bary[i, 0], bary[i, 1], bary[i, 2] = l0, l1, l2
                elif kind[i] != 2 and lower <= reach:
                    d_ab, t_ab = _segment(px, py, ax, ay, bx, by)
                    d_bc, t_bc = _segment(px, py, bx, by, cx, cy)
                    d_ca, t_ca = _segment(px, py, cx, cy, ax, ay)
                    dist = min(d_ab, d_bc, d_ca)
                    # strictly nearer: a tie keeps the lower face, seen first
                    if dist <= reach and (kind[i] == 0 or dist < best[i]):
                        kind[i] = 1
                        owner[i] = f
                        best[i] = dist
                        if d_ab == dist:
                            bary[i, 0], bary[i, 1], bary[i, 2] = 1.0 - t_ab, t_ab, 0.0
                        elif d_bc == dist:
                            bary[i, 0], bary[i, 1], bary[i, 2] = 0.0, 1.0 - t_bc, t_bc
                        else:
                            bary[i, 0], bary[i, 1], bary[i, 2] = t_ca, 0.0, 1.0 - t_ca
    k = 0
    overlap = 0
    for i in range(n):
        if kind[i] != 0:
            k += 1
        if strict[i] > 1:
            overlap += 1
    index = np.empty(k, np.int64)
    face = np.empty(k, np.int64)
    out_bary = np.empty((k, 3), np.float32)
    inside = np.empty(k, np.bool_)
    j = 0
    for i in range(n):
        if kind[i] != 0:
            index[j] = i
            face[j] = owner[i]
            out_bary[j, 0], out_bary[j, 1], out_bary[j, 2] = bary[i, 0], bary[i, 1], bary[i, 2]
            inside[j] = kind[i] == 2
            j += 1
    return index, face, out_bary, inside, overlap


def raster_rows(tri, inverse, altitude, ok, rows, w, offsets, reach, inside_eps, overlap_eps, count_overlap):
    """Covering face and barycentrics of each texel sample of rows ``[r0, r1)`` (see :mod:`._raster`).

    Returns ``(index, face, bary, inside, overlap)`` as :class:`._raster.Fragments` holds them.
    ``offsets`` is (rows, W, 2) float32 or None (texel centres).
    """
    off, jitter = _offsets(offsets, rows, w)
    return _raster_rows(
        tri,
        inverse,
        altitude,
        ok,
        int(rows[0]),
        int(rows[1]),
        int(w),
        off,
        jitter,
        float(reach),
        float(inside_eps),
        float(overlap_eps),
        bool(count_overlap),
    )


@_jit
def _low_rays(table, face, bary, front, cage):
    k = face.shape[0]
    c = table.shape[2]
    values = np.empty((k, c), np.float32)
    rays = np.empty((k, 6), np.float32)
    reach = np.empty(k, np.float32)
    for i in range(k):
        f = face[i]
        b0, b1, b2 = bary[i, 0], bary[i, 1], bary[i, 2]
        for j in range(c):
            values[i, j] = b0 * table[f, 0, j] + b1 * table[f, 1, j] + b2 * table[f, 2, j]
        px, py, pz = values[i, 0], values[i, 1], values[i, 2]
        nx, ny, nz = values[i, 3], values[i, 4], values[i, 5]
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0:
            nx, ny, nz = nx / length, ny / length, nz / length
        if cage < 0:
            rays[i, 0], rays[i, 1], rays[i, 2] = px + front * nx, py + front * ny, pz + front * nz
            rays[i, 3], rays[i, 4], rays[i, 5] = -nx, -ny, -nz
            reach[i] = front
        else:
            qx, qy, qz = values[i, cage], values[i, cage + 1], values[i, cage + 2]
            dx, dy, dz = px - qx, py - qy, pz - qz
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            rays[i, 0], rays[i, 1], rays[i, 2] = qx, qy, qz
            if dist <= 1e-12:  # the cage touches LOW here: along -n
                rays[i, 3], rays[i, 4], rays[i, 5] = -nx, -ny, -nz
            else:
                rays[i, 3], rays[i, 4], rays[i, 5] = dx / dist, dy / dist, dz / dist
            reach[i] = dist
    return values, rays, reach


def low_rays(
    table: np.ndarray, face: np.ndarray, bary: np.ndarray, front: float, cage: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LOW interpolated at fragments, and the ray of each (see ``_bake._Low`` and ``_bake._rays``).

    Returns ``values`` (k, C), ``rays`` (k, 6) and each ray's front part ``reach`` (k,),
    all float32; ``cage`` is the first column of the cage's position, or -1.
    """
    return _low_rays(
        table,
        _check_index(face, len(table), "LOW face"),
        np.ascontiguousarray(bary, np.float32),
        np.float32(front),
        int(cage),
    )


@_jit
def _hit_normal(faces, normals, f, u, v):
    # the bare barycentric blend of HIGH's unit vertex normals at Open3D's (u, v)
    w0 = 1.0 - u - v
    i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
    return (
        w0 * normals[i, 0] + u * normals[j, 0] + v * normals[k, 0],
        w0 * normals[i, 1] + u * normals[j, 1] + v * normals[k, 1],
        w0 * normals[i, 2] + u * normals[j, 2] + v * normals[k, 2],
    )


@_jit
def _encode(nx, ny, nz, tx, ty, tz, ts, mx, my, mz, singular):
    # (x, y, z) ~ ((n.T)|N|^2 - (n.N)(N.T), s n.(N x T), (n.N)|T|^2 - (n.T)(N.T)), normalised;
    # (0, 0, 1) for a singular frame (|N x T| <= singular |N||T|)
    nt = nx * tx + ny * ty + nz * tz
    nn = nx * mx + ny * my + nz * mz
    mt = mx * tx + my * ty + mz * tz
    mm = mx * mx + my * my + mz * mz
    tt = tx * tx + ty * ty + tz * tz
    cx, cy, cz = my * tz - mz * ty, mz * tx - mx * tz, mx * ty - my * tx
    x = nt * mm - nn * mt
    y = nx * cx + ny * cy + nz * cz
    if ts < 0:
        y = -y
    z = nn * tt - nt * mt
    length = math.sqrt(x * x + y * y + z * z)
    if (cx * cx + cy * cy + cz * cz) <= singular * singular * tt * mm or length == 0:
        return np.float32(0.0), np.float32(0.0), np.float32(1.0)
    return x / length, y / length, z / length


@_jit
def _hit_normals(faces, normals, face, uv, unit):
    k = face.shape[0]
    out = np.empty((k, 3), np.float32)
    for i in range(k):
        x, y, z = _hit_normal(faces, normals, face[i], uv[i, 0], uv[i, 1])
        if unit:
            length = math.sqrt(x * x + y * y + z * z)
            if length > 0:
                x, y, z = x / length, y / length, z / length
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
    return out


def hit_normals(faces: np.ndarray, normals: np.ndarray, face: np.ndarray, uv: np.ndarray, unit: bool) -> np.ndarray:
    """HIGH's smooth normals at hits (see ``_high.HighSurface.hit_normals``), shape (k, 3), float32."""
    return _hit_normals(
        faces, normals, _check_index(face, len(faces), "HIGH face"), np.ascontiguousarray(uv, np.float32), bool(unit)
    )


@_jit
def _encode_tangents(n, t, m, singular):
    k = n.shape[0]
    out = np.empty((k, 3), np.float32)
    for i in range(k):
        out[i, 0], out[i, 1], out[i, 2] = _encode(
            n[i, 0], n[i, 1], n[i, 2], t[i, 0], t[i, 1], t[i, 2], t[i, 3], m[i, 0], m[i, 1], m[i, 2], singular
        )
    return out


def encode_tangents(n: np.ndarray, t: np.ndarray, m: np.ndarray, singular: float) -> np.ndarray:
    """Per row, :func:`._bake.encode_tangent` of world normal ``n``, tangent+sign ``t``, normal ``m``."""
    return _encode_tangents(
        np.ascontiguousarray(n, np.float32),
        np.ascontiguousarray(t, np.float32),
        np.ascontiguousarray(m, np.float32),
        np.float32(singular),
    )


@_jit
def _shade_normals(acc, idx, faces, normals, face, uv, values, tangent_col, singular, first):
    # one hit per row: HIGH's normal at the hit, in LOW's tangent frame (tangent_col >= 0: the column
    # of LOW's interpolated tangent and sign, LOW's normal in columns 3..5) or in object space (unit)
    for i in range(face.shape[0]):
        x, y, z = _hit_normal(faces, normals, face[i], uv[i, 0], uv[i, 1])
        if tangent_col >= 0:
            c = tangent_col
            x, y, z = _encode(
                x,
                y,
                z,
                values[i, c],
                values[i, c + 1],
                values[i, c + 2],
                values[i, c + 3],
                values[i, 3],
                values[i, 4],
                values[i, 5],
                singular,
            )
        else:
            length = math.sqrt(x * x + y * y + z * z)
            if length > 0:
                x, y, z = x / length, y / length, z / length
        r = idx[i]
        if first:
            acc[r, 0], acc[r, 1], acc[r, 2] = x, y, z
        else:
            acc[r, 0] += x
            acc[r, 1] += y
            acc[r, 2] += z


def shade_normals(
    acc: np.ndarray,
    idx: np.ndarray,
    faces: np.ndarray,
    normals: np.ndarray,
    face: np.ndarray,
    uv: np.ndarray,
    values: np.ndarray,
    tangent_col: int,
    singular: float,
    first: bool,
) -> None:
    """Add (or with ``first`` store) each hit's encoded normal into rows ``idx`` of ``acc`` (n, 3) float32."""
    _shade_normals(
        acc,
        _check_index(idx, len(acc), "texel"),
        faces,
        normals,
        _check_index(face, len(faces), "HIGH face"),
        np.ascontiguousarray(uv, np.float32),
        np.ascontiguousarray(values, np.float32),
        int(tangent_col),
        np.float32(singular),
        bool(first),
    )


@_jit
def _ao_rays(points, normals, u1, u2, base_u, base_v, eps):
    k = points.shape[0]
    n = base_u.shape[0]
    rays = np.empty((k * n, 6), np.float32)
    for i in range(k):
        nx, ny, nz = np.float64(normals[i, 0]), np.float64(normals[i, 1]), np.float64(normals[i, 2])
        # two unit vectors completing n to an orthonormal frame: Duff et al. 2017, "Building an
        # Orthonormal Basis, Revisited" (branch-free Frisvad)
        sign = 1.0 if nz >= 0 else -1.0
        a = -1.0 / (sign + nz)
        b = nx * ny * a
        t1x, t1y, t1z = 1.0 + sign * nx * nx * a, sign * b, -sign * nx
        t2x, t2y, t2z = b, sign + ny * ny * a, -ny
        ox, oy, oz = points[i, 0] + eps * nx, points[i, 1] + eps * ny, points[i, 2] + eps * nz
        for j in range(n):
            r1 = (base_u[j] + u1[i]) % 1.0
            phi = 2.0 * np.pi * ((base_v[j] + u2[i]) % 1.0)
            s1 = math.sqrt(r1)
            da, db, dc = s1 * math.cos(phi), s1 * math.sin(phi), math.sqrt(1.0 - r1)
            row = i * n + j
            rays[row, 0], rays[row, 1], rays[row, 2] = ox, oy, oz
            rays[row, 3] = da * t1x + db * t2x + dc * nx
            rays[row, 4] = da * t1y + db * t2y + dc * ny
            rays[row, 5] = da * t1z + db * t2z + dc * nz
    return rays


def ao_rays(
    points: np.ndarray,
    normals: np.ndarray,
    u1: np.ndarray,
    u2: np.ndarray,
    base_u: np.ndarray,
    base_v: np.ndarray,
    eps: float,
) -> np.ndarray:
    """Cosine-weighted hemisphere rays of each point, (k * n, 6) float32 (see ``_high.HighSurface.unoccluded``).

    Ray j of point i maps the Hammersley point (base_u[j], base_v[j]), rotated by
    (u1[i], u2[i]) modulo 1, to the hemisphere around unit normal i (float64
    inside); it starts ``eps`` above the point.
    """
    return _ao_rays(
        np.ascontiguousarray(points, np.float32),
        np.ascontiguousarray(normals, np.float32),
        np.ascontiguousarray(u1, np.float64),
        np.ascontiguousarray(u2, np.float64),
        np.ascontiguousarray(base_u, np.float64),
        np.ascontiguousarray(base_v, np.float64),
        float(eps),
    )


@_jit
def _accumulate_hits(idx, t, face, reach, rear, height_sum, n_hit, n_valid, hit):
    misses = 0
    for i in range(face.shape[0]):
        ok = face[i] != MISS and t[i] <= reach[i] + rear
        hit[i] = ok
        if ok:
            r = idx[i]
            n_hit[r] += 1
            n_valid[r] += 1
            height_sum[r] += reach[i] - t[i]
        else:
            misses += 1
    return misses


def accumulate_hits(
    idx: np.ndarray,
    t: np.ndarray,
    face: np.ndarray,
    reach: np.ndarray,
    rear: float,
    height_sum: np.ndarray,
    n_hit: np.ndarray,
    n_valid: np.ndarray,
) -> tuple[np.ndarray, int]:
    """Count the rays that hit inside the window and add their heights (``reach - t``) at rows ``idx``.

    Returns the hit mask (k,) and the number of misses; a miss changes no sum.
    """
    hit = np.empty(len(face), np.bool_)
    misses = _accumulate_hits(
        _check_index(idx, len(n_hit), "texel"), t, face, reach, np.float32(rear), height_sum, n_hit, n_valid, hit
    )
    return hit, int(misses)


@_jit
def _prefetch(
    started,
    vertices,
    faces,
    normals,
    tri,
    inverse,
    altitude,
    ok,
    r0,
    r1,
    w,
    offsets,
    jitter,
    reach,
    inside_eps,
    overlap_eps,
    count_overlap,
):
    started[0] = 1
    angle_weighted_normals(vertices, faces, normals)
    return _raster_rows(
        tri, inverse, altitude, ok, r0, r1, w, offsets, jitter, reach, inside_eps, overlap_eps, count_overlap
    )


def prefetch(
    started,
    vertices,
    faces,
    normals,
    tri,
    inverse,
    altitude,
    ok,
    rows,
    w,
    offsets,
    reach,
    inside_eps,
    overlap_eps,
    count_overlap,
):
    """HIGH's vertex normals into ``normals`` and :func:`raster_rows`, in one call that holds no GIL.

    ``started[0]`` (a uint8 array) turns 1 once the kernel runs, i.e. once the
    caller may let Open3D take the GIL.
    """
    off, jitter = _offsets(offsets, rows, w)
    # no index check here: HIGH's faces come from a Mesh, which checked them (10 ms saved before the build)
    return _prefetch(
        started,
        np.ascontiguousarray(vertices, np.float64),
        np.ascontiguousarray(faces, np.int32),
        normals,
        tri,
        inverse,
        altitude,
        ok,
        int(rows[0]),
        int(rows[1]),
        int(w),
        off,
        jitter,
        float(reach),
        float(inside_eps),
        float(overlap_eps),
        bool(count_overlap),
    )
