"""Tiled jobs on a real Dask scheduler with two workers on 127.0.0.1 (the ``cluster`` fixture, conftest.py).

The tiles of one job are separate Dask tasks, so they spread over both workers;
the stitch task gets their futures and runs after them. The real bake: spot
displaced by skimage's brick (Loop level 1) baked back onto spot, 64 x 64
normal + height + bump, in 4 tiles, against the same job untiled.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from pathlib import Path

import pytest
from _batch_outputs import (
    TILED_CHAIN,
    kill_busy_worker_during,
    load_jobs,
    normalised_bytes,
    temporaries,
    tiled_chain_rows,
)  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch import load_jobfile, run_batch
from reliefkit.batch._tiles import TILE_DIR

pytest.importorskip("distributed")

pytestmark = pytest.mark.slow

TOY = """
[[jobs]]
type = "toy-rows"
name = "{{stem}}"
src = "assets/a.txt"
size = 12
sleep = {sleep}
{extra}
"""


def _toy_plan(tmp_path, extra: str, *, sleep: float, output: str):
    return load_jobs(tmp_path, TOY.format(extra=extra, sleep=sleep), output=tmp_path / output)


def _tile_workers_of(plan, name: str) -> list[str]:
    jobs = {j["name"]: j for j in json.loads((plan.output / "batch.json").read_text())["jobs"]}
    return [t["worker"] for t in jobs[name]["tiles"]]


def test_run_batch_dask_tiles_run_on_both_workers(cluster, tmp_path, toy_rows_type, toy_assets):
    address, client, _ = cluster
    pids = set(client.run(os.getpid).values())
    untiled = _toy_plan(tmp_path, "", sleep=0.0, output="untiled")
    (first,) = run_batch(untiled, scheduler=address).results
    assert first.status == "done", first.error
    # long enough tiles that neither worker finishes its first before the other starts
    plan = _toy_plan(tmp_path, "tiles = 4", sleep=0.4, output="tiled")
    (result,) = run_batch(plan, scheduler=address).results
    assert result.status == "done", result.error
    workers = _tile_workers_of(plan, "a")
    assert len(workers) == 4 and {int(w.rsplit(":", 1)[1]) for w in workers} == pids  # both workers baked tiles
    assert int(result.worker.rsplit(":", 1)[1]) in pids  # the stitch ran on the cluster too
    assert (plan.output / "a" / "rows.txt").read_bytes() == (untiled.output / "a" / "rows.txt").read_bytes()
    assert not (plan.output / "a" / TILE_DIR).exists()


def test_run_batch_dask_failed_tile_blocks_stitch_and_rerun_redoes_it(cluster, tmp_path, toy_rows_type, toy_assets):
    address, _, _ = cluster
    block = tmp_path / "block"
    block.write_text("")
    plan = _toy_plan(tmp_path, f'tiles = 3\nblock = "{block}"', sleep=0.0, output="tiled")
    (result,) = run_batch(plan, scheduler=address).results
    assert result.status == "failed"
    assert result.error == f"tile rows 0-4: InputError: toy tile of rows 0-4 is blocked by {block}"
    assert result.worker is None and not (plan.output / "a" / "rows.txt").exists()  # the stitch never ran
    block.unlink()
    (result,) = run_batch(plan, scheduler=address).results
    assert result.status == "done", result.error
    assert [t["status"] for t in result.tiles] == ["done", "skipped", "skipped"]


@pytest.fixture(scope="module")
def bake_jobfile(real_assets, tmp_path_factory) -> Path:
    from reliefkit.displace import DisplaceSettings, displace_files

    folder = tmp_path_factory.mktemp("tiled-bake")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # spot's few out-of-square UVs; irrelevant here
        displace_files(
            real_assets["spot"],
            folder / "spot_high.obj",
            height=real_assets["brick"],
            settings=DisplaceSettings(scale=0.02, level=1),
        )
    path = folder / "jobs.toml"
    path.write_text(f"""
