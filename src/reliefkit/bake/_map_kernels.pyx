# cython: language_level=3
"""The compiled kernels of finishing a bake: maps from sums (``_accumulate``) and edge padding (``_maps``).

Both walk a coverage mask in runs of equal texels, eight texels per step through a uint64
view of the bool mask (``_maps._row_words``: texel c of a word is its byte c % 8 counted
from the least significant one). They release the GIL: the bake looks for the padding
sources on another thread while this one builds the maps. Compiled when reliefkit is
installed (``setup.py``); the Python callers check shapes and dtypes, the loops do not.
"""

from libc.math cimport INFINITY, floor, sqrt, sqrtf
from libc.stdint cimport int8_t, int32_t, int64_t, uint8_t, uint64_t
from libc.stdlib cimport free, malloc, realloc
from libc.string cimport memcpy

import numpy as np

__all__ = [
    "pad_pairs",
    "copy_texels",
    "valid_runs",
    "finish_map",
    "height_bump",
    "extend_plan",
    "extend_apply",
    "adjacent_plan",
    "taps_apply",
    "reframe_normals",
    "LANES",
]

# independent running minima / maxima in finish_map: element-wise updates vectorise where a
# float min reduction does not (without -ffast-math)
cdef enum:
    _LANES = 64
LANES = _LANES

cdef uint64_t _ONES = 0x0101010101010101ULL  # eight bytes of True: a word of an all-valid bool run


cdef inline Py_ssize_t _run_end(const uint64_t* words, Py_ssize_t nw, Py_ssize_t c, Py_ssize_t w,
                                bint cur) noexcept nogil:
    # First column > c whose byte differs from ``cur`` (the state at c), or w; a byte-by-byte scan
    # was most of the padding time
    cdef uint64_t pat = _ONES if cur else 0
    cdef uint64_t x
    cdef Py_ssize_t e = c + 1, j, b, k
    j = e >> 3
    if j >= nw:
        return w
    b = e & 7
    x = words[j] ^ pat  # nonzero bytes: texels that differ from cur
    if b:
        x = (x >> (8 * b)) << (8 * b)  # drop the bytes before e
    while x == 0:
        j += 1
        if j >= nw:
            return w
        x = words[j] ^ pat
    k = 0
    while (x & 0xFF) == 0:  # lowest differing byte: the first such texel
        x >>= 8
        k += 1
    e = j * 8 + k
    if e < c + 1:  # progress even on non-0/1 bool bytes
        e = c + 1
    return w if e > w else e


cdef void _row_offsets(const uint64_t* words, Py_ssize_t nw, Py_ssize_t w, Py_ssize_t a0, Py_ssize_t a1,
                       Py_ssize_t p, int32_t* off) noexcept nogil:
    # off[(r - a0) * w + c], rows [a0, a1): signed column offset from c to a nearest valid texel of
    # row r, or magnitude p + 1 where the row has none within p. p + 1 needs no special case later:
    # (p + 1)^2 is never accepted as a padding distance. Run by run: valid runs are 0, invalid runs
    # get the distance to their ends (the nearer one; left on ties), far middles p + 1.
    cdef Py_ssize_t far = p + 1
    cdef Py_ssize_t r, c, e, x, lft, rgt, m0, m1, dl, dr
    cdef const uint64_t* row
    cdef int32_t* o
    cdef uint64_t cur
    for r in range(a0, a1):
        row = words + r * nw
        o = off + (r - a0) * w
        c = 0
        while c < w:
            cur = (row[c >> 3] >> (8 * (c & 7))) & 1
            e = _run_end(row, nw, c, w, cur != 0)
            if cur:
                for x in range(c, e):
                    o[x] = 0
            else:
                lft = c - 1 if c > 0 else -far - w  # no valid texel on the left: far away
                rgt = e if e < w else 2 * w + far
                m0 = c + far if c + far < e else e
                m1 = e - far if e - far > m0 else m0
                for x in range(c, m0):
                    dl = x - lft if x - lft < far else far
                    dr = rgt - x if rgt - x < far else far
                    o[x] = <int32_t>(-dl if dl <= dr else dr)
                for x in range(m0, m1):
                    o[x] = <int32_t>(-far)
                for x in range(m1, e):
                    dl = x - lft if x - lft < far else far
                    dr = rgt - x if rgt - x < far else far
                    o[x] = <int32_t>(-dl if dl <= dr else dr)
            c = e


cdef inline void _count_near(const int32_t* o, int32_t* cnt, Py_ssize_t w, int32_t p, int32_t sign) noexcept nogil:
    # cnt[c] += sign where row o's nearest valid texel at column c is within p
    cdef Py_ssize_t c
    cdef int32_t v
    for c in range(w):
        v = o[c]
        v = -v if v < 0 else v
        cnt[c] += sign * <int32_t>(v <= p)


cdef bint _grow(int64_t** dst, int64_t** src, Py_ssize_t size) noexcept nogil:
    # dst and src grown to ``size`` entries (realloc: a big block grows by remapping, not copying);
    # False when out of memory, each pointer then still valid
    cdef int64_t* d = <int64_t*>realloc(dst[0], size * sizeof(int64_t))
    cdef int64_t* s
    if d == NULL:
        return False
    dst[0] = d
    s = <int64_t*>realloc(src[0], size * sizeof(int64_t))
    if s == NULL:
        return False
    src[0] = s
    return True


