"""Whether this process was asked to stop (SIGINT or SIGTERM): the one piece of state signal handling needs.

``relief``'s handler (``reliefkit.cli._entry``) notes each signal here before
raising KeyboardInterrupt. The KeyboardInterrupt can be lost on its way: a
library that catches BaseException (trimesh does, around its optional imports)
swallows it and the work goes on. :func:`stop_if_requested` raises it again at
the next place that checks -- every progress report of the CLI and the moment an
atomic set of outputs would be renamed into place -- so such a run still stops
and writes nothing. A command that answers interrupts itself (``relief batch``)
turns the checks off (:func:`answered_by_command`). In a process whose handler does
not note signals (the library used on its own, a batch worker) nothing is ever
noted and the checks do nothing. Standard library only: the entry imports this
before anything else.
"""

from __future__ import annotations

import threading

__all__ = ["note_signal", "requested", "stop_if_requested", "answered_by_command", "raises_again", "forget"]


class _State:
    """The signals noted, and whether :func:`stop_if_requested` raises them again."""

    def __init__(self) -> None:
        self.noted: list[int] = []  # in order; a list, so that a handler appends without a lock
        self.raise_again = True


_state = _State()


def note_signal(signum: int) -> None:
    """Record that ``signum`` asked this process to stop (called by a signal handler)."""
    _state.noted.append(signum)


def requested() -> int | None:
    """The first signal that asked this process to stop, or None."""
    return _state.noted[0] if _state.noted else None


def stop_if_requested() -> None:
    """Raise KeyboardInterrupt if a stop was requested (in the main thread only, where signals are handled).

    Raises
    ------
    KeyboardInterrupt
    """
    if _state.noted and _state.raise_again and threading.current_thread() is threading.main_thread():
        raise KeyboardInterrupt


def answered_by_command() -> None:
    """The running command answers interrupts itself: :func:`stop_if_requested` no longer raises.

    ``relief batch`` catches the KeyboardInterrupt, then records what finished
    (its manifest and batch.json, written atomically); raising again there
    would lose that record.
    """
    _state.raise_again = False


def raises_again() -> bool:
    """Whether :func:`stop_if_requested` raises (False once a command said it answers interrupts itself)."""
    return _state.raise_again


def forget() -> None:
    """Clear what was noted (a new run in the same process starts afresh)."""
    _state.noted.clear()
    _state.raise_again = True
