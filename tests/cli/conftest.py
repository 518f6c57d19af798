"""Running ``relief`` in-process, as the tests of every command do, and checking its one-line errors."""

from __future__ import annotations

import contextlib
import io

import pytest

from reliefkit.cli import main


def _exit_code(argv: list[str]) -> int:
    """``main(argv)``'s exit code: 0 when it returns, else the code it exits with."""
    try:
        main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture
def relief_exit():
    """``relief_exit(argv) -> int``: run ``relief ARGV`` and return its exit code."""
    return _exit_code


@pytest.fixture
def relief(capsys):
    """``relief(argv) -> (exit code, stderr)``: run ``relief ARGV`` and take what it printed to stderr."""

    def run(argv: list[str]) -> tuple[int, str]:
        code = _exit_code(argv)
        return code, capsys.readouterr().err

    return run


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> tuple:
    """One complete ``relief demo`` (Loop level 2, 64-texel maps, 32 px renders): ``(folder, exit code, stderr)``.

    Every stage runs, which takes seconds at any size; the tests that read its
    outputs share this one run (one per xdist worker) rather than each running it.
    """
    out = tmp_path_factory.mktemp("demo-run") / "demo"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # rich's console and the warnings write to sys.stderr when they print
        code = _exit_code(["demo", "-o", str(out), "--level", "2", "--size", "64", "--image", "32"])
    return out, code, err.getvalue()


def _one_error_line(err: str, pattern: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err  # no progress bar before the error either
    assert lines[0].startswith("relief: error:") and pattern in lines[0], err


@pytest.fixture
def one_error_line():
    """``one_error_line(err, pattern)``: assert that stderr ``err`` is one ``relief: error:`` line holding ``pattern``."""
    return _one_error_line
