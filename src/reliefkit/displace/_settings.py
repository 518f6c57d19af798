"""The settings of displacement, with their rules (read by ``displace``, ``relief displace``, batch, the docs).

Imports nothing heavy, so that ``relief displace --help`` stays fast.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Annotated

from .._choices import ADDRESS_MODES, FILTERS
from .._settings import Rule, check_settings
from .._units import parse_length
from ..errors import InputError, check_choice

__all__ = [
    "DisplaceSettings",
    "SCHEMES",
    "NORMAL_SOURCES",
    "VECTOR_SPACES",
    "MAX_FACES",
    "check_uniform_faces",
    "check_max_edge",
    "check_smooth_levels",
]

NORMAL_SOURCES = ("low", "subdivided")
VECTOR_SPACES = ("tangent", "object")
SCHEMES = ("loop", "midpoint")

#: Most faces any subdivision may make, uniform or adaptive (about 5 GB of positions, UVs, domain
#: attributes and the displaced copy): a larger result is refused before the work starts.
MAX_FACES = 40_000_000


def check_uniform_faces(
    n_faces: int,
    level: int,
    *,
    max_faces: int = MAX_FACES,
    name: str = "level",
    fix: str = "lower --level or use adaptive --max-edge",
) -> int:
    """The face count of ``level`` uniform 1-to-4 splits of ``n_faces`` faces, refused above ``max_faces``.

    Parameters
    ----------
    n_faces : int
        Faces of the mesh to subdivide.
    level : int
        Uniform levels; each multiplies the faces by 4.
    max_faces : int
        The limit (:data:`MAX_FACES` by default).
    name, fix : str
        The option that set ``level`` and how to stay under the limit, for the message.

    Returns
    -------
    int
        ``n_faces * 4**level``.

    Raises
    ------
    InputError
        ``"level L would make N faces (F x 4^L), above the limit of M: FIX"``,
        before anything is computed.
    """
    expected = int(n_faces) * 4 ** int(level)
    if expected > max_faces:
        raise InputError(
            f"{name} {level} would make {expected:,} faces ({int(n_faces):,} x 4^{level}), above the "
            f"limit of {max_faces:,}: {fix}"
        )
    return expected


def check_smooth_levels(value) -> None:
    """Refuse a ``smooth_levels`` that is not a whole number >= 0 (uniform Loop levels before bisection)."""
    if int(value) != value or value < 0:
        raise InputError(f"smooth_levels must be an integer >= 0, got {value}")


def check_max_edge(value: float | str, *, name: str = "max_edge") -> None:
    """Raise the one :class:`InputError` for an unusable edge bound (zero, negative, NaN, not a length).

    Parameters
    ----------
    value : float or str
        A length in mesh units (``0.01``) or a percentage of the diagonal (``'0.5%'``).
    name : str
        The option's name for the message.
    """
    try:
        length = parse_length(value, 1.0, name=name)  # the sign and finiteness do not depend on the diagonal
    except InputError:
        length = None
    if length is None or not length > 0:
        raise InputError(
            f"{name} must be a length > 0, in mesh units or N% of the bounding-box diagonal "
            f"(e.g. 0.01 or 0.5%), got {value!r}"
        )


# settings a given height map or solid texture and a vector map give different defaults (Blender's
# Displacement node moves by scale (h - 0.5); its Vector Displacement node's values are offsets already)
_SOURCE_DEFAULTS = {"scalar": {"scale": 0.05, "midlevel": 0.5}, "vector": {"scale": 1.0, "midlevel": 0.0}}
# a map is refined to its texels; a solid texture has none, so a fixed uniform level
_SOLID_LEVEL = 3


@dataclass(frozen=True, kw_only=True)
class DisplaceSettings:
    """Options of :func:`displace` and :func:`displace_files`.

    Each field's rule (range, choices, unit, help) is declared on it and read by
    the library, ``relief displace``, batch jobs and docs/options.md.

    Parameters
    ----------
    scale : float or str, optional
        Displacement per unit of height above ``midlevel``, mesh units, or
        ``"N%"`` of LOW's bounding-box diagonal (negative inverts the relief). None:
        0.05 for a height map or solid texture, 1 for a vector map (whose values
        are then offsets in mesh units, as Blender's Vector Displacement node).
    midlevel : float, optional
        Height value that does not move the surface. None: 0.5 (as Blender's
        Displacement node), 0 for a vector map.
    scheme : {'loop', 'midpoint'}
        Subdivision scheme. Loop smooths the surface; midpoint keeps LOW's facets.
    level : int or None
        Uniform subdivision level (faces x 4**level). Mutually exclusive with ``max_edge``.
    max_edge : 'auto', float, str or None
        Adaptive subdivision: split until every edge is shorter than this. ``'auto'``
        is one texel of the height map in UV space; a number or ``'0.5%'`` is a 3D
        length in mesh units or a percentage of the bounding-box diagonal.
        With ``scheme='loop'``, ``smooth_levels`` uniform Loop levels come first; a
        percentage is always of LOW's diagonal (the mesh passed), as in :func:`subdivide`.
        Neither ``level`` nor ``max_edge``: ``'auto'`` for a map, level 3 for a
        solid texture (which has no texels).
    smooth_levels : int
        Uniform Loop levels before adaptive refinement (``scheme='loop'`` only).
    normals : {'low', 'subdivided'}
        Direction field, see the module notes.
    filter, address_mode : str
        Height sampling (see :func:`reliefkit.textures.sample`).
    transform : TextureTransform or None
        M_T between the mesh's (u, v) and the texture's (s, t).
    channel : int
        Channel of a multi-channel height map (default: luminance).
    vector_space : {'tangent', 'object'}
        Space of a vector displacement map.
    frequency : float
        Spatial frequency of a solid texture (cycles per mesh unit).
    max_faces : int
        Refuse to produce more faces than this (memory guard; :data:`MAX_FACES`,
        40M, by default), before the work starts (:meth:`check_face_count`).
    """

    scale: Annotated[
        float | str | None,
        Rule(
            help="Displacement per unit of height above the midlevel",
            unit="mesh units",
            kind="length",
            signed=True,
            default_help="0.05; 1 with a vector map",
        ),
    ] = None
    midlevel: Annotated[
        float | None,
        Rule(help="Height value that does not move the surface", default_help="0.5; 0 with a vector map, as Blender"),
    ] = None
    scheme: Annotated[
        str,
        Rule(help="Subdivision: loop (smooth) or midpoint (keeps LOW's facets)", choices=SCHEMES, panel="Subdivision"),
    ] = "loop"
    level: Annotated[
        int | None,
        Rule(
            help="Uniform subdivision level (faces x 4^N)",
            lo=0,
            hi=10,
            panel="Subdivision",
            default_help="adaptive to one texel with a map, 3 with a solid texture",
        ),
    ] = None
    max_edge: Annotated[
        float | str | None,
        Rule(
            help="Adaptive: split until every edge is at most this",
            kind="length",
            lo=0,
            lo_open=True,
            extra=("auto",),
            panel="Subdivision",
            default_help="auto (one texel of the map) with a map",
        ),
    ] = None
    smooth_levels: Annotated[
        int, Rule(help="Uniform Loop levels before adaptive bisection (loop only)", lo=0, panel="Subdivision")
    ] = 1
    normals: Annotated[
        str,
        Rule(
            help="Displacement direction: LOW's interpolated normals or the subdivided mesh's", choices=NORMAL_SOURCES
        ),
    ] = "low"
    filter: Annotated[str, Rule(help="Height map sampling filter", choices=FILTERS, panel="Sampling")] = "bilinear"
    address_mode: Annotated[
        str, Rule(help="Texture addressing outside [0, 1]", choices=ADDRESS_MODES, flag="--address", panel="Sampling")
    ] = "wrap"
    # a TextureTransform (reliefkit.textures); named loosely so that this module needs no numpy
    transform: Annotated[
        object | None,
        Rule(
            cli=False,
            help="Library only: the TextureTransform M_T from the mesh's (u, v) to the texture's (s, t)",
            default_help="identity",
        ),
    ] = None
    channel: Annotated[
        int | None, Rule(help="Channel of a multi-channel height map", lo=0, cli=False, default_help="luminance")
    ] = None
    vector_space: Annotated[str, Rule(help="Space of a vector map's offsets", choices=VECTOR_SPACES)] = "tangent"
    frequency: Annotated[
        float, Rule(help="Solid texture frequency", unit="cycles per mesh unit", lo=0, lo_open=True)
    ] = 4.0
    solid_params: Annotated[
        dict,
        Rule(
            cli=False,
            help="Library only: further parameters of the solid texture (reliefkit.textures.procedural)",
            default_help="none",
        ),
    ] = field(default_factory=dict)
    max_faces: Annotated[int, Rule(help="Refuse results with more faces", lo=1, panel="Limits")] = MAX_FACES

    def __post_init__(self) -> None:
        check_settings(self)
        if self.level is not None and self.max_edge is not None:
            raise InputError("give either level (uniform) or max_edge (adaptive), not both")
        if self.max_edge is not None and self.max_edge != "auto":
            check_max_edge(self.max_edge)  # zero, negative and garbage: one message, before any work
        check_smooth_levels(self.smooth_levels)

    def for_source(self, source: str) -> "DisplaceSettings":
        """These settings with the defaults that depend on the displacement source filled in.

        Parameters
        ----------
        source : {'height', 'solid', 'vector'}

        Returns
        -------
        DisplaceSettings
            ``scale`` and ``midlevel`` given (see their defaults), and a level or
            an edge bound: ``max_edge='auto'`` for a map, ``level=3`` for a solid.
        """
        check_choice("displacement source", source, ("height", "solid", "vector"))
        fill = {
            k: v
            for k, v in _SOURCE_DEFAULTS["vector" if source == "vector" else "scalar"].items()
            if getattr(self, k) is None
        }
        if self.level is None and self.max_edge is None:
            fill.update({"level": _SOLID_LEVEL} if source == "solid" else {"max_edge": "auto"})
        return dataclasses.replace(self, **fill) if fill else self

    def check_face_count(self, n_faces: int) -> None:
        """Refuse, before any work, a uniform subdivision of ``n_faces`` faces beyond ``max_faces``.

        ``level`` (0 when neither bound is given) makes ``n_faces * 4**level``
        faces (:func:`check_uniform_faces`); a ``max_edge`` bound is estimated
        from the surface once the mesh is at hand (``refine_adaptive``).

        Raises
        ------
        InputError
            Naming the level, the face count and the limit.
        """
        if self.max_edge is None:
            check_uniform_faces(n_faces, 0 if self.level is None else int(self.level), max_faces=self.max_faces)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["transform"] = None if self.transform is None else self.transform.to_dict()
        return d
