"""``relief demo``: a real job end to end on data the package ships or generates."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._progress import console, progress_bar

DATA = Path(__file__).resolve().parent.parent / "data"


def demo_command(
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the demo's outputs.")] = Path("relief-demo"),
    level: Annotated[int, typer.Option("--level", help="Subdivision level of the displaced mesh.")] = 4,
) -> None:
    """Displace Spot the cow by a brick photograph (and, where available, bake, render and compare)."""
    import skimage.data

    from ..displace import displace_files
    from ..textures import save_texture

    out.mkdir(parents=True, exist_ok=True)
    low = DATA / "spot.obj"
    height = save_texture(skimage.data.brick(), out / "brick.png")
    with progress_bar("displace") as cb:
        s = displace_files(low, out / "spot_displaced.ply", height=height, scale=0.02, midlevel=0.5,
                           scheme="midpoint", level=level, progress=cb)
    console.print(
        f"displace: spot.obj ({s['faces_in']:,} faces) + brick.png -> {s['outputs'][0]} "
        f"({s['faces_out']:,} faces, max displacement {s['max_displacement']:.4f}, "
        f"watertight {'yes' if s['watertight'] else 'no'}, {s['seconds']['total']:.2f} s)",
        highlight=False,
    )
    console.print(f"demo outputs are in {out.resolve()}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("demo")(demo_command)
