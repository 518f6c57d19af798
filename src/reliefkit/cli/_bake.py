"""``relief bake``: normal, height, bump (and AO, position, curvature) maps from HIGH onto LOW's UVs."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..bake import BakeSettings
from ..errors import InputError
from ._warnings import advice_warnings
from ._progress import console, progress_bar

# The library's defaults are the command's: one place to change them (and no drift between the two).
_D = {f.name: f.default for f in fields(BakeSettings)}


def bake_command(
    high: Annotated[Path, typer.Option("--high", exists=True, dir_okay=False, help="Detailed mesh (e.g. the output of relief displace, or a scan).")],
    low: Annotated[Path, typer.Option("--low", exists=True, dir_okay=False, help="Coarse mesh with UVs (relief unwrap makes them).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder for the maps and bake.json.")],
    maps: Annotated[str, typer.Option("--maps", help="Comma-separated: normal,height,bump,ao,position,curvature.")] = ",".join(_D["maps"]),
    # a string, so that a non-integer size reaches BakeSettings and gets its one-line error
    size: Annotated[str, typer.Option("--size", metavar="N", help="Map size in texels (square), a whole number 8..16384.")] = str(_D["size"]),
    samples: Annotated[int, typer.Option("--samples", help="Rays per texel (stratified jitter).")] = _D["samples"],
    front: Annotated[Optional[str], typer.Option("--front", help=f"Ray start in front of LOW: mesh units or N% of the diagonal [default: {_D['front']}; not with --cage].")] = None,
    rear: Annotated[str, typer.Option("--rear", help="How far behind LOW rays look: mesh units or N%.")] = _D["rear"],
    cage: Annotated[Optional[Path], typer.Option("--cage", exists=True, dir_okay=False, help="Cage mesh with LOW's topology (replaces --front).")] = None,
    padding: Annotated[int, typer.Option("--padding", help="Edge padding around UV islands, texels.")] = _D["padding"],
    normal_space: Annotated[str, typer.Option("--normal-space", help="tangent (MikkTSpace) or object.")] = _D["normal_space"],
    y: Annotated[str, typer.Option("--y", help="Green channel: opengl (+Y up, glTF/Blender) or directx.")] = _D["y"],
    miss: Annotated[str, typer.Option("--miss", help="Rays that find nothing: closest (nearest point) or mark.")] = _D["miss"],
    hit: Annotated[str, typer.Option("--hit", help="Which HIGH hit a ray takes: first (from the ray start, as Blender) or nearest (to LOW, avoids spikes in concave regions).")] = _D["hit"],
    height_format: Annotated[str, typer.Option("--height-format", help="exr (float, mesh units) or png (16-bit).")] = _D["height_format"],
    ao_rays: Annotated[int, typer.Option("--ao-rays", help="Hemisphere rays per sample for ao.")] = _D["ao_rays"],
    ao_distance: Annotated[str, typer.Option("--ao-distance", help="Occluder range for ao: mesh units or N%.")] = _D["ao_distance"],
    gltf: Annotated[Optional[Path], typer.Option("--gltf", help="Also write LOW with the normal map as a .glb.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the jitter and AO rays.")] = _D["seed"],
) -> None:
    """Bake HIGH's detail into maps on LOW's UV layout (writes nothing on bad input)."""
    # the baker (numba, Open3D) is imported here, not with the module, so that `relief bake --help` stays fast
    from ..bake import BakeWarning, bake_files

    if cage is not None and front is not None:  # silently unused otherwise: rays start on the cage
        raise InputError("--front is not used with --cage (rays start on the cage): give one of them")
    front = _D["front"] if front is None else front
    with advice_warnings(BakeWarning):
        with progress_bar("bake") as cb:
            summary = bake_files(
                high, low, out, cage_path=cage, gltf=gltf, progress=cb, maps=maps, size=size, samples=samples,
                front=front, rear=rear, padding=padding, normal_space=normal_space, y=y, miss=miss, hit=hit,
                height_format=height_format, ao_rays=ao_rays, ao_distance=ao_distance, seed=seed,
            )
    st = summary["stats"]
    console.print(
        f"baked {', '.join(summary['settings']['maps'])} at {st['size'][1]}x{st['size'][0]}: "
        f"{st['rays']:,} rays, miss rate {100 * st['miss_rate']:.2f}%, {st['timings']['total']:.2f} s -> {out}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("bake")(bake_command)
