"""A rich progress bar behind the library's ``progress(done, total, label)`` callback."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from .._interrupt import stop_if_requested

# soft_wrap: lines are not broken at 80 columns in a pipe or log, so a printed path stays one word to copy
console = Console(stderr=True, soft_wrap=True)


@contextlib.contextmanager
def progress_bar(description: str) -> Iterator:
    """Yield a callback ``(done, total, label)`` that drives one rich bar.

    Each call first raises KeyboardInterrupt if this ``relief`` process was
    asked to stop (``reliefkit._interrupt``) and the interrupt got lost.

    The bar is drawn only on a terminal: rich cannot redraw a line in a pipe or
    a log file, where it would print the bar's last state as a stray line (one
    before every error of a stage that reports progress before it fails). On a
    terminal it appears at the first call, and a block that raises removes it,
    so an error is the one line left on stderr.
    """
    state: dict = {}

    def callback(done: int, total: int, label: str = "") -> None:
        # a Ctrl-C that a library swallowed (trimesh catches BaseException around its imports) stops the
        # work here, at its next progress report, instead of letting it run to the end
        stop_if_requested()
        if not console.is_terminal:
            return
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
    except BaseException:
        if "bar" in state:  # erase it: the error line says what happened
            state["bar"].live.transient = True
        raise
    finally:
        if "bar" in state:
            state["bar"].stop()