def pad_pairs(const uint64_t[:, ::1] words, Py_ssize_t w, Py_ssize_t p, Py_ssize_t band):
    """Flat indices (dst, src): every invalid texel within ``p`` of a valid one, and a nearest valid one.

    ``words`` is the (H, W) mask as ``_maps._row_words`` gives it; 0 < p, 0 < band.
    Exact Euclidean nearest, separably: the nearest valid texel of (r, c) lies on some row
    r + k, and on that row it is one nearest to column c, so with the per-row offsets of
    ``_row_offsets`` the squared distance is min over |k| <= p of k^2 + off[r + k, c]^2.
    The scan over k goes outwards from k = 0 and stops once k^2 reaches the best so far (a
    texel at distance d costs ~2 d look-ups). Texels with no row-nearest entry within p in the
    2 p + 1 rows around them (an atlas' empty space, most invalid texels) are skipped through a
    per-column count of such rows in the sliding window. Rows go in bands of ``band`` plus p of
    halo on each side, so the working arrays are a band's: ~4 (band + 2 p) W bytes.

    Returns
    -------
    dst, src : ndarray of shape (n,), int64
        ``dst`` in row-major order. Runs without the GIL.
    """
    cdef Py_ssize_t h = words.shape[0], nw = words.shape[1]
    if p <= 0 or band <= 0 or w < 0 or 8 * nw < w:
        raise ValueError(f"pad_pairs: p = {p} and band = {band} must be > 0, w = {w} at most 8 x {nw} words")
    off_a = np.empty((min(band + 2 * p, h), w), np.int32)  # at most the whole map: 4 bytes a texel
    cnt_a = np.zeros(w, np.int32)
    cdef int32_t[:, ::1] off_v = off_a
    cdef int32_t[::1] cnt_v = cnt_a
    cdef int32_t* off = &off_v[0, 0] if off_v.shape[0] and w else NULL
    cdef int32_t* cnt = &cnt_v[0] if w else NULL
    cdef const uint64_t* wp = &words[0, 0] if h and nw else NULL
    cdef Py_ssize_t size = 1 << 16, n = 0
    cdef int64_t* dst = <int64_t*>malloc(size * sizeof(int64_t))
    cdef int64_t* src = <int64_t*>malloc(size * sizeof(int64_t))
    if dst == NULL or src == NULL:
        free(dst)
        free(src)
        raise MemoryError("no memory for the padding's texel pairs")
    cdef int32_t pc = <int32_t>p
    cdef int64_t p2 = <int64_t>p * p, best, d2, k, k2, o0, o1
    cdef Py_ssize_t r0, r1, a0, a1, r, c, bi
    cdef const int32_t* orow
    cdef bint ok = True
    with nogil:
        r0 = 0
        while r0 < h:
            r1 = min(h, r0 + band)
            a0 = max(0, r0 - p)
            a1 = min(h, r1 + p)  # rows r0 - p .. r1 + p - 1: all that a texel of the band can reach
            _row_offsets(wp, nw, w, a0, a1, p, off)
            # cnt[c]: rows of [r - p, r + p] whose row-nearest at column c is within p
            for c in range(w):
                cnt[c] = 0
            for r in range(a0, min(a1, r0 + p + 1)):
                _count_near(off + (r - a0) * w, cnt, w, pc, 1)
            for r in range(r0, r1):
                if r > r0:  # slide the window down one row
                    if r + p < a1:
                        _count_near(off + (r + p - a0) * w, cnt, w, pc, 1)
                    if r - p - 1 >= a0:
                        _count_near(off + (r - p - 1 - a0) * w, cnt, w, pc, -1)
                if n + w > size:  # room for a whole row: no check per texel below
                    if not _grow(&dst, &src, 2 * size + w):
                        ok = False
                        break
                    size = 2 * size + w
                orow = off + (r - a0) * w
                for c in range(w):
                    o0 = orow[c]
                    if o0 == 0 or cnt[c] == 0:  # valid (offset 0), or nothing within p rows
                        continue
                    best = o0 * o0
                    bi = r - a0
                    k = 1
                    while k <= p and k * k < best:
                        k2 = k * k
                        if r - k >= a0:
                            o1 = off[(r - k - a0) * w + c]
                            d2 = k2 + o1 * o1
                            bi = r - k - a0 if d2 < best else bi  # selects, not branches
                            best = d2 if d2 < best else best
                        if r + k < a1:
                            o1 = off[(r + k - a0) * w + c]
                            d2 = k2 + o1 * o1
                            bi = r + k - a0 if d2 < best else bi
                            best = d2 if d2 < best else best
                        k += 1
                    if best <= p2:
                        dst[n] = r * w + c
                        src[n] = (bi + a0) * w + c + off[bi * w + c]
                        n += 1
            if not ok:
                break
            r0 += band
    if not ok:
        free(dst)
        free(src)
        raise MemoryError("no memory for the padding's texel pairs")
    try:
        dst_a = np.empty(n, np.int64)
        src_a = np.empty(n, np.int64)
        if n:
            _copy_out(dst, dst_a, n)
            _copy_out(src, src_a, n)
    finally:
        free(dst)
        free(src)
    return dst_a, src_a


cdef void _copy_out(const int64_t* buf, int64_t[::1] out, Py_ssize_t n) noexcept:
    memcpy(&out[0], buf, n * sizeof(int64_t))


def copy_texels(float[:, ::1] flat, const int64_t[::1] dst, const int64_t[::1] src):
    """``flat[dst[i]] = flat[src[i]]`` for every i (``flat``: texels x channels, float32).

    Sources are valid texels, never written, so any order is right. Runs without the GIL.
    """
    cdef Py_ssize_t nch = flat.shape[1], i, ch, a, b
    if flat.shape[0] == 0 or nch == 0:
        return
    cdef float* f = &flat[0, 0]
    with nogil:
        for i in range(dst.shape[0]):
            a = dst[i] * nch
            b = src[i] * nch
            for ch in range(nch):
                f[a + ch] = f[b + ch]


