# cython: language_level=3
"""The bake's per-texel and per-hit loops, compiled and free of the GIL.

Why compiled: Open3D builds HIGH's Embree BVH on *one* core and holds the GIL for
the whole build (~0.6 s for 1.5M triangles, measured), and casts on every core.
Everything a bake adds to the rays -- HIGH's vertex normals, rasterising LOW in UV
space, interpolating LOW per sample, shading each hit -- is independent per item
but too fine-grained for numpy to run without Python in between. As kernels that
release the GIL the first three run on the idle core *during* the build (see
``_bake._Prefetch``), and shading costs a third of its numpy form.

Conventions are those of the modules that call these kernels:
:mod:`._raster` (texel coordinates, the conservative edge rule, overlap),
:mod:`._high` (Open3D's barycentrics ``(u, v)``: P = v0 (1 - u - v) + v1 u + v2 v),
:func:`._bake.encode_tangent` (the MikkTSpace inverse). Compiled when reliefkit
is installed (``setup.py``). The Python wrappers check index ranges and shapes
and allocate the outputs; the loops run without the GIL and do not bounds-check.
Each argument has one dtype (the one the callers pass); the float32 and float64
steps of every formula are those of the first (numba) version of these kernels,
so that bakes stay the same bytes.
"""

from libc.math cimport M_PI, ceil, cos, floor, fmod, sin, sqrt
from libc.stdint cimport int32_t, int64_t, uint8_t, uint32_t

import numpy as np

from ..mesh._kernels cimport angle_weighted_normals_into

__all__ = [
    "raster_rows",
    "low_rays",
    "hit_normals",
    "encode_tangents",
    "shade_normals",
    "accumulate_hits",
    "front_facing",
    "ao_rays",
    "prefetch",
]

MISS = np.uint32(4294967295)  # Open3D's primitive id of a miss
cdef uint32_t _MISS = 0xFFFFFFFF

ctypedef fused real:
    float
    double


def _check_index(index, n, what):
    """``index`` as int64, after checking it lies in [0, n): the kernels do not bounds-check (speed)."""
    index = np.ascontiguousarray(index, np.int64)
    if len(index) and (index.min() < 0 or index.max() >= n):
        raise IndexError(f"{what} index out of range [0, {n}): {index.min()}..{index.max()}")
    return index


def _offsets(offsets, rows, w):
    """The raster kernels' offsets argument: checked (rows, W, 2) float32, or a dummy without jitter."""
    if offsets is None:
        return np.zeros((1, 1, 2), np.float32), False
    off = np.ascontiguousarray(offsets, np.float32)
    if off.shape != (int(rows[1]) - int(rows[0]), int(w), 2):
        raise ValueError(
            f"offsets must have shape (rows, W, 2) = ({int(rows[1]) - int(rows[0])}, {int(w)}, 2), got {off.shape}"
        )
    return off, True


# ---------------------------------------------------------------------------------------------------------------------
# rasterising LOW in UV space (see ._raster)


cdef inline double _segment(double px, double py, double ax, double ay, double bx, double by,
                            double* t_out) noexcept nogil:
    # distance from p to the segment ab, and in t_out the parameter in [0, 1] of the nearest point
    cdef double ex = bx - ax, ey = by - ay
    cdef double wx = px - ax, wy = py - ay
    cdef double denom = ex * ex + ey * ey
    cdef double t = (wx * ex + wy * ey) / denom if denom > 0.0 else 0.0
    t = min(1.0, max(0.0, t))
    cdef double dx = wx - t * ex, dy = wy - t * ey
    t_out[0] = t
    return sqrt(dx * dx + dy * dy)


