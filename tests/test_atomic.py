"""Atomic outputs (reliefkit._atomic): whole files or nothing, even when interrupted."""

from __future__ import annotations

import os
import stat

import pytest

from reliefkit import _atomic
from reliefkit._atomic import atomic_path, atomic_write_text, is_temporary, temporaries_of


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
    with pytest.raises(OSError, match="produced no data"), atomic_path(tmp_path / "a.png"):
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
    taken = tmp_path / f".n.deadbeef{_atomic.TEMP_MARK}.txt"
    taken.write_text("another writer's")
    names = iter(["deadbeef", "cafef00d"])
    monkeypatch.setattr(_atomic.secrets, "token_hex", lambda n: next(names))
    with atomic_path(out) as tmp:
        assert tmp.name == f".n.cafef00d{_atomic.TEMP_MARK}.txt"
        tmp.write_text("mine")
    assert out.read_text() == "mine" and taken.read_text() == "another writer's"
