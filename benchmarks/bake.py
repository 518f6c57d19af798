"""Benchmark of ``reliefkit.bake``: spot displaced to ~1.5M triangles baked onto spot at 2048^2.

Prints, in one run on one machine:

- our bake (normal + height, tangent space, 1 sample, padding 8) in seconds, with its phases;
- the floor: the bare Open3D ``cast_rays`` of the same rays (same count, same
  origins and directions) on a fresh Embree scene of HIGH, once cold (the first
  query builds the BVH, which our bake also pays) and once warm, and our time
  over each;
- the same warm cast in the bake's chunks of rays (``_CHUNK`` per call), the
  figure to hold the bake's "rays" phase against;
- with ``--repeat N`` (default 3) the best of N runs of both, since the machine is shared,
  and the first bake of the process on its own (it also loads the compiled kernels, once per process);
- peak resident memory of this process;
- optionally Blender 3.4 Cycles' bake of the same pair at the same settings
  (``--blender``; capped by ``--blender-timeout`` seconds).

HIGH: tests/data/spot.obj displaced by skimage's brick photograph (luminance,
scale 0.01 mesh units, midlevel 0.5), midpoint subdivision level 4
(5,856 x 4^4 = 1,499,136 triangles), made with :func:`reliefkit.displace.displace`.

Usage::

    python benchmarks/bake.py [--size 2048] [--level 4] [--repeat 3] [--blender] [--blender-timeout 900]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _bare_rays(high, low, settings, front: float) -> tuple[np.ndarray, object]:
    """The very rays our bake casts (texel centres, LOW's interpolated normals), and a fresh scene of HIGH."""
    from reliefkit.bake._bake import _Low
    from reliefkit.bake._high import HighSurface
    from reliefkit.bake._raster import rasterize, texel_triangles

    surface = HighSurface(high, normals=False)  # the floor needs no normals
    shape = settings.shape
    frags = rasterize(texel_triangles(low.corner_uvs(), shape), shape, (0, shape[0]))
    table = _Low(low, None, center=surface.center, tangent=False)
    _, rays, _ = table.rays(frags.face, frags.bary, front)
    return rays, surface


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=2048)
    parser.add_argument("--level", type=int, default=4)
    parser.add_argument("--front", type=float, default=0.02)
    parser.add_argument("--rear", type=float, default=0.02)
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="best of N for our bake and for the floor (the machine is shared: the minimum is the least disturbed run)",
    )
    parser.add_argument("--blender", action="store_true", help="also time Blender's Cycles bake")
    parser.add_argument("--blender-timeout", type=float, default=900.0)
    args = parser.parse_args()

    import open3d as o3d  # imported up front: its ~1 s import is start-up, not bake time
    import skimage.data

    from reliefkit import load_mesh

    t0 = time.perf_counter()
    from reliefkit.bake import BakeSettings, bake  # start-up too (Open3D, scipy): printed

    t_import = time.perf_counter() - t0
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import Texture

    low = load_mesh(ROOT / "tests" / "data" / "spot.obj")
    brick = Texture(skimage.data.brick().astype(np.float32) / 255.0)
    t0 = time.perf_counter()
    high = displace(low, height=brick, settings=DisplaceSettings(scale=0.01, scheme="midpoint", level=args.level)).mesh
    t_displace = time.perf_counter() - t0
    rss_before = _peak_rss_mb()
    settings = BakeSettings(
        maps=("normal", "height"), size=args.size, samples=1, front=args.front, rear=args.rear, padding=8
    )
    runs = []
    for _ in range(max(1, args.repeat)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # spot's UVs reach slightly outside [0, 1]
            t0 = time.perf_counter()
            result = bake(high, low, settings=settings)
            runs.append((time.perf_counter() - t0, result.summary()))  # not the result: its maps are large
        del result
    t_bake, summary = min(runs, key=lambda r: r[0])
    rss_bake = _peak_rss_mb()

    # the floor: the very same rays as the bake casts, bare, on a fresh Embree scene of HIGH each time
    from reliefkit.bake._bake import _CHUNK

    cold, warm, warm_chunked = [], [], []
    for _ in range(max(1, args.repeat)):
        rays, surface = _bare_rays(high, low, settings, args.front)
        tensor = o3d.core.Tensor.from_numpy(rays)
        t0 = time.perf_counter()
        surface.scene.cast_rays(tensor)  # the first query builds Embree's BVH
        cold.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        surface.scene.cast_rays(tensor)
        warm.append(time.perf_counter() - t0)
        # in the bake's chunks too, to compare with the bake's "rays" phase call for call (on this
        # shared 2-core machine the two differed by less than the run-to-run noise)
        t0 = time.perf_counter()
        for c0 in range(0, len(rays), _CHUNK):
            surface.scene.cast_rays(o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays[c0 : c0 + _CHUNK])))
        warm_chunked.append(time.perf_counter() - t0)
        del surface, tensor
    t_rays_cold, t_rays = min(cold), min(warm)

    report = {
        "high_faces": high.n_faces,
        "low_faces": low.n_faces,
        "size": args.size,
        "rays": summary["stats"]["rays"],
        "bare_rays_cast": len(rays),
        "repeat": args.repeat,
        "import_reliefkit_bake_seconds": round(t_import, 3),
        "displace_seconds": round(t_displace, 3),
        "bake_seconds": round(t_bake, 3),
        "bake_seconds_all_runs": [round(t, 3) for t, _ in runs],
        # the first run of a process also pays Open3D's first use
        "first_bake_seconds_in_process": round(runs[0][0], 3),
        "first_bake_over_bare_rays_with_bvh_build": None,
        "bare_cast_rays_seconds_with_bvh_build": round(t_rays_cold, 3),
        "bare_cast_rays_seconds": round(t_rays, 3),
        "bake_over_bare_rays": round(t_bake / t_rays, 2),
        "bake_over_bare_rays_with_bvh_build": round(t_bake / t_rays_cold, 2),
        "bare_cast_rays_seconds_in_bake_chunks": round(min(warm_chunked), 3),
        "bvh_build_seconds_estimate": round(t_rays_cold - t_rays, 3),
        "target_bake_over_bare_rays": 1.5,
        "bake_phases": {k: round(v, 3) for k, v in summary["timings"].items()},
        "miss_rate": summary["stats"]["miss_rate"],
        "peak_rss_mb_before_bake": round(rss_before, 1),
        "peak_rss_mb_after_bake": round(rss_bake, 1),
    }
    report["first_bake_over_bare_rays_with_bvh_build"] = round(runs[0][0] / t_rays_cold, 2)
    if args.blender:
        sys.path.insert(0, str(ROOT / "tests" / "data" / "blender"))
        from bake_make_fixture import run_blender

        try:
            _, info = run_blender(high, low, args.size, args.front, args.rear, timeout=args.blender_timeout)
            report["blender_bake_seconds"] = round(info["bake_seconds"], 3)
            report["blender_wall_seconds"] = round(info["wall_seconds"], 3)
            report["blender_over_ours"] = round(info["bake_seconds"] / t_bake, 2)
            report["target_blender_over_ours"] = 3.0
        except Exception as exc:  # timeout or no Blender: report, do not fail the benchmark
            report["blender"] = f"not measured: {type(exc).__name__}: {exc}"
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
