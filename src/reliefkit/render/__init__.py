"""Ray-cast renderer for the bump path and the displacement path (``relief render``).

Every pixel's visible point is found with Open3D's ``RaycastingScene``; shading
is Lambert + Blinn-Phong + one mirror bounce, with shadow rays, three
shading-normal modes (geometric, tangent-space normal map, Blinn bump),
anti-aliased textures (mip-map, summed-area table, supersampling), texture
layers with blend modes, and environment maps (mip-filtered by the spread of
the reflected rays). :func:`render` returns the image and the per-pixel
buffers the comparison stage needs.

Public API: :func:`render` (a :class:`Scene` in, a :class:`RenderResult` out),
:func:`render_files` (a scene file or a mesh in, an image and its JSON summary
out; used by the CLI and batch), :func:`quick_scene`, :func:`envmap_files`, and
:class:`RenderSettings`, which holds every option of the last three.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:  # what the names below are, for type checkers and editors; loaded on first use
    from ._camera import Camera, angles_from_direction, direction_from_angles, frame_object
    from ._color import linear_to_srgb, srgb_to_linear, to_display
    from ._envmap import CUBE_FACES, CubeMap, EquirectMap, cube_face_cameras, envmap_from_dict
    from ._files import envmap_files, quick_scene, render_cube_map, render_files, sidecar_path
    from ._lights import DirectionalLight, PointLight
    from ._material import BLEND_MODES, SHADING_MODES, TEXTURE_FILTERS, Layer, Material
    from ._options import check_render_inputs, check_render_options
    from ._output import save_aovs, save_image
    from ._render import BACKGROUND_ID, GROUND_ID, GeometryCache, RenderResult, render
    from ._scene import GroundPlane, Scene, SceneObject, load_scene, save_scene, scene_file_paths
    from ._settings import ENV_FILTERS, SCENE_SUFFIXES, UP_AXES, RenderSettings

# each public name and its module, imported on first access (PEP 562): the settings alone (what
# `relief render --help` needs) import no numpy, the renderer loads Open3D
_LAZY = {
    "Camera": "_camera",
    "angles_from_direction": "_camera",
    "direction_from_angles": "_camera",
    "frame_object": "_camera",
    "linear_to_srgb": "_color",
    "srgb_to_linear": "_color",
    "to_display": "_color",
    "CUBE_FACES": "_envmap",
    "CubeMap": "_envmap",
    "EquirectMap": "_envmap",
    "cube_face_cameras": "_envmap",
    "envmap_from_dict": "_envmap",
    "envmap_files": "_files",
    "quick_scene": "_files",
    "render_cube_map": "_files",
    "render_files": "_files",
    "sidecar_path": "_files",
    "DirectionalLight": "_lights",
    "PointLight": "_lights",
    "BLEND_MODES": "_material",
    "SHADING_MODES": "_material",
    "TEXTURE_FILTERS": "_material",
    "Layer": "_material",
    "Material": "_material",
    "check_render_inputs": "_options",
    "check_render_options": "_options",
    "save_aovs": "_output",
    "save_image": "_output",
    "BACKGROUND_ID": "_render",
    "GROUND_ID": "_render",
    "GeometryCache": "_render",
    "RenderResult": "_render",
    "render": "_render",
    "GroundPlane": "_scene",
    "Scene": "_scene",
    "SceneObject": "_scene",
    "load_scene": "_scene",
    "scene_file_paths": "_scene",
    "save_scene": "_scene",
    "ENV_FILTERS": "_settings",
    "QUICK_PANEL": "_settings",
    "SCENE_SUFFIXES": "_settings",
    "UP_AXES": "_settings",
    "RenderSettings": "_settings",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())


__all__ = [
    "GeometryCache",
    "sidecar_path",
    "Camera",
    "frame_object",
    "direction_from_angles",
    "angles_from_direction",
    "DirectionalLight",
    "PointLight",
    "Material",
    "Layer",
    "SHADING_MODES",
    "TEXTURE_FILTERS",
    "BLEND_MODES",
    "SceneObject",
    "GroundPlane",
    "Scene",
    "load_scene",
    "scene_file_paths",
    "save_scene",
    "RenderResult",
    "render",
    "BACKGROUND_ID",
    "GROUND_ID",
    "EquirectMap",
    "CubeMap",
    "CUBE_FACES",
    "ENV_FILTERS",
    "cube_face_cameras",
    "envmap_from_dict",
    "RenderSettings",
    "render_files",
    "quick_scene",
    "check_render_options",
    "check_render_inputs",
    "UP_AXES",
    "SCENE_SUFFIXES",
    "render_cube_map",
    "envmap_files",
    "save_image",
    "save_aovs",
    "srgb_to_linear",
    "linear_to_srgb",
    "to_display",
]
