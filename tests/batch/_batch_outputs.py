"""Helpers of the batch tests: job files, outputs compared across runs, leftovers, a worker killed mid-task.

Dask workers import this module by name too (``executing`` runs on them).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

from reliefkit._atomic import TEMP_MARK
from reliefkit.batch import BatchPlan, load_jobfile


def load_jobs(folder: Path, text: str, **kw) -> BatchPlan:
    """Write ``text`` to ``folder/jobs.toml`` and plan it: ``load_jobfile(folder / "jobs.toml", **kw)``."""
    path = folder / "jobs.toml"
    path.write_text(text)
    return load_jobfile(path, **kw)


def normalised_bytes(path: Path, root: Path) -> bytes:
    """File bytes; for a JSON sidecar, less its timings and with the output folder ``root`` renamed."""
    if path.suffix != ".json":
        return path.read_bytes()

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in ("timings", "seconds")}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value.replace(str(root), "<out>") if isinstance(value, str) else value

    return json.dumps(strip(json.loads(path.read_text())), sort_keys=True).encode()


def temporaries(folder: Path) -> list[str]:
    """Names of the files under ``folder`` (at any depth) that look like atomic-write temporaries."""
    return [f for _, _, files in os.walk(folder) for f in files if TEMP_MARK in f]


def executing(dask_worker) -> list[str]:
    """Keys the worker is running right now (not merely holding in its queue)."""
    return [ts.key for ts in dask_worker.state.executing]


def kill_busy_worker_during(client, run: Callable[[], object], busy: Callable[[list[str]], bool]):
    """Call ``run()`` (a batch on ``client``'s cluster) in a thread and SIGKILL the first worker
    whose running keys satisfy ``busy``, as a crashed machine would.

    Returns
    -------
    tuple
        ``(result, killed_pid, lost_keys)``: what ``run`` returned (None if it raised or
        has not ended within 120 s), the killed worker's pid and the keys it was running
        (None and [] if no worker was busy so before ``run`` ended or 60 s passed).
    """
    pids = client.run(os.getpid)
    outcome = {}
    runner = threading.Thread(target=lambda: outcome.update(result=run()))
    runner.start()
    killed_pid, lost_keys = None, []
    deadline = time.monotonic() + 60
    while killed_pid is None and time.monotonic() < deadline and runner.is_alive():
        for addr in pids:
            # one worker at a time: a run on all of them answers when the slowest does (one busy
            # importing a stage holds the GIL), by which time the others' keys may have finished
            keys = client.run(executing, workers=[addr]).get(addr, [])
            if busy(keys):
                killed_pid, lost_keys = pids[addr], keys
                os.kill(killed_pid, signal.SIGKILL)
                # reaped at once, as a crashed machine's process is gone: a zombie would still count as
                # running, and its half-written temporary would not be stale for the job's retry
                with contextlib.suppress(ChildProcessError):
                    os.waitpid(killed_pid, 0)
                break
        time.sleep(0.01)
    runner.join(timeout=120)
    return outcome.get("result"), killed_pid, lost_keys


# first (toy) -> rows (tiled toy-rows, reading first's output) -> last (toy, reading rows' stitched rows.txt),
# listed last-first so that running in plan order would fail
TILED_CHAIN = """
output = "out"
[[jobs]]
type = "toy"
name = "last"
src = "out/rows/rows.txt"
[[jobs]]
type = "toy-rows"
name = "rows"
src = "out/first/out.txt"
size = {size}
tiles = {tiles}
[[jobs]]
type = "toy"
name = "first"
src = "assets/a.txt"
mode = "upper"
"""


def tiled_chain_rows(size: int) -> str:
    """The ``rows.txt`` of `TILED_CHAIN`: toy-rows' lines of first's text ("ASSET A" upper-cased, then its
    toy footer; tests/batch/_batch_toy_jobs.py), one per row."""
    return "".join(f"{r}: ASSET A\nscale=1.0 tags= {r * r}\n" for r in range(size))
