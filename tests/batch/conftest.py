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


class _Cluster:
    """A Dask scheduler and two single-threaded ``--no-nanny`` workers on 127.0.0.1, each its own process.

    The scheduler listens on a free port (``--port 0``, read back from its
    scheduler file), so clusters of parallel test processes never meet.
    """

    N_WORKERS = 2

    def __init__(self, folder: Path) -> None:
        import distributed

        self.folder = folder
        self.sched_file = folder / "scheduler.json"
        self.common = ["--no-dashboard", "--dashboard-address", ":0"]
        # the scheduler (which unpickles task graphs) and the workers import the toy job types and
        # the test modules by name
        here = str(Path(__file__).parent)
        self.env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))}
        self.logs: list = []
        self.scheduler = self._start(
            "scheduler",
            [
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--scheduler-file",
                str(self.sched_file),
            ],
        )
        self.workers: list[subprocess.Popen] = []
        self.started = 0  # workers started so far: a replacement gets a name of its own
        deadline = time.monotonic() + 30
        while not self.sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for _ in range(self.N_WORKERS):
            self.workers.append(self._start_worker())
        self.address = json.loads(self.sched_file.read_text())["address"]
        self.client = distributed.Client(self.address, timeout="30s", set_as_default=False)
        self.client.wait_for_workers(self.N_WORKERS, timeout=60)

    def _start(self, name: str, args: list[str]) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "w")
        self.logs.append(log)
        return subprocess.Popen(
            [sys.executable, "-m", *args, *self.common], stdout=subprocess.DEVNULL, stderr=log, env=self.env
        )

    def _start_worker(self) -> subprocess.Popen:
        name = f"w{self.started}"
        self.started += 1
        args = ["distributed.cli.dask_worker", "--scheduler-file", str(self.sched_file), "--nthreads", "1"]
        return self._start(name, [*args, "--no-nanny", "--name", name, "--host", "127.0.0.1"])

    def _scheduler_workers(self) -> int:
        return len(self.client.scheduler_info()["workers"])

    def mend(self) -> None:
        """Replace the workers a test killed, so that every test starts with both (whatever ran before it)."""
        alive = [w for w in self.workers if w.poll() is None]
        if len(alive) == self.N_WORKERS:
            return
        for dead in set(self.workers) - set(alive):
            dead.wait()
        # the scheduler forgets a killed worker when its connection drops; until then it would count it
        deadline = time.monotonic() + 60
        while self._scheduler_workers() > len(alive) and time.monotonic() < deadline:
            time.sleep(0.05)
        self.workers = alive + [self._start_worker() for _ in range(self.N_WORKERS - len(alive))]
        self.client.wait_for_workers(self.N_WORKERS, timeout=60)

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            for proc in [self.scheduler, *self.workers]:  # nothing of theirs needs a graceful end
                if proc.poll() is None:
                    proc.kill()
                proc.wait()
            for log in self.logs:
                log.close()


# the cluster of this test process (an xdist worker has its own), while consecutive tests use it
_running: _Cluster | None = None


@pytest.fixture
def cluster(tmp_path_factory):
    """``(address, client, worker processes)`` of a Dask cluster with both its workers running.

    The cluster starts with the first test that asks for it and stays up while
    the tests that follow are in a module that uses it (``pytest_runtest_teardown``):
    its processes cost CPU even when idle. A test may kill a worker (a crashed
    machine): the next test gets a replacement, so no test depends on which ran
    before it.
    """
    global _running
    pytest.importorskip("distributed")
    if _running is None:
        _running = _Cluster(tmp_path_factory.mktemp("dask"))
    _running.mend()
    return _running.address, _running.client, list(_running.workers)


@pytest.fixture
def mend_cluster(cluster):
    """``mend_cluster()``: replace the workers this test killed, for a test that kills one again."""
    return _running.mend


def _stop_cluster() -> None:
    global _running
    if _running is not None:
        running, _running = _running, None
        running.close()


def pytest_runtest_teardown(item, nextitem):
    if nextitem is None or nextitem.path not in _cluster_modules(item.session):
        _stop_cluster()


def _cluster_modules(session) -> set:
    """The test files with a test that uses the cluster."""
    if not hasattr(session, "_reliefkit_cluster_modules"):
        uses = {i.path for i in session.items if "cluster" in getattr(i, "fixturenames", ())}
        session._reliefkit_cluster_modules = uses
    return session._reliefkit_cluster_modules


def pytest_sessionfinish(session):
    _stop_cluster()
