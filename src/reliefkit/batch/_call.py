"""Calling a stage function from a job's flat options: the settings fields become its ``settings=``.

A stage following the one pattern takes ``stage_files(paths..., out, *, settings=Settings())``;
a job file spells every option flat (``scale = 0.02`` beside ``low = "spot.obj"``), as the
CLI does. :func:`settings_class` finds the settings dataclass in the function's annotation,
and :func:`call_stage` folds the job's options that are its fields into one instance (whose
own rules check them) before the call, in the worker process.
"""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["settings_class", "call_stage", "split_settings"]


def settings_class(func: Callable) -> type | None:
    """The dataclass ``func``'s ``settings`` parameter is annotated with (``X`` or ``X | None``), or None."""
    if "settings" not in inspect.signature(func).parameters:
        return None
    try:
        hint = typing.get_type_hints(func).get("settings")
    except Exception:  # annotations naming what only type checkers import
        return None
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next((a for a in typing.get_args(hint) if a is not type(None)), None)
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def split_settings(func: Callable, args: Mapping[str, Any]) -> dict[str, Any]:
    """``args`` with the fields of ``func``'s settings class (not parameters of ``func``) folded into ``settings``."""
    cls = settings_class(func)
    out = dict(args)
    if cls is None or "settings" in out:
        return out
    params = inspect.signature(func).parameters
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    fields = {k: out.pop(k) for k in list(out) if k in names and k not in params}
    out["settings"] = cls(**fields)
    return out


def call_stage(func: Callable[..., Any], args: Mapping[str, Any]) -> Any:
    """``func(**args)``, a settings-taking stage getting its settings built from ``args``."""
    return func(**split_settings(func, args))
