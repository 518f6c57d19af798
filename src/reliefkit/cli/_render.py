"""``relief render`` (a scene file or a mesh, quick form) and ``relief envmap`` (six cube faces).

Their options beyond the inputs and outputs are the fields of
:class:`reliefkit.render.RenderSettings`, with the help, ranges, defaults and
help panels declared there. ``--light`` (repeatable), ``--view`` (the azimuth
and elevation as one pair) and ``--up`` are the command's own, folded into the
settings, so that their messages name the flag as typed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .._settings import field_specs, parse_direction
from ..errors import InputError
from ..render import QUICK_PANEL, SCENE_SUFFIXES, RenderSettings  # loaded lazily: no numpy for --help
from ._options import parse_numbers
from ._progress import console, progress_bar
from ._settings_options import with_settings

_FILES = "Inputs and outputs"
_SPECS = {s.name: s for s in field_specs(RenderSettings)}
_VIEW = f"{_SPECS['azimuth'].default:g},{_SPECS['elevation'].default:g}"
# the command's own quick-form parameters and their flags, in the order a refusal lists them
_OWN_QUICK = {
    "normal_map": "--normal-map",
    "height_map": "--height",
    "bump_map": "--bump-map",
    "light": "--light",
    "view": "--view",
    "up": "--up",
}
# what relief envmap takes of the settings: the rest are the quick form's or the image's
_ENVMAP_FIELDS = ("supersample", "env_filter")


def _quick_with_scene(kwargs: dict, given: dict) -> None:
    """Refuse quick-form options with a scene file, even at their default values: the scene sets them."""
    if kwargs["scene"].suffix.lower() not in SCENE_SUFFIXES:
        return
    flags = [flag for name, flag in _OWN_QUICK.items() if kwargs.get(name)]
    for name, value in given.items():
        spec = _SPECS[name]
        if spec.rule.panel == QUICK_PANEL:
            flags.append(f"--no-{spec.flag[2:]}" if value is False else spec.flag)
    if flags:
        raise InputError(
            f"{', '.join(flags)} {'is' if len(flags) == 1 else 'are'} for the quick form (a mesh); "
            "put maps, lights, camera and ground in the scene file"
        )


def _quick_values(kwargs: dict) -> dict:
    """The settings of ``--light``, ``--view`` and ``--up``, as given (the others keep their defaults)."""
    values: dict = {}
    if kwargs.get("light"):
        values["lights"] = tuple(parse_numbers(x, 2, "--light") for x in kwargs["light"])
    if kwargs.get("view") is not None:
        values["azimuth"], values["elevation"] = parse_numbers(kwargs["view"], 2, "--view")
    if kwargs.get("up") is not None:
        values["up"] = parse_direction(kwargs["up"], "--up")
    return values


@with_settings(
    RenderSettings, skip=("lights", "azimuth", "elevation", "up"), fixed=_quick_values, precheck=_quick_with_scene
)
def render_command(
    scene: Annotated[Path, typer.Argument(help="Scene (.toml/.json) or a mesh for the quick form.")],
    out: Annotated[
        Path,
        typer.Option(
            "-o",
            "--out",
            rich_help_panel=_FILES,
            help="Image: .png (display, sRGB) or .exr (linear radiance); a JSON summary OUT.json is written beside it.",
        ),
    ],
    aov: Annotated[
        Optional[Path],
        typer.Option("--aov", rich_help_panel=_FILES, help="Folder for every per-pixel buffer (NPY + PNG/EXR views)."),
    ] = None,
    normal_map: Annotated[
        Optional[Path],
        typer.Option(
            "--normal-map",
            rich_help_panel=QUICK_PANEL,
            help="Tangent-space normal map (the normal.png of relief bake).",
        ),
    ] = None,
    height_map: Annotated[
        Optional[Path], typer.Option("--height", rich_help_panel=QUICK_PANEL, help="Height map for bump shading.")
    ] = None,
    bump_map: Annotated[
        Optional[Path],
        typer.Option(
            "--bump-map",
            rich_help_panel=QUICK_PANEL,
            help="Baked (b_u, b_v) derivative map (the bump.png of relief bake).",
        ),
    ] = None,
    light: Annotated[
        Optional[list[str]], typer.Option("--light", rich_help_panel=QUICK_PANEL, help=_SPECS["lights"].help())
    ] = None,
    view: Annotated[
        Optional[str],
        typer.Option(
            "--view", rich_help_panel=QUICK_PANEL, help=f"Camera AZ,EL about the up axis; degrees (default: {_VIEW})"
        ),
    ] = None,
    up: Annotated[Optional[str], typer.Option("--up", rich_help_panel=QUICK_PANEL, help=_SPECS["up"].help())] = None,
    *,
    settings: RenderSettings,
) -> None:
    """Ray-cast a scene (or a mesh with a normal or height map) to an image."""
    # the renderer (numpy, Open3D) is imported here, not with the module, so that `relief render --help` stays fast
    from ..render import render_files

    with progress_bar("render") as cb:
        summary = render_files(
            scene,
            out,
            normal_map=normal_map,
            height_map=height_map,
            bump_map=bump_map,
            aov_dir=aov,
            settings=settings,
            progress=cb,
        )
    info = summary["render"]
    console.print(
        f"{scene.name}: {info['width']}x{info['height']} px, {info['triangles']:,} triangles, "
        f"{info['lights']} light(s), coverage {summary['coverage']:.1%}, {summary['seconds']:.2f} s -> {summary['output']}"
        + (f" (+ buffers in {summary['aovs']})" if aov else "")
        + f", summary {summary['summary']}",
        highlight=False,
    )


@with_settings(RenderSettings, skip=[name for name in _SPECS if name not in _ENVMAP_FIELDS])
def envmap_command(
    scene: Annotated[Path, typer.Argument(help="Scene (.toml/.json).")],
    out: Annotated[
        Path,
        typer.Option(
            "-o", "--out", rich_help_panel=_FILES, help="Folder for the faces px, nx, py, ny, pz, nz and envmap.json."
        ),
    ],
    position: Annotated[
        Optional[str], typer.Option("--position", help="X,Y,Z of the map's centre (default: the objects' centre).")
    ] = None,
    size: Annotated[int, typer.Option("--size", help="Face size, pixels.")] = 256,
    hide: Annotated[
        Optional[list[str]], typer.Option("--hide", help="Object name to leave out (repeatable), e.g. the mirror.")
    ] = None,
    fmt: Annotated[
        str, typer.Option("--format", rich_help_panel=_FILES, help="exr (linear) or png (display).")
    ] = "exr",
    *,
    settings: RenderSettings,
) -> None:
    """Render a cube environment map of a scene from one point (six 90-degree faces)."""
    from ..render import envmap_files

    if fmt not in ("exr", "png"):
        raise InputError(f"--format must be exr or png, got {fmt!r}")
    pos = parse_numbers(position, 3, "--position") if position else None
    with progress_bar("envmap") as cb:
        summary = envmap_files(
            scene,
            out,
            position=pos,
            size=size,
            suffix="." + fmt,
            hide=tuple(hide or ()),
            settings=settings,
            progress=cb,
        )
    console.print(
        f"{scene.name}: cube map {size}x{size} x 6 from {tuple(round(p, 4) for p in summary['position'])}, "
        f"{summary['seconds']:.2f} s -> {summary['output']} (summary {summary['summary']})",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("render")(render_command)
    app.command("envmap")(envmap_command)
