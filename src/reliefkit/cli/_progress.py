"""A rich progress bar behind the library's ``progress(done, total, label)`` callback."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

console = Console(stderr=True)


@contextlib.contextmanager
def progress_bar(description: str) -> Iterator:
    """Yield a callback ``(done, total, label)`` that drives one rich bar.

    The bar appears at the first call, so input checks that fail before any work
    leave just their one error line on stderr.
    """
    state: dict = {}

    def callback(done: int, total: int, label: str = "") -> None:
        if "bar" not in state:
            bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TextColumn("{task.fields[label]}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=console,
                transient=False,
            )
            bar.start()
            state["bar"] = bar
            state["task"] = bar.add_task(description, total=1, label="")
        state["bar"].update(state["task"], completed=done, total=max(total, 1), label=label)

    try:
        yield callback
    finally:
        if "bar" in state:
            state["bar"].stop()
