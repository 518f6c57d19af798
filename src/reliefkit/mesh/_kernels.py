"""The core's compiled kernels (numba): free of the GIL, so a stage can run them beside Open3D.

Open3D builds its ray-casting index on one core while holding the GIL; the bake
computes HIGH's vertex normals meanwhile on the other core with this module's
kernel (``reliefkit.bake._kernels``), and :func:`reliefkit.mesh.vertex_normals`
uses the same kernel, so there is one implementation of the normals. Importing
this module imports numba (lazily, from the functions that need it: ``import
reliefkit`` does not). Also here: the hash-table ``weld`` of big arrays and the UV overlap
test ``unwrap`` runs on xatlas's charts.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["angle_weighted_normals", "weld_bits", "overlapping_uv_pairs"]

# numba imports its typing and lowering registries (numpy's, scipy.linalg for BLAS, ...) on the
# first call of any kernel, ~0.3 s: done here, it is part of importing the kernels (as loading
# open3d is), and a first call pays only the loading of its kernel from the cache
numba.core.registry.cpu_target.target_context.refresh()


@numba.njit(cache=True, nogil=True, error_model="numpy")
def angle_weighted_normals(vertices, faces, out):
    # libigl's PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE (docs/conventions.md): the unit face normal weighted
    # by the corner's angle, summed per vertex, normalised, into ``out`` (float32 or float64); float64
    # throughout, so it equals libigl's to ~1e-15 (tests/mesh/test_normals.py). A zero-area face has
    # no normal and adds nothing (libigl would spread NaN from it); a vertex of none gets (0, 0, 0).
    # Faces are not bounds-checked here: callers do it
    acc = np.zeros((vertices.shape[0], 3))
    for f in range(faces.shape[0]):
        i = faces[f, 0]
        j = faces[f, 1]
        k = faces[f, 2]
        ax, ay, az = vertices[i, 0], vertices[i, 1], vertices[i, 2]
        bx, by, bz = vertices[j, 0], vertices[j, 1], vertices[j, 2]
        cx, cy, cz = vertices[k, 0], vertices[k, 1], vertices[k, 2]
        abx, aby, abz = bx - ax, by - ay, bz - az
        acx, acy, acz = cx - ax, cy - ay, cz - az
        bcx, bcy, bcz = cx - bx, cy - by, cz - bz
        nx = aby * acz - abz * acy
        ny = abz * acx - abx * acz
        nz = abx * acy - aby * acx
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        if length == 0.0:
            continue  # a degenerate face has no normal and adds nothing
        nx /= length
        ny /= length
        nz /= length
        lab = math.sqrt(abx * abx + aby * aby + abz * abz)
        lac = math.sqrt(acx * acx + acy * acy + acz * acz)
        lbc = math.sqrt(bcx * bcx + bcy * bcy + bcz * bcz)
        wa = math.acos(min(1.0, max(-1.0, (abx * acx + aby * acy + abz * acz) / (lab * lac))))
        wb = math.acos(min(1.0, max(-1.0, -(abx * bcx + aby * bcy + abz * bcz) / (lab * lbc))))
        wc = math.acos(min(1.0, max(-1.0, (acx * bcx + acy * bcy + acz * bcz) / (lac * lbc))))
        acc[i, 0] += wa * nx
        acc[i, 1] += wa * ny
        acc[i, 2] += wa * nz
        acc[j, 0] += wb * nx
        acc[j, 1] += wb * ny
        acc[j, 2] += wb * nz
        acc[k, 0] += wc * nx
        acc[k, 1] += wc * ny
        acc[k, 2] += wc * nz
    for v in range(acc.shape[0]):
        length = math.sqrt(acc[v, 0] ** 2 + acc[v, 1] ** 2 + acc[v, 2] ** 2)
        if length > 0.0:
            out[v, 0] = acc[v, 0] / length
            out[v, 1] = acc[v, 1] / length
            out[v, 2] = acc[v, 2] / length
        else:
            out[v, 0] = 0.0
            out[v, 1] = 0.0
            out[v, 2] = 0.0


@numba.njit(cache=True, nogil=True)
def weld_bits(bits):
    # rows of equal bits (uint64 view of float64 rows, -0.0 already made 0.0) get one id, numbered in order of
    # first appearance: one pass over an open-addressing table instead of a sort (4.5M UV rows: ~0.2 s vs 2 s);
    # the hash is the one of reliefkit.mesh._io._row_hash, and rows that share a slot are compared in full
    n, d = bits.shape
    size = 1
    while size < 2 * n:
        size <<= 1
    mask = np.uint64(size - 1)
    table = np.full(size, -1, np.int64)
    first = np.empty(n, np.int64)
    inverse = np.empty(n, np.int64)
    count = 0
    for i in range(n):
        h = np.uint64(0x9E3779B97F4A7C15)
        for j in range(d):
            h ^= bits[i, j]
            h *= np.uint64(0xBF58476D1CE4E5B9)
            h ^= h >> np.uint64(31)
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
            slot = (slot + np.uint64(1)) & mask
    return first[:count].copy(), inverse


@numba.njit(cache=True, nogil=True)
def overlapping_uv_pairs(tri, chart, eps):
    # sweep over the faces sorted by their smallest u; for two faces of one chart whose boxes
    # meet, the separating-axis test on the six edge normals: they overlap unless their
    # projections on one of them overlap by eps or less (neighbours sharing an edge touch at 0)
    m = tri.shape[0]
    lo = np.empty((m, 2))
    hi = np.empty((m, 2))
    for f in range(m):
        for k in range(2):
            lo[f, k] = min(tri[f, 0, k], tri[f, 1, k], tri[f, 2, k])
            hi[f, k] = max(tri[f, 0, k], tri[f, 1, k], tri[f, 2, k])
    order = np.argsort(lo[:, 0])
    pairs = [(0, 0) for _ in range(0)]  # an empty list of (int, int) that numba can type
    for ii in range(m):
        a = order[ii]
        for jj in range(ii + 1, m):
            b = order[jj]
            if lo[b, 0] >= hi[a, 0] - eps:
                break
            if chart[a] != chart[b] or lo[b, 1] >= hi[a, 1] - eps or lo[a, 1] >= hi[b, 1] - eps:
                continue
            separated = False
            for p in (a, b):
                for e in range(3):
                    nx = tri[p, e, 1] - tri[p, (e + 1) % 3, 1]
                    ny = tri[p, (e + 1) % 3, 0] - tri[p, e, 0]
                    length = math.hypot(nx, ny)
                    if length == 0.0:  # a zero-area face covers nothing
                        separated = True
                        break
                    nx /= length
                    ny /= length
                    amin = bmin = 1e300
                    amax = bmax = -1e300
                    for c in range(3):
                        pa = tri[a, c, 0] * nx + tri[a, c, 1] * ny
                        pb = tri[b, c, 0] * nx + tri[b, c, 1] * ny
                        amin, amax = min(amin, pa), max(amax, pa)
                        bmin, bmax = min(bmin, pb), max(bmax, pb)
                    if min(amax, bmax) - max(amin, bmin) <= eps:
                        separated = True
                        break
                if separated:
                    break
            if not separated:
                pairs.append((min(a, b), max(a, b)))
    return pairs
