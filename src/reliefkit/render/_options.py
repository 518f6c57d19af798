"""What ``render_files`` and ``quick_scene`` refuse, checked without loading a mesh or an image.

The option values are :class:`RenderSettings`'s own check (its fields' rules);
:func:`check_render_inputs` adds what the settings cannot see: the paths (an
output that is not an image format, a source that is neither a scene nor a
mesh, maps of unreadable formats), a normal map together with a height or bump
map, and quick-form options with a scene. ``render_files`` and ``quick_scene``
call it before any work; :func:`check_render_options` checks a job file's flat
options with both, as a batch dry run does (the render job type's ``precheck``),
so that a value the render would refuse is refused at plan time with the same
message.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..mesh import MESH_SUFFIXES
from ..textures import Texture
from ._output import IMAGE_SUFFIXES
from ._scene import Scene
from ._settings import SCENE_SUFFIXES, UP_AXES, RenderSettings, image_path

__all__ = ["UP_AXES", "SCENE_SUFFIXES", "MAPS", "check_render_inputs", "check_render_options"]

#: The maps of the quick form, data arguments of ``render_files`` and ``quick_scene``.
MAPS = ("normal_map", "height_map", "bump_map")


def _map(value, key: str) -> None:
    if value is None or isinstance(value, (Texture, np.ndarray)):
        return
    if isinstance(value, (str, os.PathLike)):
        image_path(value, key)
        return
    raise InputError(f"{key} must be a Texture, an image path or None, got {type(value).__name__} {value!r}")


def check_render_inputs(
    scene_or_mesh=None,
    out=None,
    *,
    normal_map=None,
    height_map=None,
    bump_map=None,
    settings: RenderSettings | None = None,
) -> None:
    """Refuse the inputs ``render_files`` or ``quick_scene`` would refuse, reading no file.

    Parameters
    ----------
    scene_or_mesh : Scene or path, optional
        What is rendered (not checked when None).
    out : path, optional
        The image to write (not checked when None).
    normal_map, height_map, bump_map : Texture, array or path, optional
        The quick form's maps.
    settings : RenderSettings, optional
        Its quick-form fields must keep their defaults with a scene.

    Raises
    ------
    InputError
        Naming the option and the value: an output suffix that is not an image
        format, a scene or mesh path of another kind, quick-form options (maps
        included) given with a scene, a map whose path is not an image format,
        or a normal map together with a height or bump map.

    Notes
    -----
    Files are neither opened nor required to exist: a batch plans jobs whose
    inputs other jobs write, and ``render_files`` reports missing files when it
    reads them. Tags inside a normal map (``reliefkit:y``, the map kind) are
    checked when it is read (:func:`reliefkit.textures.load_normal_map`).
    """
    maps = {"normal_map": normal_map, "height_map": height_map, "bump_map": bump_map}
    if out is not None and Path(out).suffix.lower() not in IMAGE_SUFFIXES:
        raise InputError(f"output {Path(out)} must end in one of {', '.join(IMAGE_SUFFIXES)}")
    quick = sorted(
        [k for k, v in maps.items() if v is not None] + (settings.quick_options() if settings is not None else [])
    )
    if scene_or_mesh is not None:
        if isinstance(scene_or_mesh, Scene):
            if quick:
                raise InputError(f"options {quick} apply to the quick form (a mesh file), not to a Scene")
        elif isinstance(scene_or_mesh, (str, os.PathLike)):
            suffix = Path(scene_or_mesh).suffix.lower()
            if suffix in SCENE_SUFFIXES:
                if quick:
                    raise InputError(f"options {quick} apply to the quick form (a mesh file), not to a scene file")
            elif suffix not in MESH_SUFFIXES:
                raise InputError(
                    f"{os.fspath(scene_or_mesh)} is neither a scene ({', '.join(SCENE_SUFFIXES)}) "
                    f"nor a mesh ({', '.join(MESH_SUFFIXES)})"
                )
        else:
            raise InputError(f"render needs a Scene, a scene file or a mesh file, got {type(scene_or_mesh).__name__}")
    for key, value in maps.items():
        _map(value, key)
    if normal_map is not None and (height_map is not None or bump_map is not None):
        raise InputError("give either a normal map or a height/bump map, not both")


def check_render_options(options: Mapping[str, Any]) -> None:
    """Refuse every option value ``render_files`` would refuse, given flat as a job file gives them.

    Parameters
    ----------
    options : mapping of str to object
        :class:`RenderSettings` fields, and the arguments of
        :func:`reliefkit.render.render_files` (``scene_or_mesh``, ``out``, the
        maps). Keys that are absent are not checked; others are ignored (the
        job type refuses unknown names).

    Raises
    ------
    InputError
        What the settings refuse (their rules), then what :func:`check_render_inputs` refuses.
    """
    names = {f.name for f in dataclasses.fields(RenderSettings)}
    settings = RenderSettings(**{k: v for k, v in options.items() if k in names})
    check_render_inputs(
        options.get("scene_or_mesh"), options.get("out"), **{k: options.get(k) for k in MAPS}, settings=settings
    )
