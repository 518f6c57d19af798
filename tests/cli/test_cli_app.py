"""The entry point: click usage errors as one line, --help untouched and quick, no progress bar off a terminal."""

from __future__ import annotations

import errno
import subprocess
import sys

import pytest
import typer

from reliefkit.cli._progress import progress_bar


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (
            ["bake", "--high", "nonexist.ply", "--low", "{spot}", "-o", "x"],
            "'--high': file 'nonexist.ply' does not exist",
        ),
        (["demo", "--size", "abc"], "Invalid value for '--size'"),
        (["displace", "{spot}", "--level", "1.5", "-o", "x.ply"], "'--level'"),
        (["bake", "--high", "{spot}", "--low", "{spot}"], "Missing option '-o'"),
        (["batch", "missing.toml"], "'missing.toml' does not exist"),
        (["nosuchcommand"], "No such command 'nosuchcommand'"),
    ],
)
def test_usage_errors_are_one_line_naming_the_help(
    tmp_path, monkeypatch, spot_path, relief, one_error_line, argv, fragment
):
    monkeypatch.chdir(tmp_path)
    code, err = relief([a.replace("{spot}", str(spot_path)) for a in argv])
    assert code == 2
    one_error_line(err, fragment)
    command = argv[0] if argv[0] != "nosuchcommand" else ""
    assert err.rstrip().endswith(f"(see {' '.join(['relief', command]).strip()} --help)"), err
    assert list(tmp_path.iterdir()) == []


def test_help_still_prints_the_usage(capsys, relief_exit):
    assert relief_exit(["bake", "--help"]) == 0
    assert "--high" in capsys.readouterr().out


def test_progress_bar_prints_nothing_off_a_terminal(capsys):
    # pytest's captured stderr is not a terminal, as a pipe or a log file is not
    with pytest.raises(RuntimeError):
        with progress_bar("work") as callback:
            callback(1, 4, "first")
            raise RuntimeError("the stage failed")
    assert capsys.readouterr().err == ""


# what `relief --help` and `relief CMD --help` must not import: the stages' dependencies (seconds of start-up)
_HEAVY = ("scipy", "numba", "open3d", "trimesh", "matplotlib", "dask", "skimage", "imagecodecs", "OpenEXR")


@pytest.mark.parametrize(
    "command", ["", "displace", "demo", "bake", "unwrap", "lowpoly", "render", "envmap", "compare", "batch"]
)
def test_help_imports_no_stage(command):
    # a fresh interpreter: this one has imported everything already
    code = (
        "import contextlib, io, sys\n"
        "from reliefkit.cli._entry import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
        f"    assert main({[*command.split(), '--help']!r}) == 0\n"
        "assert 'Usage' in out.getvalue()\n"
        f"print(sorted(m for m in {_HEAVY!r} if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", f"relief {command} --help imported {done.stdout.strip()}"
    if command == "":
        assert "numpy" not in done.stdout


def test_help_lists_the_commands_as_their_own_help_does(capsys):
    from reliefkit.cli import _app

    def listing(group) -> str:
        with group.make_context("relief", [], resilient_parsing=True) as ctx:
            return ctx.get_help() + capsys.readouterr().out  # typer's rich help prints rather than returns

    group = typer.main.get_command(_app.app)
    text = listing(group)  # from the docstrings in the sources: no command module imported
    for module in sorted(set(_app._COMMANDS.values())):  # every command imported: the listing is the same
        group.commands.update(_app._load(module))
    assert listing(group) == text
    for name in _app._COMMANDS:
        assert f" {name} " in text


def test_an_oserror_no_stage_caught_is_one_line(monkeypatch, tmp_path, relief):
    from reliefkit.cli import _demo

    def fail(*args, **kwargs):
        raise OSError(errno.EIO, "Input/output error", str(tmp_path / "x"))

    monkeypatch.setattr(_demo, "_check_options", fail)
    code, err = relief(["demo", "-o", str(tmp_path / "d")])
    assert code == 1
    assert err.splitlines() == [
        f"relief: error: {tmp_path / 'x'}: input/output error (check this path and its file system, then re-run)"
    ]


def test_a_mistyped_command_gets_the_close_names(relief, one_error_line):
    code, err = relief(["bak"])
    assert code == 2
    one_error_line(err, "No such command 'bak'. Did you mean 'bake'?")
