"""Atomic output files: write to a temporary name in the same folder, then rename.

A reader (or a re-run of a batch) therefore sees either the complete old file, the
complete new file, or nothing -- never a truncated one. `atomic_paths` does the same
for a set of files (a mesh and its preview, a bake's maps and bake.json): all are
renamed together once all are written, with SIGINT and SIGTERM held meanwhile, so
the set on disk is all old or all new. `atomic_path` is a set of one.

A failure to write becomes one line saying what to do: `InputError` (exit code 2)
when the output location is unusable (read-only, permission denied, a file where a
folder must be), `ProcessingError` (exit code 1) for a failure while writing (no
space left, the file-size limit, an I/O error), also when the writer is C code
that raises its own exception type (OpenEXR). Each new temporary first removes the
stale temporaries of its output: those whose writing process was killed.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from . import _interrupt
from .errors import InputError, ProcessingError, ReliefError

__all__ = [
    "atomic_path",
    "atomic_paths",
    "AtomicGroup",
    "held_signals",
    "write_error",
    "check_writable",
    "atomic_write_bytes",
    "atomic_write_text",
    "TEMP_MARK",
    "is_temporary",
    "temporaries_of",
    "stale_temporaries",
    "stale_temporaries_in",
    "remove_stale_temporaries",
]

# atomic_path names its temporary files ".<stem>.<pid>-<8 hex digits>.tmp<suffix>": the writer's process id
# tells a temporary that a killed process left (its pid is gone) from one being written now, and the exact
# pattern tells ours from a user's file that merely looks temporary (".notes.tmp.txt")
TEMP_MARK = ".tmp"
_TEMP_NAME = re.compile(r"\.(?P<stem>.*)\.(?P<pid>[0-9]{1,10})-[0-9a-f]{8}\.tmp(?P<suffix>.*)", re.DOTALL)


def _temporary_name(path: Path, suffix: str) -> Path:
    """A fresh temporary name beside ``path``: ``.<stem>.<pid>-<random>.tmp<suffix>``."""
    return path.parent / f".{path.stem}.{os.getpid()}-{secrets.token_hex(4)}{TEMP_MARK}{suffix}"


class AtomicGroup:
    """The temporaries of a set of outputs, renamed onto them together (made by `atomic_paths`).

    :meth:`path` reserves a temporary beside an output; when the ``with``
    block of `atomic_paths` ends without an error every temporary is renamed
    onto its output, SIGINT and SIGTERM held meanwhile, so a reader sees all
    the old files or all the new ones; on any exception every temporary is
    removed, with the folders the group made, and the outputs are untouched.
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []  # (temporary, output), in the order reserved
        self._folders: list[Path] = []  # folders made for the outputs, outermost first
        self._removals: list[Path] = []  # files the new set no longer has, deleted with the renames

    def path(self, out: str | os.PathLike, *, suffix: str | None = None) -> Path:
        """Reserve (create, empty) a temporary beside ``out`` and return its path.

        Parameters
        ----------
        out : path-like
            The output file. Missing folders on its way are created; the stale
            temporaries of it (`stale_temporaries`) are removed first.
        suffix : str, optional
            Suffix of the temporary (default: that of ``out``, so writers that
            pick a format by extension still work).

        Returns
        -------
        Path
            ``.<stem>.<pid>-<8 hex digits>.tmp<suffix>`` in ``out``'s folder,
            with the permissions a plain ``open()`` gives (0666 less the umask).

        Raises
        ------
        InputError
            The folder cannot take the file (read-only, permission denied, a
            file where a folder must be).
        ProcessingError
            No space left (or another failure of the file system).
        """
        out = Path(out)
        if any(o == out for _, o in self._pending):
            raise ValueError(f"{out} is reserved twice in one atomic group")
        self._make_folders(out)
        remove_stale_temporaries(out)
        suffix = out.suffix if suffix is None else suffix
        # held signals: the temporary is created and recorded as one step, so an interrupt
        # cannot leave a file that nothing removes
        with held_signals():
            for attempt in range(3):
                tmp = _temporary_name(out, suffix)
                try:
                    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
                except FileExistsError:  # another writer's name; draw again
                    continue
                except FileNotFoundError as exc:
                    # another writer's failed group removed the folder it had made, and that this one
                    # found there a moment ago: make it again
                    if attempt == 2:
                        raise write_error(out, exc) from None
                    self._make_folders(out)
                    continue
                except OSError as exc:
                    raise write_error(out, exc) from None
                self._pending.append((tmp, out))
                os.close(fd)
                return tmp
        raise ProcessingError(
            f"cannot write {_shown(out)}: no temporary name beside it could be created (check its folder, then re-run)"
        )

    def remove(self, path: str | os.PathLike) -> None:
        """Delete ``path`` (a file of the previous set that the new one does not have) with the renames.

        Nothing happens to it if the block fails: the old set stays whole.
        """
        self._removals.append(Path(path))

    def write_bytes(self, out: str | os.PathLike, data: bytes) -> Path:
        """Write ``data`` to a temporary of ``out`` (renamed with the group) and return ``out``."""
        tmp = self.path(out)
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        return Path(out)

    def write_text(self, out: str | os.PathLike, text: str) -> Path:
        """Write ``text`` (UTF-8) to a temporary of ``out`` (renamed with the group) and return ``out``."""
        return self.write_bytes(out, text.encode("utf-8"))

    def _make_folders(self, out: Path) -> None:
        missing = [p for p in (out.parent, *out.parent.parents) if not p.is_dir()][::-1]
        for folder in missing:
            try:
                folder.mkdir()
            except FileExistsError:
                if not folder.is_dir():
                    raise InputError(
                        f"cannot write {out}: {folder} is a file, not a folder (choose another output path)"
                    ) from None
            except OSError as exc:
                raise write_error(out, exc, folder=folder) from None
            else:
                self._folders.append(folder)

    def _commit(self) -> None:
        # a run asked to stop whose KeyboardInterrupt a library swallowed must not put its outputs in place
        _interrupt.stop_if_requested()
        for tmp, out in self._pending:
            if not tmp.exists() or tmp.stat().st_size == 0:
                raise ProcessingError(
                    f"writing {_shown(out)} produced no data (its writer failed without an "
                    "error): re-run, and report it if it happens again"
                )
        with held_signals():  # a rename set that an interrupt cut in two would mix old and new outputs
            while self._pending:
                tmp, out = self._pending[0]
                try:
                    os.replace(tmp, out)
                except OSError as exc:
                    raise write_error(out, exc) from None
                del self._pending[0]
            for path in self._removals:
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
        self._folders.clear()
        self._removals.clear()

    def _discard(self) -> None:
        with held_signals():  # a second Ctrl-C must not cut the clean-up short
            for tmp, _ in self._pending:
                with contextlib.suppress(OSError):
                    tmp.unlink()
            self._pending.clear()
            self._removals.clear()
            for folder in reversed(self._folders):
                with contextlib.suppress(OSError):  # not empty: something else is in it now
                    folder.rmdir()
            self._folders.clear()

    def _failure(self, exc: BaseException) -> BaseException:
        """``exc`` as the error to report: failures to write become a one-line ReliefError."""
        if isinstance(exc, ReliefError) or not isinstance(exc, Exception) or not self._pending:
            return exc
        ours = {tmp: out for tmp, out in self._pending} | {out: out for _, out in self._pending}
        if isinstance(exc, OSError):
            named = [Path(f) for f in (exc.filename, exc.filename2) if isinstance(f, (str, os.PathLike))]
            out = next((ours[p] for p in named if p in ours), None)
            if out is not None or (not named and exc.errno in _WRITE_ERRNOS):
                return write_error(out or self._pending[-1][1], exc)
            if named:
                return exc  # about another file (an input read inside the block), not ours
        # a writer in C raises its own exception type (OpenEXR's RuntimeError), numpy an OSError without
        # an errno ("65536 requested and 44000 written"): ask the file system why
        tmp, out = self._pending[-1]
        reason = _disk_reason(exc, tmp)
        return exc if reason is None else write_error(out, OSError(reason, os.strerror(reason)))


