"""``relief demo``: every stage end to end on data the package ships or generates.

Spot the cow (shipped, CC0) is displaced by a height map made from scikit-image's
brick photograph (:func:`brick_height`), the displaced mesh is baked back onto
Spot as normal/height/bump maps, both paths are rendered under the same light,
and ``relief compare`` measures the difference twice: height-map bump shading
against displacement over an amplitude sweep (``compare/``), and the baked normal
map on coarse Spot against the demo's displaced mesh (``compare_normal_map/``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .._atomic import write_error
from ..errors import InputError
from ._progress import console, progress_bar

DATA = Path(__file__).resolve().parent.parent / "data"
SCALE = 0.03  # displacement of the brick height map, mesh units (Spot is about 2 units tall)
#: Copies of the brick photograph across the height map (and so across Spot's UV square), per side.
BRICK_TILES = 3


def brick_height():
    """The demo's height map: scikit-image's brick photograph inverted and tiled ``BRICK_TILES`` times a side.

    The photograph's mortar is bright and its bricks dark, so taken as height as it
    is (height = luminance) the mortar stands out as ridges and the bricks sink
    between them, which reads as cracks; inverted (height = 1 - luminance) the
    bricks stand above sunken joints. Tiled 3 x 3 over Spot's UV atlas, each part
    of the cow carries rows of whole bricks rather than a few long grooves.

    Returns
    -------
    ndarray of shape (1536, 1536), uint8
        Row 0 at the top, as every image (docs/conventions.md); 255 is the highest.
    """
    import numpy as np
    import skimage.data

    return np.tile(255 - skimage.data.brick(), (BRICK_TILES, BRICK_TILES))


def _say(text: str) -> None:
    console.print(text, highlight=False)


def demo_command(
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the demo's outputs.")] = Path("relief-demo"),
    level: Annotated[int, typer.Option("--level", help="Subdivision level of the displaced mesh.")] = 4,
    size: Annotated[int, typer.Option("--size", help="Baked map size in texels.")] = 1024,
    image: Annotated[int, typer.Option("--image", help="Rendered image size in pixels.")] = 512,
    quick: Annotated[bool, typer.Option("--quick", help="Displace only (skip bake, render and compare).")] = False,
) -> None:
    """Displace Spot by a brick height map, bake it back, render both paths and compare them."""
    from ..displace import DisplaceSettings, displace_files
    from ..textures import save_texture

    _check_options(out, level, size, image, quick)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a read-only or full file system: one line, as for any output
        raise write_error(out, exc) from None
    low = DATA / "spot.obj"
    height = save_texture(brick_height(), out / "brick_height.png")
    with progress_bar("displace") as cb:
        s = displace_files(
            low,
            out / "spot_displaced.ply",
            height=height,
            progress=cb,
            settings=DisplaceSettings(scale=SCALE, midlevel=0.5, scheme="loop", level=level),
        )
    _say(
        f"displace: spot.obj ({s['faces_in']:,} faces) + {height.name} -> {s['outputs'][0]} "
        f"({s['faces_out']:,} faces, max displacement {s['max_displacement']:.4f}, "
        f"watertight {'yes' if s['watertight'] else 'no'}, {s['timings']['total']:.2f} s)"
    )
    if not quick:
        _bake_render_compare(out, low, height, level, size, image)
    _say(f"demo outputs are in {out.resolve()}")


def _check_options(out: Path, level: int, size: int, image: int, quick: bool) -> None:
    """Check every option with the stages' own checks before anything is written.

    Each stage would refuse a bad value only once the stages before it had
    written their files, leaving a partial demo behind.

    Raises
    ------
    InputError
        ``out`` is an existing file, or a stage refuses ``level``, ``size`` or
        ``image`` (the comparison renders at ``image // 2`` pixels).
    """
    from ..displace import DisplaceSettings

    if out.exists() and not out.is_dir():
        raise InputError(f"-o {out} is an existing file; the demo writes a folder: give a new or existing folder")
    try:
        DisplaceSettings(scale=SCALE, midlevel=0.5, scheme="loop", level=level)
    except InputError as exc:
        raise InputError(f"--level: {exc}") from None
    if quick:  # nothing is baked, rendered or compared
        return
    from ..bake import BakeSettings
    from ..compare import MIN_IMAGE_PX, CompareSettings

    try:
        BakeSettings(size=size)
    except InputError as exc:
        raise InputError(f"--size: {exc}") from None
    try:
        CompareSettings(width=image // 2, height_px=image // 2)
    except InputError as exc:
        # too small or too large: say the bound that was crossed
        fix = f"use --image {2 * MIN_IMAGE_PX} or more" if image < 2 * MIN_IMAGE_PX else "use a smaller --image"
        raise InputError(f"--image {image}: the comparison renders at half of it, and {exc}; {fix}") from None


def _bake_render_compare(out: Path, low: Path, height: Path, level: int, size: int, image: int) -> None:
    from ..bake import BakeSettings, BakeWarning, bake_files
    from ._warnings import advice_warnings
    from ..compare import CompareSettings, compare_files
    from ..render import RenderSettings, render_files

    displaced = out / "spot_displaced.ply"
    # nearest, not first: at 1% front a few of spot's rays start behind another part (the snout) and would
    # read its back face (BakeWarning); the nearest hit to LOW is the relief above each texel
    with advice_warnings(BakeWarning), progress_bar("bake") as cb:
        b = bake_files(
            displaced,
            low,
            out / "bake",
            gltf=out / "spot_normal_mapped.glb",
            settings=BakeSettings(
                maps=("normal", "height", "bump"), size=size, front="1%", rear="1%", hit="nearest", padding=8
            ),
            progress=cb,
        )
    _say(
        f"bake: {displaced.name} onto spot.obj at {size}x{size} -> {out / 'bake'} "
        f"(normal, height, bump; miss rate {b['stats']['miss_rate']:.2%}) and {out / 'spot_normal_mapped.glb'}"
    )
    view = RenderSettings(
        lights=((60.0, 35.0),), azimuth=35.0, elevation=15.0, width=image, height=image, up="y", ground=True
    )
    with progress_bar("render") as cb:
        render_files(displaced, out / "render_displaced.png", settings=view, progress=cb)
        render_files(
            low, out / "render_normal_map.png", normal_map=out / "bake" / "normal.png", settings=view, progress=cb
        )
    _say(
        f"render: {out / 'render_displaced.png'} (true displacement) and {out / 'render_normal_map.png'} "
        "(coarse Spot with the baked normal map), same camera and light"
    )
    # camera and key light from the same side, so that the relief is lit
    looks = dict(
        up="y",
        width=image // 2,
        height_px=image // 2,
        camera_azimuth=35.0,
        camera_elevation=15.0,
        light_azimuth=70.0,
        light_elevation=35.0,
    )
    with progress_bar("compare") as cb:
        c = compare_files(
            low,
            out / "compare",
            height=height,
            # the sweep sets the amplitude (an amplitude here is refused); the displaced mesh's level, not one
            # edge per texel of the 1536-texel map (7.6M faces)
            settings=CompareSettings(level=level, **looks),
            sweep=("amplitude=0:0.08:3",),
            progress=cb,
        )
    _say(
        f"compare: bump vs displacement report -> {out / 'compare' / 'report.html'} "
        f"({len(c.get('records', []))} sweep points, metrics.json beside it)"
    )
    with progress_bar("compare the baked map") as cb:
        # what the demo baked, judged against what it displaced: the normal-mapped coarse Spot
        # versus the demo's displaced mesh (not a fresh displacement of the height map)
        n = compare_files(
            low,
            out / "compare_normal_map",
            normal_map=out / "bake" / "normal.png",
            high=displaced,
            settings=CompareSettings(**looks),
            progress=cb,
        )
    flip = (n.get("records") or [{}])[0].get("metrics", {}).get("image", {}).get("flip_mean")
    _say(
        f"compare: baked normal map vs displaced mesh -> {out / 'compare_normal_map' / 'report.html'}"
        + (f" (mean FLIP {flip:.3f})" if isinstance(flip, float) else "")
    )


def register(app: typer.Typer) -> None:
    app.command("demo")(demo_command)
