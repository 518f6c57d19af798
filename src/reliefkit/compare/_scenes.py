"""The two scenes of a comparison: bump path and displacement path, identical but for the surface.

Both scenes share the camera, the lights, the ground plane (its height and size
fixed from *both* meshes, so it does not move when the relief grows), the
background, the ambient term and the material; only the object differs:

- bump path: the coarse mesh LOW with ``shading="bump"`` (height map, scale
  ``amplitude``) or ``shading="normal_map"``;
- displacement path: the displaced mesh (or a given HIGH mesh) with
  ``shading="geometric"``.

Angles follow ``reliefkit.render``: azimuth counter-clockwise about ``up``
from +X, elevation above the plane orthogonal to ``up``; ``view_angle`` is the
camera's zenith angle, ``90 - camera_elevation``. The settings and the options a
template decides are :mod:`reliefkit.compare._settings`'s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import Mesh
from ._settings import BUMP_SHADOWS, SCENE_OWNED, CompareSettings

__all__ = [
    "BUMP_SHADOWS",
    "CompareSettings",
    "Surfaces",
    "build_scenes",
    "SCENE_OWNED",
    "settings_from_scene",
    "moved_light",
]


@dataclass(frozen=True, kw_only=True, eq=False)
class Surfaces:
    """The two surfaces to compare.

    Parameters
    ----------
    low : Mesh
        The coarse mesh of the bump path.
    disp : Mesh
        The displaced (or high-resolution) mesh of the displacement path.
    height : Texture, optional
        Height map of the bump path (``shading="bump"``).
    normal_map : Texture, optional
        Tangent-space normal map of the bump path, used instead of ``height``.
    """

    low: Mesh
    disp: Mesh
    height: object = None
    normal_map: object = None
    disp_normals: str = "smooth"  # 'mesh': shade disp with its corner_normals (relief normals)


def _centre(mesh: Mesh) -> np.ndarray:
    """The point a point light circles when a sweep moves it: LOW's bounding-box centre (fixed over a sweep)."""
    return mesh.bounds().mean(axis=0)


def _light_angles(light, up, centre) -> tuple[float, float]:
    """(azimuth, elevation) of a light about ``up``: its direction, or a point light's position seen from ``centre``."""
    from ..render import angles_from_direction

    d = light.direction_to_light if hasattr(light, "direction_to_light") else np.subtract(light.position, centre)
    if np.linalg.norm(d) == 0:
        raise InputError("the key point light sits at the centre of the mesh: move it out of the object")
    return angles_from_direction(d, up=up)


def moved_light(light, azimuth: float, elevation: float, *, up, centre):
    """``light`` moved to (azimuth, elevation) about ``up``, keeping its intensity, colour and shadows.

    A directional light turns; a point light moves on its sphere around ``centre``
    (same distance, so the same irradiance at the centre).
    """
    from ..render import direction_from_angles

    d = direction_from_angles(azimuth, elevation, up=up)
    if hasattr(light, "direction_to_light"):
        return dataclasses.replace(light, direction_to_light=tuple(d))
    r = float(np.linalg.norm(np.subtract(light.position, centre)))
    return dataclasses.replace(light, position=tuple(np.asarray(centre) + r * d))


def settings_from_scene(settings: CompareSettings, scene, low: Mesh, *, up=None) -> CompareSettings:
    """``settings`` with what the scene template decides, so that ``metrics.json`` records what was used.

    Parameters
    ----------
    settings : CompareSettings
    scene : Scene
        The template.
    low : Mesh
        The coarse mesh (a point light's angles are seen from its centre).
    up : tuple of 3 floats, optional
        The template's up (its file's ``up``); default ``settings.up``, else +Z.

    Returns
    -------
    CompareSettings
        Render size, fov, camera and key-light angles, key-light intensity,
        ambient, up, ground and material from the template.

    Raises
    ------
    InputError
        A template without lights, or ``key_light`` out of its range.
    """
    from ..render import angles_from_direction

    if not scene.lights:
        raise InputError(
            "the scene template has no [[lights]]: add one (e.g. type = 'directional', azimuth = 30, "
            "elevation = 45); compare measures the shadows and shading of a key light"
        )
    if settings.key_light >= len(scene.lights):
        raise InputError(
            f"key_light {settings.key_light} is out of range: the scene has {len(scene.lights)} "
            f"light(s), use 0..{len(scene.lights) - 1}"
        )
    # what the template leaves open (a material, when it has no objects) keeps the defaults without one
    settings = settings.for_inputs(height=False)
    up = settings.up if up is None else tuple(up)
    cam, key = scene.camera, scene.lights[settings.key_light]
    mat = _template_material(scene) or _material(None, settings)
    cam_az, cam_el = angles_from_direction(np.subtract(cam.eye, cam.target), up=up)
    light_az, light_el = _light_angles(key, up, _centre(low))
    changes = dict(
        up=up,
        width=cam.width,
        height_px=cam.height,
        fov=cam.fov,
        camera_azimuth=cam_az,
        camera_elevation=cam_el,
        light_azimuth=light_az,
        light_elevation=light_el,
        light_intensity=key.intensity,
        ambient=float(scene.ambient),
        ground=scene.ground is not None,
        specular=float(mat.specular),
        shininess=float(mat.shininess),
    )
    if isinstance(mat.base_color, (tuple, list)):
        changes["base_color"] = tuple(mat.base_color)  # a textured albedo keeps the default as a placeholder
    return dataclasses.replace(settings, **changes)


def _template_material(scene):
    """The template's material (its first object's), or None: no template, or one without objects."""
    return scene.objects[0].material if scene is not None and scene.objects else None


