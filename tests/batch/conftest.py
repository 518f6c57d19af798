"""Fixtures of the batch tests: the toy job types, small real assets, a Dask cluster."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # so pool processes find _batch_toy_jobs too

from _batch_toy_jobs import register_toy_rows, toy_files  # noqa: E402


@pytest.fixture
def toy_type():
    """Register the ``toy`` job type for one test."""
    from reliefkit.batch import register_job

    return register_job("toy", toy_files, outputs={"out": "{name}/out.txt"})


@pytest.fixture
def toy_rows_type():
    """Register the tiled ``toy-rows`` job type (a folder output, ``rows.txt``) for one test."""
    return register_toy_rows()


@pytest.fixture
def toy_assets(tmp_path) -> Path:
    """A folder with three small text assets."""
    folder = tmp_path / "assets"
    folder.mkdir()
    for name in ("a", "b", "c"):
        (folder / f"{name}.txt").write_text(f"asset {name}\n")
    return folder


@pytest.fixture(scope="session")
def real_assets(tmp_path_factory, sample_mesh_path, spot_path) -> dict[str, Path]:
    """Small real inputs: spot, pymeshlab's textured bunny, skimage textures at 64 px."""
    import skimage.data

    from reliefkit.textures import save_texture

    folder = tmp_path_factory.mktemp("real-assets")
    textures = {}
    for name in ("brick", "gravel", "grass"):
        image = getattr(skimage.data, name)()[::8, ::8].astype(np.float32) / 255.0
        textures[name] = folder / f"{name}.png"
        save_texture(image, textures[name])
    return {
        "spot": spot_path,
        "bunny": sample_mesh_path("bunny10k_textured.obj"),
        **textures,
        "folder": folder,
    }


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two single-threaded workers on 127.0.0.1, each its own process (one per test module)."""
    distributed = pytest.importorskip("distributed")
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    common = ["--no-dashboard", "--dashboard-address", ":0"]
    logs = [open(folder / f"{n}.log", "w") for n in ("scheduler", "worker0", "worker1")]
    # the scheduler (which unpickles task graphs) and the workers import the toy job types and
    # the test modules by name
    here = str(Path(__file__).parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))}
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--scheduler-file",
                str(sched_file),
                *common,
            ],
            stdout=subprocess.DEVNULL,
            stderr=logs[0],
            env=env,
        )
    ]
    try:
        deadline = time.monotonic() + 30
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "distributed.cli.dask_worker",
                        "--scheduler-file",
                        str(sched_file),
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--name",
                        f"w{i}",
                        "--host",
                        "127.0.0.1",
                        *common,
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=logs[1 + i],
                    env=env,
                )
            )
        address = json.loads(sched_file.read_text())["address"]
        client = distributed.Client(address, timeout="30s", set_as_default=False)
        client.wait_for_workers(2, timeout=60)
        yield address, client, procs
        client.close()
    finally:
        for proc in procs:  # nothing of theirs needs a graceful end
            if proc.poll() is None:
                proc.kill()
            proc.wait()
        for log in logs:
            log.close()
