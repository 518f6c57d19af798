"""Quantify what bump mapping gets wrong: the bump path against the displacement path.

Public API: :func:`compare` (one comparison), :func:`compare_sweep` (a grid of
them), :func:`compare_files` (paths in, ``report.html`` + ``metrics.json`` out),
:func:`evaluate` (metrics from two existing renders), the metric registry
(:func:`register_metric`, :func:`metric_names`) and the sweep helpers. Every
metric is defined in docs/metrics.md.
"""

# metric modules register in this order; attribution comes last because it
# reads the masks of the others
from . import _geometry_metrics, _shading_metrics, _terminator_metrics, _image_metrics  # noqa: F401  (registration)
from ._compare import ComparisonResult, compare, compare_sweep, evaluate, json_safe, texel_length
from ._context import MetricContext, luminance, srgb_encode
from ._contours import contour_distance, perimeter
from ._image_metrics import ATTRIBUTION_ORDER, attribution_labels
from ._registry import (check_envelope_metric, check_metric_key, evaluate_metrics, get_metric, metric_keys,
                        metric_names, per_light, register_metric)
from ._report import METRICS_SCHEMA_VERSION, compare_files
from ._scenes import CompareSettings, Surfaces, build_scenes
from ._shading_metrics import terminator_factor
from ._terminator_metrics import luminance_gradient, terminator_band
from ._sweep import (
    MAX_RENDERS,
    SWEEP_PARAMETERS,
    Envelope,
    SweepAxis,
    check_sweep_size,
    count_renders,
    height_wavelength,
    parse_sweep,
    sweep_points,
    validity_envelope,
    Budget,
    parse_budget,
    resolve_budget,
)

__all__ = [
    "compare",
    "compare_sweep",
    "compare_files",
    "evaluate",
    "ComparisonResult",
    "CompareSettings",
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
    "Envelope",
    "validity_envelope",
    "Budget",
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


class _CallableModule(__import__("types").ModuleType):
    """Lets ``reliefkit.compare(...)`` be called as the issue's library API spells it.

    ``reliefkit.compare(low, height, ...)`` is :func:`reliefkit.compare.compare`;
    the subpackage keeps all its other names.
    """

    def __call__(self, *args, **kwargs) -> ComparisonResult:
        return compare(*args, **kwargs)


__import__("sys").modules[__name__].__class__ = _CallableModule
