"""Benchmark: displace Spot by brick to 1.5M and 6M triangles, as a user calls it, against libigl.

Times the public :func:`reliefkit.displace.displace` of Spot (``src/reliefkit/data/spot.obj``,
5,856 triangles) by scikit-image's brick, uniform level 4 (1,499,136 triangles) and 5
(5,996,544), midpoint and Loop: the whole call, the result's smooth normals included (displace
computes them; ``result.mesh.normals`` is read after it in the timed span all the same). Each
level and scheme runs in a fresh process (peak resident memory is per process), after one
small displace that loads the compiled kernels; best of ``--repeat``. In the same process,
libigl's ``igl.upsample`` (midpoint) or ``igl.loop`` (Loop) of the same mesh to the same level,
best of ``--repeat``, is the floor a C++ library sets: positions and faces only, where displace
also carries UVs and LOW's normals through the levels, samples the map and computes normals.

``--cli`` also times the whole command a user types, in fresh processes (start-up, reading the
files, the work, the atomic write; best of ``--repeat``, and the phases it records)::

    relief displace spot.obj --height brick.png --scale 0.01 --scheme midpoint --level 4 -o high.obj

and ``save_mesh`` of the same result (made by ``displace`` in this process, its normals with it)
as OBJ and as binary PLY, atomic write included, best of ``--repeat`` in one warm process.

    python benchmarks/displace.py                 # levels 4 and 5, midpoint and loop
    python benchmarks/displace.py --level 4 --scheme loop --repeat 5
    python benchmarks/displace.py --cli           # and the command, OBJ and PLY writes
    python benchmarks/displace.py --load-ply      # load_mesh of HIGH (level 4) as binary PLY

``--load-ply`` writes HIGH (midpoint level 4, as benchmarks/bake.py makes it) as binary PLY with
and without UVs, then times ``load_mesh`` (the vectorised PLY reader) against the general
trimesh path it falls back to, best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPOT = ROOT / "src" / "reliefkit" / "data" / "spot.obj"
SCALE = 0.01


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child(level: int, scheme: str, repeat: int) -> dict:
    import skimage.data

    import reliefkit as rk
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import as_texture

    low = rk.load_mesh(SPOT)
    height = as_texture(skimage.data.brick())
    # the first call of a process loads the compiled kernels and the lazy modules: not the work
    displace(low, height=height, settings=DisplaceSettings(scheme=scheme, level=1, scale=SCALE))
    settings = DisplaceSettings(scheme=scheme, level=level, scale=SCALE)
    rss_start = _rss_mb()
    best, timings, cpu = float("inf"), {}, 0.0
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        result = displace(low, height=height, settings=settings)
        result.mesh.normals  # noqa: B018 - the normals are part of the result a user needs
        seconds = time.perf_counter() - t0
        if seconds < best:
            best, timings, cpu = seconds, dict(result.timings), time.process_time() - c0
        faces, watertight = result.mesh.n_faces, result.watertight
        del result
    rss_peak = _rss_mb()
    import igl

    floor = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        igl.upsample(low.vertices, low.faces, level) if scheme == "midpoint" else igl.loop(
            low.vertices, low.faces, level
        )
        floor = min(floor, time.perf_counter() - t0)
    return {
        "level": level,
        "scheme": scheme,
        "faces": faces,
        "seconds": best,
        "cpu_seconds": cpu,
        "triangles_per_s": faces / best,
        "timings": timings,
        "rss_start_mb": rss_start,
        "rss_peak_mb": rss_peak,
        "igl_seconds": floor,
        "watertight": bool(watertight),
    }


def cli(repeat: int) -> None:
    import imageio.v3 as iio
    import skimage.data

    import reliefkit as rk
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import as_texture

    with tempfile.TemporaryDirectory() as tmp:
        brick = Path(tmp) / "brick.png"
        iio.imwrite(brick, skimage.data.brick())
        out = Path(tmp) / "high.obj"
        command = [sys.executable, "-m", "reliefkit.cli", "displace", str(SPOT), "--height", str(brick)]
        command += ["--scale", str(SCALE), "--scheme", "midpoint", "--level", "4", "-o", str(out)]
        print("relief displace spot.obj --height brick.png --scale 0.01 --scheme midpoint --level 4 -o high.obj")
        runs = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True, check=True, env=_plain_env())
            runs.append((time.perf_counter() - t0, done.stderr.strip().splitlines()[-1]))
        for seconds, line in runs:
            print(f"  whole process {seconds:6.2f} s   it printed: {line}")
        print(f"  best of {repeat}: {min(s for s, _ in runs):.2f} s ({out.stat().st_size / 1e6:.0f} MB OBJ)")
        settings = DisplaceSettings(scheme="midpoint", level=4, scale=SCALE)
        high = displace(rk.load_mesh(SPOT), height=as_texture(skimage.data.brick()), settings=settings).mesh
        print(f"save_mesh of those {high.n_faces:,} triangles, atomic write included, best of {repeat}:")
        for name in ("high.obj", "high.ply"):
            path = Path(tmp) / "again" / name
            best = min(_seconds(rk.save_mesh, high, path) for _ in range(repeat))
            print(f"  {name:9} {best:6.3f} s  {path.stat().st_size / 1e6:5.0f} MB")


def _plain_env() -> dict:
    env = dict(os.environ)
    env.pop("COLUMNS", None)
    return env


def load_ply(level: int, repeat: int) -> None:
    import skimage.data

    import reliefkit as rk
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.mesh._io import _load_trimesh
    from reliefkit.textures import as_texture

    low = rk.load_mesh(SPOT)
    settings = DisplaceSettings(scale=SCALE, scheme="midpoint", level=level)
    high = displace(low, height=as_texture(skimage.data.brick()), settings=settings).mesh
    _load_trimesh(SPOT)  # import trimesh before timing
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
    ap.add_argument("--repeat", type=int, default=3, help="repeats of each timing (the best is reported)")
    ap.add_argument("--cli", action="store_true", help="also time the relief displace command and the writes")
    ap.add_argument("--load-ply", action="store_true", help="time load_mesh of HIGH written as binary PLY")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.load_ply:
        load_ply((args.level or [4])[0], args.repeat)
        return
    levels = args.level or [4, 5]
    if args.child:
        print(json.dumps(child(levels[0], args.scheme, args.repeat)))
        return
    print(f"displace() of Spot by brick, best of {args.repeat} in a fresh process per row; floor: libigl, same process")
    print(
        f"{'level':>5} {'scheme':>8} {'triangles':>11} {'s':>7} {'Mtri/s':>7} {'CPU s':>6} {'subdiv':>7} "
        f"{'displ':>6} {'normals':>7} {'peak RSS MB':>12} {'igl s':>7} {'x igl':>6}"
    )
    for level in levels:
        for scheme in ["midpoint", "loop"] if args.scheme is None else [args.scheme]:
            out = subprocess.run(
                [sys.executable, __file__, "--child", "--level", str(level), "--scheme", scheme]
                + ["--repeat", str(args.repeat)],
                capture_output=True,
                text=True,
                check=True,
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
            t = r["timings"]
            print(
                f"{r['level']:>5} {r['scheme']:>8} {r['faces']:>11,} {r['seconds']:>7.3f} "
                f"{r['triangles_per_s'] / 1e6:>7.2f} {r['cpu_seconds']:>6.2f} {t['subdivide']:>7.3f} "
                f"{t['displace']:>6.3f} {t.get('normals', float('nan')):>7.3f} {r['rss_peak_mb']:>12.0f} "
                f"{r['igl_seconds']:>7.3f} {r['seconds'] / r['igl_seconds']:>6.2f}"
            )
    if args.cli:
        cli(args.repeat)


if __name__ == "__main__":
    main()
