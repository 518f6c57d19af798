"""The settings of a comparison, with their rules (read by ``compare``, ``relief compare``, batch, the docs).

Imports nothing heavy (no numpy, no renderer), so that ``relief compare --help`` stays fast.

Angles follow ``reliefkit.render``: azimuth counter-clockwise about ``up`` from +X,
elevation above the plane orthogonal to ``up``; ``view_angle`` is the camera's
zenith angle, ``90 - camera_elevation``.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any

from .._choices import NORMAL_MAP_Y
from .._settings import Rule, check_settings, field_specs
from ..displace import DisplaceSettings
from ..errors import InputError

__all__ = [
    "CompareSettings",
    "SCENE_OWNED",
    "SCENE_DEFAULTS",
    "BUMP_SHADOWS",
    "DISP_NORMALS",
    "KEY_LIGHT_OFFSET",
    "SWEEP_PARAMETERS",
    "MIN_IMAGE_PX",
    "DEFAULT_AMPLITUDE",
]

#: Degrees between the camera's azimuth and the default key light's (CompareSettings.light_azimuth).
KEY_LIGHT_OFFSET = 45.0

#: What the bump path's shadow rays meet (CompareSettings.bump_shadows).
BUMP_SHADOWS = ("coarse", "none", "displaced")

#: Shading normals of the displacement path (CompareSettings.disp_normals).
DISP_NORMALS = ("relief", "geometric")

#: Smallest render width and height: below 7 px the image metrics' 7 x 7 SSIM window does not fit.
MIN_IMAGE_PX = 7

#: Parameters a sweep may vary, with their meaning and unit.
SWEEP_PARAMETERS = {
    "amplitude": "displacement scale: mesh units per unit of height (the --scale)",
    "light_elevation": "key light elevation above the plane orthogonal to up, degrees",
    "light_azimuth": "key light azimuth about up, degrees",
    "view_angle": "camera zenith angle = 90 - camera elevation, degrees (0 = looking straight down)",
    "camera_azimuth": "camera azimuth about up, degrees",
}

# the same concepts as displacement's, with displacement's rules and defaults: compare displaces LOW
# with them (DisplaceSettings)
_DISPLACE = {spec.name: spec.rule for spec in field_specs(DisplaceSettings)}
_HEIGHT_DEFAULTS = DisplaceSettings().for_source("height")

#: Displacement scale of a comparison with a height map when none is given: displacement's own.
DEFAULT_AMPLITUDE: float = _HEIGHT_DEFAULTS.scale

#: What the options a scene template decides are without one (the template's values otherwise);
#: the key light's azimuth is the camera's plus :data:`KEY_LIGHT_OFFSET`.
SCENE_DEFAULTS: dict[str, Any] = {
    "width": 512,
    "height_px": 512,
    "fov": 35.0,
    "camera_azimuth": 30.0,
    "camera_elevation": 25.0,
    "light_elevation": 35.0,
    "light_intensity": 1.0,
    "ambient": 0.05,
    "up": (0.0, 0.0, 1.0),
    "ground": True,
    "base_color": (0.8, 0.8, 0.8),
    "specular": 0.0,
    "shininess": 32.0,
}

_RELIEF = "Relief"
_CAMERA = "Camera and lights (not with --scene)"
_MATERIAL = "Material (not with --scene)"
_RENDERING = "Rendering"
_DISPLACEMENT = "Displacement path"
_METRICS = "Metrics"


def _default(name: str) -> str:
    """A scene-decided field's default as ``--help`` shows it."""
    value = SCENE_DEFAULTS[name]
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return f"{value:g}"


