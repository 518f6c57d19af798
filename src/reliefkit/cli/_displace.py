"""``relief displace``: subdivide and displace a mesh by a height map, solid texture or vector map.

Its options beyond the inputs and outputs are the fields of
:class:`reliefkit.displace.DisplaceSettings`, with the help, ranges and
defaults declared there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .._choices import solid_texture_help
from ..displace import DisplaceSettings  # the package loads its heavy modules on first use only
from ._progress import console, progress_bar
from ._settings_options import with_settings
from ._warnings import advice_warnings


@with_settings(DisplaceSettings)
def displace_command(
    low: Annotated[Path, typer.Argument(help="Coarse mesh (OBJ, PLY, GLB, OFF, STL).")],
    out: Annotated[
        Path,
        typer.Option(
            "-o", "--out", help="Output mesh; its suffix picks the format.", rich_help_panel="Inputs and outputs"
        ),
    ],
    height: Annotated[
        Optional[Path],
        typer.Option(
            "--height",
            help="Height map (PNG/TIFF/EXR/NPY); the midlevel does not move.",
            rich_help_panel="Inputs and outputs",
        ),
    ] = None,
    solid: Annotated[
        Optional[str],
        typer.Option(
            "--solid",
            help=solid_texture_help(),  # the names from the texture registry
            rich_help_panel="Inputs and outputs",
        ),
    ] = None,
    vector: Annotated[
        Optional[Path],
        typer.Option("--vector", help="RGB vector displacement map.", rich_help_panel="Inputs and outputs"),
    ] = None,
    preview: Annotated[
        Optional[int],
        typer.Option(
            "--preview",
            help="Also write OUT.preview.* decimated to about this many faces (at least 4).",
            rich_help_panel="Inputs and outputs",
        ),
    ] = None,
    *,
    settings: DisplaceSettings,
) -> None:
    """Subdivide LOW and really move its vertices (no cracks at UV seams)."""
    # the stage is imported here, not with the module, so that `relief displace --help` stays fast
    from ..displace import displace_files
    from ..mesh import MeshWarning

    with advice_warnings(MeshWarning), progress_bar("displace") as cb:
        summary = displace_files(
            low, out, height=height, solid=solid, vector=vector, settings=settings, preview_faces=preview, progress=cb
        )
    s = summary["timings"]
    console.print(
        f"{low.name}: {summary['faces_in']:,} -> {summary['faces_out']:,} faces, "
        f"max displacement {summary['max_displacement']:.4g} mesh units, "
        f"watertight {'yes' if summary['watertight'] else 'no'}, "
        f"{s['total']:.2f} s (subdivide {s['subdivide']:.2f}, displace {s['displace']:.2f}, write {s['write']:.2f}) "
        f"-> {summary['outputs'][0]}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("displace")(displace_command)
