"""``relief batch`` end to end: plan, bad job files, failures, kill and resume, corrupted outputs.

The resume tests run ``python -m reliefkit.cli batch`` as a real subprocess and
SIGKILL it mid-batch, as a crashed machine or an impatient user would.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from reliefkit._atomic import TEMP_MARK
from reliefkit.cli import main

SCALES = (0.005, 0.01, 0.015, 0.02, 0.025, 0.03)


@pytest.fixture
def jobfile(tmp_path, spot_path) -> Path:
    """Six real displace jobs of spot by skimage's brick (64 px), one per scale."""
    import skimage.data

    from reliefkit.textures import save_texture

    save_texture(skimage.data.brick()[::8, ::8].astype(np.float32) / 255.0, tmp_path / "brick.png")
    jobs = "".join(
        f'[[jobs]]\ntype = "displace"\nname = "spot-{i}"\nlow = "{spot_path}"\nscale = {s}\n'
        for i, s in enumerate(SCALES)
    )
    path = tmp_path / "jobs.toml"
    path.write_text(f'output = "out"\n[defaults]\nheight = "brick.png"\nlevel = 1\n{jobs}')
    return path


def _relief(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "reliefkit.cli", "batch", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kw,
    )


def _statuses(out: Path) -> dict[str, str]:
    return {j["name"]: j["status"] for j in json.loads((out / "batch.json").read_text())["jobs"]}


def _temporaries(folder: Path) -> list[str]:
    return [f for _, _, files in os.walk(folder) for f in files if TEMP_MARK in f]


