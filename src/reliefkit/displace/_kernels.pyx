# cython: language_level=3
"""Displacement's per-edge, per-face and per-vertex loops, compiled and free of the GIL.

Why compiled: a uniform level is a handful of gathers and scatters over every
edge and face (midpoints, Loop's stencils, the 1-to-4 split and its edge
numbering). In numpy each is a pass that allocates an (n, 3) temporary, and
``np.roll``, ``np.concatenate`` and ``np.bincount`` add passes of their own; at
level 5 (6M faces) those passes, not arithmetic, were the time. Here each level
is one pass per array, written in place into buffers of the final size.

Every float step is the numpy code's, in its order, so that results are the
same bits as before (on x86-64, where the default build has no FMA to contract
``a * b + c``): midpoints ``0.5 * (a + b)``; ``np.bincount``'s sums in input
order from 0; ``np.linalg.norm``'s ``(x*x + y*y) + z*z``; the float32 steps of
:func:`reliefkit.textures.sample`'s bilinear filter. The callers (``_subdivide``,
``_displace``) allocate the outputs and check shapes and index ranges; the loops
do not bounds-check. Compiled when reliefkit is installed (``setup.py``).
"""

from libc.math cimport floor, isfinite, sqrt
from libc.stdint cimport int64_t, uint8_t

import numpy as np

from ..mesh._kernels cimport angle_weighted_normals_into

__all__ = [
    "midpoints",
    "loop_level",
    "split_faces",
    "uv_owners",
    "unit_rows_into",
    "bilinear_heights",
    "offset_vertices",
    "vertex_normals_into",
    "accumulate_normals",
    "mark_vertices",
    "faces_touching",
    "take_marked_rows",
]

# ---------------------------------------------------------------------------------------------------------------------
# uniform subdivision (see ._subdivide: the vertex, face and edge numbering is documented there)


def midpoints(double[:, ::1] a, const int64_t[:, ::1] edges, Py_ssize_t n):
    """Append one row per edge: ``a[n + i] = 0.5 * (a[lo] + a[hi])`` for edge i = (lo, hi).

    ``a`` has at least ``n + len(edges)`` rows; rows [0, n) are the input.
    """
    cdef Py_ssize_t e = edges.shape[0], d = a.shape[1], i, c
    cdef int64_t lo, hi
    with nogil:
        for i in range(e):
            lo = edges[i, 0]
            hi = edges[i, 1]
            for c in range(d):
                a[n + i, c] = 0.5 * (a[lo, c] + a[hi, c])


def loop_level(
    const double[:, ::1] v,
    const int64_t[:, ::1] faces,
    const int64_t[:, ::1] edges,
    const int64_t[:, ::1] corner_edge,
    double[:, ::1] out,
):
    """Loop's even vertices then one odd vertex per edge into ``out`` (n + e, 3); see ``loop_positions``.

    Returns
    -------
    int
        Edges shared by more than two faces; when not 0, ``out`` is not written
        (Loop needs a manifold mesh, the caller says so).
    """
    cdef Py_ssize_t n = v.shape[0], m = faces.shape[0], e = edges.shape[0]
    cdef int64_t[::1] face_count = np.zeros(e, np.int64)
    cdef int64_t[::1] valence = np.zeros(n, np.int64)
    cdef uint8_t[::1] on_boundary = np.zeros(n, np.uint8)
    # np.bincount's per-vertex sums, kept apart as it kept them: over the edges' first ends, over their
    # second ends, and the same over boundary edges; then added
    cdef double[:, ::1] opp = np.zeros((e, 3))
    cdef double[:, ::1] nb0 = np.zeros((n, 3)), nb1 = np.zeros((n, 3))
    cdef double[:, ::1] bd0 = np.zeros((n, 3)), bd1 = np.zeros((n, 3))
    cdef Py_ssize_t k, j, i, c, bad = 0
    cdef int64_t a, b, o, ed
    cdef double val, beta, w
    with nogil:
        for k in range(m):
            for j in range(3):
                face_count[corner_edge[k, j]] += 1
        for i in range(e):
            if face_count[i] > 2:
                bad += 1
    if bad:
        return bad
    with nogil:
        # odd vertices: the corners opposite each edge (corner j + 2 of the face owning corner edge j)
        for k in range(m):
            for j in range(3):
                ed = corner_edge[k, j]
                o = faces[k, (j + 2) % 3]
                for c in range(3):
                    opp[ed, c] += v[o, c]
        for i in range(e):
            a = edges[i, 0]
            b = edges[i, 1]
            valence[a] += 1
            valence[b] += 1
            for c in range(3):
                nb0[a, c] += v[b, c]
                nb1[b, c] += v[a, c]
            if face_count[i] == 1:
                on_boundary[a] = 1
                on_boundary[b] = 1
                for c in range(3):
                    bd0[a, c] += v[b, c]
                    bd1[b, c] += v[a, c]
                for c in range(3):
                    out[n + i, c] = 0.5 * (v[a, c] + v[b, c])
            else:
                for c in range(3):
                    out[n + i, c] = 0.375 * (v[a, c] + v[b, c]) + 0.125 * opp[i, c]
        # even vertices: Warren's weights, the boundary rule where a boundary edge touches
        for i in range(n):
            if on_boundary[i]:
                for c in range(3):
                    out[i, c] = 0.75 * v[i, c] + 0.125 * (bd0[i, c] + bd1[i, c])
            else:
                val = <double>valence[i]
                if val == 3.0:
                    beta = 3.0 / 16.0
                else:
                    beta = 3.0 / (8.0 * (val if val > 1.0 else 1.0))
                w = 1.0 - val * beta
                for c in range(3):
                    out[i, c] = w * v[i, c] + beta * (nb0[i, c] + nb1[i, c])
    return 0


