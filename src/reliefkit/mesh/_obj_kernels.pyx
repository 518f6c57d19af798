# cython: language_level=3
"""The OBJ reader's compiled scanner: one pass over the file's bytes, without the GIL.

numpy's text parsers cost ~350 ns per float here (``np.fromstring``, ``np.loadtxt``,
``astype`` from bytes alike), so a 1.5M-triangle OBJ (26M numbers) would take
seconds in any of them; one compiled pass reads it in a few tenths of a second.
Kept apart from ``_obj.py`` so that importing the mesh core loads no extension
module; compiled when reliefkit is installed (``setup.py``).

:func:`scan_obj` does not raise: it returns a status and the byte offset of the
offending line, and ``_obj.py`` words the error. Numbers it cannot convert
exactly on its fast path are handed back as text for numpy's correctly rounded
parser, so every float equals what ``float()`` makes of it.
"""

from libc.stdint cimport INT64_MIN, int64_t, uint8_t

import numpy as np

__all__ = [
    "scan_obj",
    "ABSENT",
    "HAS_T",
    "HAS_N",
    "OK",
    "MALFORMED",
    "MIXED",
    "UNKNOWN",
    "ZERO_INDEX",
    "NO_CORNERS",
    "FULL",
]

# statuses of scan_obj; the offset it returns is the start of the offending line
OK = 0
MALFORMED = 1  # a record with too few numbers, or text that is not a number
MIXED = 2  # a face whose corners differ in having a texture coordinate or a normal
UNKNOWN = 3  # a statement that is not OBJ
ZERO_INDEX = 4  # an index 0 (OBJ counts from 1; negative indices count back)
NO_CORNERS = 5  # a face with fewer than 3 corners
FULL = 16  # FULL + i: output array i is full (see scan_obj)

# per face: which indices its corners carry
HAS_T = 1
HAS_N = 2

cdef enum:
    _OK = 0
    _MALFORMED = 1
    _MIXED = 2
    _ZERO_INDEX = 4
    _NO_CORNERS = 5
    _FULL = 16
    _HAS_T = 1
    _HAS_N = 2
    # _parse_float's results
    _EXACT = 0
    _SLOW = 1
    _NOT_NUMBER = 2

# 10**k for k = 0..22: exactly representable, so m * 10**k and m / 10**k (m < 2**53) are one
# correctly rounded operation each, the same double strtod gives (Clinger's fast path)
cdef double _POW10[23]
for _k in range(23):
    _POW10[_k] = 10.0 ** _k
cdef int64_t _MAX_EXACT = 1LL << 53
cdef int64_t _HUGE_INDEX = 1LL << 62  # an index with more digits than int64 holds: out of range for any file
# a corner without a texture coordinate or normal; below any resolved index (those are >= -10**18)
cdef int64_t _ABSENT = INT64_MIN
ABSENT = _ABSENT


cdef inline bint _blank(uint8_t c) noexcept nogil:
    return c == 32 or c == 9 or c == 13 or c == 11 or c == 12


cdef inline Py_ssize_t _skip_blanks(const uint8_t* data, Py_ssize_t pos, Py_ssize_t n) noexcept nogil:
    """Past spaces, tabs, CR and backslash line continuations (``\\`` before a newline)."""
    cdef uint8_t c
    while pos < n:
        c = data[pos]
        if _blank(c):
            pos += 1
        elif c == 92 and pos + 1 < n and data[pos + 1] == 10:
            pos += 2
        elif c == 92 and pos + 2 < n and data[pos + 1] == 13 and data[pos + 2] == 10:
            pos += 3
        else:
            break
    return pos


cdef inline bint _ends_token(const uint8_t* data, Py_ssize_t pos, Py_ssize_t n) noexcept nogil:
    """True when a number may end at ``pos``: a blank, the end of the line or file, or a comment."""
    if pos >= n:
        return True
    cdef uint8_t c = data[pos]
    return c == 10 or c == 35 or _blank(c) or c == 92


