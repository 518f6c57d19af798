"""``relief compare``: render the bump path and the displacement path, measure the difference, write a report.

Its options beyond the inputs, outputs, sweep and envelope are the fields of
:class:`reliefkit.compare.CompareSettings`, with the help, ranges and defaults
declared there (``--scale`` is the amplitude's flag; ``--camera`` and ``--light``
each set an azimuth and an elevation).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

# the package loads its heavy modules on first use only: these import no numpy
from ..compare import BUDGETS, DEFAULT_BUDGET, SWEEP_PARAMETERS, CompareSettings, parse_budget
from ..errors import InputError
from ._progress import console, progress_bar
from ._settings_options import with_settings

_IO = "Inputs and outputs"
_ENVELOPE = "Sweep and envelope"

# every budget with what it bounds, from compare's own table (N: the number given)
_BUDGET_HELP = (
    "Error budget of the validity envelope: "
    + ", ".join(f"{name}=N{unit} ({words.replace('{value:g}', 'N')})" for name, (_, unit, _, words) in BUDGETS.items())
    + f" (default: {DEFAULT_BUDGET})."
)


@with_settings(CompareSettings, panel="Options")
def compare_command(
    out: Annotated[
        Path, typer.Option("-o", "--out", help="Report folder (report.html, metrics.json, PNGs).", rich_help_panel=_IO)
    ],
    low: Annotated[Optional[Path], typer.Argument(help="Coarse mesh with UVs (both paths are made from it).")] = None,
    height: Annotated[
        Optional[Path],
        typer.Option("--height", help="Height map: the bump path's map and LOW's displacement.", rich_help_panel=_IO),
    ] = None,
    bump_from: Annotated[
        Optional[Path],
        typer.Option("--bump-from", help="Coarse mesh of the bump path (instead of LOW).", rich_help_panel=_IO),
    ] = None,
    normal_map: Annotated[
        Optional[Path],
        typer.Option(
            "--normal-map",
            help="Tangent-space normal map for the bump path (relief bake's normal.png).",
            rich_help_panel=_IO,
        ),
    ] = None,
    disp_from: Annotated[
        Optional[Path],
        typer.Option("--disp-from", help="Already-displaced mesh for the displacement path.", rich_help_panel=_IO),
    ] = None,
    scene: Annotated[
        Optional[Path],
        typer.Option(
            "--scene",
            help="Scene template (TOML/JSON): its camera, lights, "
            "ambient, up, ground and material are used (the options that set "
            "those are refused with it).",
            rich_help_panel=_IO,
        ),
    ] = None,
    sweep: Annotated[
        Optional[list[str]],
        typer.Option(
            "--sweep",
            help="NAME=START:STOP:COUNT (or NAME=a,b,c); NAME in "
            + ", ".join(SWEEP_PARAMETERS)
            + ". Repeat for a grid.",
            rich_help_panel=_ENVELOPE,
        ),
    ] = None,
    budget: Annotated[Optional[str], typer.Option("--budget", help=_BUDGET_HELP, rich_help_panel=_ENVELOPE)] = None,
    envelope_metric: Annotated[
        Optional[str],
        typer.Option(
            "--envelope-metric",
            help="Instead of --budget: any error group.key of docs/metrics.md (e.g. "
            "image.rmse_object); worst case over sweep axes beyond amplitude and one angle.",
            rich_help_panel=_ENVELOPE,
        ),
    ] = None,
    envelope_threshold: Annotated[
        Optional[float],
        typer.Option(
            "--envelope-threshold",
            help="With --envelope-metric: the largest acceptable error (default: "
            f"{parse_budget(DEFAULT_BUDGET).threshold:g}, the default budget's).",
            rich_help_panel=_ENVELOPE,
        ),
    ] = None,
    *,
    settings: CompareSettings,
) -> None:
    """Quantify what bump mapping gets wrong against true displacement, with an HTML report."""
    # the stage is imported here, not with the module, so that `relief compare --help` stays fast
    from ..compare import compare_files

    if low is not None and bump_from is not None:
        raise InputError("give the coarse mesh once: either LOW or --bump-from LOW")
    low = low if low is not None else bump_from
    if low is None:
        raise InputError("no coarse mesh: give LOW (relief compare LOW --height MAP -o DIR) or --bump-from LOW")
    with progress_bar("compare") as cb:
        doc = compare_files(
            low,
            out,
            height=height,
            normal_map=normal_map,
            high=disp_from,
            scene=scene,
            settings=settings,
            sweep=tuple(sweep or ()),
            budget=budget,
            envelope_metric=envelope_metric,
            envelope_threshold=envelope_threshold,
            progress=cb,
        )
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
