"""Benchmark of ``relief batch``: 8 bake jobs on 1 core, a 2-process local pool and a 2-worker Dask cluster.

The jobs: spot displaced by skimage's brick photograph (scale 0.02, Loop level
``--level``) as HIGH, spot as LOW, maps normal + height + bump at ``--size``
texels, 1 sample, padding 4; the 8 jobs differ by their ``seed`` (so each is a
real, separate bake with its own outputs). Every executor starts from scratch
(``force=True``, a fresh output folder), so each wall time includes starting its
worker processes (spawned, importing reliefkit and Open3D) and hashing inputs
and outputs for the manifest.

"1 core" pins this process, and so the pool process it spawns, to one CPU
(``os.sched_setaffinity``): Open3D's ray casting is multi-threaded, so a
single process would otherwise already use both cores. The executors run
``--repeat`` times in turn and the best wall time of each counts (the machine
is shared; the CPU seconds of the worker processes are printed too, where they
were reaped by this process).

Prints the wall time of each executor, the sum of the jobs' own times, and the
parallel efficiency ``T(1 core) / (2 * T(2 workers))``; the outputs of every
run are checked to be byte-identical (maps; ``bake.json`` holds timings).

Usage::

    python benchmarks/batch.py [--size 512] [--level 2] [--jobs 8] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _prepare(folder: Path, level: int) -> Path:
    import skimage.data

    from reliefkit.displace import displace_files
    from reliefkit.textures import save_texture

    brick = folder / "brick.png"
    save_texture(skimage.data.brick().astype(np.float32) / 255.0, brick)
    high = folder / "spot_high.obj"
    summary = displace_files(ROOT / "tests" / "data" / "spot.obj", high, height=brick, scale=0.02, level=level)
    print(f"HIGH: spot displaced, {summary['faces_out']:,} triangles")
    return high


def _jobfile(folder: Path, high: Path, size: int, jobs: int) -> Path:
    low = ROOT / "tests" / "data" / "spot.obj"
    body = "".join(
        f'[[jobs]]\ntype = "bake"\nname = "bake-{i}"\nhigh = "{high}"\nlow = "{low}"\nseed = {i}\n' for i in range(jobs)
    )
    path = folder / "jobs.toml"
    path.write_text(f'[defaults.bake]\nsize = {size}\nsamples = 1\npadding = 4\nmaps = ["normal", "height", "bump"]\n{body}')
    return path


def _maps(output: Path) -> dict[str, bytes]:
    return {str(p.relative_to(output)): p.read_bytes() for p in sorted(output.glob("bake-*/*")) if p.suffix != ".json"}


def _burn(n: int) -> float:
    start = time.perf_counter()
    total = 0
    for i in range(n):  # pure Python on purpose: one core, no memory traffic
        total += i
    return time.perf_counter() - start


def _machine_parallelism(n: int = 10_000_000) -> float:
    """Speed-up of two CPU-bound processes over one, right now (2.0 on an idle 2-core machine)."""
    import multiprocessing

    one = _burn(n)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_burn, [1000, 1000])  # started and warm
        both = max(pool.map(_burn, [n, n]))
    return 2 * one / both


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--level", type=int, default=2)
    parser.add_argument("--jobs", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()

    from reliefkit.batch import load_jobfile, run_batch

    warnings.simplefilter("ignore")  # spot's few out-of-square UVs warn in every job
    with tempfile.TemporaryDirectory(prefix="relief-batch-bench-") as tmp:
        folder = Path(tmp)
        jobfile = _jobfile(folder, _prepare(folder, args.level), args.size, args.jobs)
        runs = {
            "1 core (local pool, 1 process)": dict(processes=1),
            "local pool, 2 processes": dict(processes=2),
            "local Dask cluster, 2 workers": dict(workers=2),
        }
        walls: dict[str, float] = {}
        outputs = []
        all_cpus = os.sched_getaffinity(0)
        print(f"{args.jobs} bake jobs, {args.size}^2 texels, normal + height + bump; {os.cpu_count()} CPUs, "
              f"load average {os.getloadavg()[0]:.1f} (shared machine)")
        print(f"ceiling: two CPU-bound processes run {_machine_parallelism():.2f}x as fast as one on this machine now")
        for round_ in range(args.repeat):
            for label, executor in runs.items():
                plan = load_jobfile(jobfile, output=folder / f"out-{round_}-{len(outputs)}")
                if label.startswith("1 core"):
                    os.sched_setaffinity(0, {min(all_cpus)})
                cpu0 = _children_cpu()
                start = time.perf_counter()
                try:
                    batch = run_batch(plan, force=True, **executor)
                finally:
                    os.sched_setaffinity(0, all_cpus)
                wall = time.perf_counter() - start
                walls[label] = min(wall, walls.get(label, float("inf")))
                failed = [f"{r.name}: {r.error}" for r in batch.failed]
                if failed:
                    raise SystemExit(f"{label}: jobs failed: {failed}")
                job_seconds = sum(r.seconds for r in batch.results)
                print(f"{label:32s} wall {wall:7.2f} s   sum of job times {job_seconds:7.2f} s   "
                      f"worker CPU {_children_cpu() - cpu0:6.2f} s", flush=True)
                outputs.append(_maps(plan.output))
        differing = [i for i, o in enumerate(outputs) if o != outputs[0]]
        print(f"outputs byte-identical across all {len(outputs)} runs: {not differing} ({len(outputs[0])} map files each)"
              + (f"; runs {differing} differ from run 0 (was the bake code edited meanwhile?)" if differing else ""))
        t1 = walls["1 core (local pool, 1 process)"]
        print(f"best of {args.repeat}: " + ", ".join(f"{k} {v:.2f} s" for k, v in walls.items()))
        for label in ("local pool, 2 processes", "local Dask cluster, 2 workers"):
            print(f"parallel efficiency, {label}: {t1 / (2 * walls[label]):.0%} (speed-up {t1 / walls[label]:.2f}x on 2 cores)")
        print(f"ceiling again: {_machine_parallelism():.2f}x")


if __name__ == "__main__":
    main()