@contextlib.contextmanager
def atomic_paths() -> Iterator[AtomicGroup]:
    """Write a set of outputs all or none: yield an `AtomicGroup` to reserve temporaries in.

    Examples
    --------
    >>> with atomic_paths() as group:                      # doctest: +SKIP
    ...     save_mesh(mesh, group.path("out.ply"))
    ...     save_mesh(preview, group.path("out.preview.ply"))

    Both files are renamed into place once the block succeeded; if it raises (or
    is interrupted) neither is, and no temporary is left. The renames cannot
    fail for want of space (each temporary lies beside its output); should one
    fail all the same, those done stay done and the error says which output.

    Raises
    ------
    InputError
        Writing failed because the output location is unusable: read-only,
        permission denied, not a folder (exit code 2).
    ProcessingError
        Writing failed while working: no space left, the file-size limit
        (``ulimit -f``) reached, an I/O error (exit code 1). Errors that are not
        about writing these outputs pass through unchanged.
    """
    group = AtomicGroup()
    try:
        yield group
        group._commit()
    except BaseException as exc:
        error = group._failure(exc)  # before the clean-up: a full disk is full until the temporaries go
        group._discard()
        if error is exc:
            raise
        raise error from None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    A group of one (`atomic_paths`): on any exception the temporary is removed
    and ``path`` is untouched; a failure to write becomes an `InputError` or a
    `ProcessingError` as there.

    Parameters
    ----------
    path : path-like
        The final output file. Its folder is created if missing.
    suffix : str, optional
        Suffix of the temporary file (default: that of ``path``, so writers that
        pick a format by extension still work).

    Notes
    -----
    The temporary is created and recorded with SIGINT and SIGTERM held, so a
    Ctrl-C or SIGTERM landing in between (a batch interrupting its workers does
    exactly that) cannot leave a temporary that nothing deletes, as
    ``tempfile.mkstemp`` followed by ``try`` could.
    """
    with atomic_paths() as group:
        yield group.path(path, suffix=suffix)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_paths() as group:
        return group.write_bytes(path, data)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


# -- signals held around the renames ------------------------------------------------

_HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block runs, and deliver them when it ends.

    Each signal's own handler is put back and the signals that came meanwhile
    are raised again, so whatever would have happened (KeyboardInterrupt,
    ``relief``'s handler, a batch worker ignoring SIGINT, SIGTERM's default of
    ending the process) happens once the block is done. Only the main thread
    runs Python's signal handlers; in any other thread the block runs as is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    previous: dict[int, object] = {}
    try:
        for sig in _HELD_SIGNALS:
            handler = signal.getsignal(sig)
            if handler is not None:  # None: installed outside Python, which we could not put back
                previous[sig] = signal.signal(sig, lambda signum, frame: came.append(signum))
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(came):
            signal.raise_signal(sig)


# -- why a write failed --------------------------------------------------------------

# errors that only writing gives: reported as ours whichever file the OSError names (often none)
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO}
# the output location itself is unusable: fix the path, not the machine (InputError, exit 2)
_LOCATION_ERRNOS = {errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOTDIR, errno.EISDIR}


def write_error(out: str | os.PathLike, exc: OSError, *, folder: str | os.PathLike | None = None) -> ReliefError:
    """The one-line error for an OSError while writing ``out`` (creating ``folder`` for it, if given).

    Returns
    -------
    InputError
        The location is unusable: read-only file system, permission denied,
        a file where a folder must be, a folder where the file must be.
    ProcessingError
        A failure while writing: no space, disk quota, the file-size limit, an
        I/O error, or any other.
    """
    out = _shown(Path(out))
    where = Path(folder) if folder is not None else out.parent
    code = exc.errno
    reason = (exc.strerror or str(exc)).lower()
    if code == errno.EROFS:
        fix = f"{where} is on a read-only file system: choose another output folder"
    elif code in (errno.EACCES, errno.EPERM):
        fix = f"permission denied in {where}: choose a folder you can write, or change its permissions"
    elif code == errno.ENOTDIR:
        fix = "a file lies where a folder of its path must be: choose another output path"
    elif code == errno.EISDIR:
        fix = "it is a folder: give a file name"
    elif code == errno.ENOSPC:
        fix = f"no space left on the device of {where} (free some space or choose another output folder)"
    elif code == errno.EDQUOT:
        fix = f"disk quota exceeded in {where} (free some space or choose another output folder)"
    elif code == errno.EFBIG:
        limit = _size_limit()
        fix = (
            f"file too large: the file-size limit ({'ulimit -f, ' if limit else ''}"
            f"{_size(limit) if limit else 'of the file system'}) was reached (raise the limit, write a smaller "
            "output or choose another file system)"
        )
    else:
        fix = f"{reason} (check the output folder and its file system, then re-run)"
    message = f"cannot write {out}: {fix}"
    return InputError(message) if code in _LOCATION_ERRNOS else ProcessingError(message)


def check_writable(path: str | os.PathLike) -> None:
    """Raise now, before any work, if a file could not be written at ``path``.

    The nearest existing folder on its way must be a folder in which a file
    can be created: a probe file (removed at once) is the one test that holds
    for root too, for whom ``os.access`` says yes on a read-only mount.

    Raises
    ------
    InputError, ProcessingError
        As `write_error`: read-only, permission denied, a file in the way;
        no space for even an empty file.
    """
    path = Path(path)
    ancestor = path.absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"cannot write {path}: {ancestor} is a file, not a folder (choose another output path)")
    probe = _temporary_name(ancestor / ".probe", "")
    with held_signals():  # created and removed as one step
        try:
            os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except OSError as exc:
            raise write_error(path, exc, folder=ancestor) from None
        with contextlib.suppress(OSError):
            probe.unlink()


def _shown(path: Path) -> Path:
    """The output a path stands for: a temporary's own output (a writer nested in a group writes to one)."""
    while (match := _TEMP_NAME.fullmatch(path.name)) is not None:
        path = path.with_name(match["stem"] + match["suffix"])
    return path


