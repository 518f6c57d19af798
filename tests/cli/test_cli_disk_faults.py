"""Real disk faults under real ``relief`` processes: a read-only folder, a full disk, the file-size limit.

Each gives one line on stderr (``relief: error: cannot write OUT: ...`` saying what
to do), the documented exit code (2: the output location is unusable; 1: writing
failed while working) and leaves the folder as it was: no temporary, no half file,
the earlier run's complete outputs untouched.

The read-only folder and the small disk are a read-only bind mount and a tmpfs in a
mount namespace of the test's own (``unshare -rm``, which needs no privileges, or
``unshare -m`` as root), so nothing outside the test changes. The size limit is
RLIMIT_FSIZE (``ulimit -f``) set in the child: Python ignores SIGXFSZ, so writes fail
with EFBIG, and OpenEXR then raises its own RuntimeError. The earlier outputs are made
in the test's own process (only its files matter, and a process start is seconds); the
run under the fault is a real ``relief`` process.
"""

from __future__ import annotations

import functools
import json
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _relief_process import files_under, relief_argv, run_here, stderr_lines, temporaries_under

# run inside the namespace: mount (the earlier outputs moved in), remount, run relief, list what is left
_INNER = r"""
import hashlib, json, os, subprocess, sys
spec = json.load(open(sys.argv[1]))
for cmd in spec["setup"]:
    subprocess.run(cmd, check=True, capture_output=True)
listing = lambda: {os.path.relpath(os.path.join(r, n), spec["folder"]):
                   hashlib.sha256(open(os.path.join(r, n), "rb").read()).hexdigest()
                   for r, _, names in os.walk(spec["folder"]) for n in names}
old = listing()
for cmd in spec["then"]:
    subprocess.run(cmd, check=True, capture_output=True)
run = subprocess.run(spec["argv"], capture_output=True, text=True)
json.dump({"rc": run.returncode, "stderr": run.stderr, "old": old, "left": listing()}, open(spec["result"], "w"))
"""


@functools.cache
def _unshare() -> list[str] | None:
    """The ``unshare`` command that gives this test a mount namespace of its own, or None."""
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return None
    for cmd in (["unshare", "-rm"], ["unshare", "-m"]):
        try:
            probe = subprocess.run(
                [*cmd, "mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", "/mnt"], capture_output=True, timeout=30
            )
        except (OSError, subprocess.SubprocessError):
            continue
        if probe.returncode == 0:
            return cmd
    return None


def _earlier_run(argv: list[str]) -> None:
    """Make the earlier outputs of ``argv`` (a ``relief_argv``) in this process (``_relief_process.run_here``)."""
    run_here(argv[len(relief_argv()) :])


def _in_namespace(tmp_path: Path, *, setup, then, argv, folder) -> dict:
    cmd = _unshare()
    if cmd is None:
        pytest.skip(
            "needs a private mount namespace for a tmpfs or a read-only bind mount: neither "
            "'unshare -rm' nor (as root) 'unshare -m' works here"
        )
    spec = tmp_path / "spec.json"
    result = tmp_path / "result.json"
    spec.write_text(
        json.dumps(
            {
                "setup": setup,
                "then": then,
                "argv": argv,
                "folder": str(folder),
                "result": str(result),
            },
            default=str,
        )
    )
    subprocess.run([*cmd, sys.executable, "-c", _INNER, str(spec)], check=True, timeout=600)
    return json.loads(result.read_text())


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, spot_path) -> dict[str, Path]:
    import skimage.data

    from reliefkit import load_mesh, save_mesh
    from reliefkit.mesh import lowpoly
    from reliefkit.textures import save_texture

    folder = tmp_path_factory.mktemp("disk-inputs")
    return {
        "spot": spot_path,
        "brick": save_texture(skimage.data.brick().astype(np.float32) / 255.0, folder / "brick.png"),
        "low": save_mesh(lowpoly(load_mesh(spot_path), faces=1500), folder / "low.obj"),
    }


