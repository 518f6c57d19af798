"""Ray-cast renderer for the bump path and the displacement path (``relief render``).

Every pixel's visible point is found with Open3D's ``RaycastingScene``; shading
is Lambert + Blinn-Phong + one mirror bounce, with shadow rays, three
shading-normal modes (geometric, tangent-space normal map, Blinn bump),
anti-aliased textures (mip-map, summed-area table, supersampling), texture
layers with blend modes, and environment maps (mip-filtered by the spread of
the reflected rays). :func:`render` returns the image and the per-pixel
buffers the comparison stage needs.
"""

from ._camera import Camera, angles_from_direction, direction_from_angles, frame_object
from ._color import linear_to_srgb, srgb_to_linear, to_display
from ._envmap import CUBE_FACES, ENV_FILTERS, CubeMap, EquirectMap, cube_face_cameras, envmap_from_dict
from ._files import envmap_files, quick_scene, render_cube_map, render_files, sidecar_path
from ._lights import DirectionalLight, PointLight
from ._material import BLEND_MODES, SHADING_MODES, TEXTURE_FILTERS, Layer, Material
from ._options import SCENE_SUFFIXES, UP_AXES, check_render_options
from ._output import save_aovs, save_image
from ._render import BACKGROUND_ID, GROUND_ID, GeometryCache, RenderResult, render
from ._scene import GroundPlane, Scene, SceneObject, load_scene, save_scene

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
    "render_files",
    "quick_scene",
    "check_render_options",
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
