"""Benchmark: load_mesh and save_mesh of a 1.5M-triangle mesh as OBJ and binary PLY, against trimesh and the bare read.

HIGH is Spot displaced by scikit-image's brick, midpoint level 4 (1,499,136 triangles), written by
``save_mesh`` as OBJ (``v``, ``vt``, ``vn``, ``f v/t/n``; ~170 MB) and as binary PLY (one vertex per
position and UV pair, ~85 MB). Times, in this process, best of ``--repeat``:

- ``load_mesh`` of each (its first call in the process too), against reading the file's bytes
  (the floor any reader pays) and, for OBJ, trimesh's loader (``reliefkit.mesh._io._load_trimesh``,
  what ``load_mesh`` falls back to for formats it does not read itself), with a check that both
  give the same arrays;
- ``save_mesh`` of each (formatting, and the atomic write of a temporary file then renamed);

and with ``--cold``, the first ``load_mesh`` of the OBJ in a fresh process (imports included).

    python benchmarks/load.py
    python benchmarks/load.py --repeat 5 --trimesh-repeat 2 --cold
    python benchmarks/load.py --obj some.obj        # time another file instead
"""

from __future__ import annotations

import argparse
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


def _best(fn, *args, repeat: int) -> float:
    return min(_seconds(fn, *args)[0] for _ in range(max(1, repeat)))


def run(path: Path, repeat: int, trimesh_repeat: int) -> None:
    import numpy as np

    import reliefkit as rk
    from reliefkit.mesh._io import _load_trimesh

    # trimesh and the compiled modules loaded before timing: imports are not the work measured
    rk.load_mesh(ROOT / "tests" / "data" / "spot.obj")
    _load_trimesh(ROOT / "tests" / "data" / "spot.obj")
    first, ours = _seconds(rk.load_mesh, path)
    warm = _best(rk.load_mesh, path, repeat=repeat)
    read = _best(np.fromfile, path, np.uint8, repeat=repeat)
    print(f"{path.name}: {path.stat().st_size / 1e6:.1f} MB, {ours.n_faces:,} triangles, {ours.n_vertices:,} vertices")
    print(
        f"load_mesh OBJ  first in process {first:.3f} s, best of {repeat} {warm:.3f} s ({warm / read:.1f}x the bare read)"
    )
    print(f"bare read      {read:.3f} s (np.fromfile of the file's bytes)")
    if trimesh_repeat:
        general, theirs = min((_seconds(_load_trimesh, path) for _ in range(trimesh_repeat)), key=lambda r: r[0])
        print(
            f"trimesh OBJ    best of {trimesh_repeat} {general:.3f} s ({general / warm:.1f}x ours); "
            f"same arrays (UV table up to order): {_same(ours, theirs)}"
        )
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".obj", ".ply"):
            out = Path(tmp) / f"high{suffix}"
            save = _best(rk.save_mesh, ours, out, repeat=repeat)
            size = out.stat().st_size / 1e6
            line = f"save_mesh {suffix[1:].upper()}  best of {repeat} {save:.3f} s ({size:.1f} MB)"
            if suffix == ".ply":
                load = _best(rk.load_mesh, out, repeat=repeat)
                read = _best(np.fromfile, out, np.uint8, repeat=repeat)
                same = np.array_equal(rk.load_mesh(out).vertices, ours.vertices)
                line += f"; load_mesh PLY best of {repeat} {load:.3f} s ({load / read:.1f}x its bare read {read:.3f} s)"
                line += f", same positions: {same}"
            print(line)


def cold(path: Path) -> None:
    """The first load_mesh of the file in a fresh process (importing reliefkit, numpy and the kernels included)."""
    code = (
        "import time; t = time.perf_counter(); import reliefkit as rk; rk.load_mesh(%r); "
        "print(f'load_mesh OBJ  first in a fresh process {time.perf_counter() - t:.3f} s (imports and the load)')"
        % str(path)
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--obj", type=Path, help="an OBJ to time (default: HIGH, written to a temporary folder)")
    ap.add_argument("--repeat", type=int, default=3, help="warm load_mesh runs (best is reported)")
    ap.add_argument("--trimesh-repeat", type=int, default=1, help="trimesh runs (best is reported; 0 skips)")
    ap.add_argument("--cold", action="store_true", help="also time a first load in a fresh process")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.obj or make_high(Path(tmp) / "high.obj")
        if args.cold:
            cold(path)
        run(path, args.repeat, args.trimesh_repeat)


if __name__ == "__main__":
    main()