def _size_limit() -> int | None:
    """This process's file-size limit (RLIMIT_FSIZE) in bytes, None if unlimited."""
    try:
        import resource
    except ImportError:  # not on this platform
        return None
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if soft == resource.RLIM_INFINITY else int(soft)


def _size(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} bytes"


def _disk_reason(exc: BaseException, tmp: Path) -> int | None:
    """The errno behind a writer's own exception type while writing ``tmp``, if the file system explains it.

    OpenEXR, for one, raises ``RuntimeError('... No space left on device.')``:
    its message, an empty file system, or a temporary grown to the file-size
    limit say which it was; None when nothing does (a bug, not the disk).
    """
    text = str(exc)
    for code in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        if os.strerror(code).lower() in text.lower():
            return code
    with contextlib.suppress(OSError):
        st = os.statvfs(tmp.parent)
        if st.f_bavail == 0 or (st.f_favail == 0 and st.f_files > 0):
            return errno.ENOSPC
    limit = _size_limit()
    with contextlib.suppress(OSError):
        if limit is not None and tmp.stat().st_size >= limit:
            return errno.EFBIG
    return None


def is_temporary(name: str) -> bool:
    """Whether file name ``name`` is that of an `atomic_path` temporary (``.<stem>.<pid>-<hex>.tmp<suffix>``)."""
    return _TEMP_NAME.fullmatch(name) is not None


