"""One batch at a time per output folder: an advisory lock on ``.relief-batch.lock``.

Two ``relief batch`` runs on one folder would each redo every unfinished job and
race on the manifest. The lock is `fcntl.flock` on a file in the output folder:
the kernel releases it when its process ends however it ends, so a killed batch
never leaves the folder locked. The file holds who took it (pid, host, start
time) so that the refusal can say so; it is removed when the batch ends.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
from collections.abc import Iterator
from datetime import datetime, timezone
from pathlib import Path

from ..errors import ProcessingError
from ._ownership import LOCK_NAME

__all__ = ["batch_lock", "FolderBusy"]


class FolderBusy(ProcessingError):
    """Another batch holds the output folder's lock."""


@contextlib.contextmanager
def batch_lock(folder: str | os.PathLike) -> Iterator[None]:
    """Hold the lock of batch output folder ``folder`` (created if missing) for the block.

    Raises
    ------
    FolderBusy
        Another process holds it; the message names it.
    """
    path = Path(folder) / LOCK_NAME
    Path(folder).mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(path)
            os.close(fd)
            raise FolderBusy(
                f"the output folder {folder} is in use by another relief batch ({holder}); wait for it "
                "to finish or choose another folder (-o)"
            ) from None
        # the holder before us may have removed the file between our open and our lock: then
        # our lock is on a file nobody else sees, and a third batch could lock a new one
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "command": sys.argv,
        }
        os.ftruncate(fd, 0)
        os.write(fd, (json.dumps(info) + "\n").encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # while still holding it: nobody can be inside between unlink and unlock
        os.close(fd)


def _holder(path: Path) -> str:
    """Who holds the lock, as its file says: ``pid 123 on host, started 2026-..., relief batch jobs.toml``."""
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        command = " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(info.get("command", [])))
        return f"pid {info['pid']} on {info['host']}, started {info['started']}" + (f": {command}" if command else "")
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that is still starting"
