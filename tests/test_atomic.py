"""Atomic outputs (reliefkit._atomic): whole files or nothing, even when interrupted."""

from __future__ import annotations

import errno
import os
import signal
import stat
import subprocess
import sys

import pytest

from reliefkit import InputError, ProcessingError, _atomic, _interrupt
from reliefkit._atomic import (
    atomic_path,
    atomic_paths,
    atomic_write_text,
    check_writable,
    held_signals,
    is_temporary,
    remove_stale_temporaries,
    stale_temporaries,
    temporaries_of,
)


def _names(folder) -> list[str]:
    return sorted(os.listdir(folder))


def test_atomic_write_replaces_whole_file_with_plain_open_permissions(tmp_path):
    out = tmp_path / "sub" / "map.txt"
    atomic_write_text(out, "old")
    atomic_write_text(out, "new")
    assert out.read_text() == "new"
    assert _names(out.parent) == ["map.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask


def test_atomic_path_failure_keeps_old_file_and_leaves_no_temporary(tmp_path):
    out = tmp_path / "height.exr"
    out.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(out) as tmp:
        assert is_temporary(tmp.name) and tmp.suffix == ".exr" and tmp.parent == tmp_path
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert out.read_text() == "old"
    assert temporaries_of(out) == []


def test_atomic_path_empty_write_is_an_error(tmp_path):
    with pytest.raises(ProcessingError, match="produced no data"), atomic_path(tmp_path / "a.png"):
        pass
    assert _names(tmp_path) == []


def test_atomic_path_interrupt_while_creating_the_temporary_leaves_nothing(tmp_path, monkeypatch):
    # a batch SIGINTs its busy workers: the KeyboardInterrupt can land right after the
    # temporary file exists; with mkstemp-then-try that file was left behind
    close = os.close
    calls = []

    def close_then_interrupt(fd):
        close(fd)
        if not calls:
            calls.append(fd)
            raise KeyboardInterrupt

    monkeypatch.setattr(_atomic.os, "close", close_then_interrupt)
    with pytest.raises(KeyboardInterrupt), atomic_path(tmp_path / "out.txt"):
        pytest.fail("the body must not run")
    assert calls and _names(tmp_path) == []


def test_atomic_path_draws_a_new_name_when_one_exists(tmp_path, monkeypatch):
    out = tmp_path / "n.txt"
    pid = os.getpid()
    taken = tmp_path / f".n.{pid}-deadbeef{_atomic.TEMP_MARK}.txt"
    taken.write_text("another writer's")
    names = iter(["deadbeef", "cafef00d"])
    monkeypatch.setattr(_atomic.secrets, "token_hex", lambda n: next(names))
    with atomic_path(out) as tmp:
        assert tmp.name == f".n.{pid}-cafef00d{_atomic.TEMP_MARK}.txt"
        tmp.write_text("mine")
    assert out.read_text() == "mine" and taken.read_text() == "another writer's"


def test_is_temporary_knows_only_our_pattern():
    assert is_temporary(".normal.123-0a1b2c3d.tmp.png")
    assert is_temporary(".out.preview.9-ffffffff.tmp.obj")
    # a user's files that merely look temporary
    for name in (".notes.tmp.txt", ".normal.x1y2.tmp.png", "normal.123-0a1b2c3d.tmp.png", ".a.123-0A1B2C3D.tmp"):
        assert not is_temporary(name), name


def test_stale_temporaries_are_those_of_dead_writers_only(tmp_path):
    out = tmp_path / "normal.png"
    # a process that has exited: its pid is free (the kernel may reuse it, not within this test)
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    dead = tmp_path / f".normal.{child.pid}-0a1b2c3d.tmp.png"
    mine = tmp_path / f".normal.{os.getpid()}-0a1b2c3d.tmp.png"
    other_stem = tmp_path / f".height.{child.pid}-0a1b2c3d.tmp.png"
    users = tmp_path / ".normal.tmp.notes.txt"
    for p in (dead, mine, other_stem, users):
        p.write_text("x")
    assert temporaries_of(out) == sorted([dead, mine])
    assert stale_temporaries(out) == [dead]
    assert remove_stale_temporaries(out) == [dead]
    assert not dead.exists() and mine.exists() and other_stem.exists() and users.exists()


def _dead_pid() -> int:
    """The id of a process that has exited (the kernel may reuse it, not within a test)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_atomic_paths_renames_the_whole_set_or_nothing(tmp_path):
    mesh, preview = tmp_path / "m.ply", tmp_path / "m.preview.ply"
    with atomic_paths() as group:
        group.write_text(mesh, "old mesh")
        group.write_text(preview, "old preview")
    with pytest.raises(RuntimeError), atomic_paths() as group:
        group.write_text(mesh, "new mesh")
        assert mesh.read_text() == "old mesh"  # nothing is renamed before the block ends
        raise RuntimeError("decimation failed")
    assert (mesh.read_text(), preview.read_text()) == ("old mesh", "old preview")
    assert _names(tmp_path) == ["m.ply", "m.preview.ply"]
    with atomic_paths() as group:
        group.write_text(mesh, "new mesh")
        group.write_text(preview, "new preview")
    assert (mesh.read_text(), preview.read_text()) == ("new mesh", "new preview")


def test_atomic_paths_failure_removes_the_folders_it_made_and_nothing_else(tmp_path):
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError), atomic_paths() as group:
        group.write_text(tmp_path / "kept" / "a.txt", "a")
        group.write_text(tmp_path / "new" / "deeper" / "b.txt", "b")
        raise RuntimeError("stop")
    assert _names(tmp_path) == ["kept"] and _names(tmp_path / "kept") == []


def test_atomic_paths_removes_what_the_new_set_drops_only_when_it_is_renamed(tmp_path):
    old = tmp_path / "p05_bump.png"
    old.write_text("a sweep point the new report does not have")
    with pytest.raises(RuntimeError), atomic_paths() as group:
        group.remove(old)
        group.write_text(tmp_path / "report.html", "new")
        raise RuntimeError("stop")
    assert old.exists()
    with atomic_paths() as group:
        group.remove(old)
        group.write_text(tmp_path / "report.html", "new")
    assert _names(tmp_path) == ["report.html"]


def test_a_writer_given_a_temporary_writes_a_temporary_of_the_same_output(tmp_path):
    # save_texture(data, group.path(out)) writes through its own atomic_path: that file is out's too
    out = tmp_path / "normal.png"
    pid = _dead_pid()
    nested = tmp_path / f"..normal.{pid}-0a1b2c3d.tmp.{pid}-11223344.tmp.png"
    nested.write_text("x")
    assert temporaries_of(out) == [nested] and stale_temporaries(out) == [nested]
    with atomic_paths() as group:
        tmp = group.path(out)
        with atomic_path(tmp) as inner:
            assert temporaries_of(out) == sorted([tmp, inner])
            inner.write_text("map")
    assert _names(tmp_path) == ["normal.png"] and out.read_text() == "map"


def test_writing_an_output_removes_its_stale_temporaries_only(tmp_path):
    out = tmp_path / "normal.png"
    dead = tmp_path / f".normal.{_dead_pid()}-0a1b2c3d.tmp.png"
    alive = tmp_path / f".normal.{os.getpid()}-0a1b2c3d.tmp.png"  # a write of this process in progress
    other = tmp_path / f".height.{_dead_pid()}-0a1b2c3d.tmp.exr"  # another output's: its writer removes it
    users = tmp_path / ".notes.tmp.txt"
    for p in (dead, alive, other, users):
        p.write_text("x")
    atomic_write_text(out, "map")
    assert not dead.exists() and alive.exists() and other.exists() and users.exists()


def test_held_signals_deliver_the_signal_once_the_block_is_done():
    handler = signal.getsignal(signal.SIGINT)
    done = []
    with pytest.raises(KeyboardInterrupt):
        with held_signals():
            signal.raise_signal(signal.SIGINT)
            done.append("the renames")  # not cut short
    assert done == ["the renames"] and signal.getsignal(signal.SIGINT) is handler


def test_a_noted_interrupt_stops_the_renames(tmp_path):
    # a KeyboardInterrupt that a library swallowed: the set must not be put in place
    out = tmp_path / "m.ply"
    out.write_text("old")
    _interrupt.forget()
    _interrupt.note_signal(signal.SIGINT)
    try:
        with pytest.raises(KeyboardInterrupt), atomic_paths() as group:
            group.write_text(out, "new")
    finally:
        _interrupt.forget()
    assert out.read_text() == "old" and _names(tmp_path) == ["m.ply"]


@pytest.mark.parametrize(
    ("code", "kind", "fragment"),
    [
        (errno.EROFS, InputError, "is on a read-only file system: choose another output folder"),
        (errno.EACCES, InputError, "permission denied in"),
        (errno.ENOSPC, ProcessingError, "no space left on the device of"),
        (errno.EFBIG, ProcessingError, "file too large"),
        (errno.EIO, ProcessingError, "input/output error"),
    ],
)
def test_oserrors_while_writing_become_one_line_saying_what_to_do(tmp_path, code, kind, fragment):
    out = tmp_path / "maps" / "normal.png"

    with pytest.raises(kind) as caught, atomic_paths() as group:
        tmp = group.path(out)
        if kind is InputError:  # as open() fails: naming the file
            raise OSError(code, os.strerror(code), str(tmp))
        raise OSError(code, os.strerror(code))  # as write() fails: no file name
    assert str(caught.value).startswith(f"cannot write {out}: ") and fragment in str(caught.value)
    assert caught.value.exit_code == (2 if kind is InputError else 1)
    assert not tmp.exists() and not out.parent.exists()


def test_a_c_writers_own_error_is_explained_by_the_file_system(tmp_path):
    out = tmp_path / "height.exr"
    with pytest.raises(ProcessingError, match="no space left"), atomic_paths() as group:
        tmp = group.path(out)
        raise RuntimeError(f'Failed to write pixel data to image file "{tmp}". No space left on device.')
    with pytest.raises(RuntimeError, match="a bug"), atomic_paths() as group:
        group.path(out)
        raise RuntimeError("a bug, not the disk")
    assert _names(tmp_path) == []


def test_an_oserror_about_another_file_passes_through(tmp_path):
    with pytest.raises(FileNotFoundError), atomic_paths() as group:
        group.path(tmp_path / "out.png")
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(tmp_path / "input.png"))
    assert _names(tmp_path) == []


def test_check_writable_refuses_a_file_in_the_way(tmp_path):
    (tmp_path / "f").write_text("a file")
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_writable(tmp_path / "f" / "sub" / "out.png")
    check_writable(tmp_path / "new" / "out.png")  # a folder to be made under a writable one is fine
    assert _names(tmp_path) == ["f"]
