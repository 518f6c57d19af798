"""The settings of rendering, with their rules (read by ``render_files``, ``relief render``, batch, the docs).

:class:`RenderSettings` holds every option of :func:`render_files` and of the
quick form (:func:`quick_scene`: a mesh file rendered in a framed one-object
scene). The quick form's fields are those of the :data:`QUICK_PANEL` help
panel: a scene file sets them itself, so with one they must keep their defaults
(:meth:`RenderSettings.quick_options`).

Imports nothing heavy (no numpy), so that ``relief render --help`` stays fast.
"""

from __future__ import annotations

import math
import numbers
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Annotated, Any

from .._choices import AXES, NORMAL_MAP_Y, TEXTURE_SUFFIXES
from .._settings import Rule, check_settings, field_specs
from ..errors import InputError, check_choice
from ._tables import number

__all__ = [
    "RenderSettings",
    "ENV_FILTERS",
    "SCENE_SUFFIXES",
    "UP_AXES",
    "QUICK_PANEL",
    "check_supersample",
    "check_pixels",
    "check_fov",
]

#: Environment-map filters (``filter`` of an equirect or cube map, ``env_filter``), see ``_envmap``.
ENV_FILTERS = ("bilinear", "mipmap")

#: Suffixes of scene files (anything else given to ``render_files`` must be a mesh).
SCENE_SUFFIXES = (".toml", ".json")

#: Axis names an up direction may be given as (``--up y``, ``up = "-z"``), as unit vectors.
UP_AXES = AXES

#: The help panel of the quick form's options; with a scene file they are refused (the scene sets them).
QUICK_PANEL = "Quick form (a mesh)"
_RENDER_PANEL = "Render"

# an image is 1..32768 pixels a side, a pixel 1..64 samples a side
_MAX_PIXELS_SIDE = 32768
_MAX_SUPERSAMPLE = 64


def _whole(value) -> bool:
    """Whether ``value`` is a finite whole number (numpy's included, booleans and text not)."""
    return (
        not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value) and int(value) == value
    )


def check_supersample(value, *, name: str = "supersample") -> int:
    """``value`` as an int: a whole number of samples per pixel side in 1..64, else `InputError`."""
    # a job file's "4" or true is not a sample count
    if not _whole(value) or not 1 <= int(value) <= _MAX_SUPERSAMPLE:
        raise InputError(
            f"{name} must be a whole number in 1..{_MAX_SUPERSAMPLE} (samples per pixel side), got {value!r}"
        )
    return int(value)


def check_pixels(value, name: str) -> int:
    """An image size: a whole number of pixels in 1..32768, else `InputError` naming ``name``."""
    if not _whole(value) or not 1 <= int(value) <= _MAX_PIXELS_SIDE:
        raise InputError(f"{name} must be a whole number of pixels in 1..{_MAX_PIXELS_SIDE}, got {value!r}")
    return int(value)


def _env_filter(value) -> str:
    check_choice("environment filter", value, ENV_FILTERS)
    return value


def check_fov(value, name: str = "camera fov") -> float:
    """A vertical field of view in degrees, in (0, 180), else `InputError` naming ``name``."""
    fov = number(value, name)
    if not 0.0 < fov < 180.0:
        raise InputError(f"{name} is the vertical angle in degrees, in (0, 180); got {fov:g}")
    return fov


def _angle(what: str):
    """The check of an angle in degrees (any finite number), named ``what`` in its message."""
    return lambda value: number(value, f"{what} (degrees)")


def _sequence(value) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes)) or _in_memory_image(value)


def _lights(value) -> tuple[tuple[float, float], ...]:
    form = "a list of [azimuth, elevation] pairs in degrees, e.g. [[30, 45]]"
    if isinstance(value, Mapping) or not _sequence(value):
        raise InputError(f"lights must be {form}, got {value!r}")
    lights = []
    for i, light in enumerate(value):
        if isinstance(light, Mapping) or not _sequence(light) or len(light) != 2:
            raise InputError(f"lights entry {i} must be [azimuth, elevation] in degrees ({form}), got {light!r}")
        lights.append(
            (
                number(light[0], f"lights entry {i} azimuth (degrees)"),
                number(light[1], f"lights entry {i} elevation (degrees)"),
            )
        )
    return tuple(lights)


