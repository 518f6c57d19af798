"""``relief bake``: normal, height, bump (and AO, position, curvature) maps from HIGH onto LOW's UVs.

Its options beyond the inputs and outputs are the fields of
:class:`reliefkit.bake.BakeSettings`, with the help, ranges, defaults and
help panels declared there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..bake import BakeSettings  # the package loads its heavy modules on first use only
from ._progress import console, progress_bar
from ._settings_options import with_settings
from ._warnings import advice_warnings

_FILES = "Inputs and outputs"


@with_settings(BakeSettings)
def bake_command(
    high: Annotated[
        Path,
        typer.Option(
            "--high",
            exists=True,
            dir_okay=False,
            rich_help_panel=_FILES,
            help="Detailed mesh (e.g. the output of relief displace, or a scan).",
        ),
    ],
    low: Annotated[
        Path,
        typer.Option(
            "--low",
            exists=True,
            dir_okay=False,
            rich_help_panel=_FILES,
            help="Coarse mesh with UVs (relief unwrap makes them).",
        ),
    ],
    out: Annotated[
        Path, typer.Option("-o", "--out", rich_help_panel=_FILES, help="Output folder for the maps and bake.json.")
    ],
    cage: Annotated[
        Optional[Path],
        typer.Option(
            "--cage",
            exists=True,
            dir_okay=False,
            rich_help_panel=_FILES,
            help="Cage mesh with LOW's topology: rays start on it (instead of --front).",
        ),
    ] = None,
    gltf: Annotated[
        Optional[Path],
        typer.Option("--gltf", rich_help_panel=_FILES, help="Also write LOW with the normal map as a .glb."),
    ] = None,
    *,
    settings: BakeSettings,
) -> None:
    """Bake HIGH's detail into maps on LOW's UV layout (writes nothing on bad input)."""
    # the baker (Open3D, scipy) is imported here, not with the module, so that `relief bake --help` stays fast
    from ..bake import BakeWarning, bake_files

    settings = settings.for_cage(cage is not None)  # --front with --cage: refused before the progress bar
    with advice_warnings(BakeWarning):
        with progress_bar("bake") as cb:
            summary = bake_files(high, low, out, cage=cage, gltf=gltf, settings=settings, progress=cb)
    st = summary["stats"]
    console.print(
        f"baked {', '.join(summary['settings']['maps'])} at {st['size'][1]}x{st['size'][0]}: "
        f"{st['rays']:,} rays, miss rate {100 * st['miss_rate']:.2f}%, {summary['timings']['total']:.2f} s -> {out}",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    app.command("bake")(bake_command)
