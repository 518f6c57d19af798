"""Library entry points: :func:`evaluate` (two renders in), :func:`compare` and :func:`compare_sweep`.

``compare`` renders the bump path and the displacement path of the same input
with the same camera, lights and material (``reliefkit.compare._scenes``) and
runs every registered metric (docs/metrics.md) on the pair.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._progress import ProgressCallback, report
from .._units import parse_signed_length
from ..errors import InputError
from ..mesh import Mesh, double_areas, load_mesh, signed_uv_areas
from ..textures import Texture, as_texture, check_normal_map, load_normal_map, load_texture
from ._context import MetricContext
from ._registry import evaluate_metrics, get_metric
from ._scenes import Surfaces, build_scenes, settings_from_scene
from ._settings import BUMP_SHADOWS, SCENE_OWNED, CompareSettings
from ._sweep import SweepAxis, check_swept_settings, check_sweep_size, point_label, sweep_points

__all__ = ["ComparisonResult", "evaluate", "compare", "compare_sweep", "check_sources", "json_safe", "texel_length"]


def json_safe(value: Any) -> Any:
    """``value`` with NaN and infinities as None and numpy scalars/arrays as Python types."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


@dataclass(frozen=True, kw_only=True, eq=False)
class ComparisonResult:
    """The metrics of one bump-vs-displacement comparison.

    Attributes
    ----------
    metrics : dict
        ``{metric name: {key: value}}`` (docs/metrics.md).
    params : dict
        Every parameter that produced it (settings, swept values, camera, lights, inputs).
    context : MetricContext
        The two renders and the error masks (for pictures; not serialised).
    timings : dict
        Seconds per phase: ``{"surfaces": s, "render": s, "metrics": s}`` (only
        ``metrics`` from :func:`evaluate`).
    settings : CompareSettings or None
        The settings of this comparison, its defaults (or the scene template's
        values) and its sweep point's values filled in; None from :func:`evaluate`,
        which has none.
    """

    metrics: dict
    params: dict = field(default_factory=dict)
    context: MetricContext | None = field(default=None, repr=False)
    timings: dict = field(default_factory=dict)
    settings: CompareSettings | None = None

    @property
    def seconds(self) -> dict:
        """``timings`` (the name of earlier versions)."""
        return self.timings

    @property
    def bump(self):
        """The bump path's RenderResult."""
        return self.context.bump

    @property
    def disp(self):
        """The displacement path's RenderResult."""
        return self.context.disp

    def summary(self) -> dict:
        """The record of metrics.json: ``params``, ``metrics``, ``timings`` (JSON-serialisable, NaN and inf as None)."""
        return json_safe({"params": self.params, "metrics": self.metrics, "timings": self.timings})

    def to_dict(self) -> dict:
        """:meth:`summary`, the record ``metrics.json`` holds for this comparison."""
        return self.summary()


def evaluate(
    bump,
    disp,
    *,
    bump_image: np.ndarray | None = None,
    height: "Texture | np.ndarray | None" = None,
    scale: float = 1.0,
    midlevel: float = 0.5,
    texture_shape: tuple[int, int] | None = None,
    light: int = 0,
    grazing_angle: float = 60.0,
    angle_bins: int = 9,
    terminator_band: int = 3,
    metrics: list[str] | None = None,
) -> ComparisonResult:
    """Run the metrics on two renders of the same scene.

    Parameters
    ----------
    bump, disp : RenderResult
        Bump path and displacement path (same camera and lights).
    bump_image : ndarray of shape (H, W, 3), optional
        Replaces ``bump.image`` (e.g. the terminator-fixed image).
    height : Texture or ndarray, optional
        Height map, for the parallax prediction; ``scale``, ``midlevel`` as in displacement.
    texture_shape : tuple of int, optional
        (rows, columns) of the texture the uv shift is counted in (default: the height map's).
    light : int
        Key light index.
    grazing_angle, angle_bins, terminator_band :
        See :class:`MetricContext`.
    metrics : list of str, optional
        Names of registered metrics (default: all).

    Returns
    -------
    ComparisonResult

    Raises
    ------
    InputError
        Different image sizes or a bad light index.
    """
    h = _one_channel(None if height is None else as_texture(height))
    ctx = MetricContext(
        bump=bump,
        disp=disp,
        bump_image=bump_image,
        height=None if h is None else h.data,
        scale=scale,
        midlevel=midlevel,
        texture_shape=texture_shape,
        light=light,
        grazing_angle=grazing_angle,
        angle_bins=angle_bins,
        terminator_band=terminator_band,
    )
    t0 = time.perf_counter()
    values = evaluate_metrics(ctx, metrics)
    return ComparisonResult(metrics=values, context=ctx, timings={"metrics": time.perf_counter() - t0})