def _in_memory_image(value) -> bool:
    """Whether ``value`` is a Texture or a numpy array, imported neither: an instance's module is loaded."""
    np = sys.modules.get("numpy")
    textures = sys.modules.get("reliefkit.textures._texture")
    return (np is not None and isinstance(value, np.ndarray)) or (
        textures is not None and isinstance(value, textures.Texture)
    )


def image_path(value, key: str) -> None:
    """Refuse a texture path whose suffix ``load_texture`` does not read (the file is not opened)."""

    suffix = Path(value).suffix.lower()
    if suffix not in TEXTURE_SUFFIXES:
        raise InputError(
            f"{key} {os.fspath(value)}: unsupported image format {suffix!r}: use one of {', '.join(TEXTURE_SUFFIXES)}"
        )


def _base_color(value):
    if _in_memory_image(value):
        return value
    if isinstance(value, (tuple, list)):
        try:
            rgb = tuple(float(c) for c in value) if all(isinstance(c, numbers.Real) for c in value) else ()
        except (TypeError, ValueError):
            rgb = ()
        if len(rgb) != 3 or not all(math.isfinite(c) for c in rgb):
            raise InputError(f"base_color must be three finite numbers (r, g, b), got {value!r}")
        if min(rgb) < 0:
            raise InputError(f"base_color must be non-negative (linear RGB), got {value!r}")
        return rgb
    if isinstance(value, (str, os.PathLike)):
        image_path(value, "base_color")
        return value
    raise InputError(
        f"base_color must be [r, g, b] (linear), a Texture or an image path, got {type(value).__name__} {value!r}"
    )


def _same(a, b) -> bool:
    """Whether field value ``a`` equals default ``b`` (an image is never a default)."""
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if _in_memory_image(a) or _in_memory_image(b):  # an array's == is elementwise
        return False
    return bool(a == b)


