"""The option values ``render_files`` and ``quick_scene`` accept, checked without loading a mesh or an image.

:func:`check_render_options` is the one place these rules are applied:
``render_files`` and ``quick_scene`` call it before any work, and a batch dry
run calls it on each render job's options (the render job type's
``precheck``), so that a value the render would refuse is refused at plan time
with the same message.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import MESH_SUFFIXES
from ..textures import TEXTURE_SUFFIXES, Texture
from ._camera import _fov, _pixels, _unit
from ._envmap import ENV_FILTERS
from ._lights import _colour
from ._output import IMAGE_SUFFIXES
from ._render import check_supersample
from ._scene import Scene
from ._tables import number

__all__ = ["UP_AXES", "SCENE_SUFFIXES", "check_render_options"]

#: Axis names for an up direction (``relief render --up y``); the library takes the vectors.
UP_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
           "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0)}

#: Suffixes of scene files (anything else given to ``render_files`` must be a mesh).
SCENE_SUFFIXES = (".toml", ".json")

_MAPS = ("normal_map", "height_map", "bump_map")


def _quick_options() -> tuple[str, ...]:
    """The options of the quick form alone: ``quick_scene``'s keyword parameters that ``render_files`` lacks.

    The two signatures declare them; ``width`` and ``height`` belong to both
    (they re-frame a scene too).
    """
    from ._files import quick_scene, render_files  # _files imports this module

    own = inspect.signature(render_files).parameters
    return tuple(p.name for p in inspect.signature(quick_scene).parameters.values()
                 if p.kind == p.KEYWORD_ONLY and p.name not in own)


def _image_path(value, key: str) -> None:
    """A texture given as a path must name a format ``load_texture`` reads (the file is not opened)."""
    suffix = Path(value).suffix.lower()
    if suffix not in TEXTURE_SUFFIXES:
        raise InputError(f"{key} {os.fspath(value)}: unsupported image format {suffix!r}: use one of "
                         f"{', '.join(TEXTURE_SUFFIXES)}")


def _map(value, key: str) -> None:
    if value is None or isinstance(value, (Texture, np.ndarray)):
        return
    if isinstance(value, (str, os.PathLike)):
        _image_path(value, key)
        return
    raise InputError(f"{key} must be a Texture, an image path or None, got {type(value).__name__} {value!r}")


def _up(value) -> None:
    if isinstance(value, str):
        hint = f": write {list(UP_AXES[value])} for {value!r}" if value in UP_AXES else ""
        raise InputError(f"up must be three numbers (x, y, z), got {value!r}{hint}")
    _unit(value, "up")


def _lights(value) -> None:
    form = "a list of [azimuth, elevation] pairs in degrees, e.g. [[30, 45]]"
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise InputError(f"lights must be {form}, got {value!r}")
    for i, light in enumerate(value):
        if isinstance(light, (str, bytes, Mapping)) or not isinstance(light, (Sequence, np.ndarray)) \
                or len(light) != 2:
            raise InputError(f"lights entry {i} must be [azimuth, elevation] in degrees ({form}), got {light!r}")
        number(light[0], f"lights entry {i} azimuth (degrees)")
        number(light[1], f"lights entry {i} elevation (degrees)")


def check_render_options(options: Mapping[str, Any]) -> None:
    """Refuse every option value ``render_files`` or ``quick_scene`` would refuse, loading nothing.

    Parameters
    ----------
    options : mapping of str to object
        Keyword arguments of :func:`reliefkit.render.render_files` (with
        ``scene_or_mesh``, the scene or mesh it renders) and of
        :func:`reliefkit.render.quick_scene` (the quick form). Keys that are
        absent are not checked; other keys are ignored (the caller's signature
        refuses unknown names).

    Raises
    ------
    InputError
        Naming the option and the value: an output suffix that is not an
        image format, a scene or mesh path of another kind, quick-form options
        given with a scene, an ``up`` that is not a non-zero vector (an axis
        name such as ``"y"`` included), ``fov`` outside (0, 180) degrees,
        ``width``/``height`` outside 1..32768 pixels, ``supersample`` outside
        1..64, ``exposure`` <= 0, ``ambient`` < 0, a non-finite angle,
        ``bump_scale`` or number, ``lights`` that are not (azimuth, elevation)
        pairs, an unknown ``normal_map_y`` or ``env_filter``, a ``base_color``
        that is neither a colour nor an image path, a map whose path is not an
        image format, or a normal map together with a height or bump map.

    Notes
    -----
    Files are neither opened nor required to exist: a batch plans jobs whose
    inputs other jobs write, and ``render_files`` reports missing files when
    it reads them. Tags inside a normal map (``reliefkit:y``, the map kind) are
    checked when it is read.
    """
    if "out" in options:
        out = Path(options["out"])
        if out.suffix.lower() not in IMAGE_SUFFIXES:
            raise InputError(f"output {out} must end in one of {', '.join(IMAGE_SUFFIXES)}")
    quick = sorted(k for k in _quick_options() if k in options)
    source = options.get("scene_or_mesh")
    if source is not None:
        if isinstance(source, Scene):
            if quick:
                raise InputError(f"options {quick} apply to the quick form (a mesh file), not to a Scene")
        elif isinstance(source, (str, os.PathLike)):
            suffix = Path(source).suffix.lower()
            if suffix in SCENE_SUFFIXES:
                if quick:
                    raise InputError(f"options {quick} apply to the quick form (a mesh file), not to a scene file")
            elif suffix not in MESH_SUFFIXES:
                raise InputError(f"{os.fspath(source)} is neither a scene ({', '.join(SCENE_SUFFIXES)}) nor a mesh "
                                 f"({', '.join(MESH_SUFFIXES)})")
        else:
            raise InputError(f"render needs a Scene, a scene file or a mesh file, got {type(source).__name__}")
    if "exposure" in options:
        number(options["exposure"], "exposure", positive=True)
    for key in ("width", "height"):
        if options.get(key) is not None:
            _pixels(options[key], f"image {key}")
    if "supersample" in options:
        check_supersample(options["supersample"])
    if options.get("env_filter") is not None:
        check_choice("environment filter", options["env_filter"], ENV_FILTERS)
    if "fov" in options:
        _fov(options["fov"])
    if "up" in options:
        _up(options["up"])
    for key in ("azimuth", "elevation"):
        if key in options:
            number(options[key], f"view {key} (degrees)")
    if "lights" in options:
        _lights(options["lights"])
    if "ambient" in options:
        number(options["ambient"], "ambient", minimum=0.0)
    if "ground" in options and not isinstance(options["ground"], (bool, np.bool_)):
        raise InputError(f"ground must be true or false, got {options['ground']!r}")
    if "bump_scale" in options:
        number(options["bump_scale"], "bump_scale")
    if options.get("normal_map_y") is not None:
        check_choice("normal_map_y", options["normal_map_y"], ("opengl", "directx"))
    for key in _MAPS:
        if key in options:
            _map(options[key], key)
    if options.get("normal_map") is not None and (options.get("height_map") is not None
                                                 or options.get("bump_map") is not None):
        raise InputError("give either a normal map or a height/bump map, not both")
    if "base_color" in options:
        color = options["base_color"]
        if isinstance(color, (tuple, list)):
            _colour(color, "base_color")
        elif isinstance(color, (str, os.PathLike)):
            _image_path(color, "base_color")
        elif not isinstance(color, (Texture, np.ndarray)):
            raise InputError(f"base_color must be [r, g, b] (linear), a Texture or an image path, got "
                             f"{type(color).__name__} {color!r}")