def _one_channel(height: Texture | None) -> Texture | None:
    """A height map as one channel: the luminance of an RGB map, as displacement and bump shading read it."""
    return height.luminance() if height is not None and height.channels > 1 else height


def _texture(value, what: str) -> Texture | None:
    if value is None:
        return None
    if isinstance(value, (str, os.PathLike)):
        if not os.path.isfile(value):
            raise InputError(f"{what} {os.fspath(value)!r} does not exist: check the path")
        return load_texture(value)
    return as_texture(value)


def _normal_map(value) -> tuple[Texture | None, str | None]:
    """A normal map and the green convention its file's tags give (None for an array): one reader for all stages."""
    if value is None:
        return None, None
    if isinstance(value, (str, os.PathLike)):
        if not os.path.isfile(value):
            raise InputError(f"normal map {os.fspath(value)!r} does not exist: check the path")
        # refuses what render refuses: a grey image, a map tagged as another kind (bake's bump.png) or object space
        return load_normal_map(value)
    return check_normal_map(as_texture(value), "normal map"), None


def _mesh(value, what: str) -> Mesh:
    if isinstance(value, Mesh):
        return value
    if isinstance(value, (str, os.PathLike)):
        if not os.path.isfile(value):
            raise InputError(f"{what} {os.fspath(value)!r} does not exist: check the path")
        return load_mesh(value)
    raise InputError(f"{what} must be a Mesh or a mesh file path, got {type(value).__name__}")


def texel_length(mesh: Mesh, shape: tuple[int, int]) -> float:
    """Mean length of one texel of an (rows, cols) texture on the surface of ``mesh``, mesh units."""
    area3 = double_areas(mesh.vertices, mesh.faces).sum() / 2.0
    area_uv = np.abs(signed_uv_areas(mesh.corner_uvs())).sum()
    if area_uv <= 0:
        raise InputError("the mesh's UVs have zero area: unwrap it (`relief unwrap`)")
    return float(math.sqrt(area3 / (area_uv * shape[0] * shape[1])))


# how the command line spells each input, for check_sources' messages (batch passes its job-file keys)
_CLI_SPELLING = {"height": "--height MAP", "normal_map": "--normal-map MAP", "high": "--disp-from HIGH"}


def check_sources(height, normal_map, high, *, spelling: dict[str, str] = _CLI_SPELLING) -> None:
    """Refuse inputs that leave a path without a surface: the bump path needs a height or a normal map,
    the displacement path a height map or a displaced mesh (HIGH). Only presence is checked (None or not).

    ``spelling`` names each input in the message as the caller's user writes it.
    """
    if height is None and normal_map is None:
        raise InputError(
            f"the bump path needs a height map ({spelling['height']}) or a normal map ({spelling['normal_map']})"
        )
    if high is None and height is None:
        raise InputError(
            f"the displacement path needs a height map ({spelling['height']}) or a displaced mesh ({spelling['high']})"
        )