def _kill_after(proc: subprocess.Popen, manifest: Path, finished: int, sig: int) -> str:
    """Send ``sig`` once the manifest lists ``finished`` jobs (or the batch ends); return stderr."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if len(json.loads(manifest.read_text())["jobs"]) >= finished:
                break
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.02)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    return err


def _group_gone(pgid: int, *, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def test_batch_dry_run_prints_plan_and_writes_nothing(jobfile, capsys):
    main(["batch", str(jobfile), "--dry-run"])
    printed = capsys.readouterr()
    text = printed.out + printed.err
    for i in range(len(SCALES)):
        assert f"spot-{i}" in text
    assert "6 job(s)" in text
    assert not (jobfile.parent / "out").exists()


def test_batch_bad_jobfile_names_each_job_and_key_before_running(jobfile, capsys, relief_exit):
    text = jobfile.read_text()
    text = text.replace("scale = 0.01\n", 'scale = "big"\n').replace("scale = 0.02\n", "scael = 0.02\n")
    text += '[[jobs]]\ntype = "displace"\nname = "nothing"\nlow = "meshes/*.obj"\n'
    jobfile.write_text(text)
    assert relief_exit(["batch", str(jobfile)]) == 2
    err = capsys.readouterr().err
    assert "3 problem(s), nothing was run" in err
    assert "job 2 ('spot-1'): key 'scale': expected a number, got 'big' (str)" in err
    assert "job 4 ('spot-3'): unknown key 'scael'" in err
    assert "job 7 ('nothing'): key 'low': the glob 'meshes/*.obj' matches no file" in err
    assert not (jobfile.parent / "out").exists()


def test_batch_failing_job_does_not_stop_others_and_exits_1(jobfile, spot_path, capsys, relief_exit):
    broken = jobfile.parent / "broken.obj"
    broken.write_text("v 0 0 0\nf 1 2 3\n")  # a face naming vertices that do not exist
    jobfile.write_text(
        jobfile.read_text().split("[[jobs]]")[0] + f'[[jobs]]\ntype = "displace"\nname = "ok"\nlow = "{spot_path}"\n'
        f'[[jobs]]\ntype = "displace"\nname = "broken"\nlow = "{broken}"\n'
    )
    assert relief_exit(["batch", str(jobfile), "-j", "2"]) == 1
    err = capsys.readouterr().err
    lines = [l for l in err.splitlines() if l.startswith("relief: job")]
    assert "relief: error: 1 of 2 job(s) did not finish (broken)" in err
    assert len(lines) == 1 and lines[0].startswith("relief: job broken (displace) failed: ")
    assert _statuses(jobfile.parent / "out") == {"ok": "done", "broken": "failed"}


@pytest.mark.slow
def test_batch_killed_then_rerun_runs_only_unfinished_jobs(jobfile):
    out = jobfile.parent / "out"
    proc = _relief(str(jobfile), "-j", "1")
    _kill_after(proc, out / "manifest.json", 2, signal.SIGKILL)
    # the pool process notices its batch process is gone and exits by itself
    assert _group_gone(proc.pid, timeout=15)
    finished = set(json.loads((out / "manifest.json").read_text())["jobs"])
    assert 2 <= len(finished) < len(SCALES), "the batch was not interrupted mid-run"

    rerun = _relief(str(jobfile), "-j", "2")
    stdout, stderr = rerun.communicate(timeout=120)
    assert rerun.returncode == 0, stderr
    statuses = _statuses(out)
    assert {n for n, s in statuses.items() if s == "skipped"} == finished
    assert {n for n, s in statuses.items() if s == "done"} == {f"spot-{i}" for i in range(len(SCALES))} - finished
    assert _temporaries(out) == []

    # corrupt one output by hand: only that job runs again
    victim = out / "spot-0" / "displaced.ply"
    good = victim.read_bytes()
    victim.write_bytes(good[: len(good) // 2])
    again = _relief(str(jobfile))
    again.communicate(timeout=120)
    assert again.returncode == 0
    assert [n for n, s in _statuses(out).items() if s != "skipped"] == ["spot-0"]
    assert victim.read_bytes() == good


@pytest.mark.slow
def test_batch_sigterm_stops_cleanly(jobfile):
    out = jobfile.parent / "out"
    proc = _relief(str(jobfile), "-j", "1")
    err = _kill_after(proc, out / "manifest.json", 1, signal.SIGTERM)
    assert proc.returncode == 130, err
    assert "relief: error: batch interrupted" in err
    manifest = json.loads((out / "manifest.json").read_text())  # valid
    statuses = _statuses(out)
    assert set(manifest["jobs"]) == {n for n, s in statuses.items() if s == "done"}
    assert "interrupted" in statuses.values()
    assert _temporaries(out) == []


def test_batch_chained_displace_then_bake_in_one_file(jobfile, spot_path, capsys):
    """The bake reads the displace job's output (listed after it): it waits, and a re-run skips both."""
    jobfile.write_text(f"""output = "out"
[[jobs]]
type = "bake"
name = "bake-spot"
high = "out/displace-spot/displaced.ply"
low = "{spot_path}"
size = 64
padding = 2
maps = ["normal", "height"]
[[jobs]]
type = "displace"
name = "displace-spot"
low = "{spot_path}"
height = "brick.png"
scale = 0.02
level = 1
""")
    main(["batch", str(jobfile), "--dry-run"])
    printed = "".join(capsys.readouterr())
    assert "order 1: displace-spot" in printed and "order 2: bake-spot" in printed
    assert not (jobfile.parent / "out").exists()

    main(["batch", str(jobfile), "-j", "2"])
    out = jobfile.parent / "out"
    report = json.loads((out / "batch.json").read_text())
    assert report["counts"]["done"] == 2, report
    assert {"normal.png", "bake.json"} <= {p.name for p in (out / "bake-spot").iterdir()}
    from reliefkit.textures import load_texture

    normal = load_texture(out / "bake-spot" / "normal.png").data
    assert normal.shape[:2] == (64, 64)
    # the brick relief of the displaced HIGH: x varies by ~0.026 (a bake of spot onto itself: ~1e-5)
    assert float(normal[..., 0].std()) > 0.01
    main(["batch", str(jobfile)])
    assert set(_statuses(out).values()) == {"skipped"}


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        (["-o", "{brick}"], "is an existing file; choose a folder"),
        (["--scheduler", "nonsense", "--force"], "scheduler address 'nonsense' is not of the form tcp://HOST:PORT"),
        (["--workers", "2", "-j", "2"], "give either processes (a local pool, -j) or a Dask cluster"),
    ],
)
def test_batch_bad_options_are_one_line_and_write_nothing(jobfile, relief, one_error_line, options, fragment):
    brick = jobfile.parent / "brick.png"
    before = brick.read_bytes()
    code, err = relief(["batch", str(jobfile), *(o.replace("{brick}", str(brick)) for o in options)])
    assert code == 2
    one_error_line(err, fragment)
    assert not (jobfile.parent / "out").exists()
    assert brick.read_bytes() == before


