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
camera's zenith angle, ``90 - camera_elevation``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, check_choice
from ..mesh import Mesh

#: Degrees between the camera's azimuth and the default key light's (CompareSettings.light_azimuth).
KEY_LIGHT_OFFSET = 45.0

# what the bump path's shadow rays meet (CompareSettings.bump_shadows)
BUMP_SHADOWS = ("coarse", "none", "displaced")

__all__ = ["BUMP_SHADOWS", "CompareSettings", "Surfaces", "build_scenes", "SCENE_OWNED", "settings_from_scene",
           "moved_light"]

#: Settings a scene template decides, with the CLI option that would set them: given together with a
#: template they would be ignored, so they are refused (:func:`settings_from_scene` records the template's).
SCENE_OWNED = {
    "width": "--width", "height_px": "--height-px", "fov": "--fov", "camera_azimuth": "--camera",
    "camera_elevation": "--camera", "light_azimuth": "--light", "light_elevation": "--light",
    "light_intensity": "--light-intensity", "ambient": "--ambient", "up": "--up", "ground": "--ground/--no-ground",
    "base_color": "--base-color", "specular": "--specular", "shininess": "shininess",
}


@dataclass(frozen=True, kw_only=True)
class CompareSettings:
    """Every parameter of one comparison (recorded in ``metrics.json``).

    Parameters
    ----------
    amplitude : float
        Displacement scale, mesh units per unit of height above ``midlevel``
        (the ``--scale``); the bump path uses it as ``bump_scale``.
    midlevel : float
        Height value of the undisplaced surface.
    width, height_px : int
        Render size, pixels.
    fov : float
        Vertical field of view, degrees.
    camera_azimuth, camera_elevation : float
        Direction from the object towards the camera, degrees.
    margin : float
        Framing margin (>= 1) around the displaced mesh's bounding sphere.
    light_azimuth, light_elevation : float
        Direction towards the key light (a directional light), degrees. The
        azimuth defaults to the camera's plus ``KEY_LIGHT_OFFSET`` (45 degrees):
        the light falls on the side the camera sees, from far enough aside that
        the relief shades.
    light_intensity : float
    ambient : float
        Ambient term, a fraction of the albedo.
    up : tuple of 3 floats
        World up: the axis of the angles and the ground plane's normal.
    ground : bool
        Add a ground plane under both meshes (0.5% of the diagonal below the lowest
        point along ``up``) to receive the cast shadows.
    base_color : tuple of 3 floats
        Linear albedo of the object.
    specular, shininess : float
        Blinn-Phong term of the object's material.
    supersample : int
        Samples per pixel side of the renderer (1 = one ray per pixel).
    terminator_fix : bool
        Also render the bump path with Chiang, Li & Burley's (2019) shadowing
        term (``Material.terminator_fix``); the metrics then use that image.
    key_light : int
        Index into the scene's lights of the key light, whose shadows and N.L
        the metrics' top-level keys use (every light also gets a ``per_light``
        record). Without a scene template the only light is the key light
        (``light_azimuth``, ``light_elevation``); light sweeps move the key light.
    terminator_band : int
        Half-width, pixels, of the band around the coarse terminator
        (N_g.L = 0) in which the terminator jump is measured.
    grazing_angle : float
        View angle (degrees from the coarse normal) from which pixels count as grazing.
    angle_bins : int
        Bins of the angle-binned error curve over [0, 90] degrees.
    scheme : {'midpoint', 'loop'}
        Subdivision before displacement. 'midpoint' (default) keeps LOW's
        facets, so that at zero amplitude both paths see the same surface.
    level : int, optional
        Uniform subdivision level; default: adaptive with ``max_edge``.
    max_edge : 'auto', float, str or None
        Adaptive subdivision edge bound ('auto' = one texel of the height map).
    normal_map_y : {'opengl', 'directx'}
        Green-channel convention of a given normal map (``relief bake --y``).
    disp_normals : {'relief', 'geometric'}
        Shading normals of the displacement path when reliefkit displaces LOW.
        'relief' (default): the displaced surface's normals transported onto LOW's
        smooth normal field (:meth:`reliefkit.displace.DisplaceResult.relief_normals`),
        so the refined base's facets do not count as bump-mapping error and zero
        amplitude gives zero error. 'geometric': the displaced mesh's own normals.
        Silhouettes and shadows always come from the displaced geometry.
    bump_shadows : {'coarse', 'none', 'displaced'}
        What the bump path's shadow rays meet. 'coarse' (default): LOW itself,
        as a ray tracer shades a bump-mapped mesh; its own silhouette then hides
        most light-averted bump normals. 'none': the object receives no shadows
        (the ground still does), as a rasteriser without shadow maps shades it,
        where averted bump normals receive the light they should not (the seed's
        error 5 as stated). 'displaced': the displaced mesh, unseen, casts the
        bump path's shadows (a shadow proxy). ``compare`` also reports the leaked
        and missed light under every policy (``metrics['bump_shadows']``).
    """

    amplitude: float = 0.02
    midlevel: float = 0.5
    width: int = 512
    height_px: int = 512
    fov: float = 35.0
    camera_azimuth: float = 30.0
    camera_elevation: float = 25.0
    margin: float = 1.1
    light_azimuth: float | None = None
    light_elevation: float = 35.0
    light_intensity: float = 1.0
    ambient: float = 0.05
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    ground: bool = True
    base_color: tuple[float, float, float] = (0.8, 0.8, 0.8)
    specular: float = 0.0
    shininess: float = 32.0
    supersample: int = 1
    terminator_fix: bool = False
    key_light: int = 0
    terminator_band: int = 3
    grazing_angle: float = 60.0
    angle_bins: int = 9
    scheme: str = "midpoint"
    disp_normals: str = "relief"
    bump_shadows: str = "coarse"
    normal_map_y: str = "opengl"
    level: int | None = None
    max_edge: float | str | None = "auto"

    def __post_init__(self) -> None:
        if self.light_azimuth is None and isinstance(self.camera_azimuth, (int, float)):
            object.__setattr__(self, "light_azimuth", float(self.camera_azimuth) + KEY_LIGHT_OFFSET)
        for name in ("amplitude", "midlevel", "fov", "camera_azimuth", "camera_elevation", "light_azimuth",
                     "light_elevation", "light_intensity", "ambient", "grazing_angle", "margin"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("width", "height_px"):
            v = getattr(self, name)
            if int(v) != v or not 7 <= int(v) <= 8192:
                raise InputError(f"{name} must be a whole number of pixels in 7..8192, got {v!r}")
            object.__setattr__(self, name, int(v))
        if int(self.supersample) != self.supersample or not 1 <= self.supersample <= 16:
            raise InputError(f"supersample must be a whole number in 1..16, got {self.supersample!r}")
        if not -90.0 <= self.camera_elevation <= 90.0 or not -90.0 <= self.light_elevation <= 90.0:
            raise InputError("camera_elevation and light_elevation must lie in [-90, 90] degrees")
        up = np.asarray(self.up, dtype=np.float64).reshape(-1)
        if up.shape != (3,) or not np.isfinite(up).all() or np.linalg.norm(up) == 0:
            raise InputError(f"up must be three numbers, not all zero, e.g. 0,0,1; got {self.up!r}")
        object.__setattr__(self, "up", tuple(float(x) for x in up / np.linalg.norm(up)))
        object.__setattr__(self, "base_color", tuple(float(x) for x in self.base_color))
        if self.normal_map_y not in ("opengl", "directx"):
            raise InputError(f"unknown normal_map_y {self.normal_map_y!r}: use opengl or directx")
        if self.disp_normals not in ("relief", "geometric"):
            raise InputError(f"unknown disp_normals {self.disp_normals!r}: use relief or geometric")
        check_choice("bump_shadows", self.bump_shadows, BUMP_SHADOWS)
        if self.scheme not in ("midpoint", "loop"):
            raise InputError(f"unknown subdivision scheme {self.scheme!r}: use midpoint or loop")
        # every range is checked here, when the settings are made, so that a bad option fails before
        # anything is loaded or rendered (the metrics and the renderer check them again, too late for that)
        if not 0.0 < self.fov < 180.0:
            raise InputError(f"fov is the vertical field of view in degrees, in (0, 180); got {self.fov:g}")
        for name in ("ambient", "light_intensity"):
            if getattr(self, name) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name):g}")
        if not 0.0 < self.grazing_angle < 90.0:
            raise InputError(f"grazing_angle must be in (0, 90) degrees, got {self.grazing_angle:g}")
        for name, what in (("terminator_band", "a whole number of pixels in 0..64"),
                           ("angle_bins", "a whole number in 1..90"),
                           ("key_light", "a light index, a whole number >= 0")):
            v = getattr(self, name)
            lo, hi = {"terminator_band": (0, 64), "angle_bins": (1, 90)}.get(name, (0, math.inf))
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi or int(v) != v:
                raise InputError(f"{name} must be {what}, got {v!r}")
            object.__setattr__(self, name, int(v))

    @property
    def view_angle(self) -> float:
        """Camera zenith angle, degrees (90 - camera_elevation)."""
        return 90.0 - self.camera_elevation

    def with_point(self, point: dict[str, float]) -> "CompareSettings":
        """These settings with the swept values of one sweep point applied."""
        changes = {}
        for name, value in point.items():
            if name == "view_angle":
                changes["camera_elevation"] = 90.0 - float(value)
            elif name in ("amplitude", "light_elevation", "light_azimuth", "camera_azimuth"):
                changes[name] = float(value)
            else:
                raise InputError(f"cannot sweep {name!r}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["up"] = list(self.up)
        d["base_color"] = list(self.base_color)
        d["view_angle"] = self.view_angle
        return d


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
        The template's up (its file's ``up``); default ``settings.up``.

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
        raise InputError("the scene template has no [[lights]]: add one (e.g. type = 'directional', azimuth = 30, "
                         "elevation = 45); compare measures the shadows and shading of a key light")
    if settings.key_light >= len(scene.lights):
        raise InputError(f"key_light {settings.key_light} is out of range: the scene has {len(scene.lights)} "
                         f"light(s), use 0..{len(scene.lights) - 1}")
    up = settings.up if up is None else tuple(up)
    cam, key = scene.camera, scene.lights[settings.key_light]
    mat = _template_material(scene) or _material(None, settings)
    cam_az, cam_el = angles_from_direction(np.subtract(cam.eye, cam.target), up=up)
    light_az, light_el = _light_angles(key, up, _centre(low))
    changes = dict(up=up, width=cam.width, height_px=cam.height, fov=cam.fov, camera_azimuth=cam_az,
                   camera_elevation=cam_el, light_azimuth=light_az, light_elevation=light_el,
                   light_intensity=key.intensity, ambient=float(scene.ambient), ground=scene.ground is not None,
                   specular=float(mat.specular), shininess=float(mat.shininess))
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
    keep = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)
            if f.init and f.name not in ("shading", "normal_map", "normal_map_y", "height_map", "bump_map", "bump_scale",
                                         "midlevel", "terminator_fix", "sources")}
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


