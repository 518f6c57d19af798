"""Bake settings and results.

Every length is in mesh units, or a string with a ``%`` suffix for a fraction of
the bounding-box diagonal of LOW (resolved by :func:`reliefkit._units.parse_length`
when the bake starts, so a settings object can be written to JSON/TOML as given).
"""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from .._units import Length
from ..errors import InputError

__all__ = ["BakeSettings", "BakeResult", "MAP_NAMES", "MAX_SIZE", "DEFAULT_SIZE"]

#: Maps :func:`reliefkit.bake.bake` knows, in the order they are written.
MAP_NAMES = ("normal", "height", "bump", "ao", "position", "curvature")

#: Largest texture side accepted (a 16384^2 bake is ~270M rays; beyond that it is a typo).
MAX_SIZE = 16384

#: Default texture side, texels: the one default of the library, ``relief bake`` and batch bake jobs.
DEFAULT_SIZE = 2048

_NORMAL_SPACES = ("tangent", "object")
_Y_CONVENTIONS = ("opengl", "directx")
_MISS_MODES = ("closest", "mark")
_HEIGHT_FORMATS = ("exr", "png")
_HIT_MODES = ("first", "nearest")


def _whole(name: str, value: object, example: str) -> int:
    """``value`` as an int, or InputError if it is not a whole number (64.5 must not become 64 silently)."""
    if isinstance(value, bool):  # an int subclass, but never a count
        raise InputError(f"{name} must be a whole number, got {value!r}: use e.g. {example}")
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real) and float(value).is_integer():
        return int(value)  # 2048.0 (from JSON or TOML) is a whole number
    if isinstance(value, str) and value.strip().lstrip("+-").isdigit():
        return int(value)
    raise InputError(f"{name} must be a whole number, got {value!r}: use e.g. {example}")


