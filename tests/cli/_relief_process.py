"""Real ``relief`` processes for the signal and disk-fault tests: start one, wait for its handler, read what it left."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from reliefkit._atomic import is_temporary

INTERRUPTED = "relief: interrupted; no partial output was left"
# a run ends well within this after its signal (it bounds a hang, it measures nothing)
STOP_BOUND_S = 120.0


def relief_argv(*args: str | os.PathLike) -> list[str]:
    """``relief ARGS`` as the user runs it: the console script beside this Python, else ``python -m reliefkit.cli``."""
    script = Path(sys.executable).with_name("relief")
    head = [str(script)] if script.is_file() else [sys.executable, "-m", "reliefkit.cli"]
    return head + [str(a) for a in args]


def start(args: list, **kw) -> subprocess.Popen:
    """Start ``relief ARGS`` with stdout and stderr captured as text."""
    return subprocess.Popen(relief_argv(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _catches(pid: int, sig: int) -> bool | None:
    """Whether process ``pid`` has a handler for ``sig`` (its /proc status), None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return None


def wait_for_handler(proc: subprocess.Popen, timeout: float = 60.0) -> float:
    """Wait until ``relief``'s own signal handler is installed; return the monotonic time it was seen.

    Python itself catches SIGINT from its first moments but never SIGTERM:
    SIGTERM caught means the entry module runs. What comes before it is the
    interpreter starting, which no code of ours can answer.
    """
    if not Path("/proc/self/status").is_file():
        pytest.skip("needs /proc/PID/status to see when relief's handler is installed (Linux)")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = _catches(proc.pid, signal.SIGTERM)
        if state or proc.poll() is not None:
            return time.monotonic()
        time.sleep(0.0005)
    raise AssertionError(f"relief never installed its handler within {timeout} s")


def signal_after(proc: subprocess.Popen, delay: float, sig: int = signal.SIGINT) -> tuple[int, str]:
    """Send ``sig`` ``delay`` seconds after the handler is in place; return (exit code, stderr)."""
    ready = wait_for_handler(proc)
    time.sleep(max(0.0, ready + delay - time.monotonic()))
    if proc.poll() is None:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=STOP_BOUND_S)
    return proc.returncode, err


def run(args: list, **kw) -> subprocess.CompletedProcess:
    """Run ``relief ARGS`` to its end."""
    return subprocess.run(relief_argv(*args), capture_output=True, text=True, timeout=STOP_BOUND_S, **kw)


def run_here(args: list) -> str:
    """Run ``relief ARGS`` in this process to its end and return what it printed to stderr; it must succeed.

    For the earlier outputs a test starts from: only their files matter, and a
    ``relief`` process costs a second or more of start-up (Python, numpy, Open3D)
    before its work. The runs a test is about are real processes.
    """
    from reliefkit.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # rich's console and the warnings look sys.stderr up as they print
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            assert not exc.code, f"relief {' '.join(map(str, args))}: exit {exc.code}: {err.getvalue()}"
    return err.getvalue()


def files_under(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (relative name -> contents)."""
    found = {}
    for root, _, names in os.walk(folder):
        for name in names:
            path = Path(root) / name
            found[str(path.relative_to(folder))] = path.read_bytes()
    return found


def temporaries_under(folder: Path) -> list[str]:
    """Names of files below ``folder`` that look like temporaries (ours, or anything with .tmp in it)."""
    return [name for _, _, names in os.walk(folder) for name in names if is_temporary(name) or ".tmp" in name]


def check_complete(folder: Path, names) -> None:
    """Each file ``names`` below ``folder`` reads back whole with the library (mesh, image, array, JSON)."""
    from reliefkit import load_mesh, load_texture

    for name in names:
        path = folder / name
        suffix = path.suffix.lower()
        if suffix == ".json":
            json.loads(path.read_text())
        elif suffix in (".ply", ".obj", ".glb"):
            assert load_mesh(path).n_faces > 0, name
        elif suffix == ".npy":
            np.load(path)
        elif suffix in (".png", ".exr"):
            assert load_texture(path).data.size > 0, name
        else:
            assert path.stat().st_size > 0, name


def stderr_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.strip()]