def _material(template, settings: CompareSettings, **shading):
    from ..render import Material

    if template is None:
        base = Material(base_color=settings.base_color, specular=settings.specular, shininess=settings.shininess)
    else:
        base = template
    # the surface's shading and the terminator fix are the comparison's, never the template's
    keep = {
        f.name: getattr(base, f.name)
        for f in dataclasses.fields(base)
        if f.init
        and f.name
        not in (
            "shading",
            "normal_map",
            "normal_map_y",
            "height_map",
            "bump_map",
            "bump_scale",
            "midlevel",
            "terminator_fix",
            "sources",
        )
    }
    return Material(**keep, **shading)


def _bounds(*meshes: Mesh) -> np.ndarray:
    b = np.array([m.bounds() for m in meshes])
    return np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])


# vertices the framing fits (a subsample of a large mesh: the margin covers what it misses)
_FRAMING_POINTS = 200_000


def _framing_points(surfaces: Surfaces) -> np.ndarray:
    """LOW's and the displaced mesh's vertices, which the camera frames tightly."""
    parts = []
    for mesh in (surfaces.low, surfaces.disp):
        v = mesh.vertices
        parts.append(v[:: max(1, len(v) // _FRAMING_POINTS)])
    return np.concatenate(parts)


def build_scenes(
    surfaces: Surfaces,
    settings: CompareSettings,
    *,
    scene=None,
    keep_camera: bool = True,
    keep_lights: bool = True,
    terminator_fix: bool = False,
    bump_shadows: str | None = None,
):
    """The bump-path and displacement-path scenes.

    Parameters
    ----------
    surfaces : Surfaces
    settings : CompareSettings
    scene : Scene, optional
        A template (``load_scene``): its camera, lights, ground, background,
        ambient and its first object's material are used; its objects are
        replaced by the two surfaces.
    keep_camera, keep_lights : bool
        With a template, keep its camera / lights (False when a sweep varies them).
    terminator_fix : bool
        Give the bump path's material the renderer's shadow-terminator term
        (``Material.terminator_fix``). Whatever the template says, the
        displacement path never has it and the bump path has it only when asked.
    bump_shadows : str, optional
        The bump path's shadow policy (default ``settings.bump_shadows``, see
        :class:`CompareSettings`).

    Returns
    -------
    (Scene, Scene)
        Bump path, displacement path.
    """
    from ..render import DirectionalLight, GroundPlane, Scene, SceneObject, frame_object

    up = np.asarray(settings.up)
    bounds = _bounds(surfaces.low, surfaces.disp)
    if scene is not None and keep_camera:
        camera = scene.camera
    else:
        fov = scene.camera.fov if scene is not None else settings.fov
        width = scene.camera.width if scene is not None else settings.width
        height = scene.camera.height if scene is not None else settings.height_px
        camera = frame_object(
            bounds,
            azimuth=settings.camera_azimuth,
            elevation=settings.camera_elevation,
            fov=fov,
            width=width,
            height=height,
            margin=settings.margin,
            up=tuple(up),
            points=_framing_points(surfaces),
        )
    if scene is not None and scene.lights:
        lights = list(scene.lights)
        if not keep_lights:
            # a sweep moves the template's own key light: its kind, intensity and colour stay
            lights[settings.key_light] = moved_light(
                lights[settings.key_light],
                settings.light_azimuth,
                settings.light_elevation,
                up=tuple(up),
                centre=_centre(surfaces.low),
            )
    else:
        lights = [
            DirectionalLight.from_angles(
                settings.light_azimuth, settings.light_elevation, up=tuple(up), intensity=settings.light_intensity
            )
        ]
    if not 0 <= settings.key_light < len(lights):
        raise InputError(f"key_light {settings.key_light} is out of range: the scene has {len(lights)} light(s)")
    ground = None
    if scene is not None and scene.ground is not None:
        ground = scene.ground.placed(bounds)  # where the renderer puts it under these meshes
    elif settings.ground and scene is None:
        placed = GroundPlane(normal=tuple(up)).placed(bounds)
        # a hair below the lowest point, so a flat object never z-fights with the ground
        ground = dataclasses.replace(
            placed, height=placed.height - 0.005 * float(np.linalg.norm(bounds[1] - bounds[0]))
        )
    template = _template_material(scene)
    if surfaces.normal_map is not None:
        bump_mat = _material(
            template,
            settings,
            shading="normal_map",
            normal_map=surfaces.normal_map,
            normal_map_y=settings.normal_map_y,
            terminator_fix=terminator_fix,
        )
    else:
        bump_mat = _material(
            template,
            settings,
            shading="bump",
            height_map=surfaces.height,
            bump_scale=settings.amplitude,
            midlevel=settings.midlevel,
            terminator_fix=terminator_fix,
        )
    disp_mat = _material(template, settings, shading="geometric")
    common = dict(
        camera=camera,
        lights=tuple(lights),
        ground=ground,
        background=scene.background if scene is not None else (0.0, 0.0, 0.0),
        ambient=scene.ambient if scene is not None else settings.ambient,
    )
    policy = settings.bump_shadows if bump_shadows is None else bump_shadows
    check_choice("bump_shadows", policy, BUMP_SHADOWS)
    objects = [
        SceneObject(
            mesh=surfaces.low,
            material=bump_mat,
            name="bump",
            receives_shadows=policy != "none",
            casts_shadows=policy != "displaced",
        )
    ]
    if policy == "displaced":  # unseen, it shadows the bump path and the ground in LOW's place
        objects.append(SceneObject(mesh=surfaces.disp, name="shadow proxy", visible=False))
    bump = Scene(objects=tuple(objects), **common)
    disp = Scene(
        objects=(SceneObject(mesh=surfaces.disp, material=disp_mat, name="displaced", normals=surfaces.disp_normals),),
        **common,
    )
    return bump, disp
