"""Lengths given in mesh units or as a percentage of the bounding-box diagonal.

docs/conventions.md: lengths are in mesh units unless a value carries ``%``, which
makes it a fraction of the bounding-box diagonal of the reference mesh.
"""

from __future__ import annotations

from .errors import InputError

__all__ = ["parse_length", "parse_signed_length", "Length"]

Length = float | str


def parse_length(value: Length, diagonal: float, *, name: str = "length") -> float:
    """Resolve ``value`` (a number, ``"0.02"`` or ``"2%"``) to mesh units.

    Parameters
    ----------
    value : float or str
    diagonal : float
        Bounding-box diagonal of the reference mesh, mesh units.
    name : str
        Parameter name for the error message.

    Raises
    ------
    InputError
        Unparseable, negative or non-finite values.
    """
    if isinstance(value, str):
        text = value.strip()
        try:
            out = float(text[:-1]) / 100.0 * diagonal if text.endswith("%") else float(text)
        except ValueError:
            raise InputError(f"{name} must be a length like 0.02 or 2%, got {value!r}") from None
    else:
        out = float(value)
    if not out == out or out in (float("inf"), float("-inf")) or out < 0:
        raise InputError(f"{name} must be a finite length >= 0, got {value!r}")
    return out


def parse_signed_length(value: Length, diagonal: float, *, name: str = "length") -> float:
    """:func:`parse_length` of a length that may be negative (``"-2%"``, ``-0.01``): an amplitude."""
    if isinstance(value, str) and value.strip().startswith("-"):
        return -parse_length(value.strip()[1:], diagonal, name=name)
    if not isinstance(value, str) and float(value) < 0:
        return -parse_length(-float(value), diagonal, name=name)
    return parse_length(value, diagonal, name=name)
