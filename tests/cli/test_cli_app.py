"""The entry point: click usage errors as one line, --help untouched, no progress bar off a terminal."""

from __future__ import annotations

import pytest

from reliefkit.cli._progress import progress_bar


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["bake", "--high", "nonexist.ply", "--low", "{spot}", "-o", "x"], "'--high': file 'nonexist.ply' does not exist"),
        (["demo", "--size", "abc"], "Invalid value for '--size'"),
        (["displace", "{spot}", "--level", "1.5", "-o", "x.ply"], "'--level'"),
        (["bake", "--high", "{spot}", "--low", "{spot}"], "Missing option '-o'"),
        (["batch", "missing.toml"], "'missing.toml' does not exist"),
        (["nosuchcommand"], "No such command 'nosuchcommand'"),
    ],
)
def test_usage_errors_are_one_line_naming_the_help(tmp_path, monkeypatch, spot_path, relief, one_error_line, argv, fragment):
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
