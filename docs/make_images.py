"""Regenerate the pictures in README.md (docs/images/) from shipped or bundled data.

    python docs/make_images.py            # ~2 minutes on 2 cores

Spot (tests/data, CC0) with ``relief demo``'s height map (scikit-image's brick photograph
inverted, so that the bricks stand above the mortar, and tiled 3 x 3), and pymeshlab's
bunny10k_textured with gravel: displacement vs the baked normal map under one light, as the
demo makes and renders them,
then ``compare_files`` amplitude sweeps (strips of displaced | bump | |B-D| | FLIP |
error masks at the largest amplitude, and every metric against amplitude), the top of
spot's report (its verdict and five error panels) as headless Chromium shows it, and the
validity envelope over amplitude x view angle.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "images"


def strip(paths: list[Path], dest: Path) -> None:
    ims = [Image.open(p).convert("RGB") for p in paths]
    canvas = Image.new("RGB", (sum(i.width for i in ims), max(i.height for i in ims)), "white")
    x = 0
    for im in ims:
        canvas.paste(im, (x, 0))
        x += im.width
    canvas.save(dest, optimize=True)


def report_top(report: Path, dest: Path, *, size=(1280, 1000)) -> bool:
    """Screenshot of the top of ``report`` (an HTML file) by headless Chromium; False without Chromium."""
    chromium = shutil.which("chromium")
    if chromium is None:
        print(f"chromium not found: {dest.name} not updated (apt-get install chromium)")
        return False
    with tempfile.TemporaryDirectory(prefix="reliefkit-chromium-") as profile:
        subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--hide-scrollbars",
                f"--user-data-dir={profile}",
                f"--screenshot={dest}",
                f"--window-size={size[0]},{size[1]}",
                report.resolve().as_uri(),
            ],
            check=True,
            timeout=120,
            capture_output=True,
        )
    Image.open(dest).convert("RGB").save(dest, optimize=True)  # the screenshot's alpha channel is all opaque
    return True


def main() -> None:
    import pymeshlab
    import skimage.data

    from reliefkit.bake import BakeSettings, bake_files
    from reliefkit.cli._demo import SCALE, brick_height
    from reliefkit.compare import CompareSettings, compare_files
    from reliefkit.displace import DisplaceSettings, displace_files
    from reliefkit.render import RenderSettings, render_files
    from reliefkit.textures import save_texture

    OUT.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="reliefkit-images-"))
    spot = ROOT / "tests" / "data" / "spot.obj"
    bunny = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny10k_textured.obj"
    brick = save_texture(brick_height(), tmp / "brick_height.png")  # the demo's own
    gravel = save_texture(skimage.data.gravel(), tmp / "gravel.png")

    # displacement path vs bump path (baked normal map), same camera and light: the demo's settings
    displace_files(
        spot, tmp / "spot_d.ply", height=brick, settings=DisplaceSettings(scale=SCALE, scheme="loop", level=4)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's UVs poke 0.4% outside [0, 1] (BakeWarning)
        bake_files(
            tmp / "spot_d.ply",
            spot,
            tmp / "bake",
            settings=BakeSettings(maps=("normal",), size=1024, front="1%", rear="1%", hit="nearest", padding=8),
        )
    view = RenderSettings(
        lights=((60.0, 35.0),), azimuth=35.0, elevation=15.0, width=512, height=512, up="y", ground=True
    )
    render_files(tmp / "spot_d.ply", tmp / "disp.png", settings=view)
    render_files(spot, tmp / "nmap.png", normal_map=tmp / "bake" / "normal.png", settings=view)
    strip([tmp / "disp.png", tmp / "nmap.png"], OUT / "render_spot_displaced_vs_normal_map.png")

    # compare sweeps: camera and key light from the same side, so the relief is lit; spot at the demo's level 4
    # (1.5M triangles), not one edge per texel of its 1536-texel map (7.6M)
    cases = {"spot_brick": (spot, brick, 0.08, 35.0, 4), "bunny_gravel": (bunny, gravel, 0.6, 30.0, None)}
    for name, (mesh, height, amp, cam_az, level) in cases.items():
        folder = tmp / name
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            compare_files(
                mesh,
                folder,
                height=height,
                sweep=(f"amplitude=0:{amp}:5",),
                settings=CompareSettings(
                    up="y",
                    width=256,
                    height_px=256,
                    camera_azimuth=cam_az,
                    camera_elevation=15.0,
                    light_azimuth=cam_az + 35.0,
                    light_elevation=35.0,
                    level=level,
                ),
            )
        strip([folder / f"p04_{k}.png" for k in ("disp", "bump", "diff", "flip", "masks")], OUT / f"compare_{name}.png")
        shutil.copy(folder / "sweep_amplitude.png", OUT / f"sweep_{name}.png")
        if name == "spot_brick":
            report_top(folder / "report.html", OUT / "report_top.png")
    env = tmp / "envelope"
    compare_files(
        spot,
        env,
        height=brick,
        sweep=("amplitude=0:0.16:5", "view_angle=10:80:4"),
        settings=CompareSettings(
            up="y", width=128, height_px=128, camera_azimuth=35.0, light_azimuth=70.0, light_elevation=35.0, level=4
        ),
        envelope_threshold=0.01,
    )
    shutil.copy(env / "envelope.png", OUT / "envelope_spot.png")
    shutil.rmtree(tmp, ignore_errors=True)
    print(f"wrote {', '.join(sorted(p.name for p in OUT.glob('*.png')))} to {OUT}")


if __name__ == "__main__":
    main()
