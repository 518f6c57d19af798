"""File-level entry points: ``render_files`` (``relief render``) and ``envmap_files`` (``relief envmap``)."""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from .._atomic import AtomicGroup, atomic_paths
from .._progress import ProgressCallback
from .._outputs import check_output_file, check_output_folder
from ..errors import InputError
from ..mesh import Mesh, load_mesh
from ..textures import Texture, load_normal_map
from ._camera import _vec3, frame_object
from ._envmap import CUBE_FACES, FACE_STEMS, CubeMap, EquirectMap, cube_face_cameras
from ._lights import DirectionalLight
from ._material import Material
from ._options import check_render_inputs
from ._output import aov_files, save_aovs, save_image
from ._render import render
from ._scene import GroundPlane, Scene, SceneObject, load_scene
from ._settings import SCENE_SUFFIXES, RenderSettings

__all__ = ["quick_scene", "render_files", "render_cube_map", "envmap_files", "sidecar_path"]

# the quick form's image size where the settings give none, pixels
_QUICK_SIZE = 512
# what a cube map takes of the render settings (the face size is its own)
_ENVMAP_SETTINGS = ("supersample", "env_filter")


def quick_scene(
    mesh: "Mesh | str | os.PathLike",
    *,
    normal_map: "Texture | str | os.PathLike | None" = None,
    height_map: "Texture | str | os.PathLike | None" = None,
    bump_map: "Texture | str | os.PathLike | None" = None,
    settings: RenderSettings | None = None,
) -> Scene:
    """A one-object scene: framed camera, directional lights at (azimuth, elevation) degrees about ``up``.

    Parameters
    ----------
    mesh : Mesh or path
    normal_map, height_map, bump_map : Texture, array or path, optional
        The shading mode follows the map given: ``normal_map`` -> normal_map,
        ``height_map`` or ``bump_map`` -> bump, none -> geometric. A normal map
        given as a path is read with :func:`reliefkit.textures.load_normal_map`
        (its ``reliefkit:y`` tag gives the convention unless
        ``settings.normal_map_y`` is set; a map tagged as another kind or as
        object space, or a grey image, is refused), as a scene file's.
    settings : RenderSettings, optional
        The quick form's fields (view, lights, up, ...), ``width`` (default 512)
        and ``height`` (default: the width).

    Raises
    ------
    InputError
        A bad map argument (:func:`check_render_inputs`, before the mesh is
        read), a missing or unreadable mesh or map.
    """
    settings = RenderSettings() if settings is None else settings
    check_render_inputs(normal_map=normal_map, height_map=height_map, bump_map=bump_map)
    source = None
    if isinstance(mesh, (str, os.PathLike)):
        source = str(mesh)
        mesh = load_mesh(mesh)
    shading = (
        "normal_map"
        if normal_map is not None
        else ("bump" if height_map is not None or bump_map is not None else "geometric")
    )
    normal_map_y, sources = settings.normal_map_y, {}
    if isinstance(normal_map, (str, os.PathLike)):
        # the one reader of normal maps (tags checked, grey images refused); the file is remembered so that
        # the summary's scene names it
        sources["normal_map"] = str(normal_map)
        normal_map, tagged = load_normal_map(normal_map)
        normal_map_y = normal_map_y or tagged
    material = Material(
        base_color=settings.base_color,
        shading=shading,
        normal_map=normal_map,
        height_map=height_map,
        bump_map=bump_map,
        bump_scale=settings.bump_scale,
        normal_map_y=normal_map_y,
        sources=sources,
    )
    # square unless both sides are given (the settings refuse a size of 0, so 'or' means "not given")
    width = settings.width or settings.height or _QUICK_SIZE
    height = settings.height or width
    up = settings.up
    camera = frame_object(
        mesh,
        azimuth=settings.azimuth,
        elevation=settings.elevation,
        fov=settings.fov,
        width=width,
        height=height,
        up=up,
    )
    lights = tuple(DirectionalLight.from_angles(az, el, up=up) for az, el in settings.lights)
    return Scene(
        objects=(SceneObject(mesh=mesh, material=material, name="object", source=source),),
        camera=camera,
        lights=lights,
        ground=GroundPlane(normal=up) if settings.ground else None,
        ambient=settings.ambient,
        up=up,
    )


