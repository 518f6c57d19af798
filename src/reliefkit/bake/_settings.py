"""The settings of baking, with their rules (read by ``bake``, ``relief bake``, batch bake jobs, the docs).

Every length is in mesh units, or a string with a ``%`` suffix for a fraction of
the bounding-box diagonal of LOW (resolved when the bake starts, so a settings
object can be written to JSON/TOML as given).

Imports nothing heavy (no numpy), so that ``relief bake --help`` stays fast.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, fields
from typing import Annotated

from .._choices import NORMAL_MAP_Y
from .._settings import Rule, check_settings, field_specs
from .._units import Length
from ..errors import InputError

__all__ = [
    "BakeSettings",
    "MAP_NAMES",
    "MAX_SIZE",
    "DEFAULT_SIZE",
    "DEFAULT_FRONT",
    "NORMAL_SPACES",
    "MISS_MODES",
    "HIT_MODES",
    "HEIGHT_FORMATS",
    "PADDING_MODES",
]

#: Maps :func:`reliefkit.bake.bake` knows, in the order they are written.
MAP_NAMES = ("normal", "height", "bump", "ao", "position", "curvature")

#: Largest texture side accepted (a 16384^2 bake is ~270M rays; beyond that it is a typo).
MAX_SIZE = 16384

#: Default texture side, texels: the one default of the library, ``relief bake`` and batch bake jobs.
DEFAULT_SIZE = 2048

#: How far in front of LOW rays start without a cage (with one they start on it).
DEFAULT_FRONT = "1%"

NORMAL_SPACES = ("tangent", "object")
MISS_MODES = ("closest", "mark")
HIT_MODES = ("first", "nearest")
HEIGHT_FORMATS = ("exr", "png")
#: How padding fills the texels around the islands (:func:`reliefkit.bake._maps.pad_plan`):
#: Blender's two margin types, "Adjacent Faces" (its default) and "Extend", and a copy of the
#: nearest baked texel.
PADDING_MODES = ("adjacent", "extend", "nearest")

# "coverage.png" is always written: naming it among the maps is accepted and changes nothing
_ALWAYS = "coverage"


@dataclass(frozen=True, kw_only=True)
class BakeSettings:
    """How to bake HIGH onto LOW's UV layout: options of :func:`bake` and :func:`bake_files`.

    Each field's rule (range, choices, unit, help, ``--help`` panel) is declared
    on it and read by the library, ``relief bake``, batch bake jobs and the docs.

    Parameters
    ----------
    maps : tuple of str
        Any of :data:`MAP_NAMES`, as a sequence or one comma-separated string
        (``"coverage"`` is accepted and ignored: the coverage mask is always
        made). Default ``("normal", "height", "bump")``; none at all is an error.
    size : int or (int, int)
        Texture size in texels: ``2048`` (:data:`DEFAULT_SIZE`, the default) or
        ``(height, width)`` (text ``"512,1024"`` too); whole numbers from 8 to
        :data:`MAX_SIZE` (``64.5`` is refused, not truncated). Stored as
        ``(height, width)``.
    samples : int
        Rays per texel (stratified jitter inside the texel; 1 = texel centre only), 1 to 64.
    front : float, str or None
        How far in front of LOW (along its smooth normal) rays start; mesh units
        or ``"2%"`` of LOW's diagonal. None: :data:`DEFAULT_FRONT` without a cage;
        with a cage rays start on it, and a front is an error (:meth:`for_cage`).
    rear : float or str
        How far behind LOW rays still look for HIGH.
    padding : int
        Edge padding (dilation) in texels around every UV island, so mip-mapped
        lookups do not bleed background across seams; 0 to 256.
    padding_mode : {'adjacent', 'extend', 'nearest'}
        How padding fills those texels: ``adjacent`` (the default, Blender's "Adjacent
        Faces") continues the face on the other side of the island's UV seam, so a
        bilinear or mip-mapped lookup past the island's edge reads the surface beyond
        the seam; ``extend`` (Blender's "Extend") averages the filled neighbours, round
        after round; ``nearest`` copies a nearest baked texel.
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
        Hemisphere rays per sample for the ``ao`` map, 1 to 1024.
    ao_distance : float or str
        Occluders further than this from the surface do not count.
    height_format : {'exr', 'png'}
        Float EXR in mesh units, or a 16-bit PNG normalised as
        ``h = scale * (value - 0.5)`` with ``scale`` recorded.
    tile : int
        Texels rasterised at once, rounded down to whole rows (bounds the
        working memory: about 60 bytes per texel of a tile, besides the maps).
    seed : int
        Seed (>= 0) of the jitter and AO directions. Every random number is hashed
        from ``seed`` and the texel sample it serves, so a bake is reproducible and
        the same however its rows are split (bands, or tiles baked apart and stitched).
    """

    maps: Annotated[
        tuple[str, ...],
        Rule(
            help="Maps to bake (coverage.png is always written)",
            kind="names",
            choices=MAP_NAMES,
            item="map",
            panel="Maps",
        ),
    ] = ("normal", "height", "bump")
    size: Annotated[
        int | tuple[int, int],
        Rule(help="Map size: N (square) or HEIGHT,WIDTH", unit="texels", lo=8, hi=MAX_SIZE, panel="Maps"),
    ] = DEFAULT_SIZE
    samples: Annotated[
        int, Rule(help="Rays per texel (stratified jitter; 1 is the texel centre)", lo=1, hi=64, panel="Rays")
    ] = 1
    front: Annotated[
        Length | None,
        Rule(
            help="How far in front of LOW rays start, along its smooth normal",
            kind="length",
            lo=0,
            default_help=f"{DEFAULT_FRONT}; not with --cage",
            panel="Rays",
        ),
    ] = None
    rear: Annotated[
        Length, Rule(help="How far behind LOW rays still look for HIGH", kind="length", lo=0, panel="Rays")
    ] = "1%"
    hit: Annotated[
        str,
        Rule(
            help="Which HIGH surface a ray takes: the first from the ray start (as Blender), "
            "or the nearest to LOW (no spikes in concave regions)",
            choices=HIT_MODES,
            panel="Rays",
        ),
    ] = "first"
    miss: Annotated[
        str,
        Rule(
            help="A ray that finds no HIGH takes the closest point of HIGH, or is marked (left for padding to fill)",
            choices=MISS_MODES,
            panel="Rays",
        ),
    ] = "closest"
    seed: Annotated[int, Rule(help="Seed of the jitter and AO directions", lo=0, panel="Rays")] = 0
    padding: Annotated[
        int, Rule(help="Edge padding around every UV island", unit="texels", lo=0, hi=256, panel="Maps")
    ] = 8
    padding_mode: Annotated[
        str,
        Rule(
            help="How padding fills: adjacent (continue the face beyond each UV seam, as Blender's Adjacent Faces), "
            "extend (average the filled neighbours, as Blender's Extend) or nearest (copy the nearest baked texel)",
            choices=PADDING_MODES,
            panel="Maps",
        ),
    ] = "adjacent"
    normal_space: Annotated[
        str, Rule(help="Normal map space (tangent: MikkTSpace)", choices=NORMAL_SPACES, panel="Maps")
    ] = "tangent"
    y: Annotated[
        str,
        Rule(
            help="Normal map green channel: +Y up (opengl: glTF, Blender) or flipped (directx)",
            choices=NORMAL_MAP_Y,
            panel="Maps",
        ),
    ] = "opengl"
    height_format: Annotated[
        str,
        Rule(
            help="Height map file: float EXR in mesh units, or 16-bit PNG (its scale in bake.json)",
            choices=HEIGHT_FORMATS,
            panel="Maps",
        ),
    ] = "exr"
    ao_rays: Annotated[
        int, Rule(help="Hemisphere rays per sample for the ao map", lo=1, hi=1024, panel="Ambient occlusion")
    ] = 16
    ao_distance: Annotated[
        Length,
        Rule(
            help="Occluders further than this from the surface do not count (ao)",
            kind="length",
            lo=0,
            panel="Ambient occlusion",
        ),
    ] = "10%"
    # working memory, not a result: the same maps whatever it is (batch jobs and the library may set it)
    tile: Annotated[
        int,
        Rule(
            help="Texels rasterised at once, in whole rows (about 60 bytes each)",
            unit="texels",
            lo=1024,
            hi=1 << 26,
            cli=False,
        ),
    ] = 1 << 22

    def __post_init__(self) -> None:
        maps = self.maps
        if isinstance(maps, (str, tuple, list)):
            # bake's own spelling of the names: any case, and the coverage mask (always made) ignored
            parts = maps.split(",") if isinstance(maps, str) else maps
            maps = tuple(p.strip().lower() if isinstance(p, str) else p for p in parts)
            maps = tuple(p for p in maps if p != "" and p != _ALWAYS)
            if not maps:
                raise InputError(f"no maps given: choose from {', '.join(MAP_NAMES)} (e.g. --maps normal,height)")
            object.__setattr__(self, "maps", maps)
        _check_choices(self)
        check_settings(self)
        size = self.size
        object.__setattr__(self, "size", size if isinstance(size, tuple) else (size, size))

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of every map, texels."""
        return self.size  # type: ignore[return-value]

    def for_cage(self, cage: bool) -> "BakeSettings":
        """These settings with the defaults that depend on a cage filled in.

        Parameters
        ----------
        cage : bool
            Whether the bake has a cage (rays start on it, so there is no front).

        Returns
        -------
        BakeSettings
            Without a cage, ``front`` given (:data:`DEFAULT_FRONT` if it was None);
            with one, ``front`` None.

        Raises
        ------
        InputError
            A ``front`` given with a cage: it would silently not be used.
        """
        if cage:
            if self.front is not None:
                raise InputError("--front is not used with --cage (rays start on the cage): give one of them")
            return self
        return self if self.front is not None else dataclasses.replace(self, front=DEFAULT_FRONT)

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
        return cls(**data)


def _check_choices(settings: BakeSettings) -> None:
    """The fields with choices, in bake's wording: ``hit must be one of first, nearest, got 'last'``.

    Scripts and job files have matched these messages since bake first had them;
    the choices themselves are the rules' (:func:`check_settings` checks them again).
    """
    for spec in field_specs(type(settings)):
        value = getattr(settings, spec.name)
        if spec.rule.choices is not None and spec.rule.kind is None and value not in spec.rule.choices:
            raise InputError(f"{spec.name} must be one of {', '.join(spec.rule.choices)}, got {value!r}")
