"""Procedural and solid textures: a small named databank of mathematical patterns.

Every texture is a function of points -- 2D texture coordinates (u, v) or 3D
positions (x, y, z) -- that returns one float32 value in [0, 1] per point. A 3D
(*solid*) texture is evaluated at surface positions, so it needs no UVs and has
no seams. All textures accept both 2D and 3D points (the table below), are
vectorised, and are deterministic: the same ``seed`` gives the same values on
every machine, because the random lattice comes from an integer hash of the
cell coordinates rather than from a random-number generator's state.

=============  =====  ==========================================================
name           dims   pattern
=============  =====  ==========================================================
perlin         2, 3   one octave of Perlin gradient noise
fbm            2, 3   fractional Brownian motion: octaves of Perlin noise
marble         2, 3   sine veins along x, perturbed by turbulence
wood           2, 3   rings around the z axis (2D: around the origin), grain noise
bricks         2, 3   running-bond bricks (3D: stacked blocks) with mortar
cobblestones   2, 3   Worley (Voronoi) cells, domed stones, dark gaps
worley         2, 3   distance to the nearest Worley feature point
checker        2, 3   alternating squares (cubes); white at the origin
sine           2, 3   sine waves (one plane wave, or one per axis averaged)
bumps          2, 3   Gaussian bumps on a jittered grid
constant       2, 3   one value everywhere
=============  =====  ==========================================================

``frequency`` scales space: the pattern repeats (or its noise features appear)
about ``frequency`` times per unit of the input coordinates -- per UV unit for 2D
points, per mesh unit for 3D ones. All patterns except ``checker`` and
``constant`` are continuous (a small step in space changes the value a little);
``checker`` jumps at the cell faces by design.

New textures are added with :func:`register_texture`.

References
----------
K. Perlin, "Improving noise", SIGGRAPH 2002.
S. Worley, "A cellular texture basis function", SIGGRAPH 1996.
D. Ebert et al., *Texturing and Modeling: A Procedural Approach*, 3rd ed., 2003.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._sampling import texel_centers
from ._texture import Texture

__all__ = ["register_texture", "procedural", "procedural_names", "procedural_image", "procedural_dims"]

TextureFunction = Callable[..., np.ndarray]


@dataclass(frozen=True, kw_only=True)
class _Entry:
    function: TextureFunction
    dims: tuple[int, ...]
    params: tuple[str, ...]


# The registry is filled at import by the decorators below (as Mitsuba's plugin
# table); it is the only module-level state and it never changes afterwards
# unless a user registers a texture of their own.
_REGISTRY: dict[str, _Entry] = {}


def register_texture(name: str, *, dims: tuple[int, ...] = (2, 3)) -> Callable[[TextureFunction], TextureFunction]:
    """Decorator that adds a texture function to the databank under ``name``.

    Parameters
    ----------
    name : str
        The name :func:`procedural` looks it up by.
    dims : tuple of int, optional
        Point dimensions the function accepts (2 for (u, v), 3 for (x, y, z)).

    Notes
    -----
    The function is called as ``function(points, **params)`` with ``points`` a
    float64 array of shape (n, d) and must return n values; they are clipped to
    [0, 1] and cast to float32 by :func:`procedural`. Its parameters must be
    keyword-only with defaults: they are the accepted ``**params``.
    """
    if not name or not isinstance(name, str):
        raise InputError(f"texture name must be a non-empty string, got {name!r}")
    if not set(dims) <= {2, 3} or not dims:
        raise InputError(f"texture dims must be a subset of (2, 3), got {dims!r}")

    def decorate(function: TextureFunction) -> TextureFunction:
        sig = inspect.signature(function)
        params = tuple(p.name for p in sig.parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY)
        _REGISTRY[name] = _Entry(function=function, dims=tuple(sorted(dims)), params=params)
        return function

    return decorate


def procedural_names() -> list[str]:
    """Names of the registered textures, sorted."""
    return sorted(_REGISTRY)


def procedural_dims(name: str) -> tuple[int, ...]:
    """Point dimensions (2 and/or 3) that texture ``name`` accepts."""
    return _lookup(name).dims


def _lookup(name: str) -> _Entry:
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown procedural texture {name!r}: use one of {', '.join(procedural_names())}") from None


def procedural(name: str, points: np.ndarray, **params) -> np.ndarray:
    """Evaluate a named procedural texture at points.

    Parameters
    ----------
    name : str
        A registered texture (:func:`procedural_names`).
    points : ndarray of shape (..., 2) or (..., 3)
        Texture coordinates (u, v) or positions (x, y, z), in UV or mesh units.
    **params
        The texture's own options, e.g. ``frequency`` (cycles per unit),
        ``seed`` (int), ``octaves``. Unknown options are an error.

    Returns
    -------
    ndarray of shape (...,), float32
        Values in [0, 1].

    Raises
    ------
    InputError
        Unknown name (the message lists the known ones), unknown option, points of
        the wrong shape or dimension, or non-finite points.

    Examples
    --------
    >>> import numpy as np
    >>> procedural("checker", np.array([[0.1, 0.1], [0.6, 0.1]]), frequency=2).tolist()
    [1.0, 0.0]
    """
    entry = _lookup(name)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim < 1 or pts.shape[-1] not in (2, 3):
        raise InputError(f"points for texture {name!r} must have shape (..., 2) or (..., 3), got {pts.shape}")
    dim = pts.shape[-1]
    if dim not in entry.dims:
        raise InputError(
            f"texture {name!r} accepts {' or '.join(map(str, entry.dims))}D points, got {dim}D: "
            "use UVs for 2D textures or positions for solid ones"
        )
    unknown = sorted(set(params) - set(entry.params))
    if unknown:
        raise InputError(
            f"texture {name!r} has no option {', '.join(unknown)}: it accepts {', '.join(entry.params) or 'none'}"
        )
    lead = pts.shape[:-1]
    flat = pts.reshape(-1, dim)
    if not np.isfinite(flat).all():
        raise InputError(f"points for texture {name!r} contain NaN or infinite values: fix the coordinates")
    values = np.asarray(entry.function(flat, **params), dtype=np.float64).reshape(-1)
    if values.shape != (len(flat),):
        raise InputError(f"texture {name!r} returned {values.shape} values for {len(flat)} points")
    return np.clip(values, 0.0, 1.0).astype(np.float32).reshape(lead)


def procedural_image(name: str, size: int | tuple[int, int], **params) -> Texture:
    """Evaluate a 2D procedural texture at the texel centres of an image.

    Parameters
    ----------
    name : str
        A texture that accepts 2D points.
    size : int or (int, int)
        Image size, ``H`` (square) or ``(H, W)`` in texels.
    **params
        As for :func:`procedural`.

    Returns
    -------
    Texture
        Single-channel float texture (bit depth 32); texel (r, c) holds the value
        at u = (c + 0.5) / W, v = 1 - (r + 0.5) / H (row 0 at the top).
    """
    h, w = (size, size) if np.isscalar(size) else tuple(size)
    if int(h) != h or int(w) != w or h < 1 or w < 1:
        raise InputError(f"image size must be a positive integer or (height, width), got {size!r}")
    uv = texel_centers(int(h), int(w))
    return Texture(procedural(name, uv, **params)[:, :, None], 32)


# -- validation helpers -----------------------------------------------------------------------
def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"texture option {name} must be a positive number, got {value}")
    return value


def _fraction(name: str, value: float) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise InputError(f"texture option {name} must lie in [0, 1], got {value}")
    return value


def _count(name: str, value: int, low: int = 1, high: int = 16) -> int:
    if int(value) != value or not low <= value <= high:
        raise InputError(f"texture option {name} must be an integer in {low}..{high}, got {value}")
    return int(value)


def _seed(value: int) -> np.uint64:
    if int(value) != value:
        raise InputError(f"texture option seed must be an integer, got {value!r}")
    return np.uint64(int(value) % (1 << 64))


# -- hashing: the deterministic random lattice ------------------------------------------------
_M1 = np.uint64(0xFF51AFD7ED558CCD)
_M2 = np.uint64(0xC4CEB9FE1A85EC53)
_PRIMES = (np.uint64(0x9E3779B97F4A7C15), np.uint64(0xC2B2AE3D27D4EB4F), np.uint64(0x165667B19E3779F9))
_S33 = np.uint64(33)


def _mix(h: np.ndarray) -> np.ndarray:
    """MurmurHash3's 64-bit finaliser, in place (uint64 arithmetic wraps, as intended)."""
    h ^= h >> _S33
    h *= _M1
    h ^= h >> _S33
    h *= _M2
    h ^= h >> _S33
    return h


