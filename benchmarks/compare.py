"""Benchmark and real-data run of ``relief compare``: spot with brick, bunny10k_textured with gravel.

For each input, an amplitude sweep (``compare_files``) at the given render size writes a full report
(``report.html``, ``metrics.json``, PNGs) to ``benchmarks/out/compare/<name>/``, and one amplitude x
view-angle grid on spot draws the validity envelope. Prints, per run: seconds in total, per sweep
point (displacement, the renders, the metrics) and for the pictures and report, the displaced face
count, and the main metrics at the largest amplitude.

Inputs: tests/data/spot.obj (Y up) with skimage.data.brick(); pymeshlab's
``bunny10k_textured.obj`` (Y up) with skimage.data.gravel(); both maps 512 x 512 gray, used as
height maps with midlevel 0.5 and adaptive midpoint subdivision to one texel (``max_edge="auto"``).

Usage::

    python benchmarks/compare.py [--size 256] [--points 5] [--quick] [--envelope 10]
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out" / "compare"


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _inputs(tmp: Path) -> dict:
    import pymeshlab
    import skimage.data

    from reliefkit.textures import save_texture

    tmp.mkdir(parents=True, exist_ok=True)
    save_texture(skimage.data.brick().astype(np.float32) / 255.0, tmp / "brick.png", bit_depth=8)
    save_texture(skimage.data.gravel().astype(np.float32) / 255.0, tmp / "gravel.png", bit_depth=8)
    bunny = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny10k_textured.obj"
    return {
        # name: (mesh, height map, amplitude sweep end, camera azimuth, light azimuth)
        "spot_brick": (ROOT / "tests" / "data" / "spot.obj", tmp / "brick.png", 0.04, 60.0, 150.0),
        "bunny_gravel": (bunny, tmp / "gravel.png", 0.6, 70.0, 140.0),
    }


def _summary(doc: dict) -> dict:
    last = doc["records"][-1]
    m = last["metrics"]
    return {
        "amplitude": last["params"]["settings"]["amplitude"],
        "disp_faces": last["params"]["disp_path"]["faces"],
        "silhouette_px": m["silhouette"]["pixels"],
        "silhouette_1-IoU": round(m["silhouette"]["one_minus_iou"], 4),
        "shadow_1-IoU": round(m["cast_shadow"]["one_minus_iou"], 4),
        "shadow_roughness": round(m["cast_shadow"]["border_roughness"], 4),
        "self_shadow_rate": round(m["self_shadow"]["rate"], 4),
        "averted_rate": round(m["averted"]["rate"], 4),
        "rmse": round(m["image"]["rmse"], 4),
        "ssim": round(m["image"]["ssim"], 4),
        "flip": round(m["image"]["flip_mean"], 4),
        "parallax_ratio": m["grazing"]["parallax_ratio"],
        "attribution_mse_%": {k: round(m["attribution"][k]["mse_share"], 1) for k in m["attribution"]["order"]},
    }


def _timings(doc: dict) -> dict:
    secs = [r["timings"] for r in doc["records"]]
    return {
        "total": round(doc["timings"]["total"], 2),
        "per_point_surfaces": round(float(np.mean([s["surfaces"] for s in secs])), 3),
        "per_point_render": round(float(np.mean([s["render"] for s in secs])), 3),
        "per_point_metrics": round(float(np.mean([s["metrics"] for s in secs])), 3),
        "pictures_and_report": round(doc["timings"]["total"] - sum(sum(s.values()) for s in secs), 2),
    }


def main() -> None:
    from reliefkit.compare import CompareSettings, compare_files

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=256, help="render width and height, pixels")
    ap.add_argument("--points", type=int, default=5, help="amplitude sweep points")
    ap.add_argument("--quick", action="store_true", help="skip the envelope grid")
    ap.add_argument("--envelope", type=int, default=10, help="points per axis of the amplitude x view-angle envelope")
    args = ap.parse_args()
    inputs = _inputs(OUT / "inputs")
    results = {}
    for name, (mesh, height, amp, cam_az, light_az) in inputs.items():
        t0 = time.perf_counter()
        doc = compare_files(
            mesh,
            OUT / name,
            height=height,
            sweep=(f"amplitude=0:{amp}:{args.points}",),
            settings=CompareSettings(
                up="y",
                width=args.size,
                height_px=args.size,
                camera_azimuth=cam_az,
                camera_elevation=20.0,
                light_azimuth=light_az,
                light_elevation=35.0,
                terminator_fix=True,
            ),
        )
        results[name] = {
            "seconds": _timings(doc),
            "wall": round(time.perf_counter() - t0, 2),
            "at_max_amplitude": _summary(doc),
            "report": str(OUT / name / "report.html"),
        }
        print(json.dumps({name: results[name]}, indent=1), flush=True)
    if not args.quick:
        mesh, height, amp, cam_az, light_az = inputs["spot_brick"]
        # the target envelope: 10 amplitudes x 10 view angles at --size, whole compare_files call timed
        n = args.envelope
        t0 = time.perf_counter()
        doc = compare_files(
            mesh,
            OUT / "spot_envelope",
            height=height,
            sweep=(f"amplitude=0:{2 * amp}:{n}", f"view_angle=0:80:{n}"),
            settings=CompareSettings(
                up="y",
                width=args.size,
                height_px=args.size,
                camera_azimuth=cam_az,
                light_azimuth=light_az,
                light_elevation=35.0,
            ),
            budget="outline=1px",
        )
        env = doc["envelope"]
        results["spot_envelope"] = {
            "grid": f"{n} x {n} at {args.size} px",
            "wall_s": round(time.perf_counter() - t0, 2),
            "seconds": _timings(doc),
            "ratio": [round(r, 4) for r in env["ratio"]],
            "angles": env["angles"],
            "max_valid_amplitude": env["max_valid_amplitude"],
        }
        print(json.dumps({"spot_envelope": results["spot_envelope"]}, indent=1), flush=True)
    print(json.dumps({"peak_rss_mb": round(_peak_rss_mb(), 1)}))


if __name__ == "__main__":
    main()
