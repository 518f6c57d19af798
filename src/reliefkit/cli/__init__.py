"""The ``relief`` command line: a thin face over the library.

``app`` and ``main`` load on first use (PEP 562): the ``relief`` console script
enters through :mod:`reliefkit.cli._entry`, which must install its Ctrl-C handler
before typer and the commands are imported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._app import app, main

__all__ = ["app", "main"]


def __getattr__(name: str):
    """``app`` and ``main`` of :mod:`reliefkit.cli._app`, imported on first access."""
    if name in __all__:
        from . import _app

        return getattr(_app, name)
    raise AttributeError(f"module 'reliefkit.cli' has no attribute {name!r}")