@dataclass(frozen=True, kw_only=True)
class RenderSettings:
    """Options of :func:`render_files`, :func:`quick_scene` and :func:`envmap_files`.

    Each field's rule (range, choices, unit, help) is declared on it and read by
    the library, ``relief render``, batch jobs and the docs.

    Parameters
    ----------
    supersample : int
        N x N samples per pixel, 1..64 (the ground truth for texture filters).
    exposure : float
        Radiance scale before display encoding, > 0.
    width, height : int, optional
        Image size, pixels (1..32768). None: the scene camera's; for the quick
        form 512 and the width. A ``[camera.frame]`` camera is framed again at
        the size given (:meth:`Scene.with_size`).
    env_filter : {'bilinear', 'mipmap'}, optional
        Filter of every environment map in the scene (:meth:`Scene.with_env_filter`);
        None: each map's own.
    bump_scale : float
        Quick form: height (or derivative) per map unit, mesh units.
    normal_map_y : {'opengl', 'directx'}, optional
        Quick form: green channel of the normal map; None: the map's
        ``reliefkit:y`` tag (``relief bake``), else opengl.
    base_color : (r, g, b), Texture or path
        Quick form: linear albedo, or a colour image (8-bit = sRGB).
    lights : sequence of (azimuth, elevation)
        Quick form: directional lights, degrees about ``up``.
    azimuth, elevation : float
        Quick form: the camera's direction, degrees about ``up`` (the view).
    fov : float
        Quick form: vertical field of view, degrees, in (0, 180).
    up : str or three numbers
        Quick form: the mesh's up axis: ``"z"``, ``"-y"``, ``"0,0,1"`` or three
        numbers; a unit tuple after the check.
    ground : bool
        Quick form: a floor under the mesh that receives shadows.
    ambient : float
        Quick form: ambient light, >= 0.
    """

    supersample: Annotated[
        int,
        Rule(
            help="N x N samples per pixel (ground truth for filters)",
            lo=1,
            hi=_MAX_SUPERSAMPLE,
            check=check_supersample,
            panel=_RENDER_PANEL,
        ),
    ] = 1
    exposure: Annotated[
        float, Rule(help="Radiance scale before display encoding", lo=0, lo_open=True, panel=_RENDER_PANEL)
    ] = 1.0
    width: Annotated[
        int | None,
        Rule(
            help="Image width (overrides the scene's)",
            unit="px",
            lo=1,
            hi=_MAX_PIXELS_SIDE,
            check=partial(check_pixels, name="image width"),
            panel=_RENDER_PANEL,
            default_help="the scene's; 512 for a mesh",
        ),
    ] = None
    height: Annotated[
        int | None,
        Rule(
            help="Image height (overrides the scene's)",
            unit="px",
            lo=1,
            hi=_MAX_PIXELS_SIDE,
            check=partial(check_pixels, name="image height"),
            flag="--height-px",
            panel=_RENDER_PANEL,
            default_help="the scene's; the width for a mesh",
        ),
    ] = None
    env_filter: Annotated[
        str | None,
        Rule(
            help="Filter of every environment map: mipmap (anti-aliased "
            "reflections) or bilinear (one point per ray); overrides the scene's",
            choices=ENV_FILTERS,
            check=_env_filter,
            panel=_RENDER_PANEL,
            default_help="each map's own, mipmap unless it says",
        ),
    ] = None
    bump_scale: Annotated[float, Rule(help="Height per map unit", unit="mesh units", panel=QUICK_PANEL)] = 1.0
    normal_map_y: Annotated[
        str | None,
        Rule(
            help="Green channel of the normal map",
            choices=NORMAL_MAP_Y,
            panel=QUICK_PANEL,
            default_help="the map's reliefkit:y tag from `relief bake`, else opengl",
        ),
    ] = None
    # (r, g, b), an image path, or a Texture / array in memory: typed loosely so that this module needs no numpy
    base_color: Annotated[
        object,
        Rule(
            help="Base-colour image (8-bit = sRGB); linear r,g,b in the library",
            flag="--texture",
            check=_base_color,
            panel=QUICK_PANEL,
            default_help="grey, linear 0.8,0.8,0.8",
        ),
    ] = (0.8, 0.8, 0.8)
    lights: Annotated[
        object,
        Rule(
            help="Directional light AZ,EL about the up axis (repeatable)",
            unit="degrees",
            flag="--light",
            check=_lights,
            panel=QUICK_PANEL,
        ),
    ] = ((30.0, 45.0),)
    azimuth: Annotated[
        float,
        Rule(
            help="Camera azimuth about the up axis",
            unit="degrees",
            flag="--view",
            check=_angle("view azimuth"),
            panel=QUICK_PANEL,
        ),
    ] = 30.0
    elevation: Annotated[
        float,
        Rule(
            help="Camera elevation above the horizon",
            unit="degrees",
            flag="--view",
            check=_angle("view elevation"),
            panel=QUICK_PANEL,
        ),
    ] = 20.0
    fov: Annotated[
        float,
        Rule(
            help="Vertical field of view",
            unit="degrees",
            lo=0,
            hi=180,
            lo_open=True,
            hi_open=True,
            check=check_fov,
            panel=QUICK_PANEL,
        ),
    ] = 40.0
    # a list from a job file stays as written in the job's arguments; the check makes it a unit tuple
    up: Annotated[
        object,
        Rule(
            help="Up axis of the mesh; OBJ files are usually y", kind="direction", panel=QUICK_PANEL, default_help="z"
        ),
    ] = (0.0, 0.0, 1.0)
    ground: Annotated[bool, Rule(help="A floor that receives shadows", panel=QUICK_PANEL)] = False
    ambient: Annotated[float, Rule(help="Ambient light, a fraction of the albedo", lo=0, panel=QUICK_PANEL)] = 0.05

    def __post_init__(self) -> None:
        check_settings(self)

    def changed(self) -> list[str]:
        """The fields that differ from their defaults, in declaration order."""
        return [s.name for s in field_specs(type(self)) if not _same(getattr(self, s.name), s.default)]

    def quick_options(self) -> list[str]:
        """The quick form's fields (:data:`QUICK_PANEL`) that differ from their defaults: refused with a scene."""
        quick = {s.name for s in field_specs(type(self)) if s.rule.panel == QUICK_PANEL}
        return [name for name in self.changed() if name in quick]

    def to_dict(self) -> dict[str, Any]:
        """The fields, JSON-serialisable (a base colour given in memory is ``"in memory"``)."""
        d: dict[str, Any] = {}
        for spec in field_specs(type(self)):
            value = getattr(self, spec.name)
            if isinstance(value, tuple):
                value = [list(v) if isinstance(v, tuple) else v for v in value]
            elif isinstance(value, os.PathLike):
                value = os.fspath(value)
            elif _in_memory_image(value):
                value = "in memory"
            d[spec.name] = value
        return d