def _seed_term(seed: np.uint64, channel: int = 0) -> np.uint64:
    return np.uint64((int(seed) * 0xD6E8FEB86659FD93 + channel * 0x632BE59BD9B4E019 + 1) % (1 << 64))


def _hash(cells: np.ndarray, seed: np.uint64, channel: int = 0) -> np.ndarray:
    """64-bit hash of integer cell coordinates (n, d) -> (n,) uint64."""
    h = np.full(len(cells), _seed_term(seed, channel), dtype=np.uint64)
    for k in range(cells.shape[1]):
        h += cells[:, k].astype(np.int64).view(np.uint64) * _PRIMES[k]
    return _mix(h)


def _hash_unit(cells: np.ndarray, seed: np.uint64, channel: int = 0) -> np.ndarray:
    """Uniform floats in [0, 1) from the top 53 bits of the hash."""
    return (_hash(cells, seed, channel) >> np.uint64(11)).astype(np.float64) / float(1 << 53)


# Gradients indexed by the top 4 (3D) or 3 (2D) hash bits. 3D: Perlin's twelve cube-edge
# vectors padded to sixteen with four of them repeated (Perlin 2002); 2D: eight unit directions.
_GRAD3 = np.array(
    [
        [1, 1, 0],
        [-1, 1, 0],
        [1, -1, 0],
        [-1, -1, 0],
        [1, 0, 1],
        [-1, 0, 1],
        [1, 0, -1],
        [-1, 0, -1],
        [0, 1, 1],
        [0, -1, 1],
        [0, 1, -1],
        [0, -1, -1],
        [1, 1, 0],
        [-1, 1, 0],
        [0, -1, 1],
        [0, -1, -1],
    ],
    dtype=np.float64,
)
_GRAD2 = np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], axis=1)
# Largest |noise| is about sqrt(d)/2 times the gradient length; scale both to about [-1, 1].
_NOISE_SCALE = {2: 1.0 / (np.sqrt(2.0) / 2.0), 3: 1.0 / (np.sqrt(3.0) / 2.0 * np.sqrt(2.0))}
_CHUNK = 1 << 16  # points per block: keeps the temporaries in cache


