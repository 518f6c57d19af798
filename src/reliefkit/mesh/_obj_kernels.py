"""The OBJ reader's compiled scanner (numba): one pass over the file's bytes.

numpy's text parsers cost ~350 ns per float here (``np.fromstring``, ``np.loadtxt``,
``astype`` from bytes alike), so a 1.5M-triangle OBJ (26M numbers) would take
seconds in any of them; one compiled pass reads it in a few tenths of a second.
Kept apart from ``_obj.py`` so that importing the mesh core does not import
numba; compiled once per machine (``cache=True``).

:func:`scan_obj` does not raise: it returns a status and the byte offset of the
offending line, and ``_obj.py`` words the error. Numbers it cannot convert
exactly on its fast path are handed back as text for numpy's correctly rounded
parser, so every float equals what ``float()`` makes of it.
"""

from __future__ import annotations

import numba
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

# error_model="numpy": no exception checks after each call (a third of the scan's time); nothing here divides by 0
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")

# 10**k for k = 0..22: exactly representable, so m * 10**k and m / 10**k (m < 2**53) are one
# correctly rounded operation each, the same double strtod gives (Clinger's fast path)
_POW10 = np.array([10.0**k for k in range(23)])
_MAX_EXACT = 1 << 53
_HUGE_INDEX = 1 << 62  # an index with more digits than int64 holds: out of range for any file
# a corner without a texture coordinate or normal; below any resolved index (those are >= -10**18)
ABSENT = np.iinfo(np.int64).min


@_jit
def _blank(c):
    return c == 32 or c == 9 or c == 13 or c == 11 or c == 12


@_jit
def _skip_blanks(data, pos, n):
    """Past spaces, tabs, CR and backslash line continuations (``\\`` before a newline)."""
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


@_jit
def _ends_token(data, pos, n):
    """True when a number may end at ``pos``: a blank, the end of the line or file, or a comment."""
    if pos >= n:
        return True
    c = data[pos]
    return c == 10 or c == 35 or _blank(c) or c == 92


@_jit
def _parse_float(data, pos, n):
    """(value, end, status) of the number at ``pos``: status 0 exact, 1 needs the slow parser, 2 not a number."""
    start = pos
    neg = False
    if pos < n and (data[pos] == 45 or data[pos] == 43):
        neg = data[pos] == 45
        pos += 1
    m = 0  # the significant digits, while there are at most 17 (then it is not exact: the slow parser's)
    sig = 0
    exp10 = 0
    digits = 0
    dot = False
    while pos < n:
        c = data[pos]
        if 48 <= c <= 57:
            if sig > 0 or c != 48:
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
            return 0.0, start, 2
        # nan, inf, infinity: letters for the slow parser, which accepts or refuses them
        letters = pos
        while pos < n and ((65 <= data[pos] <= 90) or (97 <= data[pos] <= 122)):
            pos += 1
        if pos == letters or not _ends_token(data, pos, n):
            return 0.0, start, 2
        return 0.0, pos, 1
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
            return 0.0, start, 2
        exp10 += -e if eneg else e
    if not _ends_token(data, pos, n):
        return 0.0, start, 2
    if sig == 0:
        return -0.0 if neg else 0.0, pos, 0
    if sig > 17 or m >= _MAX_EXACT or exp10 > 22 or exp10 < -22:
        return 0.0, pos, 1
    value = float(m) * _POW10[exp10] if exp10 >= 0 else float(m) / _POW10[-exp10]
    return -value if neg else value, pos, 0


