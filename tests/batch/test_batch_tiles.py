"""Tiled jobs with the toy ``toy-rows`` type: planning the bands, running, resuming, retrying, the dry run.

The kill test SIGKILLs a batch process (``python -c`` registering the toy type,
as the CLI would a stage) once the manifest holds its first tile.

``toy-rows`` writes one line per row of a ``size``-row "map"; its tiles write
bands of those lines to .npz files and its stitch joins them, so a tiled run
must give exactly the untiled ``rows.txt`` (tests/batch/_batch_toy_jobs.py).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _batch_outputs import load_jobs  # tests/batch is on sys.path (conftest.py)

from reliefkit.batch._ownership import Claims
from reliefkit.batch import Manifest, run_batch
from reliefkit.batch._tiles import TILE_DIR

JOB = """
[[jobs]]
type = "toy-rows"
name = "{{stem}}"
src = "assets/a.txt"
size = 10
{extra}
"""


def _plan(tmp_path, extra: str = "", *, output: str = "out"):
    return load_jobs(tmp_path, JOB.format(extra=extra), output=tmp_path / output)


def _untiled_rows(tmp_path) -> bytes:
    plan = _plan(tmp_path, output="untiled")
    (result,) = run_batch(plan, processes=1).results
    assert result.status == "done" and not result.tiles
    return (plan.output / "a" / "rows.txt").read_bytes()


@pytest.mark.parametrize(
    ("extra", "bands"),
    [
        ("tiles = 3", ((0, 3), (3, 7), (7, 10))),  # the type's own split (toy_tile_rows: rounded linspace)
        ("tile_rows = 4", ((0, 4), (4, 8), (8, 10))),
        ("tile_rows = [[0, 2], [2, 10]]", ((0, 2), (2, 10))),
        ("tiles = 1", ()),  # one band: an ordinary job
        ("tile_rows = 64", ()),
    ],
)
def test_load_jobfile_tiles_become_row_bands(tmp_path, toy_rows_type, toy_assets, extra, bands):
    (job,) = _plan(tmp_path, extra).jobs
    assert job.tiles == bands
    assert "tiles" not in job.args and "tile_rows" not in job.args  # the batch's options, not the stage's
    assert job.to_dict().get("tiles", []) == [list(b) for b in bands]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("tiles = 0", "job 1 ('{stem}'): key 'tiles': expected 1 to 10 (the map's rows), got 0"),
        ("tiles = 11", "key 'tiles': expected 1 to 10 (the map's rows), got 11"),
        ('tiles = "4"', "key 'tiles': expected an integer, got '4' (str)"),
        ("tiles = 2\ntile_rows = 5", "keys 'tiles' and 'tile_rows' both split the map: keep one"),
        ("tile_rows = 0", "key 'tile_rows': expected at least 1 row per tile, got 0"),
        (
            "tile_rows = [[0, 4], [5, 10]]",
            "key 'tile_rows': the bands [[0, 4], [5, 10]] must run in order from row 0 to 10",
        ),
        ("tile_rows = [[0, 4], [4, 9]]", "must run in order from row 0 to 10"),
    ],
)
def test_load_jobfile_bad_tiles_named_before_running(tmp_path, toy_rows_type, toy_assets, extra, message):
    from reliefkit.batch import JobFileError

    with pytest.raises(JobFileError) as info:
        _plan(tmp_path, extra)
    assert message in str(info.value)
    assert not (tmp_path / "out").exists()


def test_load_jobfile_tiles_unknown_to_untiled_types(tmp_path, toy_type, toy_assets):
    from reliefkit.batch import JobFileError

    with pytest.raises(JobFileError, match="unknown key 'tiles'"):
        load_jobs(tmp_path, '[[jobs]]\ntype = "toy"\nsrc = "assets/a.txt"\ntiles = 2\n')


def test_run_batch_tiled_job_matches_untiled_and_cleans_up(tmp_path, toy_rows_type, toy_assets):
    expected = _untiled_rows(tmp_path)
    plan = _plan(tmp_path, "tiles = 3")
    (result,) = run_batch(plan, processes=2).results
    assert result.status == "done", result.error
    assert (plan.output / "a" / "rows.txt").read_bytes() == expected
    assert not (plan.output / "a" / TILE_DIR).exists()  # removed once stitched
    assert result.outputs == (str(plan.output / "a" / "rows.txt"),)
    assert [t["rows"] for t in result.tiles] == [[0, 3], [3, 7], [7, 10]]
    assert {t["status"] for t in result.tiles} == {"done"}
    assert result.seconds == pytest.approx(result.stitch_seconds + sum(t["seconds"] for t in result.tiles), abs=0.01)
    # the manifest holds one unit: the stitched output, no tiles
    entry = Manifest(plan.output).entries["a"]
    assert [o["path"] for o in entry["outputs"]] == [os.path.join("a", "rows.txt")] and "tiles" not in entry
    (job,) = json.loads((plan.output / "batch.json").read_text())["jobs"]
    assert [t["rows"] for t in job["tiles"]] == [[0, 3], [3, 7], [7, 10]]
    assert all(t["worker"] and t["seconds"] >= 0 for t in job["tiles"]) and job["stitch_seconds"] >= 0
    # current: skipped, whatever the tiling (the same bytes either way)
    assert run_batch(plan, processes=2).results[0].status == "skipped"
    assert run_batch(_plan(tmp_path, "tiles = 2"), processes=2).results[0].status == "skipped"


def test_run_batch_tiled_rerun_redoes_only_missing_or_damaged_tiles(tmp_path, toy_rows_type, toy_assets):
    expected = _untiled_rows(tmp_path)
    block = tmp_path / "block"
    block.write_text("")
    plan = _plan(tmp_path, f'tiles = 4\nblock = "{block}"')
    (result,) = run_batch(plan, processes=2).results
    # the tile of rows 0-2 fails (bad input: final), the stitch never runs, the others are kept
    assert result.status == "failed"
    assert result.error == f"tile rows 0-2: InputError: toy tile of rows 0-2 is blocked by {block}"
    assert [t["status"] for t in result.tiles] == ["failed", "done", "done", "done"]
    entry = Manifest(plan.output).entries["a"]
    assert "outputs" not in entry and [r["rows"] for r in entry["tiles"]] == [[2, 5], [5, 8], [8, 10]]
    assert not (plan.output / "a" / "rows.txt").exists()
    tiles = plan.output / "a" / TILE_DIR
    damaged = tiles / "tile-8-10.npz"
    damaged.write_bytes(damaged.read_bytes()[:-7])  # truncated: its size no longer verifies
    block.unlink()
    (result,) = run_batch(plan, processes=2).results
    assert result.status == "done", result.error
    assert [t["status"] for t in result.tiles] == ["done", "skipped", "skipped", "done"]
    assert [t["worker"] is None for t in result.tiles] == [False, True, True, False]  # reused, not run
    assert (plan.output / "a" / "rows.txt").read_bytes() == expected
    assert not tiles.exists()


def test_run_batch_tiled_unrecorded_tile_file_is_not_taken_as_done(tmp_path, toy_rows_type, toy_assets):
    expected = _untiled_rows(tmp_path)
    plan = _plan(tmp_path, "tiles = 2")
    tiles = plan.output / "a" / TILE_DIR
    tiles.mkdir(parents=True)
    # what a batch killed mid-write leaves, and a tile never recorded in the manifest: that batch
    # had claimed the job's folder before its workers wrote there
    (tiles / ".tile-0-5.x1y2.tmp.npz").write_bytes(b"half")
    (tiles / "tile-0-5.npz").write_bytes(b"not a tile")
    Claims(plan.output).claim(plan.jobs)
    (result,) = run_batch(plan, processes=2).results
    assert result.status == "done", result.error
    assert [t["status"] for t in result.tiles] == ["done", "done"]
    assert (plan.output / "a" / "rows.txt").read_bytes() == expected
    assert not tiles.exists()


def test_run_batch_tiled_dead_worker_tile_is_retried(tmp_path, toy_rows_type, toy_assets):
    marker = tmp_path / "crashed.marker"
    plan = _plan(tmp_path, f'tiles = 2\ncrash_once = "{marker}"')
    (result,) = run_batch(plan, processes=2, retries=1).results
    assert marker.exists()  # the process of the tile of rows 0-5 really died
    assert result.status == "done", result.error
    assert [(t["rows"], t["attempts"]) for t in result.tiles][0] == ([0, 5], 2)


def test_run_batch_tiled_retries_are_bounded(tmp_path, toy_rows_type, toy_assets):
    marker = tmp_path / "crashed.marker"
    plan = _plan(tmp_path, f'tiles = 2\ncrash_once = "{marker}"')
    (result,) = run_batch(plan, processes=1, retries=0).results
    assert result.status == "failed"
    # (the pool broke under both tiles, so the other one may have failed with it)
    assert result.error.startswith("tile rows 0-5: its worker process died (killed, or out of memory) (1 attempts)")
    assert result.tiles[0]["status"] == "failed" and "outputs" not in Manifest(plan.output).entries["a"]
    assert not (plan.output / "a" / "rows.txt").exists()


def test_batch_cli_dry_run_shows_tiles(tmp_path, toy_rows_type, toy_assets, capsys):
    from reliefkit.cli import main

    (tmp_path / "jobs.toml").write_text(JOB.format(extra="tiles = 3"))
    main(["batch", str(tmp_path / "jobs.toml"), "--dry-run", "-o", str(tmp_path / "out")])
    printed = capsys.readouterr()
    out = " ".join((printed.out + printed.err).split())
    assert "4 tasks: 1 job(s) in tiles" in out and "3 tiles: rows 0-3, 3-7, 7-10" in out
    assert not (tmp_path / "out").exists()


_RUNNER = """
import sys
sys.path.insert(0, {here!r})
from _batch_toy_jobs import register_toy_rows
from reliefkit.batch import load_jobfile, run_batch
register_toy_rows()
run_batch(load_jobfile({jobs!r}, output={out!r}), processes=1)
"""


def test_run_batch_killed_mid_tiled_job_rerun_keeps_finished_tiles(tmp_path, toy_rows_type, toy_assets):
    expected = _untiled_rows(tmp_path)
    plan = _plan(tmp_path, "tiles = 4\nsleep = 0.3")
    script = _RUNNER.format(here=str(Path(__file__).parent), jobs=str(tmp_path / "jobs.toml"), out=str(plan.output))
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.DEVNULL)
    manifest = plan.output / "manifest.json"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if json.loads(manifest.read_text())["jobs"]["a"].get("tiles"):
                break
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)  # the batch process, as a crashed machine; its pool worker follows
    proc.wait(timeout=30)
    recorded = [r["rows"] for r in Manifest(plan.output).entries["a"]["tiles"]]
    assert 1 <= len(recorded) < 4, "the batch was not killed between its first and last tile"
    (result,) = run_batch(plan, processes=2).results
    assert result.status == "done", result.error
    assert [t["rows"] for t in result.tiles if t["status"] == "skipped"] == recorded
    assert (plan.output / "a" / "rows.txt").read_bytes() == expected


def test_get_job_type_bake_is_tiled_by_the_bake_api():
    import reliefkit.bake
    from reliefkit.batch import get_job_type

    tiling = get_job_type("bake").tiling
    assert (tiling.split, tiling.tile, tiling.stitch) == (
        reliefkit.bake.tile_rows,
        reliefkit.bake.bake_tile_files,
        reliefkit.bake.stitch_tiles,
    )
    # the field's default, whatever bake makes it (BakeSettings normalises an instance's size to (h, w))
    default = next(f.default for f in dataclasses.fields(reliefkit.bake.BakeSettings) if f.name == "size")
    assert tiling.size_default == default
    assert {"tiles", "tile_rows"} <= set(get_job_type("bake").options)