def _displace(i, out: Path, big: bool) -> list[str]:
    return relief_argv(
        "displace",
        i["spot"],
        "--height",
        i["brick"],
        "--level",
        "2" if big else "1",
        "--preview",
        "300",
        "-o",
        out / "m.ply",
    )


def _bake(i, out: Path, big: bool, maps: str = "normal,height,bump") -> list[str]:
    return relief_argv(
        "bake",
        "--high",
        i["spot"],
        "--low",
        i["low"],
        "--size",
        "1024" if big else "64",
        "--hit",
        "nearest",
        "--maps",
        maps,
        "-o",
        out / "maps",
    )


def _render(i, out: Path, big: bool) -> list[str]:
    return relief_argv(
        "render", i["spot"], "--up", "y", "--width", "256" if big else "32", "--aov", out / "aov", "-o", out / "img.exr"
    )


COMMANDS = {"displace": _displace, "bake": _bake, "render": _render}


def _one_error(stderr: str, *fragments: str) -> str:
    lines = stderr_lines(stderr)
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith("relief: error: cannot write "), stderr
    for fragment in fragments:
        assert fragment in lines[0], stderr
    return lines[0]


@pytest.mark.parametrize("command", list(COMMANDS))
def test_read_only_output_folder_is_refused_with_exit_2_before_any_work(command, inputs, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    argv = COMMANDS[command]
    _earlier_run(argv(inputs, out, big=False))
    got = _in_namespace(
        tmp_path,
        setup=[],
        then=[["mount", "--bind", out, out], ["mount", "-o", "remount,bind,ro", out]],
        argv=argv(inputs, out, big=True),
        folder=out,
    )
    assert got["rc"] == 2, got["stderr"]
    line = _one_error(got["stderr"])
    assert "read-only file system" in line.lower() and "choose another output folder" in line
    assert got["left"] == got["old"] and got["old"]


@pytest.mark.slow
@pytest.mark.parametrize("command", list(COMMANDS))
def test_full_disk_is_one_line_exit_1_and_leaves_the_earlier_outputs(command, inputs, tmp_path):
    out = tmp_path / "disk"
    out.mkdir()
    # room for the small earlier run, not for the new one (a 5 MB mesh, 1024^2 maps, 256^2 buffers)
    size = {"displace": "3m", "bake": "2m", "render": "1m"}[command]
    argv = COMMANDS[command]
    _earlier_run(argv(inputs, out, big=False))
    # the earlier outputs move onto the small disk, at the same path, so they are what a run there left
    kept = tmp_path / "kept"
    got = _in_namespace(
        tmp_path,
        setup=[
            ["cp", "-a", out, kept],
            ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", out],
            ["cp", "-a", f"{kept}/.", out],
        ],
        then=[],
        argv=argv(inputs, out, big=True),
        folder=out,
    )
    assert got["rc"] == 1, got["stderr"]
    _one_error(got["stderr"], "no space left", "free some space or choose another output folder")
    assert got["left"] == got["old"] and got["old"]  # every earlier output whole, nothing added


def _limited(limit: int):
    def preexec() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


@pytest.mark.slow
@pytest.mark.parametrize("command", list(COMMANDS))
def test_file_size_limit_is_one_line_exit_1_and_leaves_the_earlier_outputs(command, inputs, tmp_path):
    out = tmp_path / "out"
    # displace's PLY is written by Python (EFBIG); bake's height.exr and render's img.exr, the first files
    # of their sets, by OpenEXR (C++), whose error is its own RuntimeError
    argv = functools.partial(_bake, maps="height") if command == "bake" else COMMANDS[command]
    _earlier_run(argv(inputs, out, big=False))
    old = files_under(out)
    limit = {"displace": 2_000_000, "bake": 100_000, "render": 100_000}[command]
    assert max(len(data) for data in old.values()) < limit  # the earlier outputs fit; the new ones do not
    got = subprocess.run(
        argv(inputs, out, big=True), capture_output=True, text=True, timeout=300, preexec_fn=_limited(limit)
    )
    assert got.returncode == 1, got.stderr
    _one_error(got.stderr, "file too large", "ulimit -f")
    assert temporaries_under(out) == []
    assert files_under(out) == old
