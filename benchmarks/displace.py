"""Benchmark: displace Spot by brick to ~1.5M and ~6M triangles.

Prints seconds and peak resident memory for subdivision and displacement
separately, each size in a fresh process (peak RSS is per process), and, in the
same process, the cost of the same subdivision by libigl (``igl.upsample``) as the
floor a C++ library sets for the work.

    python benchmarks/displace.py            # levels 4 and 5, midpoint and loop
    python benchmarks/displace.py --level 4 --scheme loop
    python benchmarks/displace.py --load-ply  # load_mesh of HIGH (level 4, 1,499,136 triangles) as binary PLY

``--load-ply`` writes HIGH (midpoint level 4, as benchmarks/bake.py makes it) as
binary PLY with and without UVs, then times ``load_mesh`` (the vectorised PLY
reader) against the general trimesh path it falls back to, best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child(level: int, scheme: str) -> dict:
    import numpy as np
    import skimage.data

    import reliefkit as rk
    from reliefkit.displace import DisplaceSettings, corner_heights, refine_uniform
    from reliefkit.textures import as_texture

    low = rk.load_mesh(ROOT / "tests" / "data" / "spot.obj")
    height = as_texture(skimage.data.brick())
    settings = DisplaceSettings(scheme=scheme, level=level, scale=0.02)
    # import libigl (vertex_normals) before timing: a one-off ~0.5 s that is not the work
    rk.vertex_normals(low.vertices[:3], low.faces[:1] * 0 + np.arange(3))
    rss0 = _rss_mb()
    t0 = time.perf_counter()
    normals = rk.vertex_normals(low.vertices, low.faces)
    refined = refine_uniform(low, np.hstack([low.vertices, normals]), scheme=scheme, level=level)
    t1 = time.perf_counter()
    rss1 = _rss_mb()
    m = refined.mesh
    d = refined.domain[:, 3:6]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    h = corner_heights(m, height, settings=settings)
    displaced = m.vertices + (settings.scale * (h - settings.midlevel))[:, None] * d
    t2 = time.perf_counter()
    rss2 = _rss_mb()
    watertight = rk.mesh.is_watertight(m.faces)
    t3 = time.perf_counter()
    import igl

    t4 = time.perf_counter()
    igl.upsample(low.vertices, low.faces, level) if scheme == "midpoint" else igl.loop(low.vertices, low.faces, level)
    t5 = time.perf_counter()
    return {
        "level": level,
        "scheme": scheme,
        "faces": int(m.n_faces),
        "vertices": int(len(displaced)),
        "subdivide_s": t1 - t0,
        "displace_s": t2 - t1,
        "watertight_check_s": t3 - t2,
        "rss_start_mb": rss0,
        "rss_after_subdivide_mb": rss1,
        "rss_peak_mb": rss2,
        "igl_same_subdivision_s": t5 - t4,
        "watertight": bool(watertight),
    }


def load_ply(level: int, repeat: int) -> None:
    import tempfile

    import skimage.data

    import reliefkit as rk
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.mesh._io import _load_trimesh
    from reliefkit.textures import as_texture

    low = rk.load_mesh(ROOT / "tests" / "data" / "spot.obj")
    settings = DisplaceSettings(scale=0.01, scheme="midpoint", level=level)
    high = displace(low, height=as_texture(skimage.data.brick()), settings=settings).mesh
    _load_trimesh(ROOT / "tests" / "data" / "spot.obj")  # import trimesh before timing
    print(f"{'file':>14} {'MB':>6} {'faces':>11} {'load_mesh s':>12} {'trimesh path s':>15}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, mesh in (("with UVs", high), ("without UVs", high.replace(uvs=None, uv_faces=None))):
            path = rk.save_mesh(mesh, Path(tmp) / "high.ply")
            fast = min(_seconds(rk.load_mesh, path) for _ in range(repeat))
            general = min(_seconds(_load_trimesh, path) for _ in range(repeat))
            print(f"{name:>14} {path.stat().st_size / 1e6:>6.1f} {mesh.n_faces:>11,} {fast:>12.3f} {general:>15.3f}")


def _seconds(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--level", type=int, action="append")
    ap.add_argument("--scheme", choices=["midpoint", "loop"], help="one scheme only (default: both)")
    ap.add_argument("--load-ply", action="store_true", help="time load_mesh of HIGH written as binary PLY")
    ap.add_argument("--repeat", type=int, default=3, help="repeats for --load-ply (best is reported)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.load_ply:
        load_ply((args.level or [4])[0], args.repeat)
        return
    levels = args.level or [4, 5]
    if args.child:
        print(json.dumps(child(levels[0], args.scheme)))
        return
    print(
        f"{'level':>5} {'scheme':>8} {'faces':>11} {'subdivide s':>12} {'displace s':>11} {'total s':>8} "
        f"{'peak RSS MB':>12} {'igl same s':>11}"
    )
    for level in levels:
        for scheme in ["midpoint", "loop"] if args.scheme is None else [args.scheme]:
            out = subprocess.run(
                [sys.executable, __file__, "--child", "--level", str(level), "--scheme", scheme],
                capture_output=True,
                text=True,
                check=True,
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(
                f"{r['level']:>5} {r['scheme']:>8} {r['faces']:>11,} {r['subdivide_s']:>12.3f} "
                f"{r['displace_s']:>11.3f} {r['subdivide_s'] + r['displace_s']:>8.3f} {r['rss_peak_mb']:>12.0f} "
                f"{r['igl_same_subdivision_s']:>11.3f}"
            )


if __name__ == "__main__":
    main()