def _worded(message: str, *, whole: bool = False, **rule: Any) -> Rule:
    """A number's Rule whose refusal keeps the wording compare has always used (``message``, with ``{value}``).

    The bounds are declared once, in the Rule (``--help`` and the docs show them); the
    check applies those same bounds with these words.
    """

    def check(value: Any) -> float | int:
        try:
            number = math.nan if isinstance(value, bool) else float(value)
        except (TypeError, ValueError):
            number = math.nan
        lo, hi = made.lo, made.hi
        ok = math.isfinite(number) and (not whole or number == int(number))
        ok = ok and (lo is None or number > lo or (number == lo and not made.lo_open))
        ok = ok and (hi is None or number < hi or (number == hi and not made.hi_open))
        if not ok:
            raise InputError(message.format(value=f"{value:g}" if isinstance(value, float) else repr(value)))
        return int(number) if whole else number

    made = Rule(check=check, **rule)
    return made


def _pixels(name: str) -> Rule:
    return _worded(
        f"{name} must be a whole number of pixels in {MIN_IMAGE_PX}..32768, got {{value}}",
        whole=True,
        help=f"Render {'width' if name == 'width' else 'height'} (from {MIN_IMAGE_PX}, not render's 1, so "
        "that the image metrics' 7 x 7 SSIM window fits)",
        unit="px",
        lo=MIN_IMAGE_PX,
        hi=32768,
        default_help=_default(name),
        panel=_CAMERA,
    )


