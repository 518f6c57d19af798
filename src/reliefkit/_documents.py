"""Checks on documents users give us (scene files, job files) that hold for any TOML or JSON.

A file built to be deep (100,000 nested lists) makes Python's parsers, and any
later step that recurses over the result, fail with RecursionError; it gets one
line instead.
"""

from __future__ import annotations

from collections.abc import Mapping

from .errors import InputError

__all__ = ["MAX_NESTING", "check_nesting", "nested_too_deeply"]

#: Deepest nesting of tables and lists a scene or job file may have (the deepest scene, a material layer's
#: colour or transform, needs 7).
MAX_NESTING = 32


def check_nesting(value, what: str, *, limit: int = MAX_NESTING) -> None:
    """Refuse a document (a parsed TOML or JSON file) nested more than ``limit`` tables and lists deep.

    Walked with a stack, not by recursion: every later step that recurses
    (``repr`` in a message, the checks of each table) would otherwise meet
    Python's recursion limit on a file built to be deep.

    Parameters
    ----------
    value : object
        The parsed document.
    what : str
        What it is, for the message (``"scene file s.json"``).
    limit : int
        Most levels allowed; the document itself, a table, is level 1.

    Raises
    ------
    InputError
        ``"WHAT is nested too deeply: ..."``.
    """
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, Mapping):
            children = item.values()
        elif isinstance(item, (list, tuple)):
            children = item
        else:
            continue
        if depth > limit:
            raise nested_too_deeply(what, limit)
        stack.extend((child, depth + 1) for child in children)


def nested_too_deeply(what: str, limit: int = MAX_NESTING) -> InputError:
    """The one message for a file nested beyond ``limit`` levels (by the parser's recursion, or after it)."""
    return InputError(
        f"{what} is nested too deeply: more than {limit} levels of tables and lists "
        "(a scene or job file needs at most 7): is it the right file?"
    )
