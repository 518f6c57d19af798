"""``relief displace``: subdivide and displace a mesh by a height map, solid texture or vector map."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ._progress import console, progress_bar
from ._warnings import advice_warnings


def displace_command(
    low: Annotated[Path, typer.Argument(help="Coarse mesh (OBJ, PLY, GLB, OFF, STL).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output mesh; its suffix picks the format.")],
    height: Annotated[Optional[Path], typer.Option("--height", help="Height map (PNG/TIFF/EXR/NPY); mid-level does not move.")] = None,
    solid: Annotated[Optional[str], typer.Option("--solid", help="Procedural solid texture name (no UVs needed).")] = None,
    vector: Annotated[Optional[Path], typer.Option("--vector", help="RGB vector displacement map.")] = None,
    scale: Annotated[Optional[float], typer.Option("--scale", help="Displacement per unit height, mesh units [default: 0.05; 1 with --vector].")] = None,
    midlevel: Annotated[Optional[float], typer.Option("--midlevel", help="Height value that does not move [default: 0.5; 0 with --vector, as Blender].")] = None,
    scheme: Annotated[str, typer.Option("--scheme", help="loop (smooth) or midpoint (flat).")] = "loop",
    level: Annotated[Optional[int], typer.Option("--level", help="Uniform subdivision level (faces x 4^N).")] = None,
    max_edge: Annotated[Optional[str], typer.Option("--max-edge", help="Adaptive: 'auto' (one texel), a length, or N% of the diagonal.")] = None,
    normals: Annotated[str, typer.Option("--normals", help="low (LOW's interpolated normals) or subdivided.")] = "low",
    frequency: Annotated[float, typer.Option("--frequency", help="Solid texture frequency, cycles per mesh unit.")] = 4.0,
    address: Annotated[str, typer.Option("--address", help="wrap, clamp or mirror.")] = "wrap",
    vector_space: Annotated[str, typer.Option("--vector-space", help="tangent or object.")] = "tangent",
    preview: Annotated[Optional[int], typer.Option("--preview", help="Also write OUT.preview.* decimated to about this many faces (at least 4).")] = None,
) -> None:
    """Subdivide LOW and really move its vertices (no cracks at UV seams)."""
    # the stage is imported here, not with the module, so that `relief displace --help` stays fast
    from ..displace import displace_files
    from ..mesh import MeshWarning

    with advice_warnings(MeshWarning), progress_bar("displace") as cb:
        summary = displace_files(
            low, out, height=height, solid=solid, vector=vector, scale=scale, midlevel=midlevel, scheme=scheme,
            level=level, max_edge=max_edge, normals=normals, frequency=frequency, address_mode=address,
            vector_space=vector_space, preview_faces=preview, progress=cb,
        )
    s = summary["seconds"]
    console.print(
        f"{low.name}: {summary['faces_in']:,} -> {summary['faces_out']:,} faces, "
        f"max displacement {summary['max_displacement']:.4g}, "
        f"watertight {'yes' if summary['watertight'] else 'no'}, "
        f"{s['total']:.2f} s (subdivide {s['subdivide']:.2f}, displace {s['displace']:.2f}, write {s['write']:.2f}) "
        f"-> {summary['outputs'][0]}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("displace")(displace_command)
