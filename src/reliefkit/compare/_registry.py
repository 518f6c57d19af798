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

import numpy as np

from ..errors import InputError
from ._context import MetricContext

__all__ = [
    "register_metric",
    "per_light",
    "metric_names",
    "metric_keys",
    "check_metric_key",
    "check_envelope_metric",
    "get_metric",
    "evaluate_metrics",
    "MetricFunction",
]

MetricFunction = Callable[[MetricContext], dict[str, Any]]

_METRICS: dict[str, MetricFunction] = {}
# the scalar keys each metric declares, so that a "group.key" (--envelope-metric) is checked before any render
_KEYS: dict[str, tuple[str, ...]] = {}


def register_metric(name: str, *, keys: Iterable[str] = ()) -> Callable[[MetricFunction], MetricFunction]:
    """Decorator registering ``fn(ctx) -> dict`` under ``name``.

    Parameters
    ----------
    name : str
        The metric's name: the top-level key of a record's ``metrics``.
    keys : iterable of str
        The scalar (number or None) keys the metric returns, including those it
        returns only on request (e.g. with the terminator fix): the keys that
        :func:`check_metric_key` accepts as ``"name.key"``.

    Raises
    ------
    InputError
        If ``name`` is empty or already taken.
    """
    if not name or not name.replace("_", "").isalnum():
        raise InputError(f"metric names are identifiers like 'silhouette', got {name!r}")

    def decorator(fn: MetricFunction) -> MetricFunction:
        if not fn.__module__.startswith(f"{__package__}."):
            _load_builtins()  # compare's own come first, and a name of theirs is taken
        if name in _METRICS and _METRICS[name] is not fn:
            raise InputError(f"a metric named {name!r} is already registered: choose another name")
        _METRICS[name] = fn
        _KEYS[name] = tuple(keys)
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


def _load_builtins() -> None:
    """Register compare's own metrics (importing their modules), whichever name of the package is used first."""
    from . import _image_metrics  # noqa: F401  (it imports the other metric modules first: attribution comes last)


def metric_names() -> tuple[str, ...]:
    """Registered metric names, in registration order (attribution last)."""
    _load_builtins()
    return tuple(_METRICS)


def metric_keys(names: Iterable[str] | None = None) -> tuple[str, ...]:
    """The ``"group.key"`` of every declared scalar of the metrics ``names`` (default: all), in order."""
    _load_builtins()
    chosen = metric_names() if names is None else tuple(names)
    return tuple(f"{n}.{k}" for n in chosen for k in _KEYS.get(n, ()))


def check_metric_key(metric: str, names: Iterable[str] | None = None) -> str:
    """``metric`` if it is a declared ``"group.key"`` of the metrics ``names`` (default: all).

    Raises
    ------
    InputError
        Naming the valid keys, when ``metric`` is not one of them.
    """
    valid = metric_keys(names)
    if metric not in valid:
        raise InputError(f"unknown metric key {metric!r}: use group.key, one of {', '.join(valid)}")
    return metric


# scalars that grow as the two paths agree (or that count, not measure, error): an envelope bounds an error from
# above, so these would come out inverted
_NOT_ERRORS = ("image.psnr_db", "image.ssim", "image.region_pixels")


def check_envelope_metric(metric: str, names: Iterable[str] | None = None, *, threshold: float | None = None) -> str:
    """``metric`` if the validity envelope can bound it: a declared key (:func:`check_metric_key`) that is an error.

    Raises
    ------
    InputError
        An unknown key, one where larger means better (``image.ssim``: use
        ``image.dssim``; ``image.psnr_db``: use ``image.rmse``), or a
        ``threshold`` that is not a finite number >= 0 (errors are never negative).
    """
    if threshold is not None:
        try:
            bound = float(threshold)
        except (TypeError, ValueError):
            bound = float("nan")
        if not (np.isfinite(bound) and bound >= 0):
            raise InputError(f"envelope_threshold must be a finite number >= 0 (an error bound), got {threshold!r}")
    check_metric_key(metric, names)
    if metric in _NOT_ERRORS:
        raise InputError(
            f"envelope metric {metric!r} is not an error (larger is not worse): the envelope keeps "
            "points under a threshold, so use an error such as image.flip_mean, image.rmse or image.dssim"
        )
    return metric


def get_metric(name: str) -> MetricFunction:
    """The metric registered as ``name``; an unknown name lists the known ones."""
    _load_builtins()
    try:
        return _METRICS[name]
    except KeyError:
        raise InputError(f"unknown metric {name!r}: use one of {', '.join(_METRICS)}") from None


def evaluate_metrics(ctx: MetricContext, names: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
    """Run the metrics ``names`` (default: all) on ``ctx``; ``{name: values}``."""
    chosen = metric_names() if names is None else tuple(names)
    fns = [(n, get_metric(n)) for n in chosen]
    return {n: fn(ctx) for n, fn in fns}
