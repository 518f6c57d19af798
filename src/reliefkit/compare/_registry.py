"""Named metrics: ``register_metric("name")`` and the function that runs them.

A metric is a function ``fn(ctx: MetricContext) -> dict`` whose values are
JSON-serialisable (float, int, bool, None, lists of those); NaN and infinity
become ``None`` in ``metrics.json``. Registered names are the top-level keys of
a record's ``metrics`` (docs/metrics.md lists every key).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from typing import Any

from ..errors import InputError
from ._context import MetricContext

__all__ = ["register_metric", "per_light", "metric_names", "get_metric", "evaluate_metrics", "MetricFunction"]

MetricFunction = Callable[[MetricContext], dict[str, Any]]

_METRICS: dict[str, MetricFunction] = {}


def register_metric(name: str) -> Callable[[MetricFunction], MetricFunction]:
    """Decorator registering ``fn(ctx) -> dict`` under ``name``.

    Raises
    ------
    InputError
        If ``name`` is empty or already taken.
    """
    if not name or not name.replace("_", "").isalnum():
        raise InputError(f"metric names are identifiers like 'silhouette', got {name!r}")

    def decorator(fn: MetricFunction) -> MetricFunction:
        if name in _METRICS and _METRICS[name] is not fn:
            raise InputError(f"a metric named {name!r} is already registered: choose another name")
        _METRICS[name] = fn
        return fn

    return decorator


def per_light(fn: MetricFunction) -> MetricFunction:
    """Decorator for a metric of one light: its values for the key light, plus ``per_light``.

    ``per_light`` is a list with one record per light of the scene, in the
    scene's order: the metric's keys for that light as the key light, and
    ``light`` (its index). The top-level keys stay the key light's, so
    records written before per-light values existed read the same.
    """

    @functools.wraps(fn)
    def metric(ctx: MetricContext) -> dict[str, Any]:
        out = fn(ctx)
        records = [dict(out if i == ctx.light else fn(ctx.for_light(i)), light=i) for i in range(ctx.n_lights)]
        out["per_light"] = records
        return out

    return metric


def metric_names() -> tuple[str, ...]:
    """Registered metric names, in registration order (attribution last)."""
    return tuple(_METRICS)


def get_metric(name: str) -> MetricFunction:
    """The metric registered as ``name``; an unknown name lists the known ones."""
    try:
        return _METRICS[name]
    except KeyError:
        raise InputError(f"unknown metric {name!r}: use one of {', '.join(_METRICS)}") from None


def evaluate_metrics(ctx: MetricContext, names: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
    """Run the metrics ``names`` (default: all) on ``ctx``; ``{name: values}``."""
    chosen = metric_names() if names is None else tuple(names)
    fns = [(n, get_metric(n)) for n in chosen]
    return {n: fn(ctx) for n, fn in fns}