cdef Py_ssize_t _raster_pass(
    const double[:, :, ::1] tri,
    const double[:, ::1] inverse,
    const double[:, ::1] altitude,
    const uint8_t[::1] ok,
    Py_ssize_t r0,
    Py_ssize_t r1,
    Py_ssize_t w,
    const float[:, :, ::1] offsets,
    bint jitter,
    double reach,
    double inside_eps,
    double overlap_eps,
    bint count_overlap,
    int32_t[::1] owner,
    uint8_t[::1] kind,
    double[::1] best,
    float[:, ::1] bary,
    uint8_t[::1] strict,
    Py_ssize_t* overlap_out,
) noexcept nogil:
    # the owner of each texel of the band into the work arrays (kind and strict zeroed by the caller:
    # kind 0 nothing, 1 within reach of a face, 2 inside a face); returns the texels covered, and in
    # overlap_out those strictly inside two faces or more
    cdef Py_ssize_t n = (r1 - r0) * w
    cdef double margin = reach + (0.5 if jitter else 0.0)
    cdef Py_ssize_t f, r, c, i, base, row0, row1, col0, col1, k, overlap
    cdef double ax, ay, bx, by, cx, cy, i00, i01, i10, i11, h0, h1, h2
    cdef double px, py, dx, dy, l0, l1, l2, lower, d_ab, d_bc, d_ca, t_ab, t_bc, t_ca, dist
    for f in range(tri.shape[0]):
        if not ok[f]:
            continue
        ax = tri[f, 0, 0]
        ay = tri[f, 0, 1]
        bx = tri[f, 1, 0]
        by = tri[f, 1, 1]
        cx = tri[f, 2, 0]
        cy = tri[f, 2, 1]
        row0 = max(<Py_ssize_t>ceil(min(ay, by, cy) - margin), r0)
        row1 = min(<Py_ssize_t>floor(max(ay, by, cy) + margin), r1 - 1)
        col0 = max(<Py_ssize_t>ceil(min(ax, bx, cx) - margin), <Py_ssize_t>0)
        col1 = min(<Py_ssize_t>floor(max(ax, bx, cx) + margin), w - 1)
        i00 = inverse[f, 0]
        i01 = inverse[f, 1]
        i10 = inverse[f, 2]
        i11 = inverse[f, 3]
        h0 = altitude[f, 0]
        h1 = altitude[f, 1]
        h2 = altitude[f, 2]
        for r in range(row0, row1 + 1):
            base = (r - r0) * w
            for c in range(col0, col1 + 1):
                i = base + c
                px = <double>c
                py = <double>r
                if jitter:
                    px += offsets[r - r0, c, 0]
                    py += offsets[r - r0, c, 1]
                dx = px - ax
                dy = py - ay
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
                        owner[i] = <int32_t>f
                        bary[i, 0] = <float>l0
                        bary[i, 1] = <float>l1
                        bary[i, 2] = <float>l2
                elif kind[i] != 2 and lower <= reach:
                    d_ab = _segment(px, py, ax, ay, bx, by, &t_ab)
                    d_bc = _segment(px, py, bx, by, cx, cy, &t_bc)
                    d_ca = _segment(px, py, cx, cy, ax, ay, &t_ca)
                    dist = min(d_ab, d_bc, d_ca)
                    # strictly nearer: a tie keeps the lower face, seen first
                    if dist <= reach and (kind[i] == 0 or dist < best[i]):
                        kind[i] = 1
                        owner[i] = <int32_t>f
                        best[i] = dist
                        if d_ab == dist:
                            bary[i, 0] = <float>(1.0 - t_ab)
                            bary[i, 1] = <float>t_ab
                            bary[i, 2] = 0.0
                        elif d_bc == dist:
                            bary[i, 0] = 0.0
                            bary[i, 1] = <float>(1.0 - t_bc)
                            bary[i, 2] = <float>t_bc
                        else:
                            bary[i, 0] = <float>t_ca
                            bary[i, 1] = 0.0
                            bary[i, 2] = <float>(1.0 - t_ca)
    k = 0
    overlap = 0
    for i in range(n):
        if kind[i] != 0:
            k += 1
        if strict[i] > 1:
            overlap += 1
    overlap_out[0] = overlap
    return k


