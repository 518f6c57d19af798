"""Progress reporting without printing.

Library functions take ``progress: ProgressCallback | None`` and call it as
``progress(done, total, label)``; the CLI turns that into a rich progress bar.
The library never imports rich.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["ProgressCallback", "report"]

ProgressCallback = Callable[[int, int, str], None]


def report(progress: ProgressCallback | None, done: int, total: int, label: str = "") -> None:
    """Call ``progress`` if one was given."""
    if progress is not None:
        progress(int(done), int(total), label)
