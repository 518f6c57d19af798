"""Per-texel random numbers: jittered sample positions and AO directions.

A bake must give the same bytes however its rows are split (into bands for
memory, or into tiles baked by separate processes), so no random number may
depend on the order in which texels are visited. Every number is therefore a
hash of *what it is for*: the bake's seed, a stream (jitter or AO), and an integer
key made of the texel's global flat index ``row * W + col``, the sample and the
ray. The hash is SplitMix64's finaliser (Steele, Lea and Flood 2014, "Fast
splittable pseudorandom number generators"), whose outputs pass BigCrush for
consecutive keys; the top 53 bits give a float64 in [0, 1).
"""

from __future__ import annotations

import numpy as np

__all__ = ["uniform", "jitter_offsets", "JITTER", "AO"]

#: Streams: independent sequences of one seed.
JITTER = 1
AO = 2

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(x: np.ndarray) -> np.ndarray:
    """SplitMix64 finaliser, in place on a uint64 array (wraps modulo 2^64 by design)."""
    x ^= x >> np.uint64(30)
    x *= _M1
    x ^= x >> np.uint64(27)
    x *= _M2
    x ^= x >> np.uint64(31)
    return x


def _stream_key(seed: int, stream: int) -> np.uint64:
    x = np.array([(int(seed) * 0x100000001B3 + int(stream)) % (1 << 64)], dtype=np.uint64)
    x *= _GOLDEN
    return _mix(x)[0]


def uniform(seed: int, stream: int, keys: np.ndarray) -> np.ndarray:
    """Uniform floats in [0, 1), one per key, the same wherever and whenever computed.

    Parameters
    ----------
    seed : int
        The bake's seed.
    stream : int
        :data:`JITTER` or :data:`AO`.
    keys : ndarray of int
        Non-negative integer keys (any shape), unique per number wanted.

    Returns
    -------
    ndarray of float64, the shape of ``keys``
    """
    x = np.asarray(keys).astype(np.uint64)
    x *= _GOLDEN
    x ^= _stream_key(seed, stream)
    _mix(x)
    x >>= np.uint64(11)
    return x.astype(np.float64) * (1.0 / (1 << 53))


def jitter_offsets(
    seed: int, rows: tuple[int, int], width: int, *, sample: int, samples: int, cell: int, k: int
) -> np.ndarray:
    """Sub-texel offsets of sample ``sample`` for texel rows ``[r0, r1)``, shape (r1 - r0, W, 2), float32.

    The sample lies in stratum ``cell`` of a k x k grid over the texel, uniformly
    jittered inside it: offsets (dx, dy) in texels, in [-0.5, 0.5).
    """
    r0, r1 = rows
    texel = np.arange(r0 * width, r1 * width, dtype=np.uint64)
    key = (texel * np.uint64(samples) + np.uint64(sample)) * np.uint64(2)
    i, j = divmod(int(cell), k)
    out = np.empty((r1 - r0, width, 2), np.float32)
    out[..., 0] = ((j + uniform(seed, JITTER, key)) / k - 0.5).reshape(r1 - r0, width)
    key += np.uint64(1)
    out[..., 1] = ((i + uniform(seed, JITTER, key)) / k - 0.5).reshape(r1 - r0, width)
    return out
