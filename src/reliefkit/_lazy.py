"""Public names of a package imported from their modules on first access (PEP 562).

The stage packages name dozens of functions whose modules load numpy, Open3D or
matplotlib; importing them all with the package would cost ``relief CMD --help``
and a Ctrl-C handler a second and more. A package declares ``{name: module}`` and
takes the two module hooks from :func:`lazy_names`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_names(package: str, table: dict[str, str], namespace: dict[str, Any]) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for ``package``: each name of ``table`` imported from ``package.table[name]``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    table : dict of str to str
        Each public name and the submodule (relative, e.g. ``"_bake"``) that defines it.
    namespace : dict
        The package's ``globals()``: a loaded name is stored there, so later accesses
        are plain attribute lookups and no longer reach ``__getattr__``.
    """

    def __getattr__(name: str):
        if name in table:
            value = getattr(importlib.import_module(f"{package}.{table[name]}"), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__
