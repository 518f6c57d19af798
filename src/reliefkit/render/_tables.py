"""Checks on the tables and values of a scene file, shared by every part of the scene.

A scene file is user input: a wrong type or a typo must give one line that
names the key and says what it should be, not the ``TypeError`` or
``ValueError`` of the constructor it would otherwise reach.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import fields

from ..errors import InputError

__all__ = ["check_keys", "check_field_keys", "table", "tables", "number"]


def check_keys(d: Mapping, known: Iterable[str], what: str) -> None:
    """Refuse keys of the table ``d`` that are not in ``known``, listing the valid ones.

    Parameters
    ----------
    d : mapping
        The table as read from the file.
    known : iterable of str
        Its valid keys.
    what : str
        The table's name in the message, e.g. ``"light"`` or ``"[ground]"``.

    Raises
    ------
    InputError
        Naming the unknown keys and the valid ones.
    """
    known = sorted(set(known))
    unknown = sorted(set(d) - set(known))
    if unknown:
        raise InputError(f"unknown {what} keys {unknown}: use {known}")


def check_field_keys(cls, d: Mapping, what: str, *, extra: Iterable[str] = ()) -> None:
    """:func:`check_keys` with the init fields of the dataclass ``cls`` (and ``extra``) as the valid keys.

    A typo (``height`` for ``height_map``, ``colour`` for ``color``) would
    otherwise surface as the constructor's ``TypeError`` about ``__init__``.
    Private fields and ``sources`` (filled in from the paths) are not keys.
    """
    known = {f.name for f in fields(cls) if f.init and not f.name.startswith("_") and f.name != "sources"}
    check_keys(d, known | set(extra), what)


def table(value, what: str) -> dict:
    """A copy of ``value`` as a dict, or an ``InputError`` saying that ``what`` must be a table."""
    if not isinstance(value, Mapping):
        raise InputError(
            f"{what} must be a table (TOML [section] or JSON object), got {type(value).__name__} {value!r}"
        )
    return dict(value)


def tables(value, what: str) -> list[dict]:
    """``value`` as a list of tables (TOML ``[[what]]``, a JSON list of objects), checked one by one."""
    if isinstance(value, Mapping) or not isinstance(value, (list, tuple)):
        raise InputError(
            f"{what} must be a list of tables (TOML [[{what}]] sections, a JSON list of objects), "
            f"got {type(value).__name__} {value!r}"
        )
    return [table(x, f"{what} entry {i}") for i, x in enumerate(value)]


def number(value, name: str, *, minimum: float | None = None, positive: bool = False) -> float:
    """``value`` as a finite float (not a string or a bool), optionally ``>= minimum`` or ``> 0``.

    Raises
    ------
    InputError
        Naming ``name`` and the value, when it is not such a number.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be a finite number, got {x}")
    if positive and not x > 0:
        raise InputError(f"{name} must be > 0, got {x:g}")
    if minimum is not None and not x >= minimum:
        raise InputError(f"{name} must be >= {minimum:g}, got {x:g}")
    return x