def split_faces(
    int64_t[:, ::1] faces,
    int64_t[:, ::1] corner_edge,
    int64_t[:, ::1] edges,
    Py_ssize_t m,
    Py_ssize_t e,
    int64_t n,
    bint next_edges,
):
    """One 1-to-4 split of faces [0, m) in place; with ``next_edges`` also the next level's edge numbering.

    Face k's children become faces 4k .. 4k + 3 (``_four``'s order). The faces are
    rewritten from the last to the first, so a face is read before its slot is
    overwritten: ``faces`` needs 4m rows. With ``next_edges``, ``corner_edge`` is
    split the same way (4m rows) and ``edges`` (2e + 3m rows) becomes the next
    level's edges (``_four_edges``): old edge i = (lo, hi) with midpoint n + i
    becomes edges 2i = (lo, mid) and 2i + 1 = (hi, mid); face k adds interior
    edges 2e + 3k + (0, 1, 2) = (m01, m12), (m12, m20), (m20, m01), lower index first.
    """
    cdef Py_ssize_t k, i
    cdef int64_t a0, a1, a2, c0, c1, c2, m01, m12, m20, i0, i1, i2, s0, s1, s2, lo, hi
    with nogil:
        for k in range(m - 1, -1, -1):
            a0 = faces[k, 0]
            a1 = faces[k, 1]
            a2 = faces[k, 2]
            c0 = corner_edge[k, 0]
            c1 = corner_edge[k, 1]
            c2 = corner_edge[k, 2]
            m01 = c0 + n
            m12 = c1 + n
            m20 = c2 + n
            if next_edges:
                # the child of corner edge j next to its start corner j is 2c + (start is not lo)
                s0 = edges[c0, 0] == a0
                s1 = edges[c1, 0] == a1
                s2 = edges[c2, 0] == a2
                i0 = 2 * e + 3 * k
                i1 = i0 + 1
                i2 = i0 + 2
                edges[i0, 0] = min(m01, m12)
                edges[i0, 1] = max(m01, m12)
                edges[i1, 0] = min(m12, m20)
                edges[i1, 1] = max(m12, m20)
                edges[i2, 0] = min(m20, m01)
                edges[i2, 1] = max(m20, m01)
                corner_edge[4 * k, 0] = 2 * c0 + 1 - s0
                corner_edge[4 * k, 1] = i2
                corner_edge[4 * k, 2] = 2 * c2 + s2
                corner_edge[4 * k + 1, 0] = 2 * c1 + 1 - s1
                corner_edge[4 * k + 1, 1] = i0
                corner_edge[4 * k + 1, 2] = 2 * c0 + s0
                corner_edge[4 * k + 2, 0] = 2 * c2 + 1 - s2
                corner_edge[4 * k + 2, 1] = i1
                corner_edge[4 * k + 2, 2] = 2 * c1 + s1
                corner_edge[4 * k + 3, 0] = i0
                corner_edge[4 * k + 3, 1] = i1
                corner_edge[4 * k + 3, 2] = i2
            faces[4 * k, 0] = a0
            faces[4 * k, 1] = m01
            faces[4 * k, 2] = m20
            faces[4 * k + 1, 0] = a1
            faces[4 * k + 1, 1] = m12
            faces[4 * k + 1, 2] = m01
            faces[4 * k + 2, 0] = a2
            faces[4 * k + 2, 1] = m20
            faces[4 * k + 2, 2] = m12
            faces[4 * k + 3, 0] = m01
            faces[4 * k + 3, 1] = m12
            faces[4 * k + 3, 2] = m20
        if next_edges:
            # after the faces, which read the old edges' first ends
            for i in range(e - 1, -1, -1):
                lo = edges[i, 0]
                hi = edges[i, 1]
                edges[2 * i, 0] = lo
                edges[2 * i, 1] = n + i
                edges[2 * i + 1, 0] = hi
                edges[2 * i + 1, 1] = n + i


