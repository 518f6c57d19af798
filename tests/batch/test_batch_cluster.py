"""Real jobs on a real Dask scheduler with two workers on 127.0.0.1, against the local pool.

The scheduler and workers are separate processes started by the ``cluster``
fixture (conftest.py: ``python -m distributed.cli.dask_scheduler`` /
``dask_worker --no-nanny``), so killing a worker is what a crashed machine does: the scheduler reschedules its job on the
other worker. The jobs: displace spot (brick) and pymeshlab's textured bunny
(gravel), and bake a displaced spot and bunny back onto them (64 px maps).
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import pytest
from _batch_outputs import (
    kill_busy_worker_during,
    normalised_bytes,
    temporaries,
)  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch import load_jobfile, run_batch

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def real_jobfile(real_assets, tmp_path_factory) -> Path:
    """Two displace and two bake jobs on real meshes; the bake HIGHs are displaced here."""
    import warnings

    from reliefkit.displace import DisplaceSettings, displace_files

    folder = tmp_path_factory.mktemp("real-jobs")
    highs = folder / "highs"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # bunny is not watertight; irrelevant here
        displace_files(
            real_assets["spot"],
            highs / "spot.obj",
            height=real_assets["brick"],
            settings=DisplaceSettings(scale=0.02, level=1),
        )
        displace_files(
            real_assets["bunny"],
            highs / "bunny10k_textured.obj",
            height=real_assets["grass"],
            settings=DisplaceSettings(scale=0.002, level=1),
        )
    path = folder / "jobs.toml"
    path.write_text(f"""
[defaults]
level = 1
[defaults.bake]
size = 64
padding = 2
maps = ["normal", "height", "bump"]

[[jobs]]
type = "displace"
name = "displace-spot"
low = "{real_assets["spot"]}"
height = "{real_assets["brick"]}"
scale = 0.02

[[jobs]]
type = "displace"
name = "displace-bunny"
low = "{real_assets["bunny"]}"
height = "{real_assets["gravel"]}"
scale = 0.002

[[jobs]]
type = "bake"
name = "bake-{{stem}}"
high = "highs/*.obj"
low = "{{stem}}.obj"
""")
    # the LOWs sit beside the job file under their HIGH's name, as a library would be laid out
    os.symlink(real_assets["spot"], folder / "spot.obj")
    os.symlink(real_assets["bunny"], folder / "bunny10k_textured.obj")
    return path


@pytest.fixture(scope="module")
def local_result(real_jobfile, tmp_path_factory):
    plan = load_jobfile(real_jobfile, output=tmp_path_factory.mktemp("out-local"))
    batch = run_batch(plan, processes=2)
    assert [r.status for r in batch.results] == ["done"] * 4, [r.error for r in batch.results]
    return plan, batch


def _outputs(plan) -> dict[str, bytes]:
    files = {}
    for job in plan.jobs:
        folder = Path(next(iter(job.outputs.values())))
        folder = folder if folder.is_dir() else folder.parent
        for file in sorted(folder.iterdir()):
            files[str(file.relative_to(plan.output))] = normalised_bytes(file, plan.output)
    return files


def test_run_batch_dask_outputs_match_local_pool(local_result, real_jobfile, cluster, tmp_path):
    plan_local, _ = local_result
    address, _, _ = cluster
    plan = load_jobfile(real_jobfile, output=tmp_path / "out-dask")
    batch = run_batch(plan, scheduler=address)
    assert [r.status for r in batch.results] == ["done"] * 4, [r.error for r in batch.results]
    assert batch.executor == f"Dask scheduler {address}"
    expected = _outputs(plan_local)
    # spot.obj, bunny10k_textured.obj displaced; normal/height/bump/coverage + bake.json for each bake
    assert len(expected) == 2 + 2 * 5
    assert _outputs(plan) == expected
    # the manifest of one is the manifest of the other: same keys, sizes, hashes
    manifests = [json.loads((p.output / "manifest.json").read_text())["jobs"] for p in (plan_local, plan)]
    for name, entry in manifests[0].items():
        other = manifests[1][name]
        displaced = [(o["path"], o["sha256"]) for o in entry["outputs"] if not o["path"].endswith(".json")]
        assert displaced == [(o["path"], o["sha256"]) for o in other["outputs"] if not o["path"].endswith(".json")]
    # and a re-run on the cluster skips everything
    assert {r.status for r in run_batch(plan, scheduler=address).results} == {"skipped"}


def test_batch_cli_scheduler_option(local_result, real_jobfile, cluster, tmp_path, capsys):
    from reliefkit.cli import main

    plan_local, _ = local_result
    address, _, _ = cluster
    main(["batch", str(real_jobfile), "--scheduler", address, "-o", str(tmp_path / "out-cli")])
    err = capsys.readouterr().err
    assert f"Dask scheduler {address}" in err
    assert len([line for line in err.splitlines() if line.lstrip().startswith("done ")]) == 4
    plan = load_jobfile(real_jobfile, output=tmp_path / "out-cli")
    assert _outputs(plan) == _outputs(plan_local)


def test_run_batch_local_dask_cluster_matches_local_pool(local_result, real_jobfile, tmp_path):
    plan_local, _ = local_result
    plan = load_jobfile(real_jobfile, output=tmp_path / "out-localcluster")
    # the displace jobs only (the bakes ran on the other cluster): the time goes to starting workers
    plan = dataclasses.replace(plan, jobs=plan.jobs[:2])
    batch = run_batch(plan, workers=2)
    assert batch.executor == "local Dask cluster of 2 worker(s)"
    assert [r.status for r in batch.results] == ["done"] * 2
    expected = {k: v for k, v in _outputs(plan_local).items() if k.startswith("displace-")}
    assert _outputs(plan) == expected


def test_run_batch_dask_worker_killed_mid_job_loses_nothing(
    local_result, real_jobfile, cluster, mend_cluster, tmp_path
):
    # it leaves the cluster one worker short: the `cluster` fixture gives the next test a new one
    plan_local, _ = local_result
    address, client, _ = cluster
    for attempt in range(3):
        # a job takes a tenth of a second: the SIGKILL may land just after the killed worker finished
        # it and handed its result over, and then nothing was lost mid-job; try again, on both workers
        if attempt:
            mend_cluster()
        plan = load_jobfile(real_jobfile, output=tmp_path / f"out-kill-{attempt}")
        batch, killed_pid, lost_keys = kill_busy_worker_during(
            client, lambda: run_batch(plan, scheduler=address), busy=bool
        )
        assert lost_keys, "no worker was running a job: nothing was killed mid-job"
        lost = [r for r in batch.results if any(k.startswith(f"relief-{r.name}-") for k in lost_keys)]
        if not (len(lost) == 1 and lost[0].worker.endswith(f":{killed_pid}")):
            break
    assert [r.status for r in batch.results] == ["done"] * 4, [r.error for r in batch.results]
    assert len(lost) == 1
    assert not lost[0].worker.endswith(f":{killed_pid}")  # redone by the surviving worker
    assert _outputs(plan) == _outputs(plan_local)
    assert temporaries(plan.output) == []
