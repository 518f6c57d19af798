"""Quantify what bump mapping gets wrong: the bump path against the displacement path.

Public API: :func:`compare` (one comparison), :func:`compare_sweep` (a grid of
them), :func:`compare_files` (paths in, ``report.html`` + ``metrics.json`` out),
:class:`CompareSettings` (every option, with its rule), :class:`ComparisonResult`,
:func:`evaluate` (metrics from two existing renders), the metric registry
(:func:`register_metric`, :func:`metric_names`) and the sweep and budget helpers.
Every metric is defined in docs/metrics.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:  # what the names below are, for type checkers and editors; loaded on first use
    from ._budget import BUDGETS, DEFAULT_BUDGET, Budget, parse_budget
    from ._compare import ComparisonResult, check_sources, compare, compare_sweep, evaluate, json_safe, texel_length
    from ._context import MetricContext, luminance, srgb_encode
    from ._contours import contour_distance, perimeter
    from ._image_metrics import ATTRIBUTION_ORDER, attribution_labels
    from ._registry import (
        check_envelope_metric,
        check_metric_key,
        evaluate_metrics,
        get_metric,
        metric_keys,
        metric_names,
        per_light,
        register_metric,
    )
    from ._report import METRICS_SCHEMA_VERSION, compare_files
    from ._scenes import Surfaces, build_scenes
    from ._settings import (
        BUMP_SHADOWS,
        DEFAULT_AMPLITUDE,
        MIN_IMAGE_PX,
        SCENE_DEFAULTS,
        SCENE_OWNED,
        SWEEP_PARAMETERS,
        CompareSettings,
    )
    from ._shading_metrics import terminator_factor
    from ._sweep import (
        MAX_RENDERS,
        Envelope,
        SweepAxis,
        check_swept_settings,
        check_sweep_size,
        count_renders,
        height_wavelength,
        parse_sweep,
        resolve_budget,
        sweep_points,
        validity_envelope,
    )
    from ._terminator_metrics import luminance_gradient, terminator_band

# each public name and its module, imported on first access (PEP 562): the settings and budgets alone
# (what `relief compare --help` needs) import no numpy and no renderer
_LAZY = {
    **dict.fromkeys(("BUDGETS", "DEFAULT_BUDGET", "Budget", "parse_budget"), "_budget"),
    **dict.fromkeys(
        ("ComparisonResult", "check_sources", "compare", "compare_sweep", "evaluate", "json_safe", "texel_length"),
        "_compare",
    ),
    **dict.fromkeys(("MetricContext", "luminance", "srgb_encode"), "_context"),
    **dict.fromkeys(("contour_distance", "perimeter"), "_contours"),
    **dict.fromkeys(("ATTRIBUTION_ORDER", "attribution_labels"), "_image_metrics"),
    **dict.fromkeys(
        (
            "check_envelope_metric",
            "check_metric_key",
            "evaluate_metrics",
            "get_metric",
            "metric_keys",
            "metric_names",
            "per_light",
            "register_metric",
        ),
        "_registry",
    ),
    **dict.fromkeys(("METRICS_SCHEMA_VERSION", "compare_files"), "_report"),
    **dict.fromkeys(("Surfaces", "build_scenes"), "_scenes"),
    **dict.fromkeys(
        (
            "BUMP_SHADOWS",
            "DEFAULT_AMPLITUDE",
            "MIN_IMAGE_PX",
            "SCENE_DEFAULTS",
            "SCENE_OWNED",
            "SWEEP_PARAMETERS",
            "CompareSettings",
        ),
        "_settings",
    ),
    "terminator_factor": "_shading_metrics",
    **dict.fromkeys(
        (
            "MAX_RENDERS",
            "Envelope",
            "SweepAxis",
            "check_sweep_size",
            "check_swept_settings",
            "count_renders",
            "height_wavelength",
            "parse_sweep",
            "resolve_budget",
            "sweep_points",
            "validity_envelope",
        ),
        "_sweep",
    ),
    **dict.fromkeys(("luminance_gradient", "terminator_band"), "_terminator_metrics"),
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())


__all__ = [
    "compare",
    "compare_sweep",
    "compare_files",
    "evaluate",
    "check_sources",
    "ComparisonResult",
    "CompareSettings",
    "DEFAULT_AMPLITUDE",
    "MIN_IMAGE_PX",
    "SCENE_OWNED",
    "SCENE_DEFAULTS",
    "BUMP_SHADOWS",
    "Surfaces",
    "build_scenes",
    "MetricContext",
    "register_metric",
    "metric_names",
    "metric_keys",
    "check_metric_key",
    "check_envelope_metric",
    "get_metric",
    "evaluate_metrics",
    "SWEEP_PARAMETERS",
    "SweepAxis",
    "parse_sweep",
    "sweep_points",
    "MAX_RENDERS",
    "count_renders",
    "check_sweep_size",
    "check_swept_settings",
    "Envelope",
    "validity_envelope",
    "Budget",
    "BUDGETS",
    "DEFAULT_BUDGET",
    "parse_budget",
    "resolve_budget",
    "height_wavelength",
    "texel_length",
    "terminator_factor",
    "terminator_band",
    "luminance_gradient",
    "per_light",
    "attribution_labels",
    "ATTRIBUTION_ORDER",
    "contour_distance",
    "perimeter",
    "srgb_encode",
    "luminance",
    "json_safe",
    "METRICS_SCHEMA_VERSION",
]
