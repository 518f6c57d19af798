"""``relief unwrap`` (xatlas UVs) and ``relief lowpoly`` (decimate + unwrap)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer

from .._atomic import check_writable
from .._outputs import check_output_file
from ._progress import console, progress_bar
from ._warnings import advice_warnings

if TYPE_CHECKING:
    from ..mesh import Mesh

# reliefkit.mesh (trimesh, xatlas) is imported by the commands, not with the module,
# so that `relief unwrap --help` and `relief lowpoly --help` stay fast

_OUT_HELP = "Output mesh: obj, ply, glb or gltf (they hold UVs); OBJ and PLY keep positions welded."
_RES_HELP = "Square texture size in texels the charts are packed for (default: xatlas's estimate)."
_PAD_HELP = "Texels between charts at that resolution."


def _check_output(out: Path, source: Path) -> None:
    """Fail before any work on an output that could not be written, or that is the input.

    The result always has UVs, so formats without them (OFF, STL) are refused;
    a missing output folder is created when writing, as ``displace`` and ``bake`` do.
    """
    from ..mesh import check_mesh_output

    check_output_file(out, source)
    check_mesh_output(out, uvs=True)
    check_writable(out)  # a read-only folder is refused now, not after the work


def _summary(name: str, before: Mesh, after: Mesh, out: Path, seconds: float) -> str:
    from ..mesh import uv_summary

    uv = uv_summary(after)
    faces = f"{before.n_faces:,}" if before.n_faces == after.n_faces else f"{before.n_faces:,} -> {after.n_faces:,}"
    return (
        f"{name}: {faces} faces, {after.n_vertices:,} vertices, {uv.charts} charts, "
        f"{len(after.uvs):,} UVs, {100 * uv.uv_area:.1f}% of the texture used, {seconds:.2f} s -> {out}"
    )


def unwrap_command(
    mesh: Annotated[Path, typer.Argument(help="Mesh to unwrap (OBJ, PLY, GLB, OFF, STL); its UVs are replaced.")],
    out: Annotated[Path, typer.Option("-o", "--out", help=_OUT_HELP)],
    resolution: Annotated[Optional[int], typer.Option("--resolution", help=_RES_HELP)] = None,
    padding: Annotated[int, typer.Option("--padding", help=_PAD_HELP)] = 2,
) -> None:
    """New UVs with xatlas; positions and faces stay as they are (seams split only UVs)."""
    from ..mesh import MeshWarning, load_mesh, save_mesh, unwrap
    from ..mesh import check_unwrap_options

    start = time.perf_counter()
    check_unwrap_options(resolution=resolution, padding=padding)
    _check_output(out, mesh)
    with advice_warnings(MeshWarning):  # an OBJ that looks truncated, say: one line
        source = load_mesh(mesh)
    with progress_bar("unwrap") as cb:
        result = unwrap(source, resolution=resolution, padding=padding, progress=cb)
        save_mesh(result, out)
    console.print(_summary(mesh.name, source, result, out, time.perf_counter() - start), highlight=False)


def lowpoly_command(
    high: Annotated[Path, typer.Argument(help="Detailed mesh, e.g. a scan (OBJ, PLY, GLB, OFF, STL).")],
    faces: Annotated[int, typer.Option("--faces", help="Target triangle count of the coarse mesh.")],
    out: Annotated[Path, typer.Option("-o", "--out", help=_OUT_HELP)],
    resolution: Annotated[Optional[int], typer.Option("--resolution", help=_RES_HELP)] = None,
    padding: Annotated[int, typer.Option("--padding", help=_PAD_HELP)] = 2,
) -> None:
    """Decimate HIGH (fast-simplification) and unwrap the result (xatlas): a LOW for `relief bake`."""
    from ..mesh import MeshWarning, load_mesh, lowpoly, save_mesh
    from ..mesh import check_face_count
    from ..mesh import check_unwrap_options

    start = time.perf_counter()
    check_face_count(faces)
    check_unwrap_options(resolution=resolution, padding=padding)
    _check_output(out, high)
    with advice_warnings(MeshWarning):
        source = load_mesh(high)
    with advice_warnings(MeshWarning), progress_bar("lowpoly") as cb:
        result = lowpoly(source, faces=faces, resolution=resolution, padding=padding, progress=cb)
        save_mesh(result, out)
    console.print(_summary(high.name, source, result, out, time.perf_counter() - start), highlight=False)


def register(app: typer.Typer) -> None:
    app.command("unwrap")(unwrap_command)
    app.command("lowpoly")(lowpoly_command)
