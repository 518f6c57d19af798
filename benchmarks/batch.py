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

Tiled bakes (``--tiled-size``, default 4096; 0 skips them): the same HIGH and
LOW baked once at ``--tiled-size``^2 texels, untiled and then with ``tiles =
N`` for each N of ``--tiles`` (default 2 and 4), on one local Dask cluster of
2 single-threaded workers started beforehand (so its start-up is not timed).
A small tiled bake first warms both workers up (imports, Open3D), untimed.
Prints each wall time, the tiles' and the stitch's own seconds, the speed-up
over the untiled bake and the parallel efficiency ``speed-up / 2``, and checks
that every tiled bake's maps are byte-identical to the untiled one's. Open3D's
ray casting already spreads one bake over both cores, so on this 2-core
machine the speed-up from tiles is bounded by the part of a bake that is not
ray casting (rasterising, padding, encoding), which is what tiles parallelise.

Usage::

    python benchmarks/batch.py [--size 512] [--level 2] [--jobs 8] [--repeat 2]
                               [--tiled-size 4096] [--tiles 2,4] [--tiled-only]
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

    from reliefkit.displace import DisplaceSettings, displace_files
    from reliefkit.textures import save_texture

    brick = folder / "brick.png"
    save_texture(skimage.data.brick().astype(np.float32) / 255.0, brick)
    high = folder / "spot_high.obj"
    summary = displace_files(
        ROOT / "tests" / "data" / "spot.obj", high, height=brick, settings=DisplaceSettings(scale=0.02, level=level)
    )
    print(f"HIGH: spot displaced, {summary['faces_out']:,} triangles")
    return high


def _jobfile(folder: Path, high: Path, size: int, jobs: int) -> Path:
    low = ROOT / "tests" / "data" / "spot.obj"
    body = "".join(
        f'[[jobs]]\ntype = "bake"\nname = "bake-{i}"\nhigh = "{high}"\nlow = "{low}"\nseed = {i}\n' for i in range(jobs)
    )
    path = folder / "jobs.toml"
    path.write_text(
        f'[defaults.bake]\nsize = {size}\nsamples = 1\npadding = 4\nmaps = ["normal", "height", "bump"]\n{body}'
    )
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