# ---------------------------------------------------------------------------------------------------------------------
# displacement (see ._displace)


def uv_owners(const int64_t[:, ::1] faces, const int64_t[:, ::1] uv_faces, int64_t[::1] owner):
    """The welded vertex of each UV index into ``owner`` (-1 where unused), as ``Mesh.split_at_seams``.

    Returns
    -------
    bool
        False when some UV index belongs to two positions (the caller then
        pairs them by sorting); ``owner`` is then incomplete.
    """
    cdef Py_ssize_t m = faces.shape[0], k, j
    cdef int64_t u, p
    cdef bint ok = True
    with nogil:
        owner[:] = -1
        for k in range(m):
            for j in range(3):
                u = uv_faces[k, j]
                p = faces[k, j]
                if owner[u] < 0:
                    owner[u] = p
                elif owner[u] != p:
                    ok = False
                    break
            if not ok:
                break
    return ok


def unit_rows_into(const double[:, ::1] v, double[:, ::1] out):
    """``reliefkit.mesh.unit_rows(v)[0]`` of (n, 3) ``v`` into ``out``: ``v / |v|``, zero rows kept."""
    cdef Py_ssize_t n = v.shape[0], i
    cdef double x, y, z, length
    with nogil:
        for i in range(n):
            x = v[i, 0]
            y = v[i, 1]
            z = v[i, 2]
            length = sqrt((x * x + y * y) + z * z)
            if not length > 0.0:
                length = 1.0
            out[i, 0] = x / length
            out[i, 1] = y / length
            out[i, 2] = z / length


cdef inline int64_t _address(int64_t i, int64_t size, int mode) noexcept nogil:
    # textures.address: 0 wrap (np.mod), 1 clamp, 2 mirror (period 2 * size)
    cdef int64_t r
    if mode == 0:
        r = i % size
        return r + size if r < 0 else r
    if mode == 1:
        return 0 if i < 0 else (size - 1 if i >= size else i)
    r = i % (2 * size)
    if r < 0:
        r += 2 * size
    return r if r < size else 2 * size - 1 - r


def bilinear_heights(
    const float[:, ::1] data,
    const double[:, ::1] uvs,
    const int64_t[::1] owner,
    int mode,
    double[::1] out,
):
    """Per welded vertex, the mean of the bilinear height at each of its distinct UVs, into ``out``.

    ``data`` (H, W) is one channel; ``owner`` from :func:`uv_owners`; ``mode`` 0
    wrap, 1 clamp, 2 mirror. Each sample is ``sample(..., filter='bilinear')``'s
    float32 arithmetic; the mean is ``np.bincount``'s (sums in UV order, divided
    by the count; 0 for a vertex with no UV).

    Returns
    -------
    bool
        False when a UV is not finite (``out`` is then incomplete).
    """
    cdef Py_ssize_t h = data.shape[0], w = data.shape[1], k = uvs.shape[0], n = out.shape[0], i
    cdef int64_t[::1] count = np.zeros(n, np.int64)
    cdef double x, y, x0, y0
    # float32 throughout, as numpy's float32 arrays (Cython would write ``1 - fx`` as the double ``1.0 - fx``)
    cdef float fx, fy, gx, gy, top, bottom
    cdef int64_t xi, yi, xa, xb, ya, yb, p
    cdef bint ok = True
    with nogil:
        out[:] = 0.0
        for i in range(k):
            p = owner[i]
            if p < 0:
                continue
            if not (isfinite(uvs[i, 0]) and isfinite(uvs[i, 1])):
                ok = False
                break
            x = uvs[i, 0] * w - 0.5
            y = (1.0 - uvs[i, 1]) * h - 0.5
            x0 = floor(x)
            y0 = floor(y)
            fx = <float>(x - x0)
            fy = <float>(y - y0)
            xi = <int64_t>x0
            yi = <int64_t>y0
            xa = _address(xi, w, mode)
            xb = _address(xi + 1, w, mode)
            ya = _address(yi, h, mode)
            yb = _address(yi + 1, h, mode)
            gx = <float>1 - fx
            gy = <float>1 - fy
            top = data[ya, xa] * gx + data[ya, xb] * fx
            bottom = data[yb, xa] * gx + data[yb, xb] * fx
            out[p] += <double>(top * gy + bottom * fy)
            count[p] += 1
        if ok:
            for i in range(n):
                if count[i] > 1:
                    out[i] = out[i] / <double>count[i]
    return ok


