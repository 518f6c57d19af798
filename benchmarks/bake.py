"""Benchmark of ``reliefkit.bake``: spot displaced to ~1.5M triangles baked onto spot at 2048^2.

Prints, in one run on one machine:

- our bake (normal + height, tangent space, 1 sample, padding 8) in seconds, with its phases;
- the floor: the bare Open3D ``cast_rays`` of the same rays (same count, same
  origins and directions) on a fresh Embree scene of HIGH, once cold (the first
  query builds the BVH, which our bake also pays) and once warm;
- peak resident memory of this process;
- optionally Blender 3.4 Cycles' bake of the same pair at the same settings
  (``--blender``; capped by ``--blender-timeout`` seconds).

HIGH: tests/data/spot.obj displaced by skimage's brick photograph (luminance,
scale 0.01 mesh units, midlevel 0.5), midpoint subdivision level 4
(5,856 x 4^4 = 1,499,136 triangles), made with :func:`reliefkit.displace.displace`.

Usage::

    python benchmarks/bake.py [--size 2048] [--level 4] [--blender] [--blender-timeout 900]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=2048)
    parser.add_argument("--level", type=int, default=4)
    parser.add_argument("--front", type=float, default=0.02)
    parser.add_argument("--rear", type=float, default=0.02)
    parser.add_argument("--blender", action="store_true", help="also time Blender's Cycles bake")
    parser.add_argument("--blender-timeout", type=float, default=900.0)
    args = parser.parse_args()

    import open3d  # noqa: F401  (imported up front: its ~1 s import is start-up, not bake time)
    import skimage.data

    from reliefkit import load_mesh
    from reliefkit.bake import BakeSettings, bake
    from reliefkit.bake._bake import _Sampler
    from reliefkit.bake._high import HighSurface
    from reliefkit.bake._raster import rasterize, texel_triangles
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import Texture

    low = load_mesh(ROOT / "tests" / "data" / "spot.obj")
    brick = Texture(skimage.data.brick().astype(np.float32) / 255.0)
    t0 = time.perf_counter()
    high = displace(low, height=brick, settings=DisplaceSettings(scale=0.01, scheme="midpoint", level=args.level)).mesh
    t_displace = time.perf_counter() - t0
    rss_before = _peak_rss_mb()
    settings = BakeSettings(maps=("normal", "height"), size=args.size, samples=1, front=args.front, rear=args.rear,
                            padding=8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's UVs reach slightly outside [0, 1]
        t0 = time.perf_counter()
        result = bake(high, low, settings=settings)
        t_bake = time.perf_counter() - t0
    rss_bake = _peak_rss_mb()

    # the floor: the very same rays as _bake._shoot makes, cast bare on a fresh scene of HIGH
    import open3d as o3d

    surface = HighSurface(high)
    shape = settings.shape
    frags = rasterize(texel_triangles(low.corner_uvs(), shape), shape, (0, shape[0]))
    sampler = _Sampler(low, None, tangent=False)
    p = sampler.interpolate(frags.face, frags.bary, low.vertices)
    n = sampler.interpolate(frags.face, frags.bary, sampler.normals)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    rays = np.empty((len(p), 6), np.float32)
    rays[:, :3] = p + args.front * n - surface.center
    rays[:, 3:] = -n
    tensor = o3d.core.Tensor.from_numpy(rays)
    t0 = time.perf_counter()
    surface.scene.cast_rays(tensor)  # the first query builds Embree's BVH
    t_rays_cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    surface.scene.cast_rays(tensor)
    t_rays = time.perf_counter() - t0

    report = {
        "high_faces": high.n_faces,
        "low_faces": low.n_faces,
        "size": args.size,
        "rays": result.stats["rays"],
        "bare_rays_cast": len(rays),
        "displace_seconds": round(t_displace, 3),
        "bake_seconds": round(t_bake, 3),
        "bare_cast_rays_seconds_with_bvh_build": round(t_rays_cold, 3),
        "bare_cast_rays_seconds": round(t_rays, 3),
        "bake_over_bare_rays": round(t_bake / t_rays, 2),
        "bake_over_bare_rays_with_bvh_build": round(t_bake / t_rays_cold, 2),
        "bake_phases": {k: round(v, 3) for k, v in result.stats["timings"].items()},
        "miss_rate": result.stats["miss_rate"],
        "peak_rss_mb_before_bake": round(rss_before, 1),
        "peak_rss_mb_after_bake": round(rss_bake, 1),
    }
    if args.blender:
        sys.path.insert(0, str(ROOT / "tests" / "data" / "blender"))
        from bake_make_fixture import run_blender

        try:
            _, info = run_blender(high, low, args.size, args.front, args.rear, timeout=args.blender_timeout)
            report["blender_bake_seconds"] = round(info["bake_seconds"], 3)
            report["blender_wall_seconds"] = round(info["wall_seconds"], 3)
            report["blender_over_ours"] = round(info["bake_seconds"] / t_bake, 2)
        except Exception as exc:  # timeout or no Blender: report, do not fail the benchmark
            report["blender"] = f"not measured: {type(exc).__name__}: {exc}"
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
