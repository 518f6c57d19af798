"""Ctrl-C, SIGTERM and SIGKILL sent to real ``relief`` processes: one line, exit 130, whole outputs only.

Each signal goes to a ``relief`` console-script process started here, on real
inputs (Spot, scikit-image's brick photograph), at a spread of moments: a few ms
after relief's handler is installed (typer and the stages are still being
imported), then at fractions of a complete run's duration, through the work and
the writing. Before each interrupted run the output folder holds the complete
outputs of an earlier run with other options, so that what is left afterwards
shows whether the set stayed consistent: all old, or all new and complete.

A signal in the first ~10 ms of a process, before the interpreter has run a line
of ours, gets Python's own answer; the waits below start once relief's handler
is in place (see ``_relief_process.wait_for_handler``).
"""

from __future__ import annotations

import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from _relief_process import (
    INTERRUPTED,
    check_complete,
    files_under,
    run,
    run_here,
    signal_after,
    start,
    stderr_lines,
    temporaries_under,
    wait_for_handler,
)

from reliefkit._atomic import is_temporary


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, spot_path) -> dict[str, Path]:
    """Spot, the brick photograph as a PNG, a lowpoly LOW with UVs inside the unit square, a scene file."""
    import skimage.data

    from reliefkit import load_mesh, save_mesh
    from reliefkit.mesh import lowpoly
    from reliefkit.textures import save_texture

    folder = tmp_path_factory.mktemp("interrupt-inputs")
    brick = save_texture(skimage.data.brick().astype(np.float32) / 255.0, folder / "brick.png")
    # xatlas's UVs stay inside [0, 1], so the bake has nothing to warn about: its stderr is its summary alone
    low = save_mesh(lowpoly(load_mesh(spot_path), faces=1500), folder / "low.obj")
    scene = folder / "scene.toml"
    scene.write_text(
        "[camera]\neye = [3, 2, 3]\ntarget = [0, 0, 0]\nfov = 40\nwidth = 32\nheight = 32\n"
        '[[lights]]\ntype = "directional"\nazimuth = 30\nelevation = 45\n'
        f'[[objects]]\nmesh = "{spot_path.as_posix()}"\nname = "spot"\n'
    )
    return {"spot": spot_path, "brick": brick, "low": low, "scene": scene}


def _displace(i: dict, out: Path, new: bool) -> list:
    level, preview = ("2", "500") if new else ("1", "300")
    return ["displace", i["spot"], "--height", i["brick"], "--level", level, "--preview", preview, "-o", out / "m.ply"]


def _bake(i: dict, out: Path, new: bool) -> list:
    return [
        "bake",
        "--high",
        i["spot"],
        "--low",
        i["low"],
        "--size",
        "256" if new else "128",
        "--hit",
        "nearest",
        "--gltf",
        out / "low.glb",
        "-o",
        out / "maps",
    ]


def _render(i: dict, out: Path, new: bool) -> list:
    return [
        "render",
        i["spot"],
        "--up",
        "y",
        "--width",
        "96" if new else "64",
        "--aov",
        out / "aov",
        "-o",
        out / "img.png",
    ]


# each: the argv of an "old" run (other options) and of the "new" one that is interrupted
SETS = {"displace": _displace, "bake": _bake, "render": _render}


def _restore(out: Path, files: dict[str, bytes]) -> None:
    shutil.rmtree(out, ignore_errors=True)
    for name, data in files.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(data)


def _check_left(out: Path, old: dict[str, bytes], rc: int, err: str, what: str) -> str:
    """What an interrupted run left in ``out``: the old set whole, or the new set whole; returns 'old'/'new'."""
    assert temporaries_under(out) == [], what
    now = files_under(out)
    assert set(now) == set(old), f"{what}: files missing or added: {sorted(set(now) ^ set(old))}"
    kept = sorted(n for n in now if now[n] == old[n])
    assert kept in ([], sorted(now)), f"{what}: a mixed set, old {kept}, the rest new"
    state = "old" if kept else "new"
    if state == "new":
        check_complete(out, now)
    lines = stderr_lines(err)
    assert "Traceback" not in err and "Error" not in err, f"{what}: {err}"
    if rc == 130:
        assert lines and lines[-1] == INTERRUPTED, f"{what}: {err}"
        # more than the one line only when the signal came after the work was done and said so
        assert len(lines) == 1 or state == "new", f"{what}: {err}"
    else:
        assert rc == 0 and state == "new", f"{what}: rc {rc}, {state} outputs, {err}"
    return state


