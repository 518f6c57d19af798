# cython: language_level=3
"""The core's compiled kernels: free of the GIL, so a stage can run them beside Open3D.

Open3D builds its ray-casting index on one core while holding the GIL; the bake
computes HIGH's vertex normals meanwhile on the other core with this module's
kernel (``reliefkit.bake._kernels``), and :func:`reliefkit.mesh.vertex_normals`
uses the same kernel, so there is one implementation of the normals. Also here:
the hash-table ``weld`` of big arrays and the UV overlap test ``unwrap`` runs on
xatlas's charts. Compiled when reliefkit is installed (``setup.py``); the
callers check shapes, dtypes and index ranges, the loops do not.
"""

from libc.math cimport acos, hypot, sqrt
from libc.stdint cimport int64_t, uint64_t

import numpy as np

__all__ = ["angle_weighted_normals", "weld_bits", "overlapping_uv_pairs"]

# real_in, real_out, index_t: the fused types of _kernels.pxd


cdef inline double _clamp(double x) noexcept nogil:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


def angle_weighted_normals(const real_in[:, ::1] vertices, const index_t[:, ::1] faces, real_out[:, ::1] out):
    """Angle-weighted unit vertex normals of a triangle mesh, written into ``out`` (V, 3).

    libigl's ``PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE`` (docs/conventions.md): the
    unit face normal weighted by the corner's angle, summed per vertex,
    normalised; float64 throughout, so it equals libigl's to ~1e-15
    (tests/mesh/test_normals.py). A zero-area face has no normal and adds
    nothing (libigl would spread NaN from it); a vertex of none gets (0, 0, 0).
    Faces are not bounds-checked here: callers do it. Runs without the GIL.
    """
    cdef double[:, ::1] acc = np.zeros((vertices.shape[0], 3))
    with nogil:
        angle_weighted_normals_into(vertices, faces, acc, out)


cdef void angle_weighted_normals_into(
    const real_in[:, ::1] vertices, const index_t[:, ::1] faces, double[:, ::1] acc, real_out[:, ::1] out
) noexcept nogil:
    # angle_weighted_normals with the caller's zeroed (V, 3) work array ``acc``: no allocation, so a
    # kernel that holds no GIL can call it
    cdef Py_ssize_t nv = vertices.shape[0]
    cdef Py_ssize_t f, v
    cdef int64_t i, j, k
    cdef double ax, ay, az, bx, by, bz, cx, cy, cz
    cdef double abx, aby, abz, acx, acy, acz, bcx, bcy, bcz
    cdef double nx, ny, nz, length, lab, lac, lbc, wa, wb, wc
    for f in range(faces.shape[0]):
        i = faces[f, 0]
        j = faces[f, 1]
        k = faces[f, 2]
        ax = vertices[i, 0]; ay = vertices[i, 1]; az = vertices[i, 2]
        bx = vertices[j, 0]; by = vertices[j, 1]; bz = vertices[j, 2]
        cx = vertices[k, 0]; cy = vertices[k, 1]; cz = vertices[k, 2]
        abx = bx - ax; aby = by - ay; abz = bz - az
        acx = cx - ax; acy = cy - ay; acz = cz - az
        bcx = cx - bx; bcy = cy - by; bcz = cz - bz
        nx = aby * acz - abz * acy
        ny = abz * acx - abx * acz
        nz = abx * acy - aby * acx
        length = sqrt(nx * nx + ny * ny + nz * nz)
        if length == 0.0:
            continue  # a degenerate face has no normal and adds nothing
        nx = nx / length
        ny = ny / length
        nz = nz / length
        lab = sqrt(abx * abx + aby * aby + abz * abz)
        lac = sqrt(acx * acx + acy * acy + acz * acz)
        lbc = sqrt(bcx * bcx + bcy * bcy + bcz * bcz)
        wa = acos(_clamp((abx * acx + aby * acy + abz * acz) / (lab * lac)))
        wb = acos(_clamp(-(abx * bcx + aby * bcy + abz * bcz) / (lab * lbc)))
        wc = acos(_clamp((acx * bcx + acy * bcy + acz * bcz) / (lac * lbc)))
        acc[i, 0] += wa * nx
        acc[i, 1] += wa * ny
        acc[i, 2] += wa * nz
        acc[j, 0] += wb * nx
        acc[j, 1] += wb * ny
        acc[j, 2] += wb * nz
        acc[k, 0] += wc * nx
        acc[k, 1] += wc * ny
        acc[k, 2] += wc * nz
    for v in range(nv):
        length = sqrt(acc[v, 0] * acc[v, 0] + acc[v, 1] * acc[v, 1] + acc[v, 2] * acc[v, 2])
        if length > 0.0:
            out[v, 0] = <real_out>(acc[v, 0] / length)
            out[v, 1] = <real_out>(acc[v, 1] / length)
            out[v, 2] = <real_out>(acc[v, 2] / length)
        else:
            out[v, 0] = 0
            out[v, 1] = 0
            out[v, 2] = 0


