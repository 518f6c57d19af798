# cython: language_level=3
"""The OBJ writer's compiled formatter: the text of ``v``, ``vt``, ``vn`` and ``f`` records, without the GIL.

Python's ``%`` formatting costs ~250 ns a number, 3.6 s for the 27M numbers of a
1.5M-triangle mesh; this writes the same bytes in a few tenths of a second.
Positions and UVs are written as ``%.9g``, normals as ``%.6f``, indices as
``%d``, byte for byte what Python's ``%`` gives: the digits are found with one
correctly rounded multiplication by a power of ten (exact up to 10**22) and
rounded from there; a value whose scaled fraction lies within 1e-6 of one half
(where that product's error could decide the rounding), or that needs another
power, goes to C's ``snprintf``, which rounds the exact binary value correctly as
Python does (ties to even in both). ``nan`` and ``inf`` are spelled as Python
spells them. Compiled when reliefkit is installed (``setup.py``).
"""

from libc.math cimport floor, isinf, isnan, log10, signbit
from libc.stdint cimport int64_t, uint8_t, uint64_t
from libc.stdio cimport snprintf
from libc.string cimport memcpy, memset

import numpy as np

__all__ = ["obj_text"]

# 10**k for k = 0..22: exactly representable, so x * 10**k is one correctly rounded operation
cdef double _POW10[23]
for _k in range(23):
    _POW10[_k] = 10.0 ** _k

cdef enum:
    _G9 = 0  # %.9g
    _F6 = 1  # %.6f
    # the most bytes one number takes: %.9g ("-1.23456789e-308"), %.6f of a value below 1e3 ("-1000.000000",
    # rounded up) or of any double (309 integer digits)
    _G9_BYTES = 16
    _F6_SMALL_BYTES = 12
    _F6_BYTES = 320

# a scaled value whose fraction is this close to 0.5 is rounded by snprintf: the product's error is below 2**-23
cdef double _TIE = 1e-6


# "00" "01" ... "99": two digits per lookup
cdef char _PAIRS[200]
for _k in range(100):
    _PAIRS[2 * _k] = 48 + _k // 10
    _PAIRS[2 * _k + 1] = 48 + _k % 10


cdef inline Py_ssize_t _special(double x, char* out) noexcept nogil:
    """nan, inf, -inf as Python's % writes them (no sign on nan); 0 for a finite ``x``."""
    if isnan(x):
        memcpy(out, b"nan", 3)
        return 3
    if isinf(x):
        if x > 0:
            memcpy(out, b"inf", 3)
            return 3
        memcpy(out, b"-inf", 4)
        return 4
    return 0


cdef inline int _count_digits(uint64_t u) noexcept nogil:
    cdef int n = 0
    while u >= 10000:
        u = u // 10000
        n += 4
    if u >= 100:
        return n + 4 if u >= 1000 else n + 3
    return n + 2 if u >= 10 else n + 1


cdef inline void _fixed_digits(uint64_t u, int count, char* out) noexcept nogil:
    """The last ``count`` decimal digits of ``u``, zero-padded, into ``out[0:count]``."""
    cdef uint64_t q
    cdef char* p = out + count
    while p - out >= 2:
        q = u // 100
        p -= 2
        memcpy(p, &_PAIRS[2 * (u - 100 * q)], 2)
        u = q
    if p > out:
        out[0] = <char>(48 + u % 10)


cdef inline Py_ssize_t _uint(uint64_t u, char* out) noexcept nogil:
    """``u`` as ``%d``."""
    cdef int n = _count_digits(u)
    _fixed_digits(u, n, out)
    return n


cdef inline Py_ssize_t _int(int64_t x, char* out) noexcept nogil:
    """``x`` as ``%d``."""
    if x < 0:
        out[0] = 45
        return 1 + _uint(<uint64_t>(-(x + 1)) + 1, out + 1)
    return _uint(<uint64_t>x, out)


cdef inline double _scaled(double a, int scale) noexcept nogil:
    """``a * 10**scale``, one correctly rounded operation (``-22 <= scale <= 22``)."""
    return a * _POW10[scale] if scale >= 0 else a / _POW10[-scale]


