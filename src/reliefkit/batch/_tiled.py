"""Running tiled jobs: their tile and stitch tasks, the tiles' manifest records, one outcome per job.

`run_batch` hands every job with ``tiles`` to a `TiledJobs`, which

- reuses the tiles the manifest holds for the job's current key that still
  verify (size and SHA-256), deletes every other file of its tile folder
  (stale bands, a tile written by a batch killed before recording it, the
  temporaries of interrupted writes: a tile that is not in the manifest is
  never taken as done), and makes one task per missing tile plus the stitch
  task, which waits for them;
- records each tile in the manifest as it comes back (so a killed batch keeps
  it), and
- once every task of the job has reported, gives back a single outcome, shaped
  like a whole job's (`execute_job`), with each tile's rows, status, seconds,
  worker and attempts under ``tiles``, for the manifest and ``batch.json``.
"""

from __future__ import annotations

import os
from typing import Any

from ._executors import Task, worker_of
from ._jobfile import Job
from ._manifest import Manifest
from ._registry import get_job_type
from ._tiles import clear_tiles, stitch_args, tile_args, tile_file, tile_folder

__all__ = ["TiledJobs"]


class TiledJobs:
    """Bookkeeping of the tiled jobs of one `run_batch` call (its process only)."""

    def __init__(self, manifest: Manifest) -> None:
        self.manifest = manifest
        self._keys: dict[str, str] = {}
        self._tiles: dict[str, dict[tuple[int, int], dict[str, Any]]] = {}
        self._stitch: dict[str, dict[str, Any]] = {}
        self._warnings: dict[str, list[str]] = {}
        self._waiting: dict[str, int] = {}

    def tasks(self, job: Job, key: str, *, force: bool) -> list[Task]:
        """Tile tasks for the missing tiles of ``job`` and its stitch task; sets its manifest entry (not saved)."""
        job_type = get_job_type(job.type)
        tiling = job_type.tiling
        folder = tile_folder(job.outputs, job_type.tile_folder_param)
        paths = {rows: tile_file(folder, rows, tiling) for rows in job.tiles}
        kept = {} if force else self.manifest.verified_tiles(job.name, key)
        kept = {rows: p for rows, p in kept.items() if paths.get(rows) == p}
        clear_tiles(folder, keep=set(kept.values()))
        self.manifest.keep_tiles(job.name, key, set(kept))
        self._keys[job.name] = key
        self._tiles[job.name] = {
            rows: {
                "rows": list(rows),
                "status": "skipped",
                "seconds": 0.0,
                "worker": None,
                "attempts": 0,
                "error": None,
            }
            for rows in kept
        }
        tasks, ids = [], []
        for index, rows in enumerate(job.tiles):
            if rows in kept:
                continue
            ids.append(f"{job.name}@tile{index}")
            args = tile_args(tiling, job.args, job_type.path_params, rows, paths[rows])
            tasks.append(Task(id=ids[-1], job=job, func=tiling.tile, args=args, part="tile", rows=rows))
        args = stitch_args(tiling, job.args, job_type.path_params, [paths[rows] for rows in job.tiles])
        tasks.append(
            Task(id=f"{job.name}@stitch", job=job, func=tiling.stitch, args=args, after=tuple(ids), part="stitch")
        )
        self._waiting[job.name] = len(tasks)
        return tasks

    def report(self, task: Task, outcome: dict[str, Any]) -> dict[str, Any] | None:
        """Take one task's outcome; the job's combined outcome once its last task reported, else None."""
        name = task.job.name
        self._warnings.setdefault(name, []).extend(outcome.get("warnings", ()))
        if task.part == "tile":
            self._tiles[name][task.rows] = self._tile_result(task, outcome)
        else:
            self._stitch[name] = outcome
        self._waiting[name] -= 1
        return self._combined(task.job) if self._waiting[name] == 0 else None

    def _tile_result(self, task: Task, outcome: dict[str, Any]) -> dict[str, Any]:
        status = outcome.get("status", "failed")
        error = outcome.get("error")
        path = task.args["tile_path"]
        if status == "done":
            if os.path.isfile(path):
                self.manifest.record_tile(task.job.name, self._keys[task.job.name], task.rows, path)
            else:
                status, error = "failed", f"the tile function returned but wrote no {path}"
        return {
            "rows": list(task.rows),
            "status": status,
            "seconds": round(float(outcome.get("seconds", 0.0)), 3),
            "worker": worker_of(outcome),
            "attempts": int(outcome.get("attempts", 1)),
            "error": error,
        }

    def _combined(self, job: Job) -> dict[str, Any]:
        tiles = [self._tiles[job.name][rows] for rows in job.tiles if rows in self._tiles[job.name]]
        stitch = self._stitch[job.name]
        outcome = dict(stitch)
        outcome["tiles"] = tiles
        outcome["warnings"] = list(dict.fromkeys(self._warnings.get(job.name, [])))  # each tile warns alike
        outcome["stitch_seconds"] = float(stitch.get("seconds", 0.0))
        outcome["seconds"] = outcome["stitch_seconds"] + sum(t["seconds"] for t in tiles)
        bad = [t for t in tiles if t["status"] not in ("done", "skipped")]
        if bad:
            first = bad[0]
            more = f" (and {len(bad) - 1} more tile(s))" if len(bad) > 1 else ""
            outcome["status"] = "interrupted" if any(t["status"] == "interrupted" for t in bad) else "failed"
            outcome["error"] = f"tile rows {first['rows'][0]}-{first['rows'][1]}: {first['error']}{more}"
        elif stitch.get("status") != "done":
            outcome["error"] = f"stitch: {stitch.get('error', 'unknown error')}"
        if stitch.get("blocked"):  # it never ran anywhere
            outcome.pop("pid", None)
            outcome.pop("host", None)
        return outcome