cdef void _raster_compact(
    const uint8_t[::1] kind,
    const int32_t[::1] owner,
    const float[:, ::1] bary,
    int64_t[::1] index,
    int64_t[::1] face,
    float[:, ::1] out_bary,
    uint8_t[::1] inside,
) noexcept nogil:
    # the covered texels of the work arrays, in ascending order, into the first k rows of the outputs
    cdef Py_ssize_t i, j = 0
    for i in range(kind.shape[0]):
        if kind[i] != 0:
            index[j] = i
            face[j] = owner[i]
            out_bary[j, 0] = bary[i, 0]
            out_bary[j, 1] = bary[i, 1]
            out_bary[j, 2] = bary[i, 2]
            inside[j] = kind[i] == 2
            j += 1


def _raster_work(n):
    """The raster pass's work arrays for a band of ``n`` texels: owner, kind, best, bary, strict."""
    return (
        np.empty(n, np.int32),  # read only where kind != 0
        np.zeros(n, np.uint8),
        np.empty(n, np.float64),  # read only where kind == 1
        np.empty((n, 3), np.float32),
        np.zeros(n, np.uint8),
    )


def _raster_outputs(k):
    """index, face, bary, inside of ``k`` fragments (inside as bool, and its uint8 view for the kernel)."""
    inside = np.empty(k, np.bool_)
    return np.empty(k, np.int64), np.empty(k, np.int64), np.empty((k, 3), np.float32), inside, inside.view(np.uint8)