def _check_writable(path: Path) -> None:
    """Refuse an output path whose folder cannot be made or written, before any work is done.

    The nearest existing ancestor must be a folder in which a file can be
    created: a probe file (deleted at once) is the one test that holds for
    root too, for whom ``os.access`` says yes even in ``/proc``.
    """
    ancestor = Path(path).absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"cannot write {path}: {ancestor} is a file, not a folder: choose another output path")
    try:
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as exc:
        raise InputError(
            f"cannot write {path}: {ancestor} is not writable ({exc.strerror}): choose another output folder"
        ) from None


def _norm(path: Path) -> Path:
    # absolute and without '..', so that 'a/../b.png' and 'b.png' compare equal; links are not followed
    return Path(os.path.abspath(path))


def _check_outputs(files: list[Path], inputs: list[Path], folders: list[Path] = ()) -> None:
    """Every output file: usable, writable, not an input, and not another output of the same run.

    ``folders`` are output folders of the run (the AOV folder): no output file
    may be one of them or lie on the way to one (``--aov out.png`` or
    ``--aov out.json`` would make the folder where a file goes), and no output
    file may sit where another one's folder must be made.
    """
    by_path = {_norm(f): f for f in files}
    for folder in folders:
        for place in (_norm(folder), *_norm(folder).parents):
            if place in by_path:
                raise InputError(
                    f"output folder {folder} and output file {by_path[place]} collide: put the "
                    "buffers (--aov) in a folder apart from the image and its .json summary"
                )
    for f in files:
        for place in _norm(f).parents:
            if place in by_path:
                raise InputError(
                    f"output {by_path[place]} would have to be the folder of output {f}: choose other output paths"
                )
    seen: dict[Path, Path] = {}
    for f in files:
        check_output_file(f, *inputs)
        _check_writable(f)
        key = f.absolute()
        if key in seen:
            raise InputError(f"outputs {seen[key]} and {f} are the same file: put the image and the buffers apart")
        seen[key] = f


def sidecar_path(out: str | os.PathLike) -> Path:
    """The JSON summary written beside a render: ``render.png`` -> ``render.json``."""
    return Path(out).with_suffix(".json")


def _write_summary(group: AtomicGroup, path: Path, summary: dict) -> None:
    group.write_text(path, json.dumps(summary, indent=2) + "\n")


def _scene_inputs(scene: Scene, base: Path | None) -> list[Path]:
    """Every file the scene was read from (meshes, maps, layers), where the scene resolved it.

    ``base`` is the folder the scene's paths are relative to (its file's
    folder; None: the working folder, as for the quick form's paths). Only
    that resolution: a name is never also looked up elsewhere, or the summary
    would list files that were not read and refuse outputs that are no input.
    """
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
        paths.append(Path(name) if base is None else base / name)
    return paths


def _env_filters(scene: Scene) -> dict:
    """Filter of each environment map in the scene: ``background``, ``ground`` and ``objects`` by name."""

    def of(env) -> str | None:
        return env.filter if isinstance(env, (EquirectMap, CubeMap)) else None

    found = {
        "background": of(scene.background),
        "ground": None if scene.ground is None else of(scene.ground.material.environment),
        "objects": {o.name: of(o.material.environment) for o in scene.objects if of(o.material.environment) is not None}
        or None,
    }
    return {k: v for k, v in found.items() if v is not None}


