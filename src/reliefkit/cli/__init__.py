"""The ``relief`` command line: a thin face over the library."""

from ._app import app, main

__all__ = ["app", "main"]
