"""Benchmark: load_mesh of a 1.5M-triangle OBJ (positions, UVs, normals) against trimesh, in the same run.

HIGH is Spot displaced by scikit-image's brick, midpoint level 4 (1,499,136 triangles), written by
``save_mesh`` as OBJ (``v``, ``vt``, ``vn``, ``f v/t/n``; ~170 MB). Times, in this process:

- the first ``load_mesh`` (it also loads the OBJ scanner's compiled kernel from numba's cache),
- the best of ``--repeat`` further ones (a warm process),
- the best of ``--trimesh-repeat`` loads through trimesh (``reliefkit.mesh._io._load_trimesh``, what
  ``load_mesh`` used for OBJ before), and whether both give the same arrays;

and with ``--cold``, the first ``load_mesh`` in a fresh process with an empty numba cache (the kernel
compiled, once per machine).

    python benchmarks/load.py
    python benchmarks/load.py --repeat 5 --trimesh-repeat 2 --cold
    python benchmarks/load.py --obj some.obj        # time another file instead
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def make_high(path: Path) -> Path:
    import skimage.data

    import reliefkit as rk
    from reliefkit.displace import DisplaceSettings, displace
    from reliefkit.textures import as_texture

    low = rk.load_mesh(ROOT / "tests" / "data" / "spot.obj")
    high = displace(
        low, height=as_texture(skimage.data.brick()), settings=DisplaceSettings(scheme="midpoint", level=4)
    ).mesh
    return rk.save_mesh(high, path)


def _seconds(fn, *args) -> tuple[float, object]:
    t0 = time.perf_counter()
    result = fn(*args)
    return time.perf_counter() - t0, result


def _same(a, b) -> bool:
    import numpy as np

    return (
        np.array_equal(a.vertices, b.vertices)
        and np.array_equal(a.faces, b.faces)
        and np.array_equal(a.corner_uvs(), b.corner_uvs())
        and len(a.uvs) == len(b.uvs)
        and np.array_equal(a.corner_normals, b.corner_normals)
    )


def run(path: Path, repeat: int, trimesh_repeat: int) -> None:
    import reliefkit as rk
    from reliefkit.mesh._io import _load_trimesh

    # import numba and trimesh, and load the small kernels, before timing: not the work measured
    rk.load_mesh(ROOT / "tests" / "data" / "spot.obj")
    _load_trimesh(ROOT / "tests" / "data" / "spot.obj")
    first, ours = _seconds(rk.load_mesh, path)
    warm = min(_seconds(rk.load_mesh, path)[0] for _ in range(repeat))
    theirs = None
    general = float("inf")
    for _ in range(trimesh_repeat):
        seconds, theirs = _seconds(_load_trimesh, path)
        general = min(general, seconds)
    print(f"{path.name}: {path.stat().st_size / 1e6:.1f} MB, {ours.n_faces:,} triangles, {ours.n_vertices:,} vertices")
    print(f"load_mesh  first in process {first:.3f} s, best of {repeat} {warm:.3f} s")
    if theirs is not None:
        print(
            f"trimesh    best of {trimesh_repeat} {general:.3f} s ({general / warm:.1f}x ours); "
            f"same arrays (UV table up to order): {_same(ours, theirs)}"
        )


def cold(path: Path) -> None:
    """The first load_mesh of the file in a fresh process whose numba cache is empty."""
    code = (
        "import time, reliefkit as rk; t = time.perf_counter(); rk.load_mesh(%r); "
        "print(f'load_mesh  first with an empty numba cache {time.perf_counter() - t:.3f} s "
        "(numba import, OBJ kernel compile, the load)')" % str(path)
    )
    with tempfile.TemporaryDirectory() as cache:
        subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "NUMBA_CACHE_DIR": cache})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--obj", type=Path, help="an OBJ to time (default: HIGH, written to a temporary folder)")
    ap.add_argument("--repeat", type=int, default=3, help="warm load_mesh runs (best is reported)")
    ap.add_argument("--trimesh-repeat", type=int, default=1, help="trimesh runs (best is reported; 0 skips)")
    ap.add_argument("--cold", action="store_true", help="also time a first load with an empty numba cache")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.obj or make_high(Path(tmp) / "high.obj")
        if args.cold:
            cold(path)
        run(path, args.repeat, args.trimesh_repeat)


if __name__ == "__main__":
    main()