[defaults.bake]
size = 64
padding = 2
maps = ["normal", "height", "bump"]
[[jobs]]
type = "bake"
name = "whole"
high = "spot_high.obj"
low = "{real_assets["spot"]}"
[[jobs]]
type = "bake"
name = "tiled"
high = "spot_high.obj"
low = "{real_assets["spot"]}"
tiles = 4
""")
    return path


def test_run_batch_dask_tiled_bake_matches_untiled(cluster, bake_jobfile, tmp_path):
    import reliefkit.bake

    if not hasattr(reliefkit.bake, "bake_tile_files"):
        pytest.skip("reliefkit.bake has no bake_tile_files yet: tiled bakes are not available")
    address, client, _ = cluster
    pids = set(client.run(os.getpid).values())
    plan = load_jobfile(bake_jobfile, output=tmp_path / "out")
    whole_job, tiled_job = plan.jobs
    assert not whole_job.tiles and tiled_job.tiles == tuple(reliefkit.bake.tile_rows(64, 4))
    # one after the other, so the tiled job has the cluster to itself
    for job in (whole_job, tiled_job):
        (result,) = run_batch(dataclasses.replace(plan, jobs=(job,)), scheduler=address).results
        assert result.status == "done", result.error
    whole, tiled = (plan.output / name for name in ("whole", "tiled"))
    files = sorted(p.name for p in whole.iterdir())
    assert files == ["bake.json", "bump.png", "coverage.png", "height.exr", "normal.png"]
    assert sorted(p.name for p in tiled.iterdir()) == files  # and no .tiles folder left
    for name in files:
        assert normalised_bytes(tiled / name, tiled) == normalised_bytes(whole / name, whole), name
    # both workers baked tiles (the scheduler gives each idle worker one of the four at once)
    workers = _tile_workers_of(plan, "tiled")
    assert len(workers) == 4 and {int(w.rsplit(":", 1)[1]) for w in workers} == pids


def test_run_batch_dask_worker_killed_mid_tile_loses_nothing(cluster, tmp_path, toy_rows_type, toy_assets):
    # it leaves the cluster one worker short: the `cluster` fixture gives the next test a new one
    address, client, _ = cluster
    untiled = _toy_plan(tmp_path, "", sleep=0.0, output="untiled")
    run_batch(untiled, processes=1)
    plan = _toy_plan(tmp_path, "tiles = 2", sleep=1.0, output="tiled")
    batch, killed_pid, lost_keys = kill_busy_worker_during(
        client, lambda: run_batch(plan, scheduler=address), busy=lambda keys: any("@tile" in k for k in keys)
    )
    assert lost_keys, "no worker was running a tile: nothing was killed mid-tile"
    (result,) = batch.results
    assert result.status == "done", result.error
    lost_tile = int(lost_keys[0].split("@tile")[1].split("-")[0])
    assert not result.tiles[lost_tile]["worker"].endswith(f":{killed_pid}")  # redone by the surviving worker
    assert (plan.output / "a" / "rows.txt").read_bytes() == (untiled.output / "a" / "rows.txt").read_bytes()
    assert temporaries(plan.output) == [] and not (plan.output / "a" / TILE_DIR).exists()


def test_run_batch_dask_runs_dependent_jobs_after_their_tiled_prerequisite(
    cluster, tmp_path, toy_type, toy_rows_type, toy_assets
):
    """A toy job reading a tiled job's stitched output, itself reading a toy job's: in order, on the cluster."""
    address, _, _ = cluster
    plan = load_jobs(tmp_path, TILED_CHAIN.format(size=4, tiles=2))
    batch = run_batch(plan, scheduler=address)
    assert {r.name: r.status for r in batch.results} == {"last": "done", "rows": "done", "first": "done"}, batch.failed
    rows = tiled_chain_rows(4)
    assert (plan.output / "rows" / "rows.txt").read_text() == rows
    assert (plan.output / "last" / "out.txt").read_text() == rows + "scale=1.0 tags=\n"
    assert {r.status for r in run_batch(plan, scheduler=address).results} == {"skipped"}