def build_scenes(surfaces: Surfaces, settings: CompareSettings, *, scene=None, keep_camera: bool = True,
                 keep_lights: bool = True, terminator_fix: bool = False, bump_shadows: str | None = None):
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
        camera = frame_object(bounds, azimuth=settings.camera_azimuth, elevation=settings.camera_elevation,
                              fov=fov, width=width, height=height, margin=settings.margin, up=tuple(up),
                              points=_framing_points(surfaces))
    if scene is not None and scene.lights:
        lights = list(scene.lights)
        if not keep_lights:
            # a sweep moves the template's own key light: its kind, intensity and colour stay
            lights[settings.key_light] = moved_light(lights[settings.key_light], settings.light_azimuth,
                                                     settings.light_elevation, up=tuple(up),
                                                     centre=_centre(surfaces.low))
    else:
        lights = [DirectionalLight.from_angles(settings.light_azimuth, settings.light_elevation, up=tuple(up),
                                               intensity=settings.light_intensity)]
    if not 0 <= settings.key_light < len(lights):
        raise InputError(f"key_light {settings.key_light} is out of range: the scene has {len(lights)} light(s)")
    ground = None
    if scene is not None and scene.ground is not None:
        ground = scene.ground.placed(bounds)  # where the renderer puts it under these meshes
    elif settings.ground and scene is None:
        placed = GroundPlane(normal=tuple(up)).placed(bounds)
        # a hair below the lowest point, so a flat object never z-fights with the ground
        ground = dataclasses.replace(placed, height=placed.height - 0.005 * float(np.linalg.norm(bounds[1] - bounds[0])))
    template = _template_material(scene)
    if surfaces.normal_map is not None:
        bump_mat = _material(template, settings, shading="normal_map", normal_map=surfaces.normal_map,
                             normal_map_y=settings.normal_map_y, terminator_fix=terminator_fix)
    else:
        bump_mat = _material(template, settings, shading="bump", height_map=surfaces.height,
                             bump_scale=settings.amplitude, midlevel=settings.midlevel,
                             terminator_fix=terminator_fix)
    disp_mat = _material(template, settings, shading="geometric")
    common = dict(camera=camera, lights=tuple(lights), ground=ground,
                  background=scene.background if scene is not None else (0.0, 0.0, 0.0),
                  ambient=scene.ambient if scene is not None else settings.ambient)
    policy = settings.bump_shadows if bump_shadows is None else bump_shadows
    check_choice("bump_shadows", policy, BUMP_SHADOWS)
    objects = [SceneObject(mesh=surfaces.low, material=bump_mat, name="bump", receives_shadows=policy != "none",
                           casts_shadows=policy != "displaced")]
    if policy == "displaced":  # unseen, it shadows the bump path and the ground in LOW's place
        objects.append(SceneObject(mesh=surfaces.disp, name="shadow proxy", visible=False))
    bump = Scene(objects=tuple(objects), **common)
    disp = Scene(objects=(SceneObject(mesh=surfaces.disp, material=disp_mat, name="displaced",
                                      normals=surfaces.disp_normals),), **common)
    return bump, disp