def _perlin(p: np.ndarray, seed: np.uint64) -> np.ndarray:
    """Perlin gradient noise in 2D or 3D, about [-1, 1], zero at lattice points."""
    out = np.empty(len(p))
    for start in range(0, len(p), _CHUNK):
        out[start : start + _CHUNK] = _perlin_block(p[start : start + _CHUNK], seed)
    return out


def _perlin_block(p: np.ndarray, seed: np.uint64) -> np.ndarray:
    d = p.shape[1]
    grads = (_GRAD2, 61) if d == 2 else (_GRAD3, 60)
    table, shift = grads[0], np.uint64(grads[1])
    floor = [np.floor(p[:, k]) for k in range(d)]
    frac = [(p[:, k] - floor[k], p[:, k] - floor[k] - 1.0) for k in range(d)]
    fade = [f0 * f0 * f0 * (f0 * (f0 * 6.0 - 15.0) + 10.0) for f0, _ in frac]  # C2 quintic
    weights = [(1.0 - w, w) for w in fade]
    # per-axis hash terms of the cell's low and high corner; the corner hash is their sum
    low = [fl.astype(np.int64).view(np.uint64) * _PRIMES[k] for k, fl in enumerate(floor)]
    terms = [(t, t + _PRIMES[k]) for k, t in enumerate(low)]
    seed_term = _seed_term(seed)
    out = np.zeros(len(p))
    for corner in range(1 << d):
        bits = [(corner >> k) & 1 for k in range(d)]
        h = terms[0][bits[0]] + seed_term
        for k in range(1, d):
            h += terms[k][bits[k]]
        index = _mix(h) >> shift
        dot = table[index, 0] * frac[0][bits[0]]
        weight = weights[0][bits[0]].copy()
        for k in range(1, d):
            dot += table[index, k] * frac[k][bits[k]]
            weight *= weights[k][bits[k]]
        out += weight * dot
    return out * _NOISE_SCALE[d]