cdef Py_ssize_t _g9(double x, char* out) noexcept nogil:
    """``x`` as ``%.9g``."""
    cdef Py_ssize_t n = _special(x, out), k = 0
    cdef double a, prod, frac
    cdef int e, scale, nd, ae
    cdef int64_t e2
    cdef uint64_t d
    cdef char dig[16]
    if n:
        return n
    a = -x if signbit(x) else x
    if a == 0.0:
        if signbit(x):
            memcpy(out, b"-0", 2)
            return 2
        out[0] = 48
        return 1
    # the decimal exponent from the binary one (floor(e2 log10 2), 1233 / 4096 ~ log10 2): it or one below
    # the true one, which the scaled value's range tells
    e2 = <int64_t>((((<uint64_t*>&a)[0]) >> 52) & 0x7FF) - 1023
    e = <int>((e2 * 1233) >> 12)
    scale = 8 - e
    if scale < -21 or scale > 22:
        return snprintf(out, _G9_BYTES + 1, "%.9g", x)
    prod = _scaled(a, scale)
    if prod >= 1e9:
        e += 1
        scale -= 1
        prod = _scaled(a, scale)
    if prod < 1e8 or prod >= 1e9:
        return snprintf(out, _G9_BYTES + 1, "%.9g", x)
    d = <uint64_t>prod
    frac = prod - <double>d
    if 0.5 - _TIE < frac < 0.5 + _TIE:
        return snprintf(out, _G9_BYTES + 1, "%.9g", x)
    if frac > 0.5:
        d += 1
        if d == 1000000000:
            d = 100000000
            e += 1
    # %g drops trailing zeros, and the point with them
    nd = 9
    while d % 10 == 0:
        d = d // 10
        nd -= 1
    _fixed_digits(d, nd, dig)
    if signbit(x):
        out[0] = 45
        k = 1
    if -4 <= e < 9:
        if e < 0:
            memcpy(out + k, b"0.0000", 1 - e)
            k += 1 - e
            memcpy(out + k, dig, nd)
            return k + nd
        if nd <= e + 1:
            memcpy(out + k, dig, nd)
            memset(out + k + nd, 48, e + 1 - nd)
            return k + e + 1
        memcpy(out + k, dig, e + 1)
        out[k + e + 1] = 46
        memcpy(out + k + e + 2, dig + e + 1, nd - e - 1)
        return k + nd + 1
    out[k] = dig[0]
    k += 1
    if nd > 1:
        out[k] = 46
        memcpy(out + k + 1, dig + 1, nd - 1)
        k += nd
    out[k] = 101
    out[k + 1] = 45 if e < 0 else 43
    k += 2
    ae = -e if e < 0 else e
    if ae >= 100:
        out[k] = <char>(48 + ae // 100)
        k += 1
        ae = ae % 100
    memcpy(out + k, &_PAIRS[2 * ae], 2)
    return k + 2


cdef Py_ssize_t _f6(double x, char* out) noexcept nogil:
    """``x`` as ``%.6f``."""
    cdef Py_ssize_t n = _special(x, out), k = 0
    cdef double a, prod, frac
    cdef uint64_t d
    if n:
        return n
    a = -x if signbit(x) else x
    if not a < 1e3:
        return snprintf(out, _F6_BYTES + 1, "%.6f", x)
    prod = a * 1e6
    d = <uint64_t>prod
    frac = prod - <double>d
    if 0.5 - _TIE < frac < 0.5 + _TIE:
        return snprintf(out, _F6_BYTES + 1, "%.6f", x)
    if frac > 0.5:
        d += 1
    if signbit(x):
        out[0] = 45
        k = 1
    k += _uint(d // 1000000, out + k)
    out[k] = 46
    _fixed_digits(d % 1000000, 6, out + k + 1)
    return k + 7


cdef Py_ssize_t _float_rows(
    const double[:, ::1] rows, const char* prefix, int prefix_len, int mode, int row_bytes,
    char* out, Py_ssize_t pos, Py_ssize_t cap,
) noexcept nogil:
    """Each row as ``prefix x y ...\\n`` from ``pos`` on; the end, or -1 where ``cap`` would be passed."""
    cdef Py_ssize_t i, j
    for i in range(rows.shape[0]):
        if pos + row_bytes > cap:
            return -1
        memcpy(out + pos, prefix, prefix_len)
        pos += prefix_len
        for j in range(rows.shape[1]):
            out[pos] = 32
            pos += 1
            if mode == _G9:
                pos += _g9(rows[i, j], out + pos)
            else:
                pos += _f6(rows[i, j], out + pos)
        out[pos] = 10
        pos += 1
    return pos


cdef Py_ssize_t _face_rows(
    const int64_t[:, ::1] faces, const int64_t[:, ::1] uv_faces, bint with_uv, int row_bytes,
    char* out, Py_ssize_t pos, Py_ssize_t cap,
) noexcept nogil:
    """Each face as ``f a/t/a b/t/b c/t/c`` (``f a//a ...`` without UVs), 1-based; the end, or -1 past ``cap``."""
    cdef Py_ssize_t i, j, start, length
    for i in range(faces.shape[0]):
        if pos + row_bytes > cap:
            return -1
        out[pos] = 102
        pos += 1
        for j in range(3):
            out[pos] = 32
            pos += 1
            start = pos
            pos += _int(faces[i, j] + 1, out + pos)
            length = pos - start
            out[pos] = 47
            pos += 1
            if with_uv:
                pos += _int(uv_faces[i, j] + 1, out + pos)
            out[pos] = 47
            pos += 1
            memcpy(out + pos, out + start, length)  # the vertex's own normal
            pos += length
        out[pos] = 10
        pos += 1
    return pos


def obj_text(bytes header, vertices, uvs, normals, faces, uv_faces):
    """The bytes of an OBJ file: ``header``, then ``v``, ``vt`` (with UVs), ``vn``, ``f`` records.

    Parameters
    ----------
    header : bytes
        Written first (a comment line, say).
    vertices : ndarray of shape (n, 3), float64
        ``v x y z``, ``%.9g`` each.
    uvs : ndarray of shape (k, 2), float64, or None
        ``vt u v``, ``%.9g`` each.
    normals : ndarray of shape (n, 3), float64
        ``vn x y z``, ``%.6f`` each: one per vertex.
    faces : ndarray of shape (m, 3), int64
        Vertex indices from 0; written from 1, with the vertex's own normal (``v/t/v``).
    uv_faces : ndarray of shape (m, 3), int64, or None
        Per face corner, an index into ``uvs``.

    Returns
    -------
    ndarray of uint8
        The file's bytes, what ``"v %.9g %.9g %.9g\\n" % ...`` and so on give.
    """
    va = np.ascontiguousarray(vertices, dtype=np.float64)
    na = np.ascontiguousarray(normals, dtype=np.float64)
    fa = np.ascontiguousarray(faces, dtype=np.int64)
    cdef bint with_uv = uvs is not None
    ta = np.ascontiguousarray(uvs if with_uv else np.zeros((0, 2)), dtype=np.float64)
    tfa = np.ascontiguousarray(uv_faces if with_uv else fa, dtype=np.int64)
    if va.ndim != 2 or va.shape[1] != 3 or na.shape != va.shape or fa.ndim != 2 or fa.shape[1] != 3:
        raise ValueError("obj_text: vertices and normals need shape (n, 3), faces (m, 3)")
    if ta.ndim != 2 or ta.shape[1] != 2 or tfa.shape != fa.shape:
        raise ValueError("obj_text: uvs need shape (k, 2), uv_faces the shape of faces")
    # the most bytes a record may take, from its values: the buffer is never outgrown
    cdef int f6_bytes = _F6_SMALL_BYTES
    finite = na[np.isfinite(na)]
    if finite.size and np.abs(finite).max() >= 1e3:
        f6_bytes = _F6_BYTES
    cdef int index_bytes = 1
    if fa.size:
        index_bytes = max(len(str(int(a.max()) + 1)) for a in (fa, tfa))
        index_bytes = max(index_bytes, *(len(str(int(a.min()) + 1)) for a in (fa, tfa)))
    cdef const double[:, ::1] v = va
    cdef const double[:, ::1] nrm = na
    cdef const int64_t[:, ::1] f = fa
    cdef const double[:, ::1] t = ta
    cdef const int64_t[:, ::1] tf = tfa
    cdef int v_bytes = 2 + 3 * (1 + _G9_BYTES)
    cdef int t_bytes = 3 + 2 * (1 + _G9_BYTES)
    cdef int n_bytes = 3 + 3 * (1 + f6_bytes)
    cdef int f_bytes = 2 + 3 * (1 + 3 * index_bytes + 2)
    cdef Py_ssize_t cap = (
        len(header) + v.shape[0] * v_bytes + (t.shape[0] * t_bytes if with_uv else 0)
        + nrm.shape[0] * n_bytes + f.shape[0] * f_bytes
    )
    # np.empty's pages cost nothing until written: the bound may be twice the text
    buf = np.empty(max(cap, 1), dtype=np.uint8)
    cdef uint8_t[::1] mv = buf
    cdef char* out = <char*>&mv[0]
    cdef Py_ssize_t pos = len(header)
    cdef const char* h = header
    memcpy(out, h, pos)
    with nogil:
        pos = _float_rows(v, "v", 1, _G9, v_bytes, out, pos, cap)
        if with_uv and pos >= 0:
            pos = _float_rows(t, "vt", 2, _G9, t_bytes, out, pos, cap)
        if pos >= 0:
            pos = _float_rows(nrm, "vn", 2, _F6, n_bytes, out, pos, cap)
        if pos >= 0:
            pos = _face_rows(f, tf, with_uv, f_bytes, out, pos, cap)
    if pos < 0:
        raise AssertionError("obj_text: a record outgrew its bound")
    return buf[:pos]