class _SurfaceSource:
    """Makes the two surfaces for any amplitude, displacing LOW only once."""

    def __init__(self, low, height, normal_map, high, settings: CompareSettings) -> None:
        self.low = _mesh(low, "LOW mesh")
        self.height = _one_channel(_texture(height, "height map"))
        self.normal_map, tagged = _normal_map(normal_map)
        #: the normal map's green convention: the settings' if given, else its file's tag, else OpenGL's
        self.normal_map_y = None if self.normal_map is None else settings.normal_map_y or tagged or "opengl"
        self.high = None if high is None else _mesh(high, "displaced (HIGH) mesh")
        check_sources(self.height, self.normal_map, self.high)
        if self.low.uvs is None:
            # Mesh.require_uvs also offers solid textures, which compare has no option for
            raise InputError(
                "the LOW mesh has no UV coordinates, which the bump path's height or normal map "
                "needs: unwrap it first (`relief unwrap LOW -o LOW_uv.obj`) and compare LOW_uv.obj"
            )
        self._displaced = None
        self._last: tuple[float, Surfaces] | None = None
        self.settings = settings

    @property
    def amplitude_fixed(self) -> bool:
        """True when the amplitude cannot change the surfaces (normal map and HIGH mesh given)."""
        return self.high is not None and self.normal_map is not None

    @property
    def amplitude_used(self) -> bool:
        """False when no height map is given: the amplitude then changes neither path nor any metric."""
        return self.height is not None

    def texture_shape(self) -> tuple[int, int]:
        tex = self.height if self.height is not None else self.normal_map
        return (tex.height, tex.width)

    def surfaces(self, amplitude: float) -> Surfaces:
        """The two paths' meshes at ``amplitude``; the same objects again for the same amplitude (so that a
        render's :class:`~reliefkit.render.GeometryCache` recognises them)."""
        if self._last is not None and self._last[0] == amplitude:
            return self._last[1]
        surfaces = self._surfaces(amplitude)
        self._last = (amplitude, surfaces)
        return surfaces

    def _surfaces(self, amplitude: float) -> Surfaces:
        if self.high is not None:
            disp = self.high
        else:
            if self._displaced is None:
                from ..displace import DisplaceSettings, displace

                s = self.settings
                max_edge = "auto" if s.level is None and s.max_edge is None else s.max_edge  # as for_inputs fills
                # displace once at unit scale: the offsets are linear in the scale
                self._displaced = displace(
                    self.low,
                    height=self.height,
                    settings=DisplaceSettings(
                        scale=1.0, midlevel=s.midlevel, scheme=s.scheme, level=s.level, max_edge=max_edge
                    ),
                )
            res = self._displaced
            disp = res.mesh.replace(vertices=res.base.vertices + amplitude * res.offsets, corner_normals=None)
            if self.settings.disp_normals == "relief":
                relief = res.relief_normals(disp.vertices)
                disp = disp.replace(corner_normals=relief[disp.faces])
                return Surfaces(
                    low=self.low, disp=disp, height=self.height, normal_map=self.normal_map, disp_normals="mesh"
                )
        return Surfaces(low=self.low, disp=disp, height=self.height, normal_map=self.normal_map)


def _run_point(
    source: _SurfaceSource, settings: CompareSettings, point: dict, *, scene, metrics, cache=None
) -> ComparisonResult:
    from ..render import GeometryCache
    from ..render import render as render_scene

    # the points of a sweep that share an amplitude share their meshes: their ray-casting index is built once
    cache = GeometryCache() if cache is None else cache

    def render(scene_, **kw):
        return render_scene(scene_, cache=cache, **kw)

    s = settings.with_point(point)
    t0 = time.perf_counter()
    surfaces = source.surfaces(s.amplitude)
    t1 = time.perf_counter()
    # with a template, ``settings`` already hold its camera and key-light angles (settings_from_scene),
    # so a swept angle changes only itself
    camera_swept = any(k in point for k in ("view_angle", "camera_azimuth"))
    light_swept = any(k in point for k in ("light_elevation", "light_azimuth"))
    framing = dict(scene=scene, keep_camera=not camera_swept, keep_lights=not light_swept)
    bump_scene, disp_scene = build_scenes(surfaces, s, **framing)
    rb = render(bump_scene, supersample=s.supersample, refine_outlines=True)
    rd = render(disp_scene, supersample=s.supersample, refine_outlines=True)
    if not (rb.object_id >= 0).any() and not (rd.object_id >= 0).any():
        raise InputError(
            f"the camera (eye {tuple(round(c, 3) for c in bump_scene.camera.eye)}, target "
            f"{tuple(round(c, 3) for c in bump_scene.camera.target)}) sees neither mesh: aim it at the "
            "object, widen its fov, or leave the camera out of the scene file to frame the mesh"
        )
    fixed = None
    if s.terminator_fix:
        # the renderer's own fix (G per light and per sample) in one more render; rb stays the plain
        # bump path that the fix is measured against
        fixed_scene, _ = build_scenes(surfaces, s, terminator_fix=True, **framing)
        fixed = render(fixed_scene, supersample=s.supersample).image
    t2 = time.perf_counter()
    # no amplitude without a height map: it then has no effect (and scales no height)
    scale = 0.0 if s.amplitude is None else s.amplitude
    common = dict(
        height=surfaces.height,
        scale=scale,
        midlevel=s.midlevel,
        texture_shape=source.texture_shape(),
        light=s.key_light,
        grazing_angle=s.grazing_angle,
        angle_bins=s.angle_bins,
        terminator_band=s.terminator_band,
    )
    result = evaluate(rb, rd, bump_image=fixed, metrics=metrics, **common)
    if not point and "averted" in result.metrics:
        # one comparison (not a sweep): the light leaked and missed under each shadow policy of the bump path,
        # each a bump render more
        by_policy = {}
        for policy in BUMP_SHADOWS:
            other = (
                rb
                if policy == s.bump_shadows
                else render(build_scenes(surfaces, s, bump_shadows=policy, **framing)[0], supersample=s.supersample)
            )
            averted = evaluate(other, rd, metrics=["averted"], **common).metrics["averted"]
            by_policy[policy] = {k: averted[k] for k in ("leaked_energy", "missed_energy", "coarse_lit_pixels")}
        result.metrics["bump_shadows"] = {"used": s.bump_shadows, **by_policy}
    params = {
        "settings": s.to_dict(),  # amplitude None without a height map: it had no effect, so none is claimed
        "sweep": dict(point),
        "camera": bump_scene.camera.to_dict(),
        "lights": [light.to_dict() for light in bump_scene.lights],
        "ground": None
        if bump_scene.ground is None
        else {
            "height": bump_scene.ground.height,
            "size": bump_scene.ground.size,
            "normal": list(bump_scene.ground.normal),
        },
        "bump_path": {"shading": bump_scene.objects[0].material.shading, "faces": surfaces.low.n_faces},
        "bbox_diagonal": float(surfaces.low.diagonal()),  # mesh units: amplitudes as a share of the object's size
        "disp_path": {
            "shading": "geometric",
            "faces": surfaces.disp.n_faces,
            "source": "given mesh" if source.high is not None else "displaced LOW",
        },
        "texture_shape": list(source.texture_shape()),
    }
    timings = {"surfaces": t1 - t0, "render": t2 - t1, **result.timings}
    return dataclasses.replace(result, params=params, timings=timings, settings=s)