def offset_vertices(
    const double[:, ::1] base,
    const double[::1] height,
    const double[:, ::1] directions,
    double scale,
    double midlevel,
    double[:, ::1] offsets,
    double[:, ::1] out,
):
    """``offsets = (scale * (height - midlevel)) * directions`` and ``out = base + offsets``, row-wise.

    Returns
    -------
    (float, bool)
        The largest offset length (``np.linalg.norm``'s order; 0 for none), and
        whether every displaced coordinate is finite.
    """
    cdef Py_ssize_t n = base.shape[0], i, c
    cdef double t, ox, oy, oz, length, longest = 0.0
    cdef bint finite = True
    with nogil:
        for i in range(n):
            t = scale * (height[i] - midlevel)
            ox = t * directions[i, 0]
            oy = t * directions[i, 1]
            oz = t * directions[i, 2]
            offsets[i, 0] = ox
            offsets[i, 1] = oy
            offsets[i, 2] = oz
            out[i, 0] = base[i, 0] + ox
            out[i, 1] = base[i, 1] + oy
            out[i, 2] = base[i, 2] + oz
            for c in range(3):
                if not isfinite(out[i, c]):
                    finite = False
            length = sqrt((ox * ox + oy * oy) + oz * oz)
            if length > longest:
                longest = length
    return longest, finite


def vertex_normals_into(const double[:, ::1] vertices, const long long[:, ::1] faces, double[:, ::1] out):
    """``reliefkit.mesh.vertex_normals`` (the same kernel) of int64 faces the caller knows are in range."""
    cdef double[:, ::1] acc = np.zeros((vertices.shape[0], 3))
    with nogil:
        angle_weighted_normals_into(vertices, faces, acc, out)


def accumulate_normals(
    const double[:, ::1] vertices, const long long[:, ::1] faces, double[:, ::1] acc, double[:, ::1] out
):
    """The normals kernel's angle-weighted sums of ``faces`` added to ``acc`` (V, 3), ``acc`` normalised into ``out``.

    Sums continue from what ``acc`` holds, in face order: so the sums of two face
    ranges, the second continuing the first's, are the sums of both in one pass.
    """
    with nogil:
        angle_weighted_normals_into(vertices, faces, acc, out)


def mark_vertices(const int64_t[:, ::1] faces, uint8_t[::1] mark):
    """``mark[v] = 1`` for every vertex of ``faces``."""
    cdef Py_ssize_t k, j
    with nogil:
        for k in range(faces.shape[0]):
            for j in range(3):
                mark[faces[k, j]] = 1


def faces_touching(const int64_t[:, ::1] faces, const uint8_t[::1] mark):
    """Indices, ascending, of the faces with a marked corner (int64)."""
    cdef Py_ssize_t m = faces.shape[0], k, count = 0
    with nogil:
        for k in range(m):
            if mark[faces[k, 0]] or mark[faces[k, 1]] or mark[faces[k, 2]]:
                count += 1
    out_a = np.empty(count, np.int64)
    cdef int64_t[::1] out = out_a
    count = 0
    with nogil:
        for k in range(m):
            if mark[faces[k, 0]] or mark[faces[k, 1]] or mark[faces[k, 2]]:
                out[count] = k
                count += 1
    return out_a


def take_marked_rows(const uint8_t[::1] mark, const double[:, ::1] source, double[:, ::1] target):
    """``target[v] = source[v]`` where ``mark[v]``."""
    cdef Py_ssize_t i, c
    with nogil:
        for i in range(mark.shape[0]):
            if mark[i]:
                for c in range(target.shape[1]):
                    target[i, c] = source[i, c]
