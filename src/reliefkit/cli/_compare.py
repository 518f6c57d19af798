"""``relief compare``: render the bump path and the displacement path, measure the difference, write a report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import InputError
from ._options import parse_numbers
from ._progress import console, progress_bar


_AZ_EL = "AZIMUTH,ELEVATION in degrees, e.g. 30,45"
_XYZ = "three numbers x,y,z, e.g. 0,0,1"


def compare_command(
    out: Annotated[Path, typer.Option("-o", "--out", help="Report folder (report.html, metrics.json, PNGs).")],
    low: Annotated[Optional[Path], typer.Argument(help="Coarse mesh with UVs (both paths are made from it).")] = None,
    height: Annotated[Optional[Path], typer.Option("--height", help="Height map: bump path's map and LOW's displacement.")] = None,
    scale: Annotated[Optional[float], typer.Option("--scale", help="Displacement per unit height, mesh units (the amplitude; default 0.02).")] = None,
    midlevel: Annotated[float, typer.Option("--midlevel", help="Height value that does not move.")] = 0.5,
    bump_from: Annotated[Optional[Path], typer.Option("--bump-from", help="Coarse mesh of the bump path (instead of LOW).")] = None,
    normal_map: Annotated[Optional[Path], typer.Option("--normal-map", help="Tangent-space normal map for the bump path.")] = None,
    normal_map_y: Annotated[Optional[str], typer.Option("--normal-map-y", help="Green channel of --normal-map: opengl or directx (default: its reliefkit:y tag from `relief bake`, else opengl).")] = None,
    disp_from: Annotated[Optional[Path], typer.Option("--disp-from", help="Already-displaced mesh for the displacement path.")] = None,
    scene: Annotated[Optional[Path], typer.Option("--scene", help="Scene template (TOML/JSON): its camera, lights, ambient, up, ground and material are used (the options that set those are refused with it).")] = None,
    sweep: Annotated[Optional[list[str]], typer.Option("--sweep", help="NAME=START:STOP:COUNT (or NAME=a,b,c); NAME in amplitude, light_elevation, light_azimuth, view_angle, camera_azimuth. Repeat for a grid.")] = None,
    width: Annotated[Optional[int], typer.Option("--width", help="Render width, pixels (default 192; not with --scene).")] = None,
    height_px: Annotated[Optional[int], typer.Option("--height-px", help="Render height, pixels (default 192; not with --scene).")] = None,
    fov: Annotated[Optional[float], typer.Option("--fov", help="Vertical field of view, degrees (default 35; not with --scene).")] = None,
    camera: Annotated[Optional[str], typer.Option("--camera", help="Camera AZIMUTH,ELEVATION in degrees about the up axis (not with --scene).")] = None,
    light: Annotated[Optional[str], typer.Option("--light", help="Key light AZIMUTH,ELEVATION in degrees (not with --scene).")] = None,
    light_intensity: Annotated[Optional[float], typer.Option("--light-intensity", help="Key light intensity (default 1; not with --scene).")] = None,
    ambient: Annotated[Optional[float], typer.Option("--ambient", help="Ambient term, fraction of the albedo (default 0.05; not with --scene).")] = None,
    up: Annotated[Optional[str], typer.Option("--up", help="World up axis x,y,z (angles and ground plane); not with --scene, whose up key decides.")] = None,
    ground: Annotated[Optional[bool], typer.Option("--ground/--no-ground", help="Ground plane that receives the cast shadows (default on; not with --scene).")] = None,
    specular: Annotated[Optional[float], typer.Option("--specular", help="Blinn-Phong weight of the object's material (default 0; not with --scene).")] = None,
    base_color: Annotated[Optional[str], typer.Option("--base-color", help="Linear albedo r,g,b of the object (not with --scene).")] = None,
    key_light: Annotated[int, typer.Option("--key-light", help="Index of the key light in --scene's lights: the shadow and N.L metrics' top-level values (every light also gets per_light values).")] = 0,
    angle_bins: Annotated[int, typer.Option("--angle-bins", help="Bins of the error-by-view-angle curve over 0..90 deg.")] = 9,
    supersample: Annotated[int, typer.Option("--supersample", help="Samples per pixel side.")] = 1,
    terminator_fix: Annotated[bool, typer.Option("--terminator-fix", help="Apply Chiang et al.'s shadow-terminator term to the bump path.")] = False,
    terminator_band: Annotated[int, typer.Option("--terminator-band", help="Half-width, pixels, of the band around the coarse terminator where the terminator jump is measured.")] = 3,
    grazing_angle: Annotated[float, typer.Option("--grazing-angle", help="View angle (deg from the coarse normal) counted as grazing.")] = 60.0,
    scheme: Annotated[str, typer.Option("--scheme", help="Subdivision before displacement: midpoint or loop.")] = "midpoint",
    disp_normals: Annotated[str, typer.Option("--disp-normals", help="Displacement path shading: relief (over LOW's smooth normals) or geometric.")] = "relief",
    level: Annotated[Optional[int], typer.Option("--level", help="Uniform subdivision level (default: adaptive).")] = None,
    max_edge: Annotated[Optional[str], typer.Option("--max-edge", help="Adaptive edge bound: 'auto' (one texel), a length or N%.")] = "auto",
    budget: Annotated[Optional[str], typer.Option("--budget", help="Error budget of the validity envelope: outline=1px (the outline's largest offset), shadow=5% (of the true shadow's area), self-shadow=2% (of lit pixels) or flip=0.05 (mean FLIP on the object and its shadow) [default: flip=0.05].")] = None,
    envelope_metric: Annotated[Optional[str], typer.Option("--envelope-metric", help="Instead of --budget: any error group.key of docs/metrics.md (e.g. image.rmse_object); worst case over sweep axes beyond amplitude and one angle.")] = None,
    envelope_threshold: Annotated[Optional[float], typer.Option("--envelope-threshold", help="With --envelope-metric: the largest acceptable error [default: 0.05].")] = None,
    bump_shadows: Annotated[str, typer.Option("--bump-shadows", help="What the bump path's shadow rays meet: coarse (LOW), none (no shadows on the object, as a rasteriser) or displaced (the displaced mesh as an unseen shadow proxy); the leak under each is reported too.")] = "coarse",
) -> None:
    """Quantify what bump mapping gets wrong against true displacement, with an HTML report."""
    # the stage is imported here, not with the module, so that `relief compare --help` stays fast
    from ..compare import compare_files
    from ..textures import normal_map_convention

    if low is not None and bump_from is not None:
        raise InputError("give the coarse mesh once: either LOW or --bump-from LOW")
    low = low if low is not None else bump_from
    if low is None:
        raise InputError("no coarse mesh: give LOW (relief compare LOW --height MAP -o DIR) or --bump-from LOW")
    options: dict = dict(midlevel=midlevel, supersample=supersample, terminator_fix=terminator_fix,
                         grazing_angle=grazing_angle, scheme=scheme, disp_normals=disp_normals,
                         normal_map_y=normal_map_y or normal_map_convention(normal_map), level=level, max_edge=None if level is not None else max_edge,
                         key_light=key_light, angle_bins=angle_bins, terminator_band=terminator_band,
                         bump_shadows=bump_shadows)
    # only the options given: a scene template decides these otherwise, and one given with --scene is refused
    options.update({k: v for k, v in dict(width=width, height_px=height_px, fov=fov, light_intensity=light_intensity,
                                          ambient=ambient, ground=ground, specular=specular).items()
                    if v is not None})
    if base_color is not None:
        options["base_color"] = parse_numbers(base_color, 3, "--base-color", hint=_XYZ)
    if camera is not None:
        options["camera_azimuth"], options["camera_elevation"] = parse_numbers(camera, 2, "--camera", hint=_AZ_EL)
    if light is not None:
        options["light_azimuth"], options["light_elevation"] = parse_numbers(light, 2, "--light", hint=_AZ_EL)
    if up is not None:
        options["up"] = parse_numbers(up, 3, "--up", hint=_XYZ)
    if max_edge not in (None, "auto"):
        try:
            options["max_edge"] = float(max_edge)
        except ValueError:
            options["max_edge"] = max_edge  # "N%", resolved by displace
    with progress_bar("compare") as cb:
        doc = compare_files(low, out, height=height, normal_map=normal_map, high=disp_from, scale=scale,
                            scene=scene, sweep=tuple(sweep or ()), budget=budget, envelope_metric=envelope_metric,
                            envelope_threshold=envelope_threshold, progress=cb, **options)
    last = doc["records"][-1]["metrics"]
    console.print(
        f"{len(doc['records'])} comparison(s); last: silhouette {last['silhouette']['pixels']} px, "
        f"cast shadow 1-IoU {last['cast_shadow']['one_minus_iou']:.3g}, "
        f"self-shadow rate {last['self_shadow']['rate']:.3g}, averted rate {last['averted']['rate']:.3g}, "
        f"terminator step ratio {_number(last.get('terminator', {}).get('ratio_step'))}, "
        f"RMSE {last['image']['rmse']:.3g}, FLIP {last['image']['flip_mean']:.3g} "
        f"-> {Path(out) / 'report.html'}",
        highlight=False,
    )


def _number(value) -> str:
    """A metric for the summary line; metrics.json writes infinity and NaN as null."""
    return "n/a" if value is None else f"{value:.3g}"


def register(app: typer.Typer) -> None:
    app.command("compare")(compare_command)