def _refuse_scene_options(settings: CompareSettings, scene_path) -> None:
    """Refuse settings a scene template decides (:data:`SCENE_OWNED`): with it they would be ignored."""
    # a Scene built in code has +Z unless its maker set up: there the caller's up (or the ground's normal) decides
    given = [name for name in settings.scene_options() if name != "up" or scene_path is not None]
    clash = sorted({SCENE_OWNED[name] for name in given})
    if clash:
        raise InputError(
            f"{', '.join(clash)} cannot be combined with --scene, whose camera, lights, ambient, "
            "up, ground and material are used: change them in the scene file, or leave --scene out"
        )


def _template_settings(settings: CompareSettings, scene, scene_path, low: Mesh) -> CompareSettings:
    """The settings of a comparison with a scene template: the template's values where it decides them."""
    if scene_path is not None:
        up = scene.up  # load_scene read and checked the file's up
    elif settings.up is None and scene.ground is not None:
        up = tuple(scene.ground.normal)
    else:
        up = settings.up
    return settings_from_scene(settings, scene, low, up=up)


def compare_sweep(
    low,
    height=None,
    *,
    sweep: tuple[SweepAxis, ...] | list[SweepAxis] = (),
    normal_map=None,
    high=None,
    scene=None,
    settings: CompareSettings = CompareSettings(),
    metrics: list[str] | None = None,
    progress: ProgressCallback | None = None,
) -> list[ComparisonResult]:
    """:func:`compare` at every point of a sweep (one point without sweep axes).

    Parameters
    ----------
    sweep : sequence of SweepAxis
        Parameters to vary (:func:`reliefkit.compare.parse_sweep`); their grid is run.
    Other parameters : see :func:`compare`.

    Returns
    -------
    list of ComparisonResult
        One per sweep point, in grid order (last axis fastest).

    Raises
    ------
    InputError
        As :func:`compare`, and a sweep of more than
        :data:`~reliefkit.compare.MAX_RENDERS` renders (2 per point, 3 with
        ``terminator_fix``), before anything is loaded or rendered.
    """
    settings = CompareSettings() if settings is None else settings
    if not isinstance(settings, CompareSettings):
        raise InputError(
            f"settings must be a CompareSettings, got {type(settings).__name__}: "
            "CompareSettings(amplitude=..., ...) or CompareSettings.from_dict({...})"
        )
    check_sweep_size(sweep, terminator_fix=settings.terminator_fix)  # the renders counted before any is made
    check_swept_settings(sweep, settings.amplitude)
    points = sweep_points(list(sweep))
    for name in metrics or ():
        get_metric(name)  # an unknown name fails now, not after the first render
    scene_path = None
    if scene is not None and not hasattr(scene, "camera"):
        from ..render import load_scene

        scene_path, scene = scene, load_scene(scene)
    if scene is not None:
        _refuse_scene_options(settings, scene_path)  # before the meshes and maps are read
    source = _SurfaceSource(low, height, normal_map, high, settings)
    if source.amplitude_fixed and any(a.name == "amplitude" for a in sweep):
        raise InputError(
            "an amplitude sweep needs a height map: with a normal map and a given HIGH mesh "
            "the amplitude changes nothing"
        )
    if not source.amplitude_used and settings.amplitude is not None:
        raise InputError(
            "--scale (amplitude) has no effect here: the bump path is the normal map and the "
            "displacement path the given HIGH mesh; leave --scale out (or add --height MAP)"
        )
    if scene is not None:
        settings = _template_settings(settings, scene, scene_path, source.low)
    elif settings.key_light != 0:
        raise InputError(
            f"key_light {settings.key_light} is out of range: without a scene template the only "
            "light is the key light, index 0; give --scene with several [[lights]] or leave it out"
        )
    settings = dataclasses.replace(
        settings.for_inputs(height=source.amplitude_used, scene=scene is not None), normal_map_y=source.normal_map_y
    )
    if isinstance(settings.amplitude, str):  # "1%" of LOW's diagonal: in mesh units from here on
        settings = dataclasses.replace(
            settings, amplitude=parse_signed_length(settings.amplitude, source.low.diagonal(), name="amplitude")
        )
    source.settings = settings
    out = []
    from ..render import GeometryCache

    cache = GeometryCache()
    for i, point in enumerate(points):
        report(progress, i, len(points), point_label(point))
        out.append(_run_point(source, settings, point, scene=scene, metrics=metrics, cache=cache))
    report(progress, len(points), len(points), "done")
    return out


