# cython: language_level=3
"""The compiled kernels of finishing a bake: maps from sums (``_accumulate``) and edge padding (``_maps``).

Both walk a coverage mask in runs of equal texels, eight texels per step through a uint64
view of the bool mask (``_maps._row_words``: texel c of a word is its byte c % 8 counted
from the least significant one). They release the GIL: the bake looks for the padding
sources on another thread while this one builds the maps. Compiled when reliefkit is
installed (``setup.py``); the Python callers check shapes and dtypes, the loops do not.
"""

from libc.math cimport INFINITY, sqrtf
from libc.stdint cimport int32_t, int64_t, uint8_t, uint64_t
from libc.stdlib cimport free, malloc, realloc
from libc.string cimport memcpy

import numpy as np

__all__ = ["pad_pairs", "copy_texels", "valid_runs", "finish_map", "height_bump", "LANES"]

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