def temporaries_of(path: str | os.PathLike) -> list[Path]:
    """The `atomic_path` temporaries of ``path`` beside it, whoever writes them.

    Only files named exactly as `atomic_path` names a temporary of ``path``
    (same stem, any process, any suffix), or a temporary of such a temporary:
    a user's ``.notes.tmp.txt`` is not one.
    """
    path = Path(path)
    try:
        children = list(path.parent.iterdir())
    except OSError:  # no folder yet, or unreadable: nothing of ours is there
        return []
    found = []
    for child in children:
        if path.stem in _stems(child.name) and child.is_file():
            found.append(child)
    return sorted(found)


def _stems(name: str) -> list[str]:
    """The stems of the outputs a temporary named ``name`` is for: its own, then those of the temporaries it is for.

    A writer given a temporary as its path (``save_texture(data, group.path(out))``)
    writes to a temporary of that temporary, ``..<stem>.<pid>-<hex>.tmp.<pid>-<hex>.tmp<suffix>``;
    that file belongs to ``out`` too. ``[]`` for a name that is no temporary.
    """
    stems = []
    while (match := _TEMP_NAME.fullmatch(name)) is not None:
        stems.append(match["stem"])
        name = match["stem"]
    return stems


def _alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine (one we may not signal counts)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return pid > 0
    return True


def stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """The temporaries of ``path`` (see `temporaries_of`) whose writing process no longer runs.

    A process killed outright (SIGKILL, power loss) cannot remove its temporary;
    the next writer of the same output removes it (`remove_stale_temporaries`).
    A temporary whose process still runs is somebody's write in progress and is
    left alone. Process ids are of this machine: a writer on another host
    sharing the folder would look dead.
    """
    return [p for p in temporaries_of(path) if not _alive(int(_TEMP_NAME.fullmatch(p.name)["pid"]))]


def stale_temporaries_in(folder: str | os.PathLike) -> list[Path]:
    """The stale `atomic_path` temporaries directly in ``folder``, of any output (see `stale_temporaries`)."""
    try:
        children = list(Path(folder).iterdir())
    except OSError:
        return []
    stale = []
    for child in children:
        match = _TEMP_NAME.fullmatch(child.name)
        if match is not None and not _alive(int(match["pid"])) and child.is_file():
            stale.append(child)
    return sorted(stale)


def remove_stale_temporaries(*paths: str | os.PathLike) -> list[Path]:
    """Delete the stale temporaries of every output in ``paths``; return what was deleted."""
    removed = []
    for path in paths:
        for tmp in stale_temporaries(path):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
                removed.append(tmp)
    return removed
