"""``relief render`` (a scene file or a mesh, quick form) and ``relief envmap`` (six cube faces)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import InputError
from ._options import parse_numbers
from ._progress import console, progress_bar


def render_command(
    scene: Annotated[Path, typer.Argument(help="Scene (.toml/.json) or a mesh for the quick form.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Image: .png (display, sRGB) or .exr (linear radiance); a JSON summary OUT.json is written beside it.")],
    aov: Annotated[Optional[Path], typer.Option("--aov", help="Folder for every per-pixel buffer (NPY + PNG/EXR views).")] = None,
    supersample: Annotated[int, typer.Option("--supersample", help="N x N samples per pixel (ground truth for filters).")] = 1,
    exposure: Annotated[float, typer.Option("--exposure", help="Radiance scale before display encoding.")] = 1.0,
    width: Annotated[Optional[int], typer.Option("--width", help="Image width, pixels (overrides the scene).")] = None,
    height_px: Annotated[Optional[int], typer.Option("--height-px", help="Image height, pixels (overrides the scene).")] = None,
    env_filter: Annotated[Optional[str], typer.Option("--env-filter", help="Filter of every environment map: mipmap (anti-aliased reflections, the default) or bilinear (one point per ray); overrides the scene's.")] = None,
    normal_map: Annotated[Optional[Path], typer.Option("--normal-map", help="Quick form: tangent-space normal map.")] = None,
    height: Annotated[Optional[Path], typer.Option("--height", help="Quick form: height map for bump shading.")] = None,
    bump_map: Annotated[Optional[Path], typer.Option("--bump-map", help="Quick form: baked (b_u, b_v) derivative map.")] = None,
    bump_scale: Annotated[Optional[float], typer.Option("--bump-scale", help="Quick form: height per map unit, mesh units (default 1).")] = None,
    normal_map_y: Annotated[Optional[str], typer.Option("--normal-map-y", help="Quick form: green channel of the normal map, opengl or directx (default: the map's reliefkit:y tag from `relief bake`, else opengl).")] = None,
    texture: Annotated[Optional[Path], typer.Option("--texture", help="Quick form: base-colour image (8-bit = sRGB).")] = None,
    light: Annotated[Optional[list[str]], typer.Option("--light", help="Quick form: directional light AZ,EL degrees (repeatable).")] = None,
    view: Annotated[Optional[str], typer.Option("--view", help="Quick form: camera AZ,EL degrees about --up (default 30,20).")] = None,
    fov: Annotated[Optional[float], typer.Option("--fov", help="Quick form: vertical field of view, degrees (default 40).")] = None,
    up: Annotated[Optional[str], typer.Option("--up", help="Quick form: up axis of the mesh (x, y, z, -x, ...; default z); OBJ files are usually y.")] = None,
    ground: Annotated[Optional[bool], typer.Option("--ground/--no-ground", help="Quick form: a floor that receives shadows (default: none).")] = None,
) -> None:
    """Ray-cast a scene (or a mesh with a normal or height map) to an image."""
    # the renderer (numpy, Open3D) is imported here, not with the module, so that `relief render --help` stays fast
    from ..render import SCENE_SUFFIXES, UP_AXES, render_files

    quick = {}
    # the quick-form options default to None so that an option given with a scene file is seen and refused
    # (the scene sets these), even when its value equals the quick form's default
    quick_only = {"--normal-map": normal_map, "--height": height, "--bump-map": bump_map, "--texture": texture,
                  "--light": light or None, "--view": view, "--fov": fov, "--up": up,
                  "--ground" if ground else "--no-ground": ground,
                  "--bump-scale": bump_scale, "--normal-map-y": normal_map_y}
    if scene.suffix.lower() not in SCENE_SUFFIXES:
        up = "z" if up is None else up
        if up not in UP_AXES:
            raise InputError(f"--up must be one of {', '.join(UP_AXES)}, got {up!r}")
        lights = tuple(parse_numbers(x, 2, "--light") for x in (light or ["30,45"]))
        azimuth, elevation = parse_numbers("30,20" if view is None else view, 2, "--view")
        quick = dict(
            normal_map=normal_map, height_map=height, bump_map=bump_map,
            bump_scale=1.0 if bump_scale is None else bump_scale,
            # None: the Material reads the map's reliefkit:y tag (and refuses a map tagged as another kind)
            normal_map_y=normal_map_y,
            base_color=texture if texture is not None else (0.8, 0.8, 0.8),
            lights=lights, azimuth=azimuth, elevation=elevation, fov=40.0 if fov is None else fov, up=UP_AXES[up],
            ground=bool(ground),
        )
    else:
        given = [name for name, value in quick_only.items() if value is not None]
        if given:
            raise InputError(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for the quick form (a mesh); "
                             "put maps, lights, camera and ground in the scene file")
    with progress_bar("render") as cb:
        summary = render_files(scene, out, aov_dir=aov, supersample=supersample, exposure=exposure, width=width,
                               height=height_px, env_filter=env_filter, progress=cb, **quick)
    info = summary["render"]
    console.print(
        f"{scene.name}: {info['width']}x{info['height']} px, {info['triangles']:,} triangles, "
        f"{info['lights']} light(s), coverage {summary['coverage']:.1%}, {summary['seconds']:.2f} s -> {summary['output']}"
        + (f" (+ buffers in {summary['aovs']})" if aov else "") + f", summary {summary['summary']}",
        highlight=False,
    )


def envmap_command(
    scene: Annotated[Path, typer.Argument(help="Scene (.toml/.json).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the faces px, nx, py, ny, pz, nz and envmap.json.")],
    position: Annotated[Optional[str], typer.Option("--position", help="X,Y,Z of the map's centre (default: the objects' centre).")] = None,
    size: Annotated[int, typer.Option("--size", help="Face size, pixels.")] = 256,
    hide: Annotated[Optional[list[str]], typer.Option("--hide", help="Object name to leave out (repeatable), e.g. the mirror.")] = None,
    fmt: Annotated[str, typer.Option("--format", help="exr (linear) or png (display).")] = "exr",
    supersample: Annotated[int, typer.Option("--supersample", help="N x N samples per pixel.")] = 1,
) -> None:
    """Render a cube environment map of a scene from one point (six 90-degree faces)."""
    from ..render import envmap_files

    if fmt not in ("exr", "png"):
        raise InputError(f"--format must be exr or png, got {fmt!r}")
    pos = parse_numbers(position, 3, "--position") if position else None
    with progress_bar("envmap") as cb:
        summary = envmap_files(scene, out, position=pos, size=size, supersample=supersample, suffix="." + fmt,
                               hide=tuple(hide or ()), progress=cb)
    console.print(f"{scene.name}: cube map {size}x{size} x 6 from {tuple(round(p, 4) for p in summary['position'])}, "
                  f"{summary['seconds']:.2f} s -> {summary['output']} (summary {summary['summary']})", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("render")(render_command)
    app.command("envmap")(envmap_command)