@dataclass(frozen=True, kw_only=True)
class BakeSettings:
    """How to bake HIGH onto LOW's UV layout.

    Parameters
    ----------
    maps : tuple of str
        Any of :data:`MAP_NAMES` (``"coverage"`` is accepted and ignored: the
        coverage mask is always made), or one comma-separated string. Default
        ``("normal", "height", "bump")``; none at all is an error.
    size : int or (int, int)
        Texture size in texels: ``2048`` (:data:`DEFAULT_SIZE`, the default, as
        ``relief bake --size``) or ``(height, width)``; whole numbers from 8 to
        :data:`MAX_SIZE` (``64.5`` is refused, not truncated).
    samples : int
        Rays per texel (stratified jitter inside the texel; 1 = texel centre only).
    front : float or str
        How far in front of LOW (along its smooth normal) rays start; mesh units or ``"2%"``.
    rear : float or str
        How far behind LOW rays still look for HIGH.
    padding : int
        Edge padding (dilation) in texels around every UV island, so mip-mapped
        lookups do not bleed background across seams.
    normal_space : {'tangent', 'object'}
        Tangent space (MikkTSpace, the default) or object space normals.
    y : {'opengl', 'directx'}
        Green channel convention: OpenGL (+Y up, glTF, Blender) or DirectX (flipped).
    miss : {'closest', 'mark'}
        What a ray that finds no HIGH in its window gets: the closest point on
        HIGH, or nothing (the texel is left uncovered and filled by padding).
    hit : {'first', 'nearest'}
        Which HIGH surface inside the window a ray takes: the first one from the
        ray's origin (Blender's "selected to active"), or the one nearest LOW's
        point P (smallest |height|), which avoids spikes where the pushed-out
        origin already lies inside HIGH (concave regions); ``"nearest"`` lists
        every intersection along the ray, so it costs more.
    ao_rays : int
        Hemisphere rays per sample for the ``ao`` map.
    ao_distance : float or str
        Occluders further than this from the surface do not count.
    height_format : {'exr', 'png'}
        Float EXR in mesh units, or a 16-bit PNG normalised as
        ``h = scale * (value - 0.5)`` with ``scale`` recorded.
    tile : int
        Texels rasterised at once, rounded down to whole rows (bounds the
        working memory: about 60 bytes per texel of a tile, besides the maps).
    seed : int
        Seed of the jitter and AO directions. Every random number is hashed from
        the seed and the texel sample it serves, so a bake is reproducible and the
        same however its rows are split (bands, or tiles baked apart and stitched).
    """

    maps: tuple[str, ...] = ("normal", "height", "bump")
    size: int | tuple[int, int] = DEFAULT_SIZE
    samples: int = 1
    front: Length = "1%"
    rear: Length = "1%"
    padding: int = 8
    normal_space: str = "tangent"
    y: str = "opengl"
    miss: str = "closest"
    hit: str = "first"
    ao_rays: int = 16
    ao_distance: Length = "10%"
    height_format: str = "exr"
    tile: int = 1 << 22
    seed: int = 0

    def __post_init__(self) -> None:
        # "normal,height" (an option's text) is the list it spells
        maps = tuple(self.maps.split(",")) if isinstance(self.maps, str) else tuple(self.maps)
        # coverage.png is always written; naming it among the maps is harmless
        maps = tuple(m.strip().lower() for m in maps if m.strip() and m.strip().lower() != "coverage")
        if not maps:
            raise InputError(f"no maps given: choose from {', '.join(MAP_NAMES)} (e.g. --maps normal,height)")
        unknown = [m for m in maps if m not in MAP_NAMES]
        if unknown:
            raise InputError(f"unknown map(s) {unknown!r}: choose from {', '.join(MAP_NAMES)}")
        object.__setattr__(self, "maps", tuple(dict.fromkeys(maps)))
        size = self.size
        if isinstance(size, (list, tuple)):
            if len(size) != 2:
                raise InputError(f"size must be N or (height, width), got {size!r}")
            h, w = (_whole("size", s, "--size 2048") for s in size)
        else:
            h = w = _whole("size", size, "--size 2048")
        if not (8 <= h <= MAX_SIZE and 8 <= w <= MAX_SIZE):
            raise InputError(f"size must be between 8 and {MAX_SIZE} texels per side, got {size!r}: use e.g. --size 2048")
        object.__setattr__(self, "size", (h, w))
        # counts are whole numbers: stored as int, so 4.5 samples is an error rather than 4
        for name, example in (("samples", "--samples 4"), ("padding", "--padding 8"), ("ao_rays", "--ao-rays 16"),
                              ("tile", "tile=4194304"), ("seed", "--seed 0")):
            object.__setattr__(self, name, _whole(name, getattr(self, name), example))
        if not 1 <= self.samples <= 64:
            raise InputError(f"samples must be 1..64 rays per texel, got {self.samples!r}")
        if not 0 <= self.padding <= 256:
            raise InputError(f"padding must be 0..256 texels, got {self.padding!r}")
        if not 1 <= self.ao_rays <= 1024:
            raise InputError(f"ao_rays must be 1..1024, got {self.ao_rays!r}")
        if not 1024 <= self.tile <= 1 << 26:
            raise InputError(f"tile must be 1024..{1 << 26} texels, got {self.tile!r}")
        for name, allowed in (("normal_space", _NORMAL_SPACES), ("y", _Y_CONVENTIONS), ("miss", _MISS_MODES),
                              ("hit", _HIT_MODES),
                              ("height_format", _HEIGHT_FORMATS)):
            if getattr(self, name) not in allowed:
                raise InputError(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of every map, texels."""
        return self.size  # type: ignore[return-value]

    def to_dict(self) -> dict:
        """JSON/TOML-ready dict (lengths kept as given, e.g. ``"1%"``)."""
        d = asdict(self)
        d["maps"] = list(self.maps)
        d["size"] = list(self.size)  # type: ignore[arg-type]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "BakeSettings":
        """Inverse of :meth:`to_dict`; unknown keys are an error (typos)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(f"unknown bake setting(s) {', '.join(unknown)}: known are {', '.join(sorted(names))}")
        d = dict(data)
        if "maps" in d and not isinstance(d["maps"], str):
            d["maps"] = tuple(d["maps"])
        if "size" in d and isinstance(d["size"], list):
            d["size"] = tuple(d["size"])
        return cls(**d)


@dataclass(frozen=True, kw_only=True)
class BakeResult:
    """The baked maps and what happened.

    Every map is float32 of shape (H, W, C), row 0 at the top (CONVENTIONS.md),
    already padded by ``settings.padding`` texels.

    Attributes
    ----------
    maps : dict of str to ndarray
        ``normal`` (H, W, 3) colour-encoded in [0, 1] (``rgb = (n + 1) / 2``,
        green per ``settings.y``); ``height`` (H, W, 1) signed distance from LOW
        to HIGH along LOW's normal, mesh units (0 where nothing was baked);
        ``bump`` (H, W, 2) (b_u, b_v) = dh/du, dh/dv, mesh units per UV unit;
        ``ao`` (H, W, 1) unoccluded fraction in [0, 1]; ``position`` (H, W, 3)
        object-space point on HIGH, mesh units; ``curvature`` (H, W, 1) mean
        curvature of HIGH, 1 / mesh units (positive where convex).
    uv_coverage : ndarray of shape (H, W), float32
        Fraction of each texel's samples that fall on LOW's UV layout.
    coverage : ndarray of shape (H, W), float32
        Fraction of each texel's samples whose ray hit HIGH inside the window.
    stats : dict
        JSON-ready numbers: miss rate, ranges, UV overlap, timings (seconds).
    settings : BakeSettings
    """

    maps: dict = field(repr=False)
    uv_coverage: np.ndarray = field(repr=False)
    coverage: np.ndarray = field(repr=False)
    stats: dict
    settings: BakeSettings
