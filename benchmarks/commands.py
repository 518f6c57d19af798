"""Benchmark: whole ``relief`` commands as a user runs them, against Blender and the bare rays in the same run.

Every figure is the wall time of a whole process (start-up, reading the files, the work, writing
the outputs), best of ``--repeat`` fresh processes, plus the first one:

- ``relief --help`` and ``relief bake --help``;
- ``relief displace`` of Spot by brick to 1,499,136 triangles (midpoint level 4), written as OBJ: that
  file is HIGH for the rest;
- ``relief bake --maps normal`` of HIGH (OBJ, positions, UVs, normals) onto Spot at ``--size``, 1 sample;
- the bare ray-casting cost of that bake, in one process: Open3D's Embree scene of HIGH built and the
  bake's very rays cast (``cast_rays``), without reading files or starting Python;
- Blender (Debian's ``blender``, when installed) doing the same work file to file: import both OBJs,
  Cycles "selected to active" tangent-space normal bake, save a 16-bit PNG
  (``benchmarks/blender_bake_obj.py``);
- ``relief demo``, first and later runs;
- with ``--fresh-venv``, all of it again from a new virtual environment into which reliefkit is
  installed from this checkout (``pip install .``, its install time printed): the first run after a
  fresh install, with no bytecode or cache from earlier runs.

Usage::

    python benchmarks/commands.py [--size 2048] [--repeat 3] [--fresh-venv] [--no-blender] [--no-demo]

Prints a table (seconds, and our time over Blender's whole run and over the bare rays) and the same
figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPOT = ROOT / "src" / "reliefkit" / "data" / "spot.obj"
FRONT = REAR = 0.02  # mesh units, both ways: Spot is ~1.4 units across; the displacement is 0.01


def _run(cmd: list[str], *, env: dict | None = None, cwd: Path | None = None) -> tuple[float, str]:
    """Wall seconds of one process, and its stdout; a failure stops the benchmark with the command's output."""
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return seconds, proc.stdout


def _times(cmd_for_run, repeat: int, **kw) -> dict:
    """First and best of ``repeat`` runs (``cmd_for_run(i)`` gives run i's command)."""
    runs = [_run(cmd_for_run(i), **kw)[0] for i in range(max(1, repeat))]
    return {"first_s": round(runs[0], 3), "best_s": round(min(runs), 3), "runs_s": [round(t, 3) for t in runs]}


def _bare_rays_seconds(high: Path, size: int, python: str) -> dict:
    """Scene build + cast of the bake's rays in one warm process: the floor under ``relief bake``."""
    code = f"""
import json, sys, time
sys.path.insert(0, {str(ROOT / "benchmarks")!r})
import open3d as o3d
from bake import _bare_rays
from reliefkit import load_mesh
from reliefkit.bake import BakeSettings
high, low = load_mesh({str(high)!r}), load_mesh({str(SPOT)!r})
best = None
for _ in range(3):
    rays, surface = _bare_rays(high, low, BakeSettings(size={size}), {FRONT})
    t = time.perf_counter()
    surface.scene.cast_rays(o3d.core.Tensor.from_numpy(rays))  # the first query builds the BVH
    t = time.perf_counter() - t
    best = t if best is None else min(best, t)
print(json.dumps({{"bare_rays_s": round(best, 3), "rays": len(rays)}}))
"""
    return json.loads(_run([python, "-c", code])[1].strip().splitlines()[-1])


def _blender(high: Path, size: int, work: Path, repeat: int) -> dict | str:
    blender = shutil.which("blender")
    if blender is None:
        return "not measured: no blender on PATH (Debian: apt-get install blender)"
    script = ROOT / "benchmarks" / "blender_bake_obj.py"
    walls, steps = [], []
    for i in range(max(1, repeat)):
        out = work / f"blender_{i}.png"
        cmd = [blender, "-b", "--factory-startup", "-noaudio", "-P", str(script), "--"]
        seconds, stdout = _run(cmd + [str(high), str(SPOT), str(size), repr(FRONT), repr(REAR), str(out)])
        walls.append(seconds)
        steps.append(json.loads(next(line[6:] for line in stdout.splitlines() if line.startswith("BENCH "))))
    best = min(range(len(walls)), key=walls.__getitem__)
    return {
        "first_s": round(walls[0], 3),
        "best_s": round(walls[best], 3),
        "runs_s": [round(t, 3) for t in walls],
        "steps_of_best_s": {k: round(v, 3) if isinstance(v, float) else v for k, v in steps[best].items()},
    }


