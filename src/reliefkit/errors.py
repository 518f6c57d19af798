"""Exceptions raised by reliefkit.

Every message says what is wrong and how to fix it, in one line, so that the
command-line interface can print it as it is (see docs/conventions.md, "Errors").
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["ReliefError", "InputError", "ProcessingError", "check_choice"]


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


def check_choice(name: str, value: object, allowed: Sequence[str]) -> None:
    """Raise :class:`InputError` unless ``value`` is one of ``allowed``.

    The message, ``unknown NAME VALUE: use one of A, B, C``, is the one every
    option with a fixed set of values uses.
    """
    if value not in allowed:
        raise InputError(f"unknown {name} {value!r}: use one of {', '.join(allowed)}")
