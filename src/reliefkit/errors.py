"""Exceptions raised by reliefkit.

Every message says what is wrong and how to fix it, in one line, so that the
command-line interface can print it as it is (see CONVENTIONS.md, "Errors").
"""

from __future__ import annotations

__all__ = ["ReliefError", "InputError", "ProcessingError"]


class ReliefError(Exception):
    """Base class of every error reliefkit raises on purpose.

    ``exit_code`` is what the CLI exits with: 2 for bad input, 1 for a failure
    while working.
    """

    exit_code = 1


class InputError(ReliefError, ValueError):
    """The input (file, mesh, image, option) is unusable as given."""

    exit_code = 2


class ProcessingError(ReliefError, RuntimeError):
    """The input was fine but the work failed (e.g. rays never hit)."""

    exit_code = 1
