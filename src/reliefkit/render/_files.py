"""File-level entry points: ``render_files`` (``relief render``) and ``envmap_files`` (``relief envmap``)."""

from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path

from .._progress import ProgressCallback
from .._outputs import check_output_file, check_output_folder
from ..errors import InputError
from ..mesh import MESH_SUFFIXES, Mesh, load_mesh
from ..textures import Texture
from ._camera import frame_object
from ._envmap import CUBE_FACES, FACE_STEMS, CubeMap, EquirectMap, cube_face_cameras
from ._lights import DirectionalLight
from ._material import Material
from ._output import IMAGE_SUFFIXES, save_aovs, save_image
from ._render import render
from ._scene import GroundPlane, Scene, SceneObject, load_scene

__all__ = ["quick_scene", "render_files", "render_cube_map", "envmap_files"]


def quick_scene(
    mesh: "Mesh | str | os.PathLike",
    *,
    normal_map=None,
    height_map=None,
    bump_map=None,
    bump_scale: float = 1.0,
    normal_map_y: str = "opengl",
    base_color=(0.8, 0.8, 0.8),
    lights=((30.0, 45.0),),
    azimuth: float = 30.0,
    elevation: float = 20.0,
    width: int = 512,
    height: int = 512,
    fov: float = 40.0,
    up=(0.0, 0.0, 1.0),
    ground: bool = False,
    ambient: float = 0.05,
) -> Scene:
    """A one-object scene: framed camera, directional lights at (azimuth, elevation) degrees about ``up``.

    The shading mode follows the maps given: ``normal_map`` -> normal_map,
    ``height_map`` or ``bump_map`` -> bump, neither -> geometric.
    """
    source = None
    if isinstance(mesh, (str, os.PathLike)):
        source = str(mesh)
        mesh = load_mesh(mesh)
    if normal_map is not None and (height_map is not None or bump_map is not None):
        raise InputError("give either a normal map or a height/bump map, not both")
    shading = "normal_map" if normal_map is not None else (
        "bump" if height_map is not None or bump_map is not None else "geometric")
    material = Material(base_color=base_color, shading=shading, normal_map=normal_map, height_map=height_map,
                        bump_map=bump_map, bump_scale=bump_scale, normal_map_y=normal_map_y)
    camera = frame_object(mesh, azimuth=azimuth, elevation=elevation, fov=fov, width=width, height=height, up=up)
    lights = tuple(DirectionalLight.from_angles(az, el, up=up) for az, el in lights)
    return Scene(objects=(SceneObject(mesh=mesh, material=material, name="object", source=source),),
                 camera=camera, lights=lights, ground=GroundPlane(normal=up) if ground else None,
                 ambient=ambient)


def _check_out(out: Path) -> None:
    if out.suffix.lower() not in IMAGE_SUFFIXES:
        raise InputError(f"output {out} must end in one of {', '.join(IMAGE_SUFFIXES)}")


def _scene_inputs(scene: Scene, base: Path | None) -> list[Path]:
    """Every file the scene was read from (meshes, maps, layers), as given and relative to ``base``."""
    names = []
    for obj in scene.objects:
        names.append(obj.source)
        names.extend(obj.material.sources.values())
        for layer in obj.material.layers:
            names.extend(layer.sources.values())
    if scene.ground is not None:
        names.extend(scene.ground.material.sources.values())
    paths = []
    for name in names:
        if name is None:
            continue
        paths.append(Path(name))
        if base is not None:
            paths.append(base / name)
    return paths


def _env_filters(scene: Scene) -> dict:
    """Filter of each environment map in the scene: ``background``, ``ground`` and ``objects`` by name."""

    def of(env) -> str | None:
        return env.filter if isinstance(env, (EquirectMap, CubeMap)) else None

    found = {"background": of(scene.background),
             "ground": None if scene.ground is None else of(scene.ground.material.environment),
             "objects": {o.name: of(o.material.environment) for o in scene.objects
                         if of(o.material.environment) is not None} or None}
    return {k: v for k, v in found.items() if v is not None}