def weld_bits(const uint64_t[:, ::1] bits):
    """Ids of equal rows of ``bits`` (N, D), numbered in order of first appearance.

    Rows are uint64 views of float64 rows (-0.0 already made 0.0). One pass
    over an open-addressing table instead of a sort (4.5M UV rows: ~0.2 s vs
    2 s); the hash is the one of ``reliefkit.mesh._io._row_hash``, and rows
    that share a slot are compared in full.

    Returns
    -------
    first : ndarray of int64
        The first row of each id.
    inverse : ndarray of int64, shape (N,)
        Each row's id.
    """
    cdef Py_ssize_t n = bits.shape[0], d = bits.shape[1]
    cdef Py_ssize_t size = 1
    while size < 2 * n:
        size <<= 1
    cdef uint64_t mask = <uint64_t>(size - 1)
    table_a = np.full(size, -1, np.int64)
    first_a = np.empty(n, np.int64)
    inverse_a = np.empty(n, np.int64)
    cdef int64_t[::1] table = table_a, first = first_a, inverse = inverse_a
    cdef int64_t count = 0, u, r
    cdef uint64_t h, slot
    cdef Py_ssize_t i, j
    cdef bint same
    with nogil:
        for i in range(n):
            h = 0x9E3779B97F4A7C15ULL
            for j in range(d):
                h ^= bits[i, j]
                h *= 0xBF58476D1CE4E5B9ULL
                h ^= h >> 31
            slot = h & mask
            while True:
                u = table[slot]
                if u < 0:
                    table[slot] = count
                    first[count] = i
                    inverse[i] = count
                    count += 1
                    break
                r = first[u]
                same = True
                for j in range(d):
                    if bits[r, j] != bits[i, j]:
                        same = False
                        break
                if same:
                    inverse[i] = u
                    break
                slot = (slot + 1) & mask
    return first_a[:count].copy(), inverse_a


def overlapping_uv_pairs(const double[:, :, ::1] tri, const int64_t[::1] chart, double eps):
    """Pairs ``(a, b)``, a < b, of UV triangles (M, 3, 2) of one chart that overlap by more than ``eps``.

    A sweep over the faces sorted by their smallest u; for two faces of one
    chart whose boxes meet, the separating-axis test on the six edge normals:
    they overlap unless their projections on one of them overlap by ``eps`` or
    less (neighbours sharing an edge touch at 0). A zero-area face overlaps nothing.
    """
    cdef Py_ssize_t m = tri.shape[0]
    lo_a = np.empty((m, 2))
    hi_a = np.empty((m, 2))
    cdef double[:, ::1] lo = lo_a, hi = hi_a
    cdef Py_ssize_t f, k, ii, jj, e, c, q
    cdef int64_t a, b, p
    for f in range(m):
        for k in range(2):
            lo[f, k] = min(tri[f, 0, k], tri[f, 1, k], tri[f, 2, k])
            hi[f, k] = max(tri[f, 0, k], tri[f, 1, k], tri[f, 2, k])
    cdef int64_t[::1] order = np.argsort(lo_a[:, 0], kind="stable").astype(np.int64)
    cdef double nx, ny, length, amin, amax, bmin, bmax, pa, pb
    cdef bint separated
    pairs = []
    for ii in range(m):
        a = order[ii]
        for jj in range(ii + 1, m):
            b = order[jj]
            if lo[b, 0] >= hi[a, 0] - eps:
                break
            if chart[a] != chart[b] or lo[b, 1] >= hi[a, 1] - eps or lo[a, 1] >= hi[b, 1] - eps:
                continue
            separated = False
            for q in range(2):
                p = a if q == 0 else b
                for e in range(3):
                    nx = tri[p, e, 1] - tri[p, (e + 1) % 3, 1]
                    ny = tri[p, (e + 1) % 3, 0] - tri[p, e, 0]
                    length = hypot(nx, ny)
                    if length == 0.0:  # a zero-area face covers nothing
                        separated = True
                        break
                    nx = nx / length
                    ny = ny / length
                    amin = 1e300
                    bmin = 1e300
                    amax = -1e300
                    bmax = -1e300
                    for c in range(3):
                        pa = tri[a, c, 0] * nx + tri[a, c, 1] * ny
                        pb = tri[b, c, 0] * nx + tri[b, c, 1] * ny
                        amin = min(amin, pa)
                        amax = max(amax, pa)
                        bmin = min(bmin, pb)
                        bmax = max(bmax, pb)
                    if min(amax, bmax) - max(amin, bmin) <= eps:
                        separated = True
                        break
                if separated:
                    break
            if not separated:
                pairs.append((min(a, b), max(a, b)))
    return pairs