def test_batch_refuses_to_replace_the_users_mesh_another_job_reads(tmp_path, spot_path, relief, one_error_line):
    # job 'b' writes out/spot.obj, the user's mesh that job 'a' displaces
    import shutil

    (tmp_path / "out").mkdir()
    shutil.copy(spot_path, tmp_path / "out" / "spot.obj")
    shutil.copy(spot_path, tmp_path / "spot_keep.obj")
    before = (tmp_path / "out" / "spot.obj").read_bytes()
    (tmp_path / "jobs.toml").write_text(
        'output = "out"\n[defaults]\nsolid = "perlin"\nlevel = 0\n'
        '[[jobs]]\ntype = "displace"\nname = "a"\nlow = "{output}/spot.obj"\n'
        '[[jobs]]\ntype = "displace"\nname = "b"\nlow = "spot_keep.obj"\nout = "spot.obj"\n'
    )
    for dry in ([], ["--dry-run"]):  # the dry run refuses what the run would
        code, err = relief(["batch", str(tmp_path / "jobs.toml"), *dry])
        assert code == 2
        one_error_line(err, "job 'b': key 'out': ")
        assert "spot.obj exists and this batch did not write it, and job 'a' reads it" in err
    assert (tmp_path / "out" / "spot.obj").read_bytes() == before
    assert sorted(os.listdir(tmp_path / "out")) == ["spot.obj"]


def test_batch_refuses_outputs_outside_its_folder(tmp_path, spot_path, relief):
    (tmp_path / "jobs.toml").write_text(
        f'output = "out"\n[[jobs]]\ntype = "displace"\nname = "b"\nlow = "{spot_path}"\nsolid = "perlin"\n'
        f'out = "{tmp_path / "spot.obj"}"\n'
    )
    for dry in ([], ["--dry-run"]):
        code, err = relief(["batch", str(tmp_path / "jobs.toml"), *dry])
        assert code == 2
        assert "job 1 ('b'): key 'out': " in err and "is outside the batch output folder" in err
        assert "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["jobs.toml"]


def _interrupt_group(
    proc: subprocess.Popen, manifest: Path, *, finished: int | None, delay: float
) -> tuple[float, str]:
    """SIGINT the batch's whole process group (as Ctrl-C in a terminal does) ``delay`` seconds after
    the start, or after the manifest lists ``finished`` jobs; return the seconds from the signal to
    its exit, and its stderr."""
    deadline = time.monotonic() + 60
    while finished is not None and time.monotonic() < deadline and proc.poll() is None:
        try:
            if len(json.loads(manifest.read_text())["jobs"]) >= finished:
                break
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.01)
    time.sleep(delay)
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return time.monotonic() - sent, err


