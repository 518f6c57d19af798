"""A small job type for the batch framework tests (registered only by the tests).

It reads a text file and writes it back transformed, atomically, like a stage.
It lives in its own module so that spawned pool processes can import it by name.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import Literal

from reliefkit._atomic import atomic_write_text
from reliefkit.errors import InputError


def toy_files(
    src: str | os.PathLike,
    out: str | os.PathLike,
    *,
    mode: Literal["copy", "upper"] = "copy",
    repeat: int = 1,
    scale: float = 1.0,
    tags: tuple[str, ...] = (),
    sleep: float = 0.0,
    fail: bool = False,
    crash_once: str | None = None,
    warn: str | None = None,
    progress=None,
) -> dict:
    """Write ``src``'s text (``mode``-transformed, ``repeat`` times) to ``out``.

    ``fail`` raises `InputError` (a bad-input failure); ``crash_once`` names a
    marker file: if it is missing, the process creates it and dies at once,
    as a worker killed by the OOM killer would. ``warn`` warns with that message.
    """
    if fail:
        raise InputError(f"toy job asked to fail on {src}")
    if crash_once is not None and not os.path.exists(crash_once):
        Path(crash_once).write_text("crashed\n")
        os._exit(3)
    time.sleep(sleep)
    if warn is not None:
        warnings.warn(warn, UserWarning, stacklevel=1)
    text = Path(src).read_text()
    text = text.upper() if mode == "upper" else text
    body = "".join([text] * repeat) + f"scale={scale} tags={','.join(tags)}\n"
    atomic_write_text(out, body)
    return {"outputs": [str(out)], "chars": len(body)}