def _fbm_raw(
    p: np.ndarray, *, octaves: int, lacunarity: float, gain: float, seed: np.uint64, absolute: bool = False
) -> np.ndarray:
    """Sum of octaves, normalised by the total amplitude (about [-1, 1], or [0, 1] if absolute)."""
    total = np.zeros(len(p))
    amplitude, norm, scale = 1.0, 0.0, 1.0
    for octave in range(octaves):
        # a fixed per-octave shift keeps the octaves' lattice zeros from lining up at the origin
        shift = 0.5 + 0.137 * octave * np.arange(1, p.shape[1] + 1)
        n = _perlin(p * scale + shift, np.uint64((int(seed) + octave) % (1 << 64)))
        total += amplitude * (np.abs(n) if absolute else n)
        norm += amplitude
        amplitude *= gain
        scale *= lacunarity
    return total / norm


# -- the databank -----------------------------------------------------------------------------
@register_texture("perlin")
def _tex_perlin(p: np.ndarray, *, frequency: float = 4.0, seed: int = 0) -> np.ndarray:
    """One octave of Perlin noise, 0.5 + noise / 2."""
    return 0.5 + 0.5 * _perlin(p * _positive("frequency", frequency), _seed(seed))


@register_texture("fbm")
def _tex_fbm(
    p: np.ndarray,
    *,
    frequency: float = 4.0,
    octaves: int = 5,
    lacunarity: float = 2.0,
    gain: float = 0.5,
    seed: int = 0,
) -> np.ndarray:
    """Fractional Brownian motion, 0.5 + fbm / 2; each octave ``lacunarity`` x finer, ``gain`` x weaker."""
    n = _fbm_raw(
        p * _positive("frequency", frequency),
        octaves=_count("octaves", octaves),
        lacunarity=_positive("lacunarity", lacunarity),
        gain=_positive("gain", gain),
        seed=_seed(seed),
    )
    # fBm rarely leaves [-0.7, 0.7]; stretch it so the values use the range
    return 0.5 + 0.7 * n


@register_texture("marble")
def _tex_marble(
    p: np.ndarray, *, frequency: float = 2.0, turbulence: float = 4.0, octaves: int = 5, seed: int = 0
) -> np.ndarray:
    """Veins 0.5 + sin(2 pi (f x + turbulence * turb(f p))) / 2 (Perlin's marble)."""
    q = p * _positive("frequency", frequency)
    turb = _fbm_raw(q, octaves=_count("octaves", octaves), lacunarity=2.0, gain=0.5, seed=_seed(seed), absolute=True)
    return 0.5 + 0.5 * np.sin(2.0 * np.pi * (q[:, 0] + float(turbulence) * turb))


@register_texture("wood")
def _tex_wood(p: np.ndarray, *, frequency: float = 8.0, grain: float = 0.3, seed: int = 0) -> np.ndarray:
    """Growth rings: ``frequency`` rings per unit of distance from the z axis, wobbled by noise."""
    f = _positive("frequency", frequency)
    radius = np.hypot(p[:, 0], p[:, 1]) * f
    wobble = _fbm_raw(p * f * 0.25, octaves=3, lacunarity=2.0, gain=0.5, seed=_seed(seed))
    ring = 0.5 - 0.5 * np.cos(2.0 * np.pi * (radius + float(grain) * 4.0 * wobble))
    # early wood light, late wood a dark narrow band: a smooth power profile keeps it continuous
    return 1.0 - 0.8 * ring**3