cdef inline int _parse_float(
    const uint8_t* data, Py_ssize_t pos, Py_ssize_t n, double* value, Py_ssize_t* end
) noexcept nogil:
    """The number at ``pos`` into ``value`` and where it ends into ``end``: _EXACT, _SLOW (the slow parser's) or
    _NOT_NUMBER (then ``end`` is ``pos``)."""
    cdef Py_ssize_t start = pos, letters
    cdef bint neg = False, dot = False, eneg
    cdef int64_t m = 0  # the significant digits (past 17 the number is the slow parser's: m stops growing)
    cdef int64_t exp10 = 0, e
    cdef int sig = 0, digits = 0, edigits
    cdef uint8_t c
    cdef double x
    value[0] = 0.0
    end[0] = start
    if pos < n and (data[pos] == 45 or data[pos] == 43):
        neg = data[pos] == 45
        pos += 1
    while pos < n:
        c = data[pos]
        if 48 <= c <= 57:
            if sig > 0 or c != 48:
                if sig < 18:
                    m = m * 10 + (c - 48)
                sig += 1
            if dot:
                exp10 -= 1
            digits += 1
        elif c == 46 and not dot:
            dot = True
        else:
            break
        pos += 1
    if digits == 0:
        if dot:
            return _NOT_NUMBER
        # nan, inf, infinity: letters for the slow parser, which accepts or refuses them
        letters = pos
        while pos < n and ((65 <= data[pos] <= 90) or (97 <= data[pos] <= 122)):
            pos += 1
        if pos == letters or not _ends_token(data, pos, n):
            return _NOT_NUMBER
        end[0] = pos
        return _SLOW
    if pos < n and (data[pos] == 101 or data[pos] == 69):
        pos += 1
        eneg = False
        if pos < n and (data[pos] == 45 or data[pos] == 43):
            eneg = data[pos] == 45
            pos += 1
        e = 0
        edigits = 0
        while pos < n and 48 <= data[pos] <= 57:
            if e < 100000:
                e = e * 10 + (data[pos] - 48)
            edigits += 1
            pos += 1
        if edigits == 0:
            return _NOT_NUMBER
        exp10 += -e if eneg else e
    if not _ends_token(data, pos, n):
        return _NOT_NUMBER
    end[0] = pos
    if sig == 0:
        value[0] = -0.0 if neg else 0.0
        return _EXACT
    if sig > 17 or m >= _MAX_EXACT or exp10 > 22 or exp10 < -22:
        return _SLOW
    x = <double>m * _POW10[exp10] if exp10 >= 0 else <double>m / _POW10[-exp10]
    value[0] = -x if neg else x
    return _EXACT