def raster_rows(tri, inverse, altitude, ok, rows, w, offsets, reach, inside_eps, overlap_eps, count_overlap):
    """Covering face and barycentrics of each texel sample of rows ``[r0, r1)`` (see :mod:`._raster`).

    Returns ``(index, face, bary, inside, overlap)`` as :class:`._raster.Fragments` holds them.
    ``tri`` (m, 3, 2), ``inverse`` (m, 4) and ``altitude`` (m, 3) are float64 and
    ``ok`` (m,) bool, as ``_raster.Triangles.arrays`` gives them; ``offsets`` is
    (rows, W, 2) float32 or None (texel centres).
    """
    off, jitter = _offsets(offsets, rows, w)
    cdef Py_ssize_t r0 = int(rows[0]), r1 = int(rows[1]), width = int(w)
    owner_a, kind_a, best_a, bary_a, strict_a = _raster_work((r1 - r0) * width)
    cdef const double[:, :, ::1] tri_v = tri
    cdef const double[:, ::1] inverse_v = inverse, altitude_v = altitude
    cdef const uint8_t[::1] ok_v = np.ascontiguousarray(ok, np.bool_).view(np.uint8)
    cdef const float[:, :, ::1] off_v = off
    cdef int32_t[::1] owner = owner_a
    cdef uint8_t[::1] kind = kind_a, strict = strict_a
    cdef double[::1] best = best_a
    cdef float[:, ::1] bary = bary_a
    cdef bint jit = jitter, count = bool(count_overlap)
    cdef double reach_d = float(reach), inside_d = float(inside_eps), overlap_d = float(overlap_eps)
    cdef Py_ssize_t k, overlap = 0
    with nogil:
        k = _raster_pass(tri_v, inverse_v, altitude_v, ok_v, r0, r1, width, off_v, jit, reach_d, inside_d, overlap_d,
                         count, owner, kind, best, bary, strict, &overlap)
    index_a, face_a, out_bary_a, inside_a, inside_u8 = _raster_outputs(k)
    cdef int64_t[::1] index = index_a, face = face_a
    cdef float[:, ::1] out_bary = out_bary_a
    cdef uint8_t[::1] inside = inside_u8
    with nogil:
        _raster_compact(kind, owner, bary, index, face, out_bary, inside)
    return index_a, face_a, out_bary_a, inside_a, overlap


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
    caller may let Open3D take the GIL: everything that needs the GIL (checks,
    every allocation) is done before. ``normals`` is (V, 3) float32, filled as by
    :func:`reliefkit.mesh.vertex_normals`. The fragments are views of the first
    rows of arrays sized for the whole band (the memory of the rest is never touched).
    """
    off, jitter = _offsets(offsets, rows, w)
    # no index check here: HIGH's faces come from a Mesh, which checked them (10 ms saved before the build)
    cdef const double[:, ::1] v = np.ascontiguousarray(vertices, np.float64)
    cdef const int[:, ::1] f = np.ascontiguousarray(faces, np.int32)
    cdef float[:, ::1] out = normals
    if out.shape[0] != v.shape[0]:
        raise ValueError(f"normals must have shape ({v.shape[0]}, 3), got {normals.shape}")
    cdef double[:, ::1] acc = np.zeros((v.shape[0], 3))
    cdef Py_ssize_t r0 = int(rows[0]), r1 = int(rows[1]), width = int(w)
    cdef Py_ssize_t n = (r1 - r0) * width
    owner_a, kind_a, best_a, bary_a, strict_a = _raster_work(n)
    index_a, face_a, out_bary_a, inside_a, inside_u8 = _raster_outputs(n)
    cdef const double[:, :, ::1] tri_v = tri
    cdef const double[:, ::1] inverse_v = inverse, altitude_v = altitude
    cdef const uint8_t[::1] ok_v = np.ascontiguousarray(ok, np.bool_).view(np.uint8)
    cdef const float[:, :, ::1] off_v = off
    cdef int32_t[::1] owner = owner_a
    cdef uint8_t[::1] kind = kind_a, strict = strict_a
    cdef double[::1] best = best_a
    cdef float[:, ::1] bary = bary_a
    cdef int64_t[::1] index = index_a, face = face_a
    cdef float[:, ::1] out_bary = out_bary_a
    cdef uint8_t[::1] inside = inside_u8
    cdef bint jit = jitter, count = bool(count_overlap)
    cdef double reach_d = float(reach), inside_d = float(inside_eps), overlap_d = float(overlap_eps)
    cdef Py_ssize_t k, overlap = 0
    cdef uint8_t[::1] flag = started
    flag[0] = 1
    with nogil:
        angle_weighted_normals_into(v, f, acc, out)
        k = _raster_pass(tri_v, inverse_v, altitude_v, ok_v, r0, r1, width, off_v, jit, reach_d, inside_d, overlap_d,
                         count, owner, kind, best, bary, strict, &overlap)
        _raster_compact(kind, owner, bary, index, face, out_bary, inside)
    return index_a[:k], face_a[:k], out_bary_a[:k], inside_a[:k], overlap


# ---------------------------------------------------------------------------------------------------------------------
# LOW at fragments, HIGH at hits


def low_rays(const float[:, :, ::1] table, face, bary, front, cage):
    """LOW interpolated at fragments, and the ray of each (see ``_bake._Low`` and ``_bake._rays``).

    ``table`` is (m, 3, C) float32. Returns ``values`` (k, C), ``rays`` (k, 6) and
    each ray's front part ``reach`` (k,), all float32; ``cage`` is the first column
    of the cage's position, or -1.
    """
    face_a = _check_index(face, table.shape[0], "LOW face")
    cdef const int64_t[::1] fv = face_a
    cdef const float[:, ::1] b = np.ascontiguousarray(bary, np.float32)
    cdef Py_ssize_t k = fv.shape[0], c = table.shape[2], i, j
    cdef int64_t q
    cdef float fr = np.float32(front)
    cdef Py_ssize_t cg = int(cage)
    values_a = np.empty((k, c), np.float32)
    rays_a = np.empty((k, 6), np.float32)
    reach_a = np.empty(k, np.float32)
    cdef float[:, ::1] values = values_a, rays = rays_a
    cdef float[::1] reach = reach_a
    cdef float b0, b1, b2, px, py, pz, nx, ny, nz, length, qx, qy, qz, dx, dy, dz, dist
    with nogil:
        for i in range(k):
            q = fv[i]
            b0 = b[i, 0]
            b1 = b[i, 1]
            b2 = b[i, 2]
            for j in range(c):
                values[i, j] = b0 * table[q, 0, j] + b1 * table[q, 1, j] + b2 * table[q, 2, j]
            px = values[i, 0]
            py = values[i, 1]
            pz = values[i, 2]
            nx = values[i, 3]
            ny = values[i, 4]
            nz = values[i, 5]
            length = sqrt(nx * nx + ny * ny + nz * nz)  # of a float32 sum, rounded to float32: sqrtf
            if length > 0:
                nx = nx / length
                ny = ny / length
                nz = nz / length
            if cg < 0:
                rays[i, 0] = px + fr * nx
                rays[i, 1] = py + fr * ny
                rays[i, 2] = pz + fr * nz
                rays[i, 3] = -nx
                rays[i, 4] = -ny
                rays[i, 5] = -nz
                reach[i] = fr
            else:
                qx = values[i, cg]
                qy = values[i, cg + 1]
                qz = values[i, cg + 2]
                dx = px - qx
                dy = py - qy
                dz = pz - qz
                dist = sqrt(dx * dx + dy * dy + dz * dz)
                rays[i, 0] = qx
                rays[i, 1] = qy
                rays[i, 2] = qz
                if dist <= 1e-12:  # the cage touches LOW here: along -n
                    rays[i, 3] = -nx
                    rays[i, 4] = -ny
                    rays[i, 5] = -nz
                else:
                    rays[i, 3] = dx / dist
                    rays[i, 4] = dy / dist
                    rays[i, 5] = dz / dist
                reach[i] = dist
    return values_a, rays_a, reach_a


def front_facing(const double[:, ::1] vertices, const int[:, ::1] faces, face, ray, const float[:, ::1] rays,
                 orientation):
    """Whether each listed hit is on the front of its HIGH face: the face's normal against the ray.

    ``vertices`` (V, 3) float64 and ``faces`` (n, 3) int32 are HIGH's; hit i is on face
    ``face[i]`` (Open3D's primitive id) of ray ``ray[i]`` (a row of ``rays``, (k, 6) float32:
    origin and direction). The face normal is ``(v1 - v0) x (v2 - v0)`` times ``orientation``
    (+1, or -1 for a HIGH wound inside out); an edge-on face (dot 0) is not in front.
    Returns (h,) bool.
    """
    face_a = _check_index(face, faces.shape[0], "HIGH face")
    ray_a = _check_index(ray, rays.shape[0], "ray")
    cdef const int64_t[::1] fv = face_a, rv = ray_a
    cdef double sign = float(orientation)
    cdef Py_ssize_t n = fv.shape[0], i
    cdef int64_t f, r
    cdef int a, b, c
    cdef double ex, ey, ez, gx, gy, gz
    out_a = np.empty(n, np.bool_)
    cdef uint8_t[::1] out = out_a.view(np.uint8)
    with nogil:
        for i in range(n):
            f = fv[i]
            r = rv[i]
            a = faces[f, 0]
            b = faces[f, 1]
            c = faces[f, 2]
            ex = vertices[b, 0] - vertices[a, 0]
            ey = vertices[b, 1] - vertices[a, 1]
            ez = vertices[b, 2] - vertices[a, 2]
            gx = vertices[c, 0] - vertices[a, 0]
            gy = vertices[c, 1] - vertices[a, 1]
            gz = vertices[c, 2] - vertices[a, 2]
            out[i] = sign * ((ey * gz - ez * gy) * rays[r, 3] + (ez * gx - ex * gz) * rays[r, 4]
                             + (ex * gy - ey * gx) * rays[r, 5]) < 0.0
    return out_a


cdef inline void _hit_normal(const int[:, ::1] faces, const float[:, ::1] normals, int64_t f, float u, float v,
                             double* x, double* y, double* z) noexcept nogil:
    # the bare barycentric blend of HIGH's unit vertex normals at Open3D's (u, v); the weight of
    # corner 0 in float64, the products u n1 and v n2 in float32 (as numba typed them)
    cdef double w0 = 1.0 - u - v
    cdef int i = faces[f, 0], j = faces[f, 1], k = faces[f, 2]
    x[0] = w0 * normals[i, 0] + u * normals[j, 0] + v * normals[k, 0]
    y[0] = w0 * normals[i, 1] + u * normals[j, 1] + v * normals[k, 1]
    z[0] = w0 * normals[i, 2] + u * normals[j, 2] + v * normals[k, 2]


cdef inline void _encode(real nx, real ny, real nz, float tx, float ty, float tz, float ts, float mx, float my,
                         float mz, float singular, real* x_out, real* y_out, real* z_out) noexcept nogil:
    # (x, y, z) ~ ((n.T)|N|^2 - (n.N)(N.T), s n.(N x T), (n.N)|T|^2 - (n.T)(N.T)), normalised;
    # (0, 0, 1) for a singular frame (|N x T| <= singular |N||T|). The frame's own products are
    # float32, those with n in n's precision
    cdef real nt = nx * tx + ny * ty + nz * tz
    cdef real nn = nx * mx + ny * my + nz * mz
    cdef float mt = mx * tx + my * ty + mz * tz
    cdef float mm = mx * mx + my * my + mz * mz
    cdef float tt = tx * tx + ty * ty + tz * tz
    cdef float cx = my * tz - mz * ty, cy = mz * tx - mx * tz, cz = mx * ty - my * tx
    cdef real x = nt * mm - nn * mt
    cdef real y = nx * cx + ny * cy + nz * cz
    if ts < 0:
        y = -y
    cdef real z = nn * tt - nt * mt
    cdef real length = sqrt(x * x + y * y + z * z)  # rounded to n's precision: sqrtf for float32
    if (cx * cx + cy * cy + cz * cz) <= singular * singular * tt * mm or length == 0:
        x_out[0] = 0.0
        y_out[0] = 0.0
        z_out[0] = 1.0
    else:
        x_out[0] = x / length
        y_out[0] = y / length
        z_out[0] = z / length


def hit_normals(const int[:, ::1] faces, const float[:, ::1] normals, face, uv, unit):
    """HIGH's smooth normals at hits (see ``_high.HighSurface.hit_normals``), shape (k, 3), float32.

    ``faces`` (n, 3) int32 and ``normals`` (V, 3) float32 are HIGH's; ``face`` and
    ``uv`` are Open3D's primitive ids and barycentrics.
    """
    face_a = _check_index(face, faces.shape[0], "HIGH face")
    cdef const int64_t[::1] fv = face_a
    cdef const float[:, ::1] uvv = np.ascontiguousarray(uv, np.float32)
    cdef bint unit_b = bool(unit)
    cdef Py_ssize_t k = fv.shape[0], i
    out_a = np.empty((k, 3), np.float32)
    cdef float[:, ::1] out = out_a
    cdef double x, y, z, length
    with nogil:
        for i in range(k):
            _hit_normal(faces, normals, fv[i], uvv[i, 0], uvv[i, 1], &x, &y, &z)
            if unit_b:
                length = sqrt(x * x + y * y + z * z)
                if length > 0:
                    x = x / length
                    y = y / length
                    z = z / length
            out[i, 0] = <float>x
            out[i, 1] = <float>y
            out[i, 2] = <float>z
    return out_a


def encode_tangents(n, t, m, singular):
    """Per row, :func:`._bake.encode_tangent` of world normal ``n``, tangent+sign ``t``, normal ``m``.

    All float32: ``n`` (k, 3), ``t`` (k, 4), ``m`` (k, 3); returns (k, 3) float32.
    """
    cdef const float[:, ::1] nv = np.ascontiguousarray(n, np.float32)
    cdef const float[:, ::1] tv = np.ascontiguousarray(t, np.float32)
    cdef const float[:, ::1] mv = np.ascontiguousarray(m, np.float32)
    cdef float s = np.float32(singular)
    cdef Py_ssize_t k = nv.shape[0], i
    out_a = np.empty((k, 3), np.float32)
    cdef float[:, ::1] out = out_a
    with nogil:
        for i in range(k):
            _encode(nv[i, 0], nv[i, 1], nv[i, 2], tv[i, 0], tv[i, 1], tv[i, 2], tv[i, 3], mv[i, 0], mv[i, 1],
                    mv[i, 2], s, &out[i, 0], &out[i, 1], &out[i, 2])
    return out_a


def shade_normals(
    float[:, ::1] acc,
    idx,
    const int[:, ::1] faces,
    const float[:, ::1] normals,
    face,
    uv,
    values,
    tangent_col,
    singular,
    first,
    flags=None,
):
    """Add (or with ``first`` store) each hit's encoded normal into rows ``idx`` of ``acc`` (n, 3) float32.

    One hit per row: HIGH's normal at the hit (``faces`` int32, ``normals`` float32),
    in LOW's tangent frame (``tangent_col >= 0``: the column of LOW's interpolated
    tangent and sign in ``values``, LOW's normal in columns 3..5) or in object
    space (unit). Rows of ``flags`` (one per row of ``acc``) get bit 4 where HIGH's
    normal points against LOW's (into LOW's surface), bit 8 where its tangent-space
    z is negative although it does not (a skewed tangent frame); None: not kept.
    """
    idx_a = _check_index(idx, acc.shape[0], "texel")
    face_a = _check_index(face, faces.shape[0], "HIGH face")
    cdef uint8_t[::1] fl = np.zeros(acc.shape[0], np.uint8) if flags is None else flags
    if fl.shape[0] != acc.shape[0]:
        raise ValueError(f"flags has {fl.shape[0]} rows, the sums {acc.shape[0]}")
    cdef const int64_t[::1] iv = idx_a, fv = face_a
    cdef const float[:, ::1] uvv = np.ascontiguousarray(uv, np.float32)
    cdef const float[:, ::1] val = np.ascontiguousarray(values, np.float32)
    cdef Py_ssize_t c = int(tangent_col)
    cdef float s = np.float32(singular)
    cdef bint first_b = bool(first)
    cdef Py_ssize_t i
    cdef int64_t r
    cdef double x, y, z, length
    cdef uint8_t seen
    with nogil:
        for i in range(fv.shape[0]):
            _hit_normal(faces, normals, fv[i], uvv[i, 0], uvv[i, 1], &x, &y, &z)
            seen = 4 if x * val[i, 3] + y * val[i, 4] + z * val[i, 5] < 0.0 else 0
            if c >= 0:
                _encode(x, y, z, val[i, c], val[i, c + 1], val[i, c + 2], val[i, c + 3], val[i, 3], val[i, 4],
                        val[i, 5], s, &x, &y, &z)
                if z < 0.0 and seen == 0:
                    seen = 8
            else:
                length = sqrt(x * x + y * y + z * z)
                if length > 0:
                    x = x / length
                    y = y / length
                    z = z / length
            r = iv[i]
            fl[r] |= seen
            if first_b:
                acc[r, 0] = <float>x
                acc[r, 1] = <float>y
                acc[r, 2] = <float>z
            else:  # in float64, rounded to float32 once
                acc[r, 0] = <float>(acc[r, 0] + x)
                acc[r, 1] = <float>(acc[r, 1] + y)
                acc[r, 2] = <float>(acc[r, 2] + z)


cdef inline double _mod1(double x) noexcept nogil:
    # Python's x % 1.0 (the sign of the divisor, +0.0 for a zero remainder)
    cdef double m = fmod(x, 1.0)
    if m != 0.0:
        if m < 0.0:
            m += 1.0
    else:
        m = 0.0
    return m


def ao_rays(points, normals, u1, u2, base_u, base_v, eps):
    """Cosine-weighted hemisphere rays of each point, (k * n, 6) float32 (see ``_high.HighSurface.unoccluded``).

    Ray j of point i maps the Hammersley point (base_u[j], base_v[j]), rotated by
    (u1[i], u2[i]) modulo 1, to the hemisphere around unit normal i (float64
    inside); it starts ``eps`` above the point.
    """
    cdef const float[:, ::1] p = np.ascontiguousarray(points, np.float32)
    cdef const float[:, ::1] nrm = np.ascontiguousarray(normals, np.float32)
    cdef const double[::1] v1 = np.ascontiguousarray(u1, np.float64), v2 = np.ascontiguousarray(u2, np.float64)
    cdef const double[::1] bu = np.ascontiguousarray(base_u, np.float64), bv = np.ascontiguousarray(base_v, np.float64)
    cdef double e = float(eps)
    cdef Py_ssize_t k = p.shape[0], n = bu.shape[0], i, j, row
    rays_a = np.empty((k * n, 6), np.float32)
    cdef float[:, ::1] rays = rays_a
    cdef double nx, ny, nz, sign, a, b, t1x, t1y, t1z, t2x, t2y, t2z, ox, oy, oz, r1, phi, s1, da, db, dc
    with nogil:
        for i in range(k):
            nx = nrm[i, 0]
            ny = nrm[i, 1]
            nz = nrm[i, 2]
            # two unit vectors completing n to an orthonormal frame: Duff et al. 2017, "Building an
            # Orthonormal Basis, Revisited" (branch-free Frisvad)
            sign = 1.0 if nz >= 0 else -1.0
            a = -1.0 / (sign + nz)
            b = nx * ny * a
            t1x = 1.0 + sign * nx * nx * a
            t1y = sign * b
            t1z = -sign * nx
            t2x = b
            t2y = sign + ny * ny * a
            t2z = -ny
            ox = p[i, 0] + e * nx
            oy = p[i, 1] + e * ny
            oz = p[i, 2] + e * nz
            for j in range(n):
                r1 = _mod1(bu[j] + v1[i])
                phi = 2.0 * M_PI * _mod1(bv[j] + v2[i])
                s1 = sqrt(r1)
                da = s1 * cos(phi)
                db = s1 * sin(phi)
                dc = sqrt(1.0 - r1)
                row = i * n + j
                rays[row, 0] = <float>ox
                rays[row, 1] = <float>oy
                rays[row, 2] = <float>oz
                rays[row, 3] = <float>(da * t1x + db * t2x + dc * nx)
                rays[row, 4] = <float>(da * t1y + db * t2y + dc * ny)
                rays[row, 5] = <float>(da * t1z + db * t2z + dc * nz)
    return rays_a


def accumulate_hits(
    idx,
    const float[::1] t,
    const uint32_t[::1] face,
    const float[::1] reach,
    rear,
    float[::1] height_sum,
    uint8_t[::1] n_hit,
    uint8_t[::1] n_valid,
    uint8_t[::1] flags,
    end_fraction,
):
    """Count the rays that hit inside the window and add their heights (``reach - t``) at rows ``idx``.

    ``t``, ``face`` and ``reach`` (k,) are Open3D's float32 distances and uint32 ids
    and the rays' float32 front parts; the sums are float32 and the counts uint8
    (wrapping at 256, as the accumulation's). A hit within ``end_fraction`` of the
    front part from the window's start (``t < end_fraction * reach``) sets bit 1 of
    its row of ``flags``, one within ``end_fraction`` of ``rear`` from its end
    (``t > reach + (1 - end_fraction) * rear``) bit 2. Returns the hit mask (k,) and
    the number of misses; a miss changes no sum.
    """
    idx_a = _check_index(idx, n_hit.shape[0], "texel")
    if flags.shape[0] != n_hit.shape[0]:
        raise ValueError(f"flags has {flags.shape[0]} rows, the counts {n_hit.shape[0]}")
    cdef const int64_t[::1] iv = idx_a
    cdef float rr = np.float32(rear)
    cdef float ef = np.float32(end_fraction)
    cdef float keep = np.float32(1.0) - ef
    cdef Py_ssize_t k = face.shape[0], i, misses = 0
    cdef int64_t r
    cdef bint ok
    hit_a = np.empty(k, np.bool_)
    cdef uint8_t[::1] hit = hit_a.view(np.uint8)
    with nogil:
        for i in range(k):
            ok = face[i] != _MISS and t[i] <= reach[i] + rr
            hit[i] = ok
            if ok:
                r = iv[i]
                n_hit[r] += 1
                n_valid[r] += 1
                height_sum[r] += reach[i] - t[i]
                if t[i] < ef * reach[i]:
                    flags[r] |= 1
                if t[i] > reach[i] + keep * rr:
                    flags[r] |= 2
            else:
                misses += 1
    return hit_a, int(misses)