def valid_runs(valid, const uint64_t[::1] words, int32_t[::1] chart):
    """[s0, e0, s1, e1, ...]: the maximal runs [s, e) of valid texels of a flat mask, in order (int64).

    ``valid`` is the flat bool mask, ``words`` the same mask as one row of ``_maps._row_words``.
    ``chart`` is set to -1 on the texels between the runs when it has one entry per texel (else
    it is left alone). Runs without the GIL.
    """
    cdef const uint8_t[::1] v = np.ascontiguousarray(valid).view(np.uint8)
    cdef Py_ssize_t n = v.shape[0], nw = words.shape[0], size = 4096, k = 0, i = 0, e, x
    if 8 * nw < n:
        raise ValueError(f"valid_runs: {n} texels but {nw} words of 8")
    cdef bint clear = chart.shape[0] == n
    cdef const uint8_t* vp = &v[0] if n else NULL
    cdef const uint64_t* wp = &words[0] if nw else NULL
    cdef int32_t* cp = &chart[0] if clear and n else NULL
    cdef int64_t* out = <int64_t*>malloc(size * sizeof(int64_t))
    cdef int64_t* grown
    cdef bint ok = True
    if out == NULL:
        raise MemoryError("no memory for the runs of valid texels")
    with nogil:
        while i < n:
            if not vp[i]:
                e = _run_end(wp, nw, i, n, False)
                if clear:
                    for x in range(i, e):
                        cp[x] = -1
                i = e
                continue
            e = _run_end(wp, nw, i, n, True)
            if k + 2 > size:
                grown = <int64_t*>realloc(out, 2 * size * sizeof(int64_t))
                if grown == NULL:
                    ok = False
                    break
                out = grown
                size *= 2
            out[k] = i
            out[k + 1] = e
            k += 2
            i = e
    if not ok:
        free(out)
        raise MemoryError("no memory for the runs of valid texels")
    try:
        runs = np.empty(k, np.int64)
        if k:
            _copy_out(out, runs, k)
    finally:
        free(out)
    return runs


cdef inline void _fill_periodic(float* seg, Py_ssize_t n, const float* pat, Py_ssize_t p) noexcept nogil:
    # seg[:n] = pat[:p] repeated (p a multiple of the channels)
    cdef Py_ssize_t j = 0
    while j + p <= n:
        memcpy(seg + j, pat, p * sizeof(float))
        j += p
    if n > j:
        memcpy(seg + j, pat, (n - j) * sizeof(float))