def _tiled_benchmark(folder: Path, high: Path, size: int, tile_counts: list[int]) -> None:
    """One ``size``^2 bake, untiled and in tiles, on a 2-worker local Dask cluster."""
    from distributed import LocalCluster

    from reliefkit.batch import load_jobfile, run_batch

    low = ROOT / "tests" / "data" / "spot.obj"
    print(
        f"\ntiled bake: one {size}^2 bake (normal + height + bump) of the same HIGH, untiled and in "
        f"{', '.join(map(str, tile_counts))} tiles, on a local Dask cluster of 2 workers; "
        f"load average {os.getloadavg()[0]:.1f} (shared machine)"
    )
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None)
    try:
        walls: dict[int, float] = {}
        maps: dict[int, dict[str, bytes]] = {}
        # warm-up, not timed: both workers import reliefkit and Open3D and bake once
        for tiles in ["warm-up", 1, *tile_counts]:
            n = 2 if tiles == "warm-up" else tiles
            path = folder / f"tiled-{tiles}.toml"
            path.write_text(
                f'[[jobs]]\ntype = "bake"\nname = "bake-big"\nhigh = "{high}"\nlow = "{low}"\n'
                f"size = {64 if tiles == 'warm-up' else size}\nsamples = 1\npadding = 4\n"
                f'maps = ["normal", "height", "bump"]\n' + (f"tiles = {n}\n" if n > 1 else "")
            )
            plan = load_jobfile(path, output=folder / f"out-tiled-{tiles}")
            if tiles == "warm-up":
                run_batch(plan, scheduler=cluster.scheduler_address, force=True)
                continue
            start = time.perf_counter()
            (result,) = run_batch(plan, scheduler=cluster.scheduler_address, force=True).results
            walls[tiles] = time.perf_counter() - start
            if result.status != "done":
                raise SystemExit(f"{tiles} tile(s): the bake failed: {result.error}")
            maps[tiles] = _maps(plan.output)
            label = "untiled" if tiles == 1 else f"{tiles} tiles"
            line = f"{label:10s} wall {walls[tiles]:7.2f} s"
            if result.tiles:
                workers = len({t["worker"] for t in result.tiles})
                per_tile = ", ".join(f"{t['seconds']:.1f}" for t in result.tiles)
                line += (
                    f"   tiles {per_tile} s on {workers} worker(s), stitch {result.stitch_seconds:.2f} s"
                    f"   speed-up {walls[1] / walls[tiles]:.2f}x, parallel efficiency {walls[1] / (2 * walls[tiles]):.0%}"
                )
            else:
                line += f"   (the bake's own {result.seconds:.2f} s)"
            print(line, flush=True)
            timings = (result.summary or {}).get("timings") or {}
            phases = {k: v for k, v in timings.items() if k != "total" and v >= 0.2}
            if phases:  # where the time goes: rays parallelise over tiles, finishing the maps does not
                print(
                    "           bake.json timings (s, summed over tiles): "
                    + ", ".join(f"{k} {v:.1f}" for k, v in phases.items()),
                    flush=True,
                )
        same = {tiles: maps[tiles] == maps[1] for tiles in tile_counts}
        print(f"tiled maps byte-identical to the untiled bake's: {same}")
    finally:
        cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--level", type=int, default=2)
    parser.add_argument("--jobs", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--tiled-size", type=int, default=4096, help="side of the tiled bake, texels; 0 skips it")
    parser.add_argument("--tiles", default="2,4", help="tile counts to compare with the untiled bake")
    parser.add_argument("--tiled-only", action="store_true", help="only the tiled bake benchmark")
    args = parser.parse_args()

    from reliefkit.batch import load_jobfile, run_batch

    warnings.simplefilter("ignore")  # spot's few out-of-square UVs warn in every job
    with tempfile.TemporaryDirectory(prefix="relief-batch-bench-") as tmp:
        folder = Path(tmp)
        high = _prepare(folder, args.level)
        if args.tiled_size:
            _tiled_benchmark(folder, high, args.tiled_size, [int(n) for n in args.tiles.split(",")])
        if args.tiled_only:
            return
        jobfile = _jobfile(folder, high, args.size, args.jobs)
        runs = {
            "1 core (local pool, 1 process)": dict(processes=1),
            "local pool, 2 processes": dict(processes=2),
            "local Dask cluster, 2 workers": dict(workers=2),
        }
        walls: dict[str, float] = {}
        outputs = []
        all_cpus = os.sched_getaffinity(0)
        print(
            f"{args.jobs} bake jobs, {args.size}^2 texels, normal + height + bump; {os.cpu_count()} CPUs, "
            f"load average {os.getloadavg()[0]:.1f} (shared machine)"
        )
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
                print(
                    f"{label:32s} wall {wall:7.2f} s   sum of job times {job_seconds:7.2f} s   "
                    f"worker CPU {_children_cpu() - cpu0:6.2f} s",
                    flush=True,
                )
                outputs.append(_maps(plan.output))
        differing = [i for i, o in enumerate(outputs) if o != outputs[0]]
        print(
            f"outputs byte-identical across all {len(outputs)} runs: {not differing} ({len(outputs[0])} map files each)"
            + (f"; runs {differing} differ from run 0 (was the bake code edited meanwhile?)" if differing else "")
        )
        t1 = walls["1 core (local pool, 1 process)"]
        print(f"best of {args.repeat}: " + ", ".join(f"{k} {v:.2f} s" for k, v in walls.items()))
        for label in ("local pool, 2 processes", "local Dask cluster, 2 workers"):
            print(
                f"parallel efficiency, {label}: {t1 / (2 * walls[label]):.0%} (speed-up {t1 / walls[label]:.2f}x on 2 cores)"
            )
        print(f"ceiling again: {_machine_parallelism():.2f}x")


if __name__ == "__main__":
    main()