def compare(
    low,
    height=None,
    *,
    normal_map=None,
    high=None,
    scene=None,
    settings: CompareSettings = CompareSettings(),
    metrics: list[str] | None = None,
    progress: ProgressCallback | None = None,
) -> ComparisonResult:
    """Render the bump path and the displacement path of one input and measure bump mapping's errors.

    Parameters
    ----------
    low : Mesh or path
        Coarse mesh with UVs.
    height : Texture, ndarray or path, optional
        Height map: the bump path's ``height_map`` and, unless ``high`` is
        given, what LOW is displaced by (scale ``amplitude``, ``midlevel``).
    normal_map : Texture, ndarray or path, optional
        Tangent-space normal map: the bump path uses it instead of the height map.
        A file is read as every stage reads one (``reliefkit.textures.load_normal_map``:
        its ``reliefkit:y`` tag is the default ``normal_map_y``; a grey image or a map
        tagged as another kind, such as bake's ``bump.png``, is refused).
    high : Mesh or path, optional
        Already-displaced mesh for the displacement path.
    scene : Scene or path, optional
        Scene template (camera, lights, ground, background, ambient, material
        and, for a file, its ``up``); it needs at least one light. The settings
        it decides (:data:`~reliefkit.compare.SCENE_OWNED`: size, fov, camera and
        light angles, light intensity, ambient, up, ground, material) are refused
        when given with it, and ``params["settings"]`` records the template's
        values. A light sweep moves the template's key light (a point light on
        its sphere around LOW's centre), keeping its intensity and colour.
    settings : CompareSettings
        Every option (:class:`CompareSettings`, whose fields declare their
        ranges and defaults); the defaults that depend on the inputs are filled
        in (:meth:`CompareSettings.for_inputs`) and recorded in the result.
    metrics : list of str, optional
        Registered metric names (default: all).
    progress : callable, optional
        ``progress(done, total, label)``.

    Returns
    -------
    ComparisonResult

    Raises
    ------
    InputError
        Missing maps or files, a mesh without UVs, settings the template decides,
        an ``amplitude`` without a height map to apply it to, a camera that sees
        neither object.

    Examples
    --------
    >>> from reliefkit.compare import CompareSettings, compare  # doctest: +SKIP
    >>> res = compare("spot.obj", "brick.png", settings=CompareSettings(amplitude=0.04, up="y"))  # doctest: +SKIP
    >>> res.metrics["silhouette"]["pixels"], res.timings["render"]  # doctest: +SKIP
    """
    return compare_sweep(
        low,
        height,
        normal_map=normal_map,
        high=high,
        scene=scene,
        settings=settings,
        metrics=metrics,
        progress=progress,
    )[0]