def render_files(
    scene_or_mesh: "Scene | str | os.PathLike",
    out: str | os.PathLike,
    *,
    normal_map: "Texture | str | os.PathLike | None" = None,
    height_map: "Texture | str | os.PathLike | None" = None,
    bump_map: "Texture | str | os.PathLike | None" = None,
    aov_dir: str | os.PathLike | None = None,
    settings: RenderSettings | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Render a scene file, a :class:`Scene` or a mesh (quick form) to an image file.

    Parameters
    ----------
    scene_or_mesh : Scene or path
        A ``.toml``/``.json`` scene, or a mesh file rendered with
        :func:`quick_scene`.
    out : path
        ``.png`` (display, sRGB) or ``.exr`` (linear); ``.tif``/``.npy`` too.
    normal_map, height_map, bump_map : Texture or path, optional
        Quick form: the shading map (see :func:`quick_scene`); refused with a scene.
    aov_dir : path, optional
        Folder for every per-pixel buffer (see ``reliefkit.render._output``).
    settings : RenderSettings, optional
        Every option (default ``RenderSettings()``). ``width``/``height``
        re-frame a scene's ``[camera.frame]`` camera (:meth:`Scene.with_size`),
        ``env_filter`` overrides every environment map's filter; with a scene,
        the quick form's fields must keep their defaults.
    progress : callable, optional

    Returns
    -------
    dict
        Outputs, parameters and timings (JSON-serialisable): camera, lights,
        exposure, environment filters, background, input files, ``settings``,
        ``render`` (the renderer's counts) and ``timings`` (seconds: ``load``,
        ``build``, ``render``, ``write``, ``total``). It is also written,
        atomically, as ``OUT.json`` beside the image (:func:`sidecar_path`:
        ``render.png`` -> ``render.json``).

    Raises
    ------
    InputError
        Before anything is rendered or written: a bad input, scene or option
        (one given with a scene that applies to the quick form included), or an
        output (the image, its JSON, any AOV file) that is an input or cannot be
        written.
    """
    t0 = time.perf_counter()
    out = Path(out)
    settings = RenderSettings() if settings is None else settings
    maps = dict(normal_map=normal_map, height_map=height_map, bump_map=bump_map)
    # cheap checks first: a bad one must not cost a scene load or a render
    check_render_inputs(scene_or_mesh, out, **maps, settings=settings)
    width, height = settings.width, settings.height
    if isinstance(scene_or_mesh, Scene):
        scene, kind = scene_or_mesh, "scene"
    else:
        path = Path(scene_or_mesh)
        if path.suffix.lower() in SCENE_SUFFIXES:
            scene, kind = load_scene(path), "scene"
        else:  # a mesh: check_render_inputs refused every other suffix
            if not path.is_file():
                raise InputError(f"mesh file not found: {path}")
            scene, kind = quick_scene(path, **maps, settings=settings), "mesh"
            width = height = None  # the quick scene is framed at the size already
    if settings.env_filter is not None:
        scene = scene.with_env_filter(settings.env_filter)
    # the folder the scene's relative paths were resolved against: a scene file's folder, the working
    # folder for the quick form (its maps are command-line paths) and for a Scene built in memory
    base = None if kind == "mesh" or scene.base_dir is None else Path(scene.base_dir)
    inputs = (
        _scene_inputs(scene, base)
        + _background_inputs(scene, base)
        + ([] if isinstance(scene_or_mesh, Scene) else [Path(scene_or_mesh)])
    )
    sidecar = sidecar_path(out)
    outputs = [out, sidecar]
    folders = []
    if aov_dir is not None:
        aov_dir = Path(aov_dir)
        # the folder against the image and the summary first: '--aov out.png' would fail after the render
        _check_outputs(outputs, inputs, [aov_dir])
        check_output_folder(aov_dir, *inputs)
        outputs += [aov_dir / name for name in aov_files(len(scene.lights))]
        folders.append(aov_dir)
    # every file this run writes, checked against every input before the render starts
    _check_outputs(outputs, inputs, folders)
    if width is not None or height is not None:
        # a framed camera is framed again at the new aspect (Scene.with_size), not cropped
        scene = scene.with_size(width, height)
    t_load = time.perf_counter() - t0
    result = render(scene, supersample=settings.supersample, progress=progress)
    exposure = settings.exposure
    summary = {
        "output": str(out),
        "input": kind,
        "inputs": _existing(inputs),
        "supersample": settings.supersample,
        "exposure": exposure,
        "env_filters": _env_filters(scene),
        "background": _describe_background(scene),
        "camera": scene.camera.to_dict(),
        "lights": [light.to_dict() for light in scene.lights],
        "coverage": float(result.coverage.mean()),
        "render": result.info,
        **_describe_scene(scene),
        "settings": settings.to_dict(),
    }
    # the image, its summary and the buffers are one set: all are renamed into place once all are
    # written, so an interrupted render leaves the previous render's files, never a mix
    t_write = time.perf_counter()
    with atomic_paths() as group:
        save_image(result.image, group.path(out), exposure=exposure)
        if aov_dir is not None:
            summary["aovs"] = str(aov_dir)
            save_aovs(result, aov_dir, exposure=exposure, group=group)
        summary["summary"] = str(sidecar)
        end = time.perf_counter()
        phases = {k: v for k, v in result.timings.items() if k != "total"}  # the renderer's part of the run
        summary["timings"] = {"load": t_load, **phases, "write": end - t_write, "total": end - t0}
        summary["seconds"] = round(end - t0, 3)
        _write_summary(group, sidecar, summary)
    return summary


def _describe_scene(scene: Scene) -> dict:
    """What the summary needs to reproduce the render besides camera and lights.

    ``scene``: the objects (mesh, normals, the material with every parameter:
    shading mode, resolved ``normal_map_y``, bump_scale, the normal/height/bump
    map roles, layers, transforms), ``up``, ``ambient`` and the ground, placed
    as the renderer places it (height and size filled in). ``Scene.to_dict``
    writes it, so that it loads back as a scene (paths relative to the scene's
    folder, ``scene_dir``). A material whose textures were given in memory has
    no file to name: its object is described without them, by its name, and
    ``scene_complete`` is false.
    """
    complete = True
    objects = []
    for o in scene.objects:
        try:
            objects.append(o.to_dict())
        except InputError:
            complete = False
            objects.append(
                {
                    "name": o.name,
                    "mesh": o.source,
                    "in_memory": True,
                    "shading": o.material.shading,
                    "normal_map_y": o.material.normal_map_y,
                    "bump_scale": o.material.bump_scale,
                }
            )
    ground = None
    if scene.ground is not None:
        placed = scene.ground.placed(scene.bounds())
        try:
            ground = placed.to_dict()
        except InputError:
            complete = False
            ground = {"normal": list(placed.normal), "height": placed.height, "size": placed.size, "in_memory": True}
    d = {"objects": objects, "up": [float(x) for x in scene.up], "ambient": scene.ambient, "ground": ground}
    return {"scene": d, "scene_dir": scene.base_dir or ".", "scene_complete": complete}


def _existing(paths: list[Path]) -> list[str]:
    """The input files that exist, once each (a file used twice, or a cube map's faces, is listed once)."""
    return sorted({str(p) for p in paths if p.is_file()})


def _describe_background(scene: Scene):
    """The background as the summary records it: a colour, or the map's dict (its file, filter, intensity)."""
    bg = scene.background
    if isinstance(bg, (EquirectMap, CubeMap)):
        return bg.to_dict() if bg.source is not None else {"type": type(bg).__name__, "filter": bg.filter}
    return list(bg)


def render_cube_map(
    scene: Scene, position, *, size: int = 256, supersample: int = 1, progress: ProgressCallback | None = None
) -> CubeMap:
    """Render the six faces of :data:`CUBE_FACES` from ``position`` into a :class:`CubeMap`.

    The faces see everything but the scene's own camera; a face that sees
    nothing shows the background.
    """
    faces = []
    for i, cam in enumerate(cube_face_cameras(position, size=size)):

        def sub(done, total, label, i=i):
            if progress is not None:
                progress(i * total + done, 6 * total, f"face {CUBE_FACES[i][0]}")

        result = render(
            scene.replace(camera=cam),
            supersample=supersample,
            progress=sub,
            require_hit=False,
            viewpoint="envmap position",
        )
        faces.append(Texture(result.image))
    return CubeMap(faces=tuple(faces))


def envmap_files(
    scene: "Scene | str | os.PathLike",
    out: str | os.PathLike,
    *,
    position=None,
    size: int = 256,
    suffix: str = ".exr",
    hide: tuple[str, ...] = (),
    settings: RenderSettings | None = None,
    progress: ProgressCallback | None = None,
) -> dict:
    """Render a cube map of a scene from ``position`` (default: the objects' centre) into the folder ``out``.

    Files ``px, nx, py, ny, pz, nz`` + ``suffix`` (``.exr`` linear, ``.png``
    display-encoded; both load back with ``{type = "cube", path = DIR}``).
    ``hide`` names objects left out (usually the mirror object the map is for);
    hiding every object is allowed when the background is an environment map
    (converting an equirect panorama to a cube map). ``size`` is the face size,
    pixels. Of ``settings`` a cube map takes ``supersample`` and ``env_filter``;
    any other field given is refused. The summary returned is also written as
    ``envmap.json`` in ``out``. Every output is checked against every input (the
    scene, its meshes, textures and maps) before the faces are rendered.
    """
    t0 = time.perf_counter()
    settings = RenderSettings() if settings is None else settings
    unused = [name for name in settings.changed() if name not in _ENVMAP_SETTINGS]
    if unused:
        raise InputError(
            f"options {unused} do not apply to a cube map (it takes {', '.join(_ENVMAP_SETTINGS)}; "
            "the face size is size)"
        )
    if suffix not in (".exr", ".png"):
        raise InputError(f"cube faces are written as .exr or .png, not {suffix!r}")
    if isinstance(size, bool) or int(size) != size or not 1 <= size <= 8192:
        raise InputError(f"cube face size must be 1..8192 pixels, got {size}")
    if position is not None:
        position = _vec3(position, "envmap position")
    scene_path = scene
    scene = scene_path if isinstance(scene_path, Scene) else load_scene(scene_path)
    if settings.env_filter is not None:
        scene = scene.with_env_filter(settings.env_filter)
    unknown = set(hide) - {o.name for o in scene.objects}
    if unknown:
        raise InputError(f"cannot hide {sorted(unknown)}: the scene's objects are {[o.name for o in scene.objects]}")
    kept = tuple(o for o in scene.objects if o.name not in hide)
    if not kept and not isinstance(scene.background, (EquirectMap, CubeMap)):
        raise InputError(
            "hiding every object leaves nothing to render: keep one, or give the scene an "
            "environment-map background to convert"
        )
    out_dir = Path(out)
    base = None if scene.base_dir is None else Path(scene.base_dir)
    inputs = _scene_inputs(scene, base) + _background_inputs(scene, base)
    if not isinstance(scene_path, Scene):
        inputs.append(Path(scene_path))
    check_output_folder(out_dir, *inputs)
    face_files = [out_dir / f"{FACE_STEMS[name]}{suffix}" for name, _, _ in CUBE_FACES]
    sidecar = out_dir / "envmap.json"
    # every face and the summary checked against every input (a scene texture px.png in the folder) first
    _check_outputs(face_files + [sidecar], inputs)
    bounds = scene.bounds()
    if position is None:
        position = tuple(bounds.mean(axis=0))
    view = scene.replace(objects=kept)
    if scene.ground is not None:
        # keep the floor where the full scene has it, whichever objects are hidden
        view = view.replace(ground=scene.ground.placed(bounds))
    t_render = time.perf_counter()
    cube = render_cube_map(view, position, size=size, supersample=settings.supersample, progress=progress)
    files = [str(f) for f in face_files]
    summary = {
        "output": str(out_dir),
        "files": files,
        "summary": str(sidecar),
        "inputs": _existing(inputs),
        "position": [float(x) for x in position],
        "size": size,
        "supersample": settings.supersample,
        "format": suffix.lstrip("."),
        "hidden": list(hide),
        "background": _describe_background(scene),
        "env_filters": _env_filters(scene),
        "lights": [light.to_dict() for light in scene.lights],
    }
    t_write = time.perf_counter()
    with atomic_paths() as group:  # the six faces and envmap.json: all or none
        for face, f in zip(cube.faces, face_files):
            save_image(face.data, group.path(f))
        end = time.perf_counter()
        summary["timings"] = {
            "load": t_render - t0,
            "render": t_write - t_render,
            "write": end - t_write,
            "total": end - t0,
        }
        summary["seconds"] = round(end - t0, 3)
        _write_summary(group, sidecar, summary)
    return summary


def _background_inputs(scene: Scene, base: Path | None) -> list[Path]:
    """The environment-map files of the background and of the materials (images, or a cube map's folder)."""
    envs = [scene.background] + [o.material.environment for o in scene.objects]
    if scene.ground is not None:
        envs.append(scene.ground.material.environment)
    paths = []
    for env in envs:
        src = getattr(env, "source", None)
        if src is None:
            continue
        root = Path(src) if base is None else base / src
        if isinstance(env, CubeMap) and root.is_dir():
            paths.extend(p for p in root.iterdir() if p.is_file())
        else:
            paths.append(root)
    return paths