def render_files(
    scene_or_mesh: "Scene | str | os.PathLike",
    out: str | os.PathLike,
    *,
    aov_dir: str | os.PathLike | None = None,
    supersample: int = 1,
    exposure: float = 1.0,
    width: int | None = None,
    height: int | None = None,
    env_filter: str | None = None,
    progress: ProgressCallback | None = None,
    **quick,
) -> dict:
    """Render a scene file, a :class:`Scene` or a mesh (quick form) to an image file.

    Parameters
    ----------
    scene_or_mesh : Scene or path
        A ``.toml``/``.json`` scene, or a mesh file rendered with
        :func:`quick_scene` (``quick`` holds its options).
    out : path
        ``.png`` (display, sRGB) or ``.exr`` (linear); ``.tif``/``.npy`` too.
    aov_dir : path, optional
        Folder for every per-pixel buffer (see ``reliefkit.render._output``).
    supersample : int
        Samples per pixel side.
    exposure : float
        Radiance scale before display encoding.
    width, height : int, optional
        Override the scene camera's resolution.
    env_filter : {'mipmap', 'bilinear'}, optional
        Override the filter of every environment map in the scene
        (:meth:`Scene.with_env_filter`); default: each map's own.
    progress : callable, optional

    Returns
    -------
    dict
        Outputs, parameters and timings (JSON-serialisable).
    """
    t0 = time.perf_counter()
    out = Path(out)
    _check_out(out)
    if isinstance(scene_or_mesh, Scene):
        scene, kind = scene_or_mesh, "scene"
        if quick:
            raise InputError(f"options {sorted(quick)} apply to the quick form (a mesh file), not to a Scene")
    else:
        path = Path(scene_or_mesh)
        if path.suffix.lower() in (".toml", ".json"):
            if quick:
                raise InputError(f"options {sorted(quick)} apply to the quick form (a mesh file), not to a scene file")
            scene, kind = load_scene(path), "scene"
        elif path.suffix.lower() in MESH_SUFFIXES:
            if not path.is_file():
                raise InputError(f"mesh file not found: {path}")
            size = {"width": width or height or 512, "height": height or width or 512}
            scene, kind = quick_scene(path, **size, **quick), "mesh"
            width = height = None
        else:
            raise InputError(f"{path} is neither a scene (.toml, .json) nor a mesh ({', '.join(MESH_SUFFIXES)})")
    if env_filter is not None:
        scene = scene.with_env_filter(env_filter)
    base = None if isinstance(scene_or_mesh, Scene) else Path(scene_or_mesh).parent
    inputs = _scene_inputs(scene, base) + ([] if isinstance(scene_or_mesh, Scene) else [Path(scene_or_mesh)])
    check_output_file(out, *inputs)
    if aov_dir is not None:
        check_output_folder(aov_dir, *inputs)
    if width is not None or height is not None:
        cam = scene.camera
        scene = scene.replace(camera=replace(cam, width=width or cam.width, height=height or cam.height))
    result = render(scene, supersample=supersample, progress=progress)
    save_image(result.image, out, exposure=exposure)
    summary = {"output": str(out), "input": kind, "supersample": supersample, "exposure": exposure,
               "env_filters": _env_filters(scene),
               "camera": scene.camera.to_dict(), "lights": [light.to_dict() for light in scene.lights],
               "coverage": float(result.coverage.mean()), "render": result.info}
    if aov_dir is not None:
        summary["aovs"] = str(aov_dir)
        save_aovs(result, aov_dir, exposure=exposure)
    summary["seconds"] = round(time.perf_counter() - t0, 3)
    return summary


def render_cube_map(scene: Scene, position, *, size: int = 256, supersample: int = 1,
                    progress: ProgressCallback | None = None) -> CubeMap:
    """Render the six faces of :data:`CUBE_FACES` from ``position`` into a :class:`CubeMap`.

    The faces see everything but the scene's own camera; a face that sees
    nothing shows the background.
    """
    faces = []
    for i, cam in enumerate(cube_face_cameras(position, size=size)):
        def sub(done, total, label, i=i):
            if progress is not None:
                progress(i * total + done, 6 * total, f"face {CUBE_FACES[i][0]}")
        result = render(scene.replace(camera=cam), supersample=supersample, progress=sub, require_hit=False)
        faces.append(Texture(result.image))
    return CubeMap(faces=tuple(faces))


def envmap_files(
    scene_path: "Scene | str | os.PathLike",
    out_dir: str | os.PathLike,
    *,
    position=None,
    size: int = 256,
    supersample: int = 1,
    suffix: str = ".exr",
    hide: tuple[str, ...] = (),
    progress: ProgressCallback | None = None,
) -> dict:
    """Render a cube map of a scene from ``position`` (default: the objects' centre) into ``out_dir``.

    Files ``px, nx, py, ny, pz, nz`` + ``suffix`` (``.exr`` linear, ``.png``
    display-encoded; both load back with ``{type = "cube", path = DIR}``).
    ``hide`` names objects left out (usually the mirror object the map is for).
    """
    t0 = time.perf_counter()
    scene = scene_path if isinstance(scene_path, Scene) else load_scene(scene_path)
    if suffix not in (".exr", ".png"):
        raise InputError(f"cube faces are written as .exr or .png, not {suffix!r}")
    if int(size) != size or not 1 <= size <= 8192:
        raise InputError(f"cube face size must be 1..8192 pixels, got {size}")
    unknown = set(hide) - {o.name for o in scene.objects}
    if unknown:
        raise InputError(f"cannot hide {sorted(unknown)}: the scene's objects are {[o.name for o in scene.objects]}")
    kept = tuple(o for o in scene.objects if o.name not in hide)
    if not kept:
        raise InputError("hiding every object leaves nothing to render")
    bounds = scene.bounds()
    if position is None:
        position = tuple(bounds.mean(axis=0))
    view = scene.replace(objects=kept)
    if scene.ground is not None:
        # keep the floor where the full scene has it, whichever objects are hidden
        view = view.replace(ground=scene.ground.placed(bounds))
    cube = render_cube_map(view, position, size=size, supersample=supersample, progress=progress)
    out_dir = Path(out_dir)
    files = []
    for (name, _, _), face in zip(CUBE_FACES, cube.faces):
        files.append(str(save_image(face.data, out_dir / f"{FACE_STEMS[name]}{suffix}")))
    return {"output": str(out_dir), "files": files, "position": [float(x) for x in position], "size": size,
            "hidden": list(hide), "seconds": round(time.perf_counter() - t0, 3)}