@pytest.mark.slow
@pytest.mark.parametrize(
    ("finished", "delay", "executor"),
    [(None, 0.3, "-j1"), (None, 1.5, "-j1"), (1, 0.0, "-j1"), (1, 0.3, "--workers=2")],
    ids=["starting", "workers-starting", "mid-run", "dask-mid-run"],
)
def test_batch_ctrl_c_stops_everything_at_once_at_any_stage(jobfile, spot_path, finished, delay, executor):
    out = jobfile.parent / "out"
    text = jobfile.read_text().replace("level = 1", "level = 3")  # ~0.25 s a job: some stay queued
    n_jobs = len(SCALES)
    if executor.startswith("--workers"):
        # two workers 0.3 s past the first job could finish all six: six more, so that some are still queued
        text += "".join(
            f'[[jobs]]\ntype = "displace"\nname = "spot-{n_jobs + i}"\nlow = "{spot_path}"\nscale = {s}\n'
            for i, s in enumerate(SCALES)
        )
        n_jobs *= 2
    jobfile.write_text(text)
    proc = _relief(str(jobfile), executor)
    took, err = _interrupt_group(proc, out / "manifest.json", finished=finished, delay=delay)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert [ln for ln in err.splitlines() if ln.startswith("relief:")] == [
        ln for ln in err.splitlines() if ln.startswith("relief: ")
    ][:1]
    assert took < 5.0, f"the batch took {took:.1f} s to stop"  # the promise is 2 s; slack for a busy CI machine
    assert _group_gone(proc.pid, timeout=5), "a worker outlived its batch"
    assert _temporaries(out) == [] if out.exists() else True
    if (out / "batch.json").exists():
        statuses = _statuses(out)
        assert "failed" not in statuses.values(), statuses
        done = {n for n, s in statuses.items() if s == "done"}
        started = done | {n for n, s in statuses.items() if s == "interrupted"}
        # no queued job ran after the interrupt: the done ones are recorded, and only jobs that had started
        # wrote anything (one may have finished its write as the interrupt reached the batch)
        assert set(json.loads((out / "manifest.json").read_text())["jobs"]) == done
        assert {p.name for p in out.iterdir() if p.is_dir() and (p / "displaced.ply").exists()} <= started
        if finished is not None:
            assert len(done) < n_jobs and "not run" in statuses.values(), statuses
    # and the next run finishes the rest
    rerun = _relief(str(jobfile), "-j", "2")
    _, stderr = rerun.communicate(timeout=180)
    assert rerun.returncode == 0, stderr
    assert set(_statuses(out).values()) <= {"done", "skipped"}


@pytest.mark.slow
def test_batch_ctrl_c_while_a_later_stage_runs(jobfile, spot_path):
    jobfile.write_text(
        f"""output = "out"
[[jobs]]
type = "displace"
name = "fine"
low = "{spot_path}"
height = "brick.png"
level = 3
[[jobs]]
type = "bake"
name = "bake"
high = "{{output}}/fine/displaced.ply"
low = "{spot_path}"
size = 2048
[[jobs]]
type = "displace"
name = "after-bake"
low = "{{output}}/bake/height.exr"
solid = "perlin"
""".replace(
            'low = "{output}/bake/height.exr"\nsolid = "perlin"',
            f'low = "{spot_path}"\nsolid = "perlin"\nafter = ["bake"]',
        )
    )
    out = jobfile.parent / "out"
    proc = _relief(str(jobfile), "-j", "2")
    took, err = _interrupt_group(proc, out / "manifest.json", finished=1, delay=1.0)  # the bake is running
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert took < 5.0, f"the batch took {took:.1f} s to stop"
    statuses = _statuses(out)
    assert statuses["fine"] == "done"
    assert statuses["bake"] == "interrupted" and statuses["after-bake"] == "not run", statuses
    assert "failed" not in statuses.values()
    assert _temporaries(out) == []


def test_batch_list_types_names_every_key_with_its_default(relief_exit, capsys):
    assert relief_exit(["batch", "--list-types"]) == 0
    captured = capsys.readouterr()
    out = " ".join((captured.out + captured.err).split())  # the table wraps its cells
    for kind in ("displace", "bake", "render", "compare"):
        assert f'type = "{kind}"' in out
    # the CLI's names (not high_path), outputs with their default paths, options with their defaults
    assert "high" in out and "high_path" not in out and "displaced.ply" in out
    assert "bump_from" in out and "disp_from" in out  # compare's meshes as relief compare names them
    assert "[defaults] and [defaults.TYPE] tables" in out  # text, not console markup
    assert "2048)" in out and "(default: loop)" in out.replace("│ ", "")