def _smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@register_texture("bricks")
def _tex_bricks(
    p: np.ndarray,
    *,
    frequency: float = 4.0,
    ratio: float = 2.0,
    mortar: float = 0.08,
    bevel: float = 0.05,
    variation: float = 0.2,
    seed: int = 0,
) -> np.ndarray:
    """Running-bond bricks: ``frequency`` courses per unit, bricks ``ratio`` times as long as high.

    In 2D, courses run along u and stack along v; in 3D they stack along z and
    blocks alternate their offset in x and y, so every face of a solid shows a
    bond. ``mortar`` and ``bevel`` are fractions of the course height; mortar is
    0, brick faces 1 - ``variation`` * random(brick).
    """
    f = _positive("frequency", frequency)
    ratio = _positive("ratio", ratio)
    mortar, bevel = _fraction("mortar", mortar), _fraction("bevel", bevel)
    q = p * f
    d = p.shape[1]
    up = d - 1  # courses stack along v (2D) or z (3D)
    course = np.floor(q[:, up])
    shift = 0.5 * np.mod(course, 2.0)
    along = [q[:, k] / ratio + shift for k in range(up)]
    cells = np.stack([np.floor(a) for a in along] + [course], axis=1)
    # distance (in course heights) to the nearest joint, per axis
    gaps = [np.abs(a - np.round(a)) * ratio for a in along] + [np.abs(q[:, up] - np.round(q[:, up]))]
    edge = np.min(np.stack(gaps, axis=1), axis=1)
    face = _smoothstep(mortar / 2.0, mortar / 2.0 + bevel + 1e-9, edge)
    tone = 1.0 - _fraction("variation", variation) * _hash_unit(cells.astype(np.int64), _seed(seed))
    return face * tone


def _feature_distances(q: np.ndarray, seed: np.uint64, jitter: float, reach: int):
    """Squared distance from each point to the feature point of every cell within ``reach`` cells.

    Each cell holds one point at its centre moved by up to ``jitter`` / 2 per axis,
    from 21-bit slices of the cell's hash. Yields one (n,) array per neighbour cell.
    """
    d = q.shape[1]
    floor = [np.floor(q[:, k]) for k in range(d)]
    rel = [q[:, k] - floor[k] - 0.5 for k in range(d)]  # position relative to the own cell's centre
    base = [fl.astype(np.int64).view(np.uint64) * _PRIMES[k] for k, fl in enumerate(floor)]
    seed_term = _seed_term(seed, 1)
    mask = np.uint64((1 << 21) - 1)
    for off in np.stack(np.meshgrid(*([np.arange(-reach, reach + 1)] * d), indexing="ij"), -1).reshape(-1, d):
        # the neighbour's hash term, in Python integers (numpy warns on scalar wrap-around)
        shift = sum(int(off[k]) * int(_PRIMES[k]) for k in range(d)) + int(seed_term)
        h = base[0] + np.uint64(shift % (1 << 64))
        for k in range(1, d):
            h += base[k]
        h = _mix(h)
        dist2 = np.zeros(len(q))
        for k in range(d):
            jit = ((h >> np.uint64(43 - 21 * k)) & mask).astype(np.float64) * (1.0 / (1 << 21)) - 0.5
            dist2 += (rel[k] - off[k] - jitter * jit) ** 2
        yield dist2