@pytest.mark.slow
@pytest.mark.parametrize("command", list(SETS))
def test_sigint_at_any_moment_leaves_one_line_and_the_old_or_the_new_set(command, inputs, tmp_path):
    argv = SETS[command]
    out, ref = tmp_path / "out", tmp_path / "ref"
    run_here(argv(inputs, out, new=False))  # the earlier outputs: only their files matter
    old = files_under(out)
    # a complete run of the new options: its duration spreads the signals over start-up, work and writing
    proc = start(argv(inputs, ref, new=True))
    ready = wait_for_handler(proc)
    _, err = proc.communicate(timeout=120)
    duration = time.monotonic() - ready
    assert proc.returncode == 0, err
    assert set(files_under(ref)) == set(old)
    states = []
    # 0.05 s: typer and the stage still being imported (test_ctrl_c_while_starting_up has the first ms);
    # then through the work, the writing, and about the end (some of these finish first: exit 0, new set)
    for delay in (0.05, *(f * duration for f in (0.35, 0.65, 0.9, 1.05))):
        _restore(out, old)
        rc, err = signal_after(start(argv(inputs, out, new=True)), delay)
        what = f"{command}, SIGINT {delay:.3f} s after the handler (a full run: {duration:.2f} s)"
        states.append((round(delay, 3), rc, _check_left(out, old, rc, err, what)))
    assert any(rc == 130 for _, rc, _ in states), states  # the early ones at least were interrupted


def test_ctrl_c_while_starting_up_is_one_line_and_exit_130(inputs, tmp_path):
    # the moments that used to print a KeyboardInterrupt traceback: typer and the stages being imported
    for sig in (signal.SIGINT, signal.SIGTERM):
        out = tmp_path / f"out-{sig}"
        rc, err = signal_after(start(_displace(inputs, out, new=True)), 0.001, sig)
        assert (rc, stderr_lines(err)) == (130, [INTERRUPTED]), err
        assert not out.exists() or files_under(out) == {}


def _other_commands(i: dict, out: Path) -> list[list]:
    return [
        ["demo", "--quick", "--level", "2", "-o", out / "demo"],
        ["lowpoly", i["spot"], "--faces", "1000", "-o", out / "lowpoly.obj"],
        ["unwrap", i["low"], "-o", out / "unwrap.obj"],
        ["envmap", i["scene"], "--position", "0,0,3", "--size", "16", "--format", "png", "-o", out / "cube"],
        [
            "compare",
            i["spot"],
            "--height",
            i["brick"],
            "--width",
            "24",
            "--height-px",
            "24",
            "--level",
            "1",
            "-o",
            out / "report",
        ],
    ]


@pytest.mark.slow
def test_sigint_in_every_other_command(inputs, tmp_path):
    for k, argv in enumerate(_other_commands(inputs, tmp_path / "ref")):
        command = argv[0]
        proc = start(argv)
        ready = wait_for_handler(proc)
        _, err = proc.communicate(timeout=120)
        duration = time.monotonic() - ready
        assert proc.returncode == 0, err
        full = files_under(tmp_path / "ref")
        shutil.rmtree(tmp_path / "ref")
        for delay in (0.6 * duration,):  # mid-run; the start-up is the same for every command
            out = tmp_path / f"out-{k}-{delay:.2f}"
            rc, err = signal_after(start(_other_commands(inputs, out)[k]), delay)
            what = f"{command}, SIGINT {delay:.2f} s after the handler (a full run: {duration:.2f} s)"
            assert rc in (0, 130), f"{what}: {err}"
            assert "Traceback" not in err, f"{what}: {err}"
            if rc == 130:
                assert stderr_lines(err)[-1] == INTERRUPTED, f"{what}: {err}"
            left = files_under(out) if out.exists() else {}
            if out.exists():
                assert temporaries_under(out) == [], what
            # whole files only: the demo's earlier stages may be done, each stage's set is whole or absent
            assert set(left) <= set(full), f"{what}: {sorted(set(left) - set(full))}"
            check_complete(out, left)
            if rc == 0:
                assert set(left) == set(full), what


@pytest.mark.slow
def test_a_killed_bake_leaves_a_temporary_that_the_next_run_removes(inputs, tmp_path):
    maps = tmp_path / "maps"
    maps.mkdir()
    notes = maps / ".notes.tmp.txt"  # a user's file that merely looks temporary
    notes.write_text("mine")
    argv = ["bake", "--high", inputs["spot"], "--low", inputs["low"], "--hit", "nearest", "-o", maps]
    left = []
    for _ in range(3):  # the temporaries live while the maps are written: kill then, or try again
        proc = start([*argv, "--size", "1024"])
        while proc.poll() is None and not left:
            left = [n for n in os.listdir(maps) if is_temporary(n)]
            time.sleep(0.0005)
        proc.kill()  # SIGKILL: nothing of the process runs any more, its temporaries stay
        proc.communicate(timeout=120)
        left = [n for n in os.listdir(maps) if is_temporary(n)]
        if left:
            break
    assert left, "the bake finished before a temporary could be caught three times"
    assert all(f".{proc.pid}-" in name for name in left), left
    done = run([*argv, "--size", "64"])
    assert done.returncode == 0, done.stderr
    names = sorted(os.listdir(maps))
    assert not [n for n in names if is_temporary(n)], names
    assert notes.read_text() == "mine"
    assert {"normal.png", "height.exr", "bump.png", "coverage.png", "bake.json"} <= set(names)
