"""Parsing of option values the commands share (comma-separated numbers)."""

from __future__ import annotations

from ..errors import InputError


def parse_numbers(text: str, n: int, option: str, *, hint: str | None = None) -> tuple[float, ...]:
    """The ``n`` comma-separated numbers of option ``option``'s value ``text``.

    Parameters
    ----------
    text : str
        The value as typed, e.g. ``"30,45"``.
    n : int
        How many numbers it must hold.
    option : str
        The option's name for the message, e.g. ``"--light"``.
    hint : str, optional
        What the value must be, e.g. ``"AZIMUTH,ELEVATION in degrees, e.g. 30,45"``;
        the message is then ``"{option} must be {hint}; got {text!r}"``, else
        ``"{option} takes {n} comma-separated numbers, got {text!r}"``.

    Returns
    -------
    tuple of float
        Exactly ``n`` of them.

    Raises
    ------
    InputError
        A part that is not a number, or not ``n`` parts.
    """
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) == n:
        return values
    if hint is not None:
        raise InputError(f"{option} must be {hint}; got {text!r}")
    raise InputError(f"{option} takes {n} comma-separated numbers, got {text!r}")