def _suite(relief: str, python: str, work: Path, size: int, repeat: int, demo: bool, blender: bool) -> dict:
    """Every timed command, with ``relief`` (and ``python``) of one environment."""
    import numpy as np
    import skimage.data
    from PIL import Image

    brick = work / "brick.png"
    if not brick.exists():
        Image.fromarray(np.asarray(skimage.data.brick())).save(brick)
    high = work / "high.obj"
    res: dict = {}
    res["help"] = _times(lambda i: [relief, "--help"], repeat)
    res["bake_help"] = _times(lambda i: [relief, "bake", "--help"], repeat)
    displace = [relief, "displace", str(SPOT), "--height", str(brick), "--scale", "0.01"]
    displace += ["--scheme", "midpoint", "--level", "4"]
    res["displace"] = _times(lambda i: displace + ["-o", str(work / f"high_{i}.obj")], repeat)
    os.replace(work / "high_0.obj", high)
    bake = [relief, "bake", "--high", str(high), "--low", str(SPOT), "--size", str(size), "--maps", "normal"]
    bake += ["--front", repr(FRONT), "--rear", repr(REAR)]
    res["bake"] = _times(lambda i: bake + ["-o", str(work / f"bake_{i}")], repeat)
    res["bare_rays"] = _bare_rays_seconds(high, size, python)
    if blender:
        res["blender"] = _blender(high, size, work, repeat)
    if demo:
        res["demo"] = _times(lambda i: [relief, "demo", "-o", str(work / f"demo_{i}")], min(repeat, 2))
    return res


def _fresh_venv(base: Path) -> tuple[str, str, float]:
    """A new venv with reliefkit installed from this checkout (not editable); its relief, python, install seconds."""
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    t0 = time.perf_counter()
    _run([python, "-m", "pip", "install", "-q", str(ROOT)])
    return str(venv / "bin" / "relief"), python, time.perf_counter() - t0


def _table(res: dict, label: str) -> list[str]:
    blender = res.get("blender")
    blender_s = blender["best_s"] if isinstance(blender, dict) else None
    bare = res["bare_rays"]["bare_rays_s"]
    rows = [
        f"{label}:",
        f"  {'command':<34}{'first (s)':>11}{'best (s)':>10}{'/ Blender (first/best)':>24}{'/ bare rays':>13}",
    ]
    for key, name in [
        ("help", "relief --help"),
        ("bake_help", "relief bake --help"),
        ("displace", "relief displace (1.5M tri, OBJ)"),
        ("bake", "relief bake (normal)"),
        ("demo", "relief demo"),
    ]:
        if key not in res:
            continue
        r = res[key]
        over_b = over_r = ""
        if key == "bake":
            over_r = f"{r['best_s'] / bare:.2f}x"
            if blender_s:
                over_b = f"{r['first_s'] / blender_s:.2f}x/{r['best_s'] / blender_s:.2f}x"
        rows.append(f"  {name:<34}{r['first_s']:>11.2f}{r['best_s']:>10.2f}{over_b:>24}{over_r:>13}")
    rows.append(f"  {'bare rays of the bake':<34}{'':>11}{bare:>10.2f}")
    if blender_s:
        rows.append(f"  {'Blender, same bake file to file':<34}{blender['first_s']:>11.2f}{blender_s:>10.2f}")
    else:
        rows.append(f"  Blender: {blender}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=2048, help="bake size, texels (default 2048)")
    parser.add_argument("--repeat", type=int, default=3, help="fresh processes per command (default 3)")
    parser.add_argument("--fresh-venv", action="store_true", help="also run everything from a new venv")
    parser.add_argument("--no-blender", action="store_true")
    parser.add_argument("--no-demo", action="store_true")
    parser.add_argument("--work", type=Path, help="keep the inputs and outputs here (default: a temporary folder)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="relief-bench-") as tmp:
        base = args.work or Path(tmp)
        base.mkdir(parents=True, exist_ok=True)
        report = {
            "machine": f"{os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}",
            "date": time.strftime("%Y-%m-%d"),
            "size": args.size,
        }
        relief = shutil.which("relief") or str(Path(sys.executable).parent / "relief")
        work = base / "installed"
        work.mkdir(exist_ok=True)
        report["installed"] = _suite(
            relief, sys.executable, work, args.size, args.repeat, not args.no_demo, not args.no_blender
        )
        if args.fresh_venv:
            relief_v, python_v, install_s = _fresh_venv(base)
            work = base / "fresh"
            work.mkdir(exist_ok=True)
            report["fresh_venv_install_s"] = round(install_s, 1)
            # Blender once is enough: its figures do not depend on our venv
            report["fresh_venv"] = _suite(relief_v, python_v, work, args.size, args.repeat, not args.no_demo, False)
            report["fresh_venv"]["blender"] = report["installed"].get("blender")
        lines = [f"{report['machine']}, {report['date']}, bake {args.size}^2, best of {args.repeat}"]
        lines += _table(report["installed"], "this environment")
        if args.fresh_venv:
            lines += _table(report["fresh_venv"], f"fresh venv (install {report['fresh_venv_install_s']} s)")
        print("\n".join(lines))
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