def scan_obj(
    const uint8_t[::1] data,
    Py_ssize_t pos,
    double[:, ::1] v,
    double[:, ::1] vt,
    double[:, ::1] vn,
    int64_t[:, ::1] corners,
    int64_t[:, ::1] faces,
    int64_t[::1] others,
    int64_t[:, ::1] slow,
    uint8_t[::1] slow_text,
    int64_t[::1] counts,
):
    """Read the ``v``, ``vt``, ``vn`` and ``f`` records of an OBJ file from byte ``pos`` on, into the arrays given.

    Parameters
    ----------
    data : uint8 array
        The file's bytes (read-only is fine).
    pos : int
        Where to start (0, or the offset a ``FULL`` return gave).
    v, vt, vn : float64 arrays (., 3), (., 2), (., 3)
        Filled with the records.
    corners : int64 array (3, .)
        Per face corner (column), the 0-based v, vt and vn index (rows), negative ones
        resolved against the records read before the face, ``ABSENT`` where the corner
        has none.
    faces : int64 array (3, .)
        Per face (column), its first corner, the offset of its line and its ``HAS_T | HAS_N`` bits.
    others : int64 array
        The offset of each line with another statement, for the caller to check.
    slow : int64 array (., 4)
        For each number left to the slow parser: array (0/1/2 for v/vt/vn), row, column,
        line offset; its text is in ``slow_text``, space-separated, in the same order.
    slow_text : uint8 array
    counts : int64 array (8,)
        Rows used in v, vt, vn, corners, faces, others, slow and bytes in slow_text;
        read at the start, and left as they were at the start of the line returned.

    Returns
    -------
    (status, offset)
        ``(OK, -1)`` at the end of the file; an error status and the offending line's
        offset; or ``FULL + i`` and the offset to resume from once array ``i`` of
        (v, vt, vn, corners, faces, others, slow, slow_text) has grown.

    Notes
    -----
    All arrays must be C-contiguous; ``v``, ``vn`` need 3 columns, ``vt`` 2, ``slow`` 4,
    ``corners`` and ``faces`` 3 rows, ``counts`` 8 entries (checked). Runs without the GIL.
    """
    if v.shape[1] != 3 or vt.shape[1] != 2 or vn.shape[1] != 3 or slow.shape[1] != 4:
        raise ValueError("scan_obj: v, vn need 3 columns, vt 2, slow 4")
    if corners.shape[0] != 3 or faces.shape[0] != 3 or counts.shape[0] != 8:
        raise ValueError("scan_obj: corners and faces need 3 rows, counts 8 entries")
    cdef Py_ssize_t n = data.shape[0]
    cdef const uint8_t* p = &data[0] if n > 0 else NULL
    cdef int64_t nv = counts[0], nvt = counts[1], nvn = counts[2], nc = counts[3]
    cdef int64_t nf = counts[4], no = counts[5], ns = counts[6], nst = counts[7]
    cdef int64_t cap_v = v.shape[0], cap_vt = vt.shape[0], cap_vn = vn.shape[0], cap_c = corners.shape[1]
    cdef int64_t cap_f = faces.shape[1], cap_o = others.shape[0], cap_s = slow.shape[0]
    cdef int64_t cap_st = slow_text.shape[0]
    cdef Py_ssize_t line = 0, length, token, j, end
    cdef int status = -1, kind, keep, count, parsed, slot, digits
    cdef int64_t row, first, fkind, ckind, iv, it, inn, ivalue
    cdef uint8_t c
    cdef double x, y, z, value
    cdef bint neg
    with nogil:
        if pos == 0 and n >= 3 and p[0] == 0xEF and p[1] == 0xBB and p[2] == 0xBF:
            pos = 3  # a UTF-8 byte order mark
        while pos < n:
            counts[0] = nv
            counts[1] = nvt
            counts[2] = nvn
            counts[3] = nc
            counts[4] = nf
            counts[5] = no
            counts[6] = ns
            counts[7] = nst
            pos = _skip_blanks(p, pos, n)
            line = pos
            if pos >= n:
                break
            c = p[pos]
            if c == 10 or c == 35:  # a blank line or a comment
                while pos < n and p[pos] != 10:
                    pos += 1
                pos += 1
                continue
            while pos < n and not _blank(p[pos]) and p[pos] != 10:
                pos += 1
            length = pos - line
            kind = 4
            if c == 118 and length == 1:
                kind = 0  # v
            elif c == 118 and length == 2 and p[line + 1] == 116:
                kind = 1  # vt
            elif c == 118 and length == 2 and p[line + 1] == 110:
                kind = 2  # vn
            elif c == 102 and length == 1:
                kind = 3  # f
            if kind == 4:
                if no == cap_o:
                    status = _FULL + 5
                    break
                others[no] = line
                no += 1
                while pos < n and p[pos] != 10:
                    pos += 1
            elif kind <= 2:
                keep = 2 if kind == 1 else 3
                row = nv if kind == 0 else (nvt if kind == 1 else nvn)
                count = 0
                x = y = z = 0.0
                while True:
                    if pos < n and p[pos] == 32:
                        pos += 1  # the usual single space, without a call
                    if pos < n and (_blank(p[pos]) or p[pos] == 92):
                        pos = _skip_blanks(p, pos, n)
                    if pos >= n or p[pos] == 10 or p[pos] == 35:
                        break
                    token = pos
                    parsed = _parse_float(p, pos, n, &value, &end)
                    pos = end
                    if parsed == _NOT_NUMBER:
                        status = _MALFORMED
                        break
                    if count == 0:
                        x = value
                    elif count == 1:
                        y = value
                    elif count == 2:
                        z = value
                    if parsed == _SLOW and count < keep:
                        if ns == cap_s:
                            status = _FULL + 6
                            break
                        if nst + pos - token + 1 > cap_st:
                            status = _FULL + 7
                            break
                        slow[ns, 0] = kind
                        slow[ns, 1] = row
                        slow[ns, 2] = count
                        slow[ns, 3] = line
                        ns += 1
                        for j in range(token, pos):
                            slow_text[nst] = p[j]
                            nst += 1
                        slow_text[nst] = 32
                        nst += 1
                    count += 1
                if status >= 0:
                    break
                # v: x y z, then w or r g b (ignored); vt: u v [w]; vn: x y z
                if (
                    (kind == 0 and not 3 <= count <= 7)
                    or (kind == 1 and not 2 <= count <= 3)
                    or (kind == 2 and count != 3)
                ):
                    status = _MALFORMED
                    break
                if kind == 0:
                    if nv == cap_v:
                        status = _FULL + 0
                        break
                    v[nv, 0] = x
                    v[nv, 1] = y
                    v[nv, 2] = z
                    nv += 1
                elif kind == 1:
                    if nvt == cap_vt:
                        status = _FULL + 1
                        break
                    vt[nvt, 0] = x
                    vt[nvt, 1] = y
                    nvt += 1
                else:
                    if nvn == cap_vn:
                        status = _FULL + 2
                        break
                    vn[nvn, 0] = x
                    vn[nvn, 1] = y
                    vn[nvn, 2] = z
                    nvn += 1
            else:
                if nf == cap_f:
                    status = _FULL + 4
                    break
                first = nc
                fkind = 0
                while True:
                    if pos < n and p[pos] == 32:
                        pos += 1  # the usual single space, without a call
                    if pos < n and (_blank(p[pos]) or p[pos] == 92):
                        pos = _skip_blanks(p, pos, n)
                    if pos >= n or p[pos] == 10 or p[pos] == 35:
                        break
                    # the corner's components v [/ [t] [/ n]], each an integer, parsed here rather than in a
                    # function: this loop runs for every index of the file
                    iv = it = inn = 0
                    ckind = 0
                    slot = 0
                    while True:
                        neg = pos < n and p[pos] == 45
                        if neg:
                            pos += 1
                        ivalue = 0
                        digits = 0
                        while pos < n:
                            c = p[pos]
                            if c < 48 or c > 57:
                                break
                            ivalue = ivalue * 10 + (c - 48) if digits < 18 else _HUGE_INDEX
                            digits += 1
                            pos += 1
                        if digits == 0:
                            # only the texture slot may be empty, and only before a second slash ("7//3")
                            if neg or slot != 1 or pos >= n or p[pos] != 47:
                                status = _MALFORMED
                                break
                        elif slot == 0:
                            iv = -ivalue if neg else ivalue
                        elif slot == 1:
                            it = -ivalue if neg else ivalue
                            ckind |= _HAS_T
                        else:
                            inn = -ivalue if neg else ivalue
                            ckind |= _HAS_N
                        if slot < 2 and pos < n and p[pos] == 47:
                            pos += 1
                            slot += 1
                        else:
                            break
                    if status >= 0:
                        break
                    if pos < n:
                        c = p[pos]
                        if not (c == 32 or c == 10 or c == 35 or _blank(c) or c == 92):
                            status = _MALFORMED
                            break
                    if iv == 0 or ((ckind & _HAS_T) and it == 0) or ((ckind & _HAS_N) and inn == 0):
                        status = _ZERO_INDEX
                        break
                    if nc == first:
                        fkind = ckind
                    elif ckind != fkind:
                        status = _MIXED
                        break
                    if nc == cap_c:
                        status = _FULL + 3
                        break
                    # OBJ counts from 1; a negative index counts back from the records read so far
                    corners[0, nc] = iv - 1 if iv > 0 else nv + iv
                    corners[1, nc] = _ABSENT if not ckind & _HAS_T else (it - 1 if it > 0 else nvt + it)
                    corners[2, nc] = _ABSENT if not ckind & _HAS_N else (inn - 1 if inn > 0 else nvn + inn)
                    nc += 1
                if status >= 0:
                    break
                if nc - first < 3:
                    status = _NO_CORNERS
                    break
                faces[0, nf] = first
                faces[1, nf] = line
                faces[2, nf] = fkind
                nf += 1
            if pos < n and p[pos] == 35:  # a comment after the record
                while pos < n and p[pos] != 10:
                    pos += 1
            pos += 1  # past the newline
        if status < 0:
            counts[0] = nv
            counts[1] = nvt
            counts[2] = nvn
            counts[3] = nc
            counts[4] = nf
            counts[5] = no
            counts[6] = ns
            counts[7] = nst
    if status >= 0:
        return status, line
    return _OK, -1