@_jit
def scan_obj(data, pos, v, vt, vn, corners, faces, others, slow, slow_text, counts):
    """Read the ``v``, ``vt``, ``vn`` and ``f`` records of an OBJ file from byte ``pos`` on, into the arrays given.

    Parameters
    ----------
    data : uint8 array
        The file's bytes.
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
    """
    n = data.shape[0]
    nv, nvt, nvn, nc, nf, no, ns, nst = (
        counts[0],
        counts[1],
        counts[2],
        counts[3],
        counts[4],
        counts[5],
        counts[6],
        counts[7],
    )
    if pos == 0 and n >= 3 and data[0] == 0xEF and data[1] == 0xBB and data[2] == 0xBF:
        pos = 3  # a UTF-8 byte order mark
    while pos < n:
        counts[0], counts[1], counts[2], counts[3], counts[4], counts[5], counts[6], counts[7] = (
            nv,
            nvt,
            nvn,
            nc,
            nf,
            no,
            ns,
            nst,
        )
        pos = _skip_blanks(data, pos, n)
        line = pos
        if pos >= n:
            break
        c = data[pos]
        if c == 10 or c == 35:  # a blank line or a comment
            while pos < n and data[pos] != 10:
                pos += 1
            pos += 1
            continue
        while pos < n and not _blank(data[pos]) and data[pos] != 10:
            pos += 1
        length = pos - line
        kind = 4
        if c == 118 and length == 1:
            kind = 0  # v
        elif c == 118 and length == 2 and data[line + 1] == 116:
            kind = 1  # vt
        elif c == 118 and length == 2 and data[line + 1] == 110:
            kind = 2  # vn
        elif c == 102 and length == 1:
            kind = 3  # f
        if kind == 4:
            if no == others.shape[0]:
                return FULL + 5, line
            others[no] = line
            no += 1
            while pos < n and data[pos] != 10:
                pos += 1
        elif kind <= 2:
            keep = 2 if kind == 1 else 3
            row = nv if kind == 0 else (nvt if kind == 1 else nvn)
            count = 0
            x = y = z = 0.0
            while True:
                if pos < n and data[pos] == 32:
                    pos += 1  # the usual single space, without a call
                if pos < n and (_blank(data[pos]) or data[pos] == 92):
                    pos = _skip_blanks(data, pos, n)
                if pos >= n or data[pos] == 10 or data[pos] == 35:
                    break
                token = pos
                value, pos, parsed = _parse_float(data, pos, n)
                if parsed == 2:
                    return MALFORMED, line
                if count == 0:
                    x = value
                elif count == 1:
                    y = value
                elif count == 2:
                    z = value
                if parsed == 1 and count < keep:
                    if ns == slow.shape[0]:
                        return FULL + 6, line
                    if nst + pos - token + 1 > slow_text.shape[0]:
                        return FULL + 7, line
                    slow[ns, 0] = kind
                    slow[ns, 1] = row
                    slow[ns, 2] = count
                    slow[ns, 3] = line
                    ns += 1
                    for j in range(token, pos):
                        slow_text[nst] = data[j]
                        nst += 1
                    slow_text[nst] = 32
                    nst += 1
                count += 1
            # v: x y z, then w or r g b (ignored); vt: u v [w]; vn: x y z
            if (kind == 0 and not 3 <= count <= 7) or (kind == 1 and not 2 <= count <= 3) or (kind == 2 and count != 3):
                return MALFORMED, line
            if kind == 0:
                if nv == v.shape[0]:
                    return FULL + 0, line
                v[nv, 0] = x
                v[nv, 1] = y
                v[nv, 2] = z
                nv += 1
            elif kind == 1:
                if nvt == vt.shape[0]:
                    return FULL + 1, line
                vt[nvt, 0] = x
                vt[nvt, 1] = y
                nvt += 1
            else:
                if nvn == vn.shape[0]:
                    return FULL + 2, line
                vn[nvn, 0] = x
                vn[nvn, 1] = y
                vn[nvn, 2] = z
                nvn += 1
        else:
            if nf == faces.shape[1]:
                return FULL + 4, line
            first = nc
            fkind = 0
            while True:
                if pos < n and data[pos] == 32:
                    pos += 1  # the usual single space, without a call
                if pos < n and (_blank(data[pos]) or data[pos] == 92):
                    pos = _skip_blanks(data, pos, n)
                if pos >= n or data[pos] == 10 or data[pos] == 35:
                    break
                # the corner's components v [/ [t] [/ n]], each an integer, parsed here rather than in a
                # function: this loop runs for every index of the file
                iv = it = inn = 0
                ckind = 0
                slot = 0
                while True:
                    neg = pos < n and data[pos] == 45
                    if neg:
                        pos += 1
                    value = 0
                    digits = 0
                    while pos < n:
                        c = data[pos]
                        if c < 48 or c > 57:
                            break
                        value = value * 10 + (c - 48) if digits < 18 else _HUGE_INDEX
                        digits += 1
                        pos += 1
                    if digits == 0:
                        # only the texture slot may be empty, and only before a second slash ("7//3")
                        if neg or slot != 1 or pos >= n or data[pos] != 47:
                            return MALFORMED, line
                    elif slot == 0:
                        iv = -value if neg else value
                    elif slot == 1:
                        it = -value if neg else value
                        ckind |= HAS_T
                    else:
                        inn = -value if neg else value
                        ckind |= HAS_N
                    if slot < 2 and pos < n and data[pos] == 47:
                        pos += 1
                        slot += 1
                    else:
                        break
                if pos < n:
                    c = data[pos]
                    if not (c == 32 or c == 10 or c == 35 or _blank(c) or c == 92):
                        return MALFORMED, line
                if iv == 0 or ((ckind & HAS_T) and it == 0) or ((ckind & HAS_N) and inn == 0):
                    return ZERO_INDEX, line
                if nc == first:
                    fkind = ckind
                elif ckind != fkind:
                    return MIXED, line
                if nc == corners.shape[1]:
                    return FULL + 3, line
                # OBJ counts from 1; a negative index counts back from the records read so far
                corners[0, nc] = iv - 1 if iv > 0 else nv + iv
                corners[1, nc] = ABSENT if not ckind & HAS_T else (it - 1 if it > 0 else nvt + it)
                corners[2, nc] = ABSENT if not ckind & HAS_N else (inn - 1 if inn > 0 else nvn + inn)
                nc += 1
            if nc - first < 3:
                return NO_CORNERS, line
            faces[0, nf] = first
            faces[1, nf] = line
            faces[2, nf] = fkind
            nf += 1
        if pos < n and data[pos] == 35:  # a comment after the record
            while pos < n and data[pos] != 10:
                pos += 1
        pos += 1  # past the newline
    counts[0], counts[1], counts[2], counts[3], counts[4], counts[5], counts[6], counts[7] = (
        nv,
        nvt,
        nvn,
        nc,
        nf,
        no,
        ns,
        nst,
    )
    return OK, -1