cdef inline void _encode_and_reduce(float* seg, Py_ssize_t n, bint encode, float* lo, float* hi,
                                    uint8_t* nan) noexcept nogil:
    # Optionally x -> (x + 1) * 0.5 in place (float32, as numpy's ``+= 1.0; *= 0.5``), and fold
    # seg into the per-lane minima / maxima / NaN flags (element-wise updates, so they vectorise),
    # a chunk at a time while it is in cache; the tail goes to lane 0
    cdef float one = 1.0, half = 0.5, x, a, b
    cdef Py_ssize_t m = n - n % _LANES, j, k
    cdef float* chunk
    for j in range(m // _LANES):
        chunk = seg + j * _LANES
        if encode:
            for k in range(_LANES):
                chunk[k] = (chunk[k] + one) * half
        for k in range(_LANES):
            x = chunk[k]
            a = lo[k]
            lo[k] = x if x < a else a
            b = hi[k]
            hi[k] = x if x > b else b
            nan[k] |= x != x
    for j in range(m, n):
        x = seg[j]
        if encode:
            x = (x + one) * half
            seg[j] = x
        a = lo[0]
        lo[0] = x if x < a else a
        b = hi[0]
        hi[0] = x if x > b else b
        nan[0] |= x != x


def finish_map(float[::1] flat, Py_ssize_t nch, const int64_t[::1] runs, const uint8_t[::1] n_valid,
               bint normalise, bint divide, bint flip, bint encode, bint fill, const float[::1] background):
    """One map from its sums, in place, and its [min, max] over the valid texels.

    ``flat`` is the map, (texels * nch,) float32; ``runs`` from :func:`valid_runs`. On each
    valid texel in this order: ``normalise`` (3 channels: v / |v|, |v| = 0 left as is),
    ``divide`` (v / n_valid: the mean; ``n_valid`` one count per texel), ``flip`` (negate
    channel 1), ``encode`` ((v + 1) / 2); with ``fill`` every invalid texel becomes
    ``background`` (its nch values, repeated; a multiple of nch long). Runs without the GIL.

    Returns
    -------
    lo, hi : float
        Over the valid texels' values (lo > hi when there is none).
    any_nan : bool
        Whether a valid texel's value is NaN.
    """
    cdef float lo[_LANES]
    cdef float hi[_LANES]
    cdef uint8_t nan[_LANES]
    cdef float one = 1.0, x, y, z, length, cnt, a, b
    cdef Py_ssize_t q, s, e, i, ch, prev = 0, nr = runs.shape[0], pl = background.shape[0]
    cdef float* f = &flat[0] if flat.shape[0] else NULL
    cdef float* seg
    cdef const float* pat = &background[0] if pl else NULL
    cdef const uint8_t* counts = &n_valid[0] if n_valid.shape[0] else NULL
    cdef bint bad = False
    for i in range(_LANES):
        lo[i] = INFINITY
        hi[i] = -INFINITY
        nan[i] = 0
    with nogil:
        for q in range(0, nr, 2):
            s = runs[q]
            e = runs[q + 1]
            if fill:
                _fill_periodic(f + prev * nch, (s - prev) * nch, pat, pl)
            prev = e
            seg = f + s * nch
            if normalise:
                # float32 throughout, as numpy's einsum then divide: sqrt((x^2 + y^2) + z^2)
                for i in range(e - s):
                    x = seg[3 * i]
                    y = seg[3 * i + 1]
                    z = seg[3 * i + 2]
                    length = sqrtf(x * x + y * y + z * z)
                    length = length if length > 0 else one
                    seg[3 * i] = x / length
                    seg[3 * i + 1] = y / length
                    seg[3 * i + 2] = z / length
            if divide:
                for i in range(e - s):
                    cnt = <float>counts[s + i]
                    for ch in range(nch):
                        seg[i * nch + ch] = seg[i * nch + ch] / cnt
            if flip:
                for i in range(e - s):
                    seg[3 * i + 1] = -seg[3 * i + 1]
            _encode_and_reduce(seg, (e - s) * nch, encode, lo, hi, nan)
        if fill:
            _fill_periodic(f + prev * nch, flat.shape[0] - prev * nch, pat, pl)
        a = lo[0]
        b = hi[0]
        for i in range(_LANES):
            a = lo[i] if lo[i] < a else a
            b = hi[i] if hi[i] > b else b
            bad |= nan[i]
    return a, b, bad


# ---------------------------------------------------------------------------------------------------------------------
# bump from height (see ``_maps.height_gradient``)


cdef void _interior_mask(const int32_t[:, ::1] chart, uint8_t* inner) noexcept nogil:
    # inner[r * w + c]: the texel and its four neighbours are in one chart (texels at the map's
    # edge are not: a neighbour is missing)
    cdef Py_ssize_t h = chart.shape[0], w = chart.shape[1], r, c
    cdef int32_t k
    for r in range(h):
        for c in range(w):
            k = chart[r, c]
            inner[r * w + c] = (
                k >= 0 and 0 < r < h - 1 and 0 < c < w - 1 and chart[r - 1, c] == k and chart[r + 1, c] == k
                and chart[r, c - 1] == k and chart[r, c + 1] == k
            )


cdef inline float _raw(const float* h, const int32_t* ch, Py_ssize_t i, Py_ssize_t step, bint has_lo, bint has_hi,
                       float two_s, float one_s) noexcept nogil:
    # the chart-aware difference of the texel's own neighbours: central, one-sided, or 0
    cdef bint lo = has_lo and ch[i - step] == ch[i]
    cdef bint hi = has_hi and ch[i + step] == ch[i]
    if lo and hi:
        return (h[i + step] - h[i - step]) / two_s
    if hi:
        return (h[i + step] - h[i]) / one_s
    if lo:
        return (h[i] - h[i - step]) / one_s
    return 0.0


cdef inline float _inner(const float* h, const uint8_t* inner, Py_ssize_t i, Py_ssize_t step, float two_s,
                         float one_s) noexcept nogil:
    # the derivative at an interior texel i from its interior neighbours along the axis (its
    # neighbours are in its chart and exist): central, one-sided, or central over the border
    # texels where it has no interior neighbour (a chart two texels wide)
    cdef bint lo = inner[i - step] != 0, hi = inner[i + step] != 0
    if hi and not lo:
        return (h[i + step] - h[i]) / one_s
    if lo and not hi:
        return (h[i] - h[i - step]) / one_s
    return (h[i + step] - h[i - step]) / two_s


def height_bump(const float[:, ::1] height, const int32_t[:, ::1] chart, float[:, :, ::1] out, su, sv):
    """(dh/du, dh/dv) of every texel into ``out`` (H, W, 2) float32, differencing inside charts only.

    ``chart`` (H, W) int32 is the UV chart of each texel (-1: none); ``su`` and ``sv`` are
    the UV steps of one column and one row down (1 / W and -1 / H). A texel is *interior*
    when its four neighbours are in its chart; the others (its border) straddle the chart's
    edge: their samples lie on or next to a UV seam, where HIGH may hold what both sides of
    the seam make of it, so they are no partners of a difference. Along each axis:

    - an interior texel takes the central difference of its interior neighbours, the
      one-sided one towards its one interior neighbour (central over the border texels
      if it has none);
    - a border texel takes its interior neighbours' central difference if it lies between
      two, else the derivative of its interior neighbour along the axis, else the mean of
      those of its interior neighbours across it; with none of these (a chart one or two
      texels wide) the chart-aware difference of its own neighbours (central, one-sided,
      0 alone).

    Texels outside every chart get 0. Central differences are ``(h1 - h0) / (2 s)``, one-sided
    ``(h1 - h0) / s``, in float32. Runs without the GIL.
    """
    cdef Py_ssize_t h = height.shape[0], w = height.shape[1], r, c, i, a
    if chart.shape[0] != h or chart.shape[1] != w or out.shape[0] != h or out.shape[1] != w or out.shape[2] != 2:
        raise ValueError(f"height_bump: height {h}x{w}, chart and out (H, W, 2) must match")
    if h == 0 or w == 0:
        return
    mask_a = np.empty(h * w, np.uint8)
    cdef uint8_t[::1] mask_v = mask_a
    cdef uint8_t* inner = &mask_v[0]
    cdef const float* hp = &height[0, 0]
    cdef const int32_t* cp = &chart[0, 0]
    cdef float* op = &out[0, 0, 0]
    cdef float s_[2]
    s_[0] = np.float32(su)
    s_[1] = np.float32(sv)
    cdef float two_s, one_s, acc, d
    cdef Py_ssize_t step, cross, pos, n_pos, span
    cdef int32_t k
    cdef int got
    cdef bint lo, hi
    with nogil:
        _interior_mask(chart, inner)
        for r in range(h):
            for c in range(w):
                i = r * w + c
                k = cp[i]
                for a in range(2):
                    if k < 0:
                        op[2 * i + a] = 0.0
                        continue
                    one_s = s_[a]
                    two_s = <float>2.0 * one_s
                    # a = 0: along the row (step 1), across it rows; a = 1: along the column
                    step = 1 if a == 0 else w
                    cross = w if a == 0 else 1
                    pos = c if a == 0 else r
                    n_pos = w if a == 0 else h
                    if inner[i]:
                        op[2 * i + a] = _inner(hp, inner, i, step, two_s, one_s)
                        continue
                    lo = pos > 0 and inner[i - step] != 0 and cp[i - step] == k
                    hi = pos < n_pos - 1 and inner[i + step] != 0 and cp[i + step] == k
                    if lo and hi:
                        op[2 * i + a] = (hp[i + step] - hp[i - step]) / two_s
                    elif hi:
                        op[2 * i + a] = _inner(hp, inner, i + step, step, two_s, one_s)
                    elif lo:
                        op[2 * i + a] = _inner(hp, inner, i - step, step, two_s, one_s)
                    else:
                        got = 0
                        acc = 0.0
                        span = c if a == 1 else r  # the position across the axis
                        if span > 0 and inner[i - cross] != 0 and cp[i - cross] == k:
                            acc = acc + _inner(hp, inner, i - cross, step, two_s, one_s)
                            got += 1
                        if span < (w if a == 1 else h) - 1 and inner[i + cross] != 0 and cp[i + cross] == k:
                            acc = acc + _inner(hp, inner, i + cross, step, two_s, one_s)
                            got += 1
                        if got:
                            op[2 * i + a] = acc / <float>got
                        else:
                            op[2 * i + a] = _raw(hp, cp, i, step, pos > 0, pos < n_pos - 1, two_s, one_s)


# ---------------------------------------------------------------------------------------------------------------------
# padding by averaging (Blender's "extend") and by adjacent faces (see ``_maps.pad``)

# the eight neighbours in the order Blender's extend filter sums them (x offset outer, y inner), and
# their weights: 2 beside, 1 diagonal
cdef int _DX[8]
cdef int _DY[8]
cdef float _WT[8]
_DX[:] = [-1, -1, -1, 0, 0, 1, 1, 1]
_DY[:] = [-1, 0, 1, -1, 1, -1, 0, 1]
_WT[:] = [1.0, 2.0, 1.0, 2.0, 2.0, 1.0, 2.0, 1.0]


def extend_plan(uint8_t[::1] assigned, Py_ssize_t w, const int64_t[::1] candidates, Py_ssize_t passes):
    """The texels ``passes`` rounds of Blender's extend filter fill, in fill order, and their sources.

    ``assigned`` (H * W, 1 = holds a value) is updated in place. In each round every texel of
    ``candidates`` (flat indices) not yet assigned, with an assigned texel beside it (4-neighbour),
    takes the weighted mean of its assigned 8-neighbours (weights 2 beside, 1 diagonal) as they
    were before the round. Returns ``dst`` (k,) int64 in fill order and ``nbrs`` (k,) uint8: bit
    i set where neighbour i (order ``_DX``, ``_DY``) was assigned; since a texel only reads texels
    filled in earlier rounds, applying the plan texel by texel in this order is the filter.
    """
    cdef Py_ssize_t n = assigned.shape[0], h = n // w if w else 0, m = candidates.shape[0]
    if w <= 0 or h * w != n:
        raise ValueError(f"extend_plan: {n} texels are not whole rows of {w}")
    dst_a = np.empty(m, np.int64)
    nb_a = np.empty(m, np.uint8)
    todo_a = np.empty(m, np.int64)
    cdef int64_t[::1] dst = dst_a, todo = todo_a
    cdef uint8_t[::1] nbrs = nb_a
    cdef Py_ssize_t k = 0, start, nt, i, j, q, rnd
    cdef int64_t p, r, c, rr, cc
    cdef uint8_t bits
    cdef bint beside
    with nogil:
        nt = 0
        for i in range(m):
            if not assigned[candidates[i]]:
                todo[nt] = candidates[i]
                nt += 1
        for rnd in range(passes):
            start = k
            q = 0
            for i in range(nt):
                p = todo[i]
                r = p // w
                c = p - r * w
                bits = 0
                beside = False
                for j in range(8):
                    rr = r + _DY[j]
                    cc = c + _DX[j]
                    if 0 <= rr < h and 0 <= cc < w and assigned[rr * w + cc] == 1:
                        bits |= <uint8_t>(1 << j)
                        if _DX[j] == 0 or _DY[j] == 0:
                            beside = True
                if beside:
                    dst[k] = p
                    nbrs[k] = bits
                    k += 1
                else:
                    todo[q] = p
                    q += 1
            nt = q
            if k == start:
                break
            for i in range(start, k):  # assigned after the round: the round read the texels before it
                assigned[dst[i]] = 1
    return dst_a[:k], nb_a[:k]


def extend_apply(float[:, ::1] flat, Py_ssize_t w, const int64_t[::1] dst, const uint8_t[::1] nbrs):
    """Run an :func:`extend_plan` on ``flat`` (texels x channels, float32) in place."""
    cdef Py_ssize_t nch = flat.shape[1], i, j, ch
    cdef int64_t p, q
    cdef float acc[16]
    cdef float wsum, wt
    if nch > 16:
        raise ValueError(f"extend_apply: at most 16 channels, got {nch}")
    with nogil:
        for i in range(dst.shape[0]):
            p = dst[i]
            for ch in range(nch):
                acc[ch] = 0.0
            wsum = 0.0
            for j in range(8):
                if nbrs[i] & (1 << j):
                    q = p + _DY[j] * w + _DX[j]
                    wt = _WT[j]
                    wsum = wsum + wt
                    for ch in range(nch):
                        acc[ch] = acc[ch] + wt * flat[q, ch]
            for ch in range(nch):
                flat[p, ch] = acc[ch] / wsum


cdef inline bint _cross_edge(const double* tri, const int32_t* nb, const int8_t* ca, const int8_t* cb, int64_t f,
                             double px, double py, int64_t* g_out, double* qx, double* qy, double* d_out,
                             int* edge_out, double* t_out, double* lin) noexcept nogil:
    # The edge of face f nearest to p among those p lies outside of and projects onto (0 <= t <= 1),
    # and p continued across it into the face beyond: at the same fraction t along the edge and the
    # same distance from it in units of the edge's length, on the neighbour's side. ``lin`` gets the
    # linear part of that map (row-major 2 x 2: the edge to the neighbour's edge, the outward normal
    # to its inward one). False when p lies outside no edge that way (beyond a corner) or the edge
    # has no neighbour (LOW's boundary).
    cdef const double* a
    cdef const double* b
    cdef const double* o
    cdef double ex, ey, len2, t, side, inner, d, best_d = -1.0, best_t = 0.0, best_len = 0.0
    cdef double fx, fy, nx, ny, s, ux, uy, wx, wy, det
    cdef int j, best = -1, ia, ib, ic
    cdef int64_t g
    for j in range(3):
        a = tri + 6 * f + 2 * j
        b = tri + 6 * f + 2 * ((j + 1) % 3)
        o = tri + 6 * f + 2 * ((j + 2) % 3)
        ex = b[0] - a[0]
        ey = b[1] - a[1]
        len2 = ex * ex + ey * ey
        if len2 <= 0.0:
            continue
        t = ((px - a[0]) * ex + (py - a[1]) * ey) / len2
        if t < 0.0 or t > 1.0:
            continue
        side = ex * (py - a[1]) - ey * (px - a[0])
        inner = ex * (o[1] - a[1]) - ey * (o[0] - a[0])
        if side * inner >= 0.0:  # on the face's side of the edge, or on it
            continue
        d = (side if side > 0.0 else -side) / sqrt(len2)
        if best < 0 or d < best_d:
            best = j
            best_d = d
            best_t = t
            best_len = sqrt(len2)
    if best < 0:
        return False
    g = nb[3 * f + best]
    if g < 0:
        return False
    a = tri + 6 * f + 2 * best
    b = tri + 6 * f + 2 * ((best + 1) % 3)
    o = tri + 6 * f + 2 * ((best + 2) % 3)
    ux = b[0] - a[0]
    uy = b[1] - a[1]
    wx = -uy  # f's outward normal, |w| = |u|
    wy = ux
    if wx * (o[0] - a[0]) + wy * (o[1] - a[1]) > 0.0:
        wx = -wx
        wy = -wy
    ia = ca[3 * f + best]
    ib = cb[3 * f + best]
    ic = 3 - ia - ib
    a = tri + 6 * g + 2 * ia  # the neighbour's corners of the edge's two ends, in f's order
    b = tri + 6 * g + 2 * ib
    o = tri + 6 * g + 2 * ic
    ex = b[0] - a[0]
    ey = b[1] - a[1]
    if ex * ex + ey * ey <= 0.0:
        return False
    fx = a[0] + best_t * ex
    fy = a[1] + best_t * ey
    nx = -ey  # |n| = the neighbour's edge length, towards its third corner
    ny = ex
    if nx * (o[0] - a[0]) + ny * (o[1] - a[1]) < 0.0:
        nx = -nx
        ny = -ny
    s = best_d / best_len
    qx[0] = fx + s * nx
    qy[0] = fy + s * ny
    g_out[0] = g
    d_out[0] = best_d
    edge_out[0] = best
    t_out[0] = best_t
    # lin [u w] = [e n]: lin = [e n] [u w]^-1
    det = ux * wy - uy * wx
    lin[0] = (ex * wy - nx * uy) / det
    lin[1] = (-ex * wx + nx * ux) / det
    lin[2] = (ey * wy - ny * uy) / det
    lin[3] = (-ey * wx + ny * ux) / det
    return True


cdef inline bint _inside(const double* tri, int64_t g, double px, double py) noexcept nogil:
    # p inside face g's UV triangle (on its edges included), whatever its winding
    cdef const double* a = tri + 6 * g
    cdef double d1 = (a[2] - a[0]) * (py - a[1]) - (a[3] - a[1]) * (px - a[0])
    cdef double d2 = (a[4] - a[2]) * (py - a[3]) - (a[5] - a[3]) * (px - a[2])
    cdef double d3 = (a[0] - a[4]) * (py - a[5]) - (a[1] - a[5]) * (px - a[4])
    cdef double eps = 1e-9
    return (d1 >= -eps and d2 >= -eps and d3 >= -eps) or (d1 <= eps and d2 <= eps and d3 <= eps)


def adjacent_plan(const int64_t[::1] dst, const int64_t[::1] src, const int32_t[::1] face, Py_ssize_t w,
                  Py_ssize_t h, const double[:, :, ::1] tri, const int32_t[:, ::1] neighbour,
                  const int8_t[:, ::1] corner_a, const int8_t[:, ::1] corner_b, const uint8_t[::1] assigned,
                  Py_ssize_t hops):
    """Where each padding texel continues the face beside its island's edge, as bilinear taps.

    For texel ``dst[i]`` (flat index) with nearest baked texel ``src[i]``, whose LOW face is
    ``face[src[i]]``: the face's nearest edge that the texel centre lies outside of leads,
    across the 3-D edge (``neighbour``, with ``corner_a`` / ``corner_b`` the neighbour's corners
    of the edge's two ends), to the face on the other side of the UV seam, and the texel centre
    is carried there (:func:`_cross_edge`, in texel coordinates ``tri`` (m, 3, 2)). Where no
    edge of that face fits (beyond a corner), its neighbours' edges are tried, the nearest
    kept. If the point lands outside the face it was carried into, it is carried on from
    there, ``hops`` times at most. The value is the bilinear mean of the four texels around
    the point that hold a value (``assigned``), weights renormalised.

    Returns
    -------
    ok : ndarray of shape (n,), bool
        The texels so continued (the others are left to the extend filter).
    taps : ndarray of shape (n, 4), int64
        Flat indices of the four texels around the point (any where a weight is 0).
    weights : ndarray of shape (n, 4), float32
    where : ndarray of shape (n, 6), float64
        Per texel: the face whose edge it was first carried across, that edge (0..2, corners
        j and j + 1), the fraction along it, the face it landed in, and the point there
        (texel coordinates x, y).
    jacobian : ndarray of shape (n, 4), float64
        The linear part of the whole carry (row-major 2 x 2, texel coordinates): how a step
        beside the first face maps to a step in the last.
    """
    cdef Py_ssize_t n = dst.shape[0], i, hop, k, j
    cdef int64_t f, g, g2, h2, c0, r0, cc, rr, f0
    cdef double px, py, qx, qy, tx, ty, d, dbest, fx, fy, wsum, wt, t, tbest, m0, m1, m2, m3
    cdef double wx[2]
    cdef double wy[2]
    cdef double lin[4]
    cdef double lbest[4]
    cdef int edge, ebest
    cdef bint found, ok
    cdef const double* tp = &tri[0, 0, 0] if tri.shape[0] else NULL
    cdef const int32_t* nbp = &neighbour[0, 0] if neighbour.shape[0] else NULL
    cdef const int8_t* cap = &corner_a[0, 0] if corner_a.shape[0] else NULL
    cdef const int8_t* cbp = &corner_b[0, 0] if corner_b.shape[0] else NULL
    if face.shape[0] != w * h or assigned.shape[0] != w * h:
        raise ValueError("adjacent_plan: face and assigned must have one entry per texel")
    ok_a = np.zeros(n, np.bool_)
    taps_a = np.zeros((n, 4), np.int64)
    wts_a = np.zeros((n, 4), np.float32)
    where_a = np.zeros((n, 6), np.float64)
    jac_a = np.zeros((n, 4), np.float64)
    cdef uint8_t[::1] okv = ok_a.view(np.uint8)
    cdef int64_t[:, ::1] taps = taps_a
    cdef float[:, ::1] wts = wts_a
    cdef double[:, ::1] where = where_a, jac = jac_a
    if tp == NULL:
        return ok_a, taps_a, wts_a, where_a, jac_a
    with nogil:
        for i in range(n):
            f = face[src[i]]
            if f < 0:
                continue
            rr = dst[i] // w
            cc = dst[i] - rr * w
            px = <double>cc
            py = <double>rr
            f0 = f
            found = _cross_edge(tp, nbp, cap, cbp, f, px, py, &g, &qx, &qy, &dbest, &ebest, &tbest, lbest)
            if not found:
                # beyond a corner of f: the edges of its neighbours, the nearest
                for j in range(3):
                    h2 = nbp[3 * f + j]
                    if h2 < 0:
                        continue
                    if _cross_edge(tp, nbp, cap, cbp, h2, px, py, &g2, &tx, &ty, &d, &edge, &t, lin):
                        if not found or d < dbest:
                            found = True
                            dbest = d
                            g = g2
                            qx = tx
                            qy = ty
                            f0 = h2
                            ebest = edge
                            tbest = t
                            lbest[0] = lin[0]
                            lbest[1] = lin[1]
                            lbest[2] = lin[2]
                            lbest[3] = lin[3]
            if not found:
                continue
            ok = False
            for hop in range(hops):
                if _inside(tp, g, qx, qy):
                    ok = True
                    break
                if not _cross_edge(tp, nbp, cap, cbp, g, qx, qy, &g2, &tx, &ty, &d, &edge, &t, lin):
                    break
                g = g2
                qx = tx
                qy = ty
                m0 = lin[0] * lbest[0] + lin[1] * lbest[2]
                m1 = lin[0] * lbest[1] + lin[1] * lbest[3]
                m2 = lin[2] * lbest[0] + lin[3] * lbest[2]
                m3 = lin[2] * lbest[1] + lin[3] * lbest[3]
                lbest[0] = m0
                lbest[1] = m1
                lbest[2] = m2
                lbest[3] = m3
            if not ok:
                continue
            c0 = <int64_t>floor(qx)
            r0 = <int64_t>floor(qy)
            fx = qx - <double>c0
            fy = qy - <double>r0
            wx[0] = 1.0 - fx
            wx[1] = fx
            wy[0] = 1.0 - fy
            wy[1] = fy
            wsum = 0.0
            for k in range(4):
                rr = r0 + k // 2
                cc = c0 + k % 2
                if 0 <= rr < h and 0 <= cc < w and assigned[rr * w + cc]:
                    taps[i, k] = rr * w + cc
                    wt = wy[k // 2] * wx[k % 2]
                    wts[i, k] = <float>wt
                    wsum += wt
                else:
                    taps[i, k] = dst[i]
                    wts[i, k] = 0.0
            if wsum <= 0.0:
                continue
            for k in range(4):
                wts[i, k] = <float>(wts[i, k] / wsum)
            okv[i] = 1
            where[i, 0] = <double>f0
            where[i, 1] = <double>ebest
            where[i, 2] = tbest
            where[i, 3] = <double>g
            where[i, 4] = qx
            where[i, 5] = qy
            for k in range(4):
                jac[i, k] = lbest[k]
    return ok_a, taps_a, wts_a, where_a, jac_a


def taps_apply(const float[:, ::1] flat, const int64_t[::1] dst, const int64_t[:, ::1] taps,
               const float[:, ::1] weights):
    """``sum_k weights[i, k] flat[taps[i, k]]`` for every i: (n, channels) float32 (``flat``: texels x channels)."""
    cdef Py_ssize_t n = dst.shape[0], nch = flat.shape[1], i, k, ch
    out_a = np.empty((n, nch), np.float32)
    cdef float[:, ::1] out = out_a
    cdef float acc
    with nogil:
        for i in range(n):
            for ch in range(nch):
                acc = 0.0
                for k in range(4):
                    acc = acc + weights[i, k] * flat[taps[i, k], ch]
                out[i, ch] = acc
    return out_a


cdef inline void _frame(const float* normal, const float* tangent, int64_t f, double w0, double w1, double w2,
                        double* t_out, double* b_out) noexcept nogil:
    # the orthonormal tangent and bitangent (s n x t) of face f's frame interpolated with weights w
    # (``normal`` (m, 3, 3) and ``tangent`` (m, 3, 4) as flat pointers: a memoryview argument would be
    # acquired on every call)
    cdef double n[3]
    cdef double t[3]
    cdef double s, d, ln, lt
    cdef int c
    cdef const float* nf = normal + 9 * f
    cdef const float* tf = tangent + 12 * f
    for c in range(3):
        n[c] = w0 * nf[c] + w1 * nf[3 + c] + w2 * nf[6 + c]
        t[c] = w0 * tf[c] + w1 * tf[4 + c] + w2 * tf[8 + c]
    s = w0 * tf[3] + w1 * tf[7] + w2 * tf[11]
    ln = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if ln > 0.0:
        for c in range(3):
            n[c] = n[c] / ln
    d = t[0] * n[0] + t[1] * n[1] + t[2] * n[2]
    for c in range(3):
        t[c] = t[c] - d * n[c]
    lt = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    if lt > 0.0:
        for c in range(3):
            t[c] = t[c] / lt
    s = -1.0 if s < 0.0 else 1.0
    for c in range(3):
        t_out[c] = t[c]
    b_out[0] = s * (n[1] * t[2] - n[2] * t[1])
    b_out[1] = s * (n[2] * t[0] - n[0] * t[2])
    b_out[2] = s * (n[0] * t[1] - n[1] * t[0])


def reframe_normals(float[:, ::1] values, const double[:, ::1] where, const double[:, :, ::1] tri,
                    const float[:, :, ::1] normal, const float[:, :, ::1] tangent, bint directx):
    """Turn encoded tangent-space normals read beyond a seam into the padded island's frame, in place.

    Row i of ``values`` (k, 3), ``(n + 1) / 2`` with green flipped for ``directx``, was read at
    ``where[i]`` (see :func:`adjacent_plan`): in face ``where[i, 3]`` at texel point
    ``where[i, 4:6]``, having left face ``where[i, 0]`` across its edge ``where[i, 1]`` at
    fraction ``where[i, 2]``. Its (x, y) are mapped by the 2 x 2 map between the orthonormal
    frames (LOW's ``normal`` (m, 3, 3) and ``tangent`` (m, 3, 4) per corner, interpolated) at
    those two places, z kept, and the vector renormalised. Runs without the GIL.
    """
    cdef Py_ssize_t k = values.shape[0], i
    cdef int64_t f, g
    cdef int j
    cdef double tt, ax, ay, bx, by, cx, cy, det, l1, l2, px, py, x, y, z, ln
    cdef double ta[3]
    cdef double ba[3]
    cdef double tg[3]
    cdef double bg[3]
    cdef double wa[3]
    cdef const float* np_ = &normal[0, 0, 0] if normal.shape[0] else NULL
    cdef const float* tp_ = &tangent[0, 0, 0] if tangent.shape[0] else NULL
    if np_ == NULL or tp_ == NULL:
        return
    with nogil:
        for i in range(k):
            g = <int64_t>where[i, 3]
            ax = tri[g, 0, 0]
            ay = tri[g, 0, 1]
            bx = tri[g, 1, 0] - ax
            by = tri[g, 1, 1] - ay
            cx = tri[g, 2, 0] - ax
            cy = tri[g, 2, 1] - ay
            det = bx * cy - by * cx
            if det == 0.0:
                continue
            px = where[i, 4] - ax
            py = where[i, 5] - ay
            l1 = (px * cy - py * cx) / det
            l2 = (bx * py - by * px) / det
            _frame(np_, tp_, g, 1.0 - l1 - l2, l1, l2, tg, bg)
            f = <int64_t>where[i, 0]
            j = <int>where[i, 1]
            tt = where[i, 2]
            wa[0] = 0.0
            wa[1] = 0.0
            wa[2] = 0.0
            wa[j] = 1.0 - tt
            wa[(j + 1) % 3] = tt
            _frame(np_, tp_, f, wa[0], wa[1], wa[2], ta, ba)
            x = 2.0 * values[i, 0] - 1.0
            y = 2.0 * values[i, 1] - 1.0
            z = 2.0 * values[i, 2] - 1.0
            if directx:
                y = -y
            # the read vector's tangent-plane part, world = x tg + y bg, in the island's (ta, ba)
            px = x * (tg[0] * ta[0] + tg[1] * ta[1] + tg[2] * ta[2]) + y * (bg[0] * ta[0] + bg[1] * ta[1] + bg[2] * ta[2])
            py = x * (tg[0] * ba[0] + tg[1] * ba[1] + tg[2] * ba[2]) + y * (bg[0] * ba[0] + bg[1] * ba[1] + bg[2] * ba[2])
            ln = sqrt(px * px + py * py + z * z)
            if ln <= 0.0:
                continue
            px = px / ln
            py = py / ln
            z = z / ln
            if directx:
                py = -py
            values[i, 0] = <float>((<float>px + 1.0) * 0.5)
            values[i, 1] = <float>((<float>py + 1.0) * 0.5)
            values[i, 2] = <float>((<float>z + 1.0) * 0.5)