@dataclass(frozen=True, kw_only=True)
class CompareSettings:
    """Every parameter of one comparison (recorded in ``metrics.json``).

    Each field's rule (range, choices, unit, help) is declared on it and read by the
    library, ``relief compare``, batch jobs and the docs. Fields that are None by
    default are filled in from the inputs (:meth:`for_inputs`) or, with a scene
    template, from the template (:data:`SCENE_OWNED`); the settings a result records
    have them all.

    Parameters
    ----------
    amplitude : float, optional
        Displacement scale, mesh units per unit of height above ``midlevel``
        (the CLI's ``--scale``); the bump path uses it as ``bump_scale``. None:
        :data:`DEFAULT_AMPLITUDE` (displacement's default scale) with a height
        map; without one (a normal map against a given HIGH mesh) it has no effect
        and stays None.
    midlevel : float
        Height value of the undisplaced surface.
    width, height_px : int, optional
        Render size, pixels (at least :data:`MIN_IMAGE_PX`).
    fov : float, optional
        Vertical field of view, degrees.
    camera_azimuth, camera_elevation : float, optional
        Direction from the object towards the camera, degrees.
    margin : float
        Framing margin (>= 1) around the displaced mesh's bounding sphere.
    light_azimuth, light_elevation : float, optional
        Direction towards the key light (a directional light), degrees. The
        azimuth defaults to the camera's plus ``KEY_LIGHT_OFFSET`` (45 degrees):
        the light falls on the side the camera sees, from far enough aside that
        the relief shades.
    light_intensity : float, optional
    ambient : float, optional
        Ambient term, a fraction of the albedo.
    up : str or 3 floats, optional
        World up: the axis of the angles and the ground plane's normal (``"z"``,
        ``"-y"``, ``"0,0,1"`` or three numbers; kept as a unit tuple).
    ground : bool, optional
        Add a ground plane under both meshes (0.5% of the diagonal below the lowest
        point along ``up``) to receive the cast shadows.
    base_color : 3 floats, optional
        Linear albedo of the object.
    specular, shininess : float, optional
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
        Subdivision before displacement. 'midpoint' (default, where displacement's
        is 'loop') keeps LOW's facets, so that at zero amplitude both paths see the
        same surface.
    level : int, optional
        Uniform subdivision level; mutually exclusive with ``max_edge``.
    max_edge : 'auto', float, str or None
        Adaptive subdivision edge bound ('auto' = one texel of the height map, the
        default without ``level``; a length or ``'N%'`` of the diagonal).
    normal_map_y : {'opengl', 'directx'}, optional
        Green-channel convention of a given normal map (``relief bake --y``). None:
        the map file's ``reliefkit:y`` tag, else 'opengl'.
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
        where averted bump normals receive the light they should not (error 5 of
        docs/metrics.md as first stated). 'displaced': the displaced mesh, unseen,
        casts the bump path's shadows (a shadow proxy). ``compare`` also reports the
        leaked and missed light under every policy (``metrics['bump_shadows']``).
    """

    amplitude: Annotated[
        float | str | None,
        dataclasses.replace(
            _DISPLACE["scale"],
            flag="--scale",
            panel=_RELIEF,
            help="Relief amplitude: displacement per unit of height above the midlevel, and the bump path's bump scale",
            default_help=f"{DEFAULT_AMPLITUDE:g} with a height map, as relief displace's --scale",
        ),
    ] = None
    midlevel: Annotated[float, dataclasses.replace(_DISPLACE["midlevel"], panel=_RELIEF, default_help=None)] = (
        _HEIGHT_DEFAULTS.midlevel
    )
    width: Annotated[int | None, _pixels("width")] = None
    height_px: Annotated[int | None, _pixels("height_px")] = None
    fov: Annotated[
        float | None,
        _worded(
            "fov is the vertical field of view in degrees, in (0, 180); got {value}",
            help="Vertical field of view",
            unit="degrees",
            lo=0,
            hi=180,
            lo_open=True,
            hi_open=True,
            default_help=_default("fov"),
            panel=_CAMERA,
        ),
    ] = None
    camera_azimuth: Annotated[
        float | None,
        Rule(
            help="Camera azimuth about up, counter-clockwise from +X",
            unit="degrees",
            flag="--camera",
            default_help=_default("camera_azimuth"),
            panel=_CAMERA,
        ),
    ] = None
    camera_elevation: Annotated[
        float | None,
        Rule(
            help="Camera elevation above the plane orthogonal to up",
            unit="degrees",
            lo=-90,
            hi=90,
            flag="--camera",
            default_help=_default("camera_elevation"),
            panel=_CAMERA,
        ),
    ] = None
    margin: Annotated[
        float,
        Rule(
            help="Framing margin: the meshes' bounding sphere times this fits the image (1 = touching its border)",
            lo=1,
            panel=_RENDERING,
        ),
    ] = 1.1
    light_azimuth: Annotated[
        float | None,
        Rule(
            help="Key light azimuth about up",
            unit="degrees",
            flag="--light",
            default_help=f"the camera's + {KEY_LIGHT_OFFSET:g}",
            panel=_CAMERA,
        ),
    ] = None
    light_elevation: Annotated[
        float | None,
        Rule(
            help="Key light elevation above the plane orthogonal to up",
            unit="degrees",
            lo=-90,
            hi=90,
            flag="--light",
            default_help=_default("light_elevation"),
            panel=_CAMERA,
        ),
    ] = None
    light_intensity: Annotated[
        float | None, Rule(help="Key light intensity", lo=0, default_help=_default("light_intensity"), panel=_CAMERA)
    ] = None
    ambient: Annotated[
        float | None,
        Rule(help="Ambient term, a fraction of the albedo", lo=0, default_help=_default("ambient"), panel=_CAMERA),
    ] = None
    up: Annotated[
        Sequence[float] | str | None,
        Rule(
            help="World up: the axis of the angles and the ground plane's normal",
            kind="direction",
            default_help=f"z ({_default('up')})",
            panel=_CAMERA,
        ),
    ] = None
    ground: Annotated[
        bool | None,
        Rule(
            help="Ground plane under both meshes that receives the cast shadows",
            default_help=_default("ground"),
            panel=_CAMERA,
        ),
    ] = None
    base_color: Annotated[
        Sequence[float] | str | None,
        Rule(
            help="Linear albedo r,g,b of the object",
            kind="numbers",
            count=3,
            default_help=_default("base_color"),
            panel=_MATERIAL,
        ),
    ] = None
    specular: Annotated[
        float | None,
        Rule(
            help="Blinn-Phong specular weight of the object's material",
            lo=0,
            default_help=_default("specular"),
            panel=_MATERIAL,
        ),
    ] = None
    shininess: Annotated[
        float | None,
        Rule(
            help="Blinn-Phong exponent of the object's material",
            lo=0,
            lo_open=True,
            default_help=_default("shininess"),
            panel=_MATERIAL,
        ),
    ] = None
    supersample: Annotated[
        int,
        _worded(
            "supersample must be a whole number in 1..64 (samples per pixel side), got {value}",
            whole=True,
            help="Samples per pixel side (as relief render's)",
            lo=1,
            hi=64,
            panel=_RENDERING,
        ),
    ] = 1
    terminator_fix: Annotated[
        bool,
        Rule(
            help="Also render the bump path with Chiang, Li & Burley's shadow-terminator term; the metrics use that "
            "image",
            panel=_RENDERING,
        ),
    ] = False
    key_light: Annotated[
        int,
        _worded(
            "key_light must be a light index, a whole number >= 0, got {value}",
            whole=True,
            lo=0,
            help="Index of the key light among --scene's lights: the shadow and N.L metrics' top-level values (every "
            "light also gets per_light values); 0 without --scene",
            panel=_METRICS,
        ),
    ] = 0
    terminator_band: Annotated[
        int,
        _worded(
            "terminator_band must be a whole number of pixels in 0..64, got {value}",
            whole=True,
            lo=0,
            hi=64,
            help="Half-width of the band around the coarse terminator where the terminator jump is measured",
            unit="px",
            panel=_METRICS,
        ),
    ] = 3
    grazing_angle: Annotated[
        float,
        Rule(
            help="View angle from the coarse normal from which pixels count as grazing",
            unit="degrees",
            lo=0,
            hi=90,
            lo_open=True,
            hi_open=True,
            panel=_METRICS,
        ),
    ] = 60.0
    angle_bins: Annotated[
        int,
        _worded(
            "angle_bins must be a whole number in 1..90, got {value}",
            whole=True,
            lo=1,
            hi=90,
            help="Bins of the error-by-view-angle curve over 0..90 degrees",
            panel=_METRICS,
        ),
    ] = 9
    scheme: Annotated[
        str,
        dataclasses.replace(
            _DISPLACE["scheme"],
            panel=_DISPLACEMENT,
            help="Subdivision before displacement: midpoint (relief displace's default is loop) keeps LOW's facets, so "
            "that at zero amplitude both paths see the same surface",
        ),
    ] = "midpoint"
    disp_normals: Annotated[
        str,
        Rule(
            help="Displacement path shading: relief (its normals carried over LOW's smooth normals, so that the "
            "refined facets are not counted as error) or geometric (the displaced mesh's own)",
            choices=DISP_NORMALS,
            panel=_DISPLACEMENT,
        ),
    ] = "relief"
    bump_shadows: Annotated[
        str,
        Rule(
            help="What the bump path's shadow rays meet: coarse (LOW), none (no shadows on the object, as a rasteriser) "
            "or displaced (the displaced mesh as an unseen shadow proxy); the leak under each is reported too",
            choices=BUMP_SHADOWS,
            panel=_RENDERING,
        ),
    ] = "coarse"
    normal_map_y: Annotated[
        str | None,
        Rule(
            help="Green channel of --normal-map",
            choices=NORMAL_MAP_Y,
            panel=_RELIEF,
            default_help="the map's reliefkit:y tag from relief bake, else opengl",
        ),
    ] = None
    level: Annotated[
        int | None, dataclasses.replace(_DISPLACE["level"], panel=_DISPLACEMENT, default_help="adaptive, --max-edge")
    ] = None
    max_edge: Annotated[
        float | str | None,
        dataclasses.replace(
            _DISPLACE["max_edge"],
            panel=_DISPLACEMENT,
            default_help="auto (one texel of the height map) without --level",
        ),
    ] = None

    def __post_init__(self) -> None:
        # every range is checked here, when the settings are made, so that a bad option fails before
        # anything is loaded or rendered (the metrics and the renderer check them again, too late for that)
        check_settings(self)
        if self.level is not None and self.max_edge is not None:
            raise InputError("give either level (uniform) or max_edge (adaptive), not both")

    @property
    def view_angle(self) -> float | None:
        """Camera zenith angle, degrees (90 - camera_elevation); None before it is filled in."""
        return None if self.camera_elevation is None else 90.0 - self.camera_elevation

    def scene_options(self) -> list[str]:
        """The fields given here that a scene template decides (:data:`SCENE_OWNED`), in declaration order."""
        return [name for name in SCENE_OWNED if getattr(self, name) is not None]

    def for_inputs(self, *, height: bool, scene: bool = False) -> "CompareSettings":
        """These settings with the defaults that depend on the inputs filled in.

        Parameters
        ----------
        height : bool
            Whether a height map is given: then ``amplitude`` defaults to
            :data:`DEFAULT_AMPLITUDE` (without one it has no effect and stays None).
        scene : bool
            Whether a scene template decides the camera, lights and material
            (``reliefkit.compare._scenes.settings_from_scene`` fills those in);
            without one, :data:`SCENE_DEFAULTS` and the key light at the camera's
            azimuth + :data:`KEY_LIGHT_OFFSET`.

        Returns
        -------
        CompareSettings
        """
        fill: dict[str, Any] = {}
        if height and self.amplitude is None:
            fill["amplitude"] = DEFAULT_AMPLITUDE
        if self.level is None and self.max_edge is None:
            fill["max_edge"] = "auto"
        if not scene:
            fill.update({k: v for k, v in SCENE_DEFAULTS.items() if getattr(self, k) is None})
            if self.light_azimuth is None:
                camera = self.camera_azimuth if self.camera_azimuth is not None else SCENE_DEFAULTS["camera_azimuth"]
                fill["light_azimuth"] = camera + KEY_LIGHT_OFFSET
        return dataclasses.replace(self, **fill) if fill else self

    def with_point(self, point: Mapping[str, float]) -> "CompareSettings":
        """These settings with the swept values of one sweep point applied."""
        changes = {}
        for name, value in point.items():
            if name == "view_angle":
                changes["camera_elevation"] = 90.0 - float(value)
            elif name in SWEEP_PARAMETERS:
                changes[name] = float(value)
            else:
                raise InputError(f"cannot sweep {name!r}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Every field (tuples as lists) and the derived ``view_angle``: ``params['settings']`` of metrics.json."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for name in ("up", "base_color"):
            d[name] = None if d[name] is None else list(d[name])
        d["view_angle"] = self.view_angle
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "CompareSettings":
        """Settings from :meth:`to_dict`'s form (a record's ``params['settings']``); ``view_angle`` is derived.

        Raises
        ------
        InputError
            A key that is no field, naming the fields.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        given = {k: v for k, v in d.items() if k != "view_angle"}
        unknown = sorted(set(given) - known)
        if unknown:
            raise InputError(f"unknown compare options {unknown}: use {', '.join(sorted(known))}")
        return cls(**given)


def _flag(spec) -> str:
    """The option that sets a field, as a message names it (``--ground/--no-ground`` for a switch)."""
    switch = spec.type is bool or bool in typing.get_args(spec.type)
    return f"{spec.flag}/--no-{spec.flag[2:]}" if switch else spec.flag


#: Settings a scene template decides, with the CLI option that would set them: given together with a
#: template they would be ignored, so they are refused (``settings_from_scene`` records the template's).
SCENE_OWNED: dict[str, str] = {
    spec.name: _flag(spec)
    for spec in field_specs(CompareSettings)
    if spec.name in SCENE_DEFAULTS or spec.name == "light_azimuth"
}