def _worley(q: np.ndarray, seed: np.uint64, jitter: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances to the nearest and second-nearest feature point (one jittered point per cell)."""
    f1, f2 = np.empty(len(q)), np.empty(len(q))
    for start in range(0, len(q), _CHUNK):
        block = q[start : start + _CHUNK]
        m1 = np.full(len(block), np.inf)
        m2 = np.full(len(block), np.inf)
        for dist2 in _feature_distances(block, seed, jitter, 1):
            np.minimum(m2, np.maximum(m1, dist2), out=m2)
            np.minimum(m1, dist2, out=m1)
        f1[start : start + _CHUNK], f2[start : start + _CHUNK] = np.sqrt(m1), np.sqrt(m2)
    return f1, f2


@register_texture("worley")
def _tex_worley(p: np.ndarray, *, frequency: float = 4.0, jitter: float = 1.0, seed: int = 0) -> np.ndarray:
    """Distance to the nearest feature point, in cell sizes (0 at the points)."""
    f1, _ = _worley(p * _positive("frequency", frequency), _seed(seed), _fraction("jitter", jitter))
    return f1


@register_texture("cobblestones")
def _tex_cobblestones(
    p: np.ndarray, *, frequency: float = 4.0, gap: float = 0.1, jitter: float = 0.8, seed: int = 0
) -> np.ndarray:
    """Domed stones in Voronoi cells: bright centres, dark gaps where F2 - F1 < ``gap`` (cell sizes)."""
    f1, f2 = _worley(p * _positive("frequency", frequency), _seed(seed), _fraction("jitter", jitter))
    border = _smoothstep(0.0, _positive("gap", gap), f2 - f1)
    dome = 1.0 - 0.5 * np.clip(f1, 0.0, 1.0) ** 2
    return border * dome


@register_texture("checker")
def _tex_checker(p: np.ndarray, *, frequency: float = 8.0, low: float = 0.0, high: float = 1.0) -> np.ndarray:
    """Squares (cubes) of side 1 / ``frequency``; ``high`` where the sum of cell indices is even."""
    parity = np.mod(np.floor(p * _positive("frequency", frequency)).sum(axis=1), 2.0)
    return np.where(parity == 0, _fraction("high", high), _fraction("low", low))


@register_texture("sine")
def _tex_sine(
    p: np.ndarray, *, frequency: float = 4.0, direction: tuple[float, ...] | None = None, phase: float = 0.0
) -> np.ndarray:
    """0.5 + sin(2 pi f (direction . p) + phase) / 2; without a direction, the mean of one wave per axis."""
    f = _positive("frequency", frequency)
    if direction is None:
        return 0.5 + 0.5 * np.mean(np.sin(2.0 * np.pi * f * p + float(phase)), axis=1)
    direction = np.asarray(direction, dtype=np.float64)
    if direction.shape != (p.shape[1],) or not np.isfinite(direction).all() or not np.any(direction):
        raise InputError(f"texture option direction must be a non-zero {p.shape[1]}-vector, got {direction.tolist()}")
    direction = direction / np.linalg.norm(direction)
    return 0.5 + 0.5 * np.sin(2.0 * np.pi * f * (p @ direction) + float(phase))


@register_texture("bumps")
def _tex_bumps(
    p: np.ndarray, *, frequency: float = 4.0, radius: float = 0.2, jitter: float = 0.5, seed: int = 0
) -> np.ndarray:
    """Gaussian bumps exp(-r^2 / (2 radius^2)), one per grid cell (``radius`` in cell sizes), summed."""
    q = p * _positive("frequency", frequency)
    sigma = _positive("radius", radius)
    jitter = _fraction("jitter", jitter)
    # cells whose bump may lie within 5 sigma of a point of this cell (what is left out is < 4e-6)
    reach = max(1, int(np.ceil(5.0 * sigma - 0.5 + jitter / 2.0)))
    seed64 = _seed(seed)
    total = np.zeros(len(q))
    for start in range(0, len(q), _CHUNK):
        block = total[start : start + _CHUNK]
        for dist2 in _feature_distances(q[start : start + _CHUNK], seed64, jitter, reach):
            block += np.exp(dist2 * (-0.5 / (sigma * sigma)))
    return total


@register_texture("constant")
def _tex_constant(p: np.ndarray, *, value: float = 0.5) -> np.ndarray:
    """``value`` everywhere (a neutral height is 0.5, the default midlevel)."""
    return np.full(len(p), _fraction("value", value))
