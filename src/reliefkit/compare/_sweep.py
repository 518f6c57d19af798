"""Sweeps (``name=start:stop:count``) and the validity envelope of bump mapping.

A sweep axis is a parameter and the values it takes; several axes make a grid
(their Cartesian product, the last axis varying fastest). The envelope is the
region of (height / wavelength, angle) where a chosen error stays at or below
a threshold.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._budget import BUDGETS, DEFAULT_BUDGET, Budget, default_budget, parse_budget
from ._settings import SWEEP_PARAMETERS

__all__ = [
    "SWEEP_PARAMETERS",
    "MAX_RENDERS",
    "SweepAxis",
    "parse_sweep",
    "sweep_points",
    "renders_per_point",
    "count_renders",
    "check_sweep_size",
    "check_swept_settings",
    "point_label",
    "height_wavelength",
    "Envelope",
    "validity_envelope",
    "metric_value",
    "Budget",
    "BUDGETS",
    "parse_budget",
    "resolve_budget",
    "DEFAULT_BUDGET",
]

#: The angle axes an envelope can be drawn over.
ENVELOPE_ANGLES = ("view_angle", "light_elevation", "light_azimuth", "camera_azimuth")

#: Most renders one comparison may make over all its sweep points and paths (a second or more each at
#: the default size: 10,000 is hours of work); a larger sweep is refused before the first render.
MAX_RENDERS = 10_000


def resolve_budget(
    budget: "str | Budget | None" = None, metric: str | None = None, threshold: float | None = None, *, metrics=None
) -> Budget:
    """The envelope's budget from what the caller gave: a budget, or a metric and threshold, or neither.

    Parameters
    ----------
    budget : str or Budget, optional
        ``NAME=VALUE`` (:func:`parse_budget`).
    metric, threshold : optional
        The general form: any error ``group.key`` of docs/metrics.md and its
        bound (default: :data:`DEFAULT_BUDGET`'s metric and threshold), checked by
        :func:`check_envelope_metric`.
    metrics : list of str, optional
        The metrics being computed (a metric key must be among them).

    Returns
    -------
    Budget
        :data:`DEFAULT_BUDGET` when nothing is given.

    Raises
    ------
    InputError
        Both a budget and a metric or threshold, or what the parsers refuse.
    """
    from ._registry import check_envelope_metric

    if budget is not None and (metric is not None or threshold is not None):
        raise InputError(
            "give the envelope's budget once: either a budget (NAME=VALUE, e.g. outline=1px) or "
            "an envelope metric and threshold"
        )
    if metric is None and threshold is None:
        chosen = budget if isinstance(budget, Budget) else parse_budget(budget or DEFAULT_BUDGET)
        check_envelope_metric(chosen.metric, metrics, threshold=chosen.threshold)
        return chosen
    metric = metric or default_budget().metric
    bound = default_budget().threshold if threshold is None else threshold
    check_envelope_metric(metric, metrics, threshold=bound)
    return Budget(
        name="metric",
        metric=metric,
        threshold=float(bound),
        value=float(bound),
        unit="",
        label=f"{metric} at most {float(bound):g}",
    )


_HOW_TO_REDUCE = "use fewer points per axis (COUNT in NAME=START:STOP:COUNT, or fewer values) or fewer axes"


def renders_per_point(*, terminator_fix: bool = False) -> int:
    """Renders of one sweep point: the bump path and the displacement path, and the fixed bump path with
    ``terminator_fix``."""
    return 3 if terminator_fix else 2


def count_renders(axes, *, terminator_fix: bool = False) -> int:
    """Renders a comparison over the grid of ``axes`` makes: points (the product of the axes' lengths) x
    :func:`renders_per_point` (one point without axes)."""
    return math.prod(len(a.values) for a in axes) * renders_per_point(terminator_fix=terminator_fix)


def check_sweep_size(axes, *, terminator_fix: bool = False) -> int:
    """Refuse a sweep that would make more than :data:`MAX_RENDERS` renders; return its render count.

    Parameters
    ----------
    axes : sequence of SweepAxis
        The swept parameters (their grid is run).
    terminator_fix : bool
        Whether each point also renders the terminator-fixed bump path.

    Returns
    -------
    int
        :func:`count_renders`.

    Raises
    ------
    InputError
        Saying the render count, how it comes about, the limit and how to reduce it.
    """
    axes = list(axes)
    renders = count_renders(axes, terminator_fix=terminator_fix)
    if renders > MAX_RENDERS:
        per = renders_per_point(terminator_fix=terminator_fix)
        grid = " x ".join(f"{len(a.values):,} {a.name}" for a in axes)
        raise InputError(
            f"the sweep would make {renders:,} renders ({grid} points x {per} paths), above the limit "
            f"of {MAX_RENDERS:,} renders per comparison: {_HOW_TO_REDUCE}"
        )
    return renders


# how the command line spells the options check_swept_settings names (batch passes its job-file keys)
_CLI_SPELLING = {"amplitude": "--scale", "sweep": "--sweep"}


def check_swept_settings(axes, amplitude=None, *, spelling: dict[str, str] = _CLI_SPELLING) -> None:
    """Refuse an amplitude given together with an amplitude sweep, which would replace it at every point.

    Only the amplitude is both a setting and a whole sweep axis: ``--camera`` and
    ``--light`` set an azimuth and an elevation together, and a sweep over one of
    them keeps the other, so those are not refused.

    Parameters
    ----------
    axes : sequence of SweepAxis
        The swept parameters.
    amplitude : float or str, optional
        The amplitude the caller gave (``CompareSettings.amplitude``; None: not given).
    spelling : dict, optional
        How the caller's user writes the amplitude and the sweep (``--scale`` and
        ``--sweep`` on the command line).

    Raises
    ------
    InputError
        Both given, in one line naming both and what to do.
    """
    swept = next((a for a in axes if a.name == "amplitude"), None)
    if swept is None or amplitude is None:
        return
    shown = f"{amplitude:g}" if isinstance(amplitude, (int, float)) else str(amplitude)
    values = ",".join(f"{v:g}" for v in swept.values[:3]) + (",..." if len(swept.values) > 3 else "")
    given, sweep = spelling["amplitude"], spelling["sweep"]
    raise InputError(
        f"{given} {shown} and {sweep} amplitude={values} both set the amplitude: the sweep replaces {given} "
        f"at every point, so leave {given} out (or sweep another parameter)"
    )


@dataclass(frozen=True, kw_only=True)
class SweepAxis:
    """One swept parameter.

    Parameters
    ----------
    name : str
        A key of :data:`SWEEP_PARAMETERS`.
    values : tuple of float
        The values, in order; at least one.
    """

    name: str
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.name not in SWEEP_PARAMETERS:
            raise InputError(f"cannot sweep {self.name!r}: use one of {', '.join(SWEEP_PARAMETERS)}")
        values = tuple(float(v) for v in self.values)
        if not values:
            raise InputError(f"sweep {self.name} has no points: give start:stop:count with count >= 1")
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"sweep {self.name} has non-finite values {values}: use finite numbers")
        object.__setattr__(self, "values", values)

    def to_dict(self) -> dict:
        return {"name": self.name, "values": list(self.values)}


def parse_sweep(text: str) -> SweepAxis:
    """Parse ``name=start:stop:count`` (``count`` evenly spaced values, ends included) or ``name=a,b,c``.

    Examples
    --------
    >>> parse_sweep("amplitude=0:0.05:11").values[:3]
    (0.0, 0.005, 0.01)

    Raises
    ------
    InputError
        Missing ``=``, unknown name, unparseable numbers, no points, or more
        points than :data:`MAX_RENDERS` renders allow (2 per point), before any
        value is computed.
    """
    name, sep, spec = str(text).partition("=")
    name, spec = name.strip(), spec.strip()
    form = "use name=start:stop:count, e.g. amplitude=0:0.05:11, or name=a,b,c"
    if not sep or not name:
        raise InputError(f"sweep {text!r} is not name=values: {form}")
    if name not in SWEEP_PARAMETERS:
        raise InputError(f"cannot sweep {name!r}: use one of {', '.join(SWEEP_PARAMETERS)}")
    if not spec:
        raise InputError(f"sweep {name} has no points: {form}")
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), float(parts[2])
            if count != int(count):
                raise ValueError
        else:
            values = tuple(float(v) for v in spec.split(",") if v.strip())
    except (ValueError, OverflowError):  # OverflowError: int() of an infinite count
        raise InputError(f"sweep {text!r} is not understood: {form}") from None
    points = int(count) if ":" in spec else len(values)
    if points * renders_per_point() > MAX_RENDERS:  # before linspace allocates the points
        raise InputError(
            f"sweep {name}={spec} has {points:,} points, {points * renders_per_point():,} renders (bump "
            f"and displacement path each), above the limit of {MAX_RENDERS:,} renders per comparison: "
            f"{_HOW_TO_REDUCE}"
        )
    if ":" in spec:
        if count < 1:
            raise InputError(f"sweep {name}={spec} has no points: the count must be >= 1, got {int(count)}")
        if count == 1 and start != stop:  # linspace would silently keep start alone
            raise InputError(
                f"sweep {name}={spec}: one point cannot include both ends {start:g} and {stop:g}; "
                f"give a count of 2 or more, or one value as {name}={start:g}"
            )
        values = tuple(np.linspace(start, stop, int(count)).tolist())
    if not all(np.isfinite(values)):
        raise InputError(f"sweep {text!r} has a value that is not a finite number: {form}")
    repeated = sorted({v for v in values if values.count(v) > 1})
    if repeated:
        raise InputError(f"sweep {name} repeats {', '.join(f'{v:g}' for v in repeated)}: give each value once")
    return SweepAxis(name=name, values=values)


def sweep_points(axes: tuple[SweepAxis, ...] | list[SweepAxis]) -> list[dict[str, float]]:
    """All combinations of the axes' values, as ``{name: value}`` dicts (one empty dict for no axes).

    Raises
    ------
    InputError
        If an axis is given twice, or the grid is larger than :data:`MAX_RENDERS`
        allows (:func:`check_sweep_size`), before it is built.
    """
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError(f"each parameter may be swept once, got {names}: merge the values into one sweep")
    check_sweep_size(axes)
    return [dict(zip(names, combo)) for combo in itertools.product(*(a.values for a in axes))]


def point_label(point: dict[str, float]) -> str:
    """``name=value, ...`` of a sweep point's swept values ('' for a point without sweep axes)."""
    return ", ".join(f"{k}={v:g}" for k, v in point.items())


def height_wavelength(height: np.ndarray, *, mesh_units_per_texel: float = 1.0) -> float:
    """Dominant wavelength of a height map: 1 / power-weighted mean spatial frequency.

    Parameters
    ----------
    height : ndarray of shape (H, W)
    mesh_units_per_texel : float
        Length of one texel on the surface (see :func:`texel_length`).

    Returns
    -------
    float
        Wavelength in mesh units (texels when ``mesh_units_per_texel`` is 1);
        infinity for a constant map.
    """
    h = np.asarray(height, dtype=np.float64)
    if h.ndim == 3:
        h = h[..., 0]
    power = np.abs(np.fft.fft2(h - h.mean())) ** 2
    fy = np.fft.fftfreq(h.shape[0])[:, None]
    fx = np.fft.fftfreq(h.shape[1])[None, :]
    f = np.sqrt(fx**2 + fy**2)
    total = power.sum()
    if total <= 0:
        return float("inf")
    return float(mesh_units_per_texel / ((power * f).sum() / total))


@dataclass(frozen=True, kw_only=True)
class Envelope:
    """The validity envelope: where bump mapping's error stays within a threshold.

    Attributes
    ----------
    ratio : tuple of float
        Height / wavelength per amplitude value (columns), peak-to-peak height.
    angle_name : str
        The angle axis (rows).
    angles : tuple of float
        Degrees.
    metric : str
        ``"group.key"`` of the error drawn.
    threshold : float
    values : tuple of tuple of float
        ``values[i][j]`` = the metric at angle i and ratio j (None if missing).
        When the sweep has further axes (e.g. ``light_azimuth`` besides
        ``amplitude`` and ``view_angle``), the worst case: the largest value
        over all their points.
    valid : tuple of tuple of bool
        ``values <= threshold``: valid at every point of the other axes.
    reduced_over : tuple of str
        The other swept axes that ``values`` is the worst case over (empty for two axes).
    amplitudes : tuple of float
        The swept amplitudes (columns), mesh units per unit of height.
    max_valid_amplitude : tuple of float or None
        Per angle row: the largest amplitude up to which every cell of the row
        is valid (None when the smallest already is not).
    budget : Budget or None
        The budget in words, when it was given as one.
    """

    ratio: tuple[float, ...]
    angle_name: str
    angles: tuple[float, ...]
    metric: str
    threshold: float
    values: tuple[tuple[float | None, ...], ...]
    valid: tuple[tuple[bool, ...], ...]
    reduced_over: tuple[str, ...] = ()
    amplitudes: tuple[float, ...] = ()
    max_valid_amplitude: tuple[float | None, ...] = ()
    budget: Budget | None = None

    def to_dict(self) -> dict:
        return {
            "ratio": list(self.ratio),
            "angle_name": self.angle_name,
            "angles": list(self.angles),
            "metric": self.metric,
            "threshold": self.threshold,
            "values": [list(r) for r in self.values],
            "valid": [list(r) for r in self.valid],
            "reduced_over": list(self.reduced_over),
            "amplitudes": list(self.amplitudes),
            "max_valid_amplitude": list(self.max_valid_amplitude),
            "budget": None if self.budget is None else self.budget.to_dict(),
        }


def metric_value(record: dict, metric: str) -> float | None:
    """Look up ``"group.key"`` in a record's ``metrics``; None when absent or not a number."""
    group, _, key = metric.partition(".")
    value = record.get("metrics", {}).get(group, {}).get(key)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def validity_envelope(
    records: list[dict],
    *,
    peak_to_peak: float,
    wavelength: float,
    metric: str | None = None,
    threshold: float | None = None,
    budget: Budget | None = None,
) -> Envelope | None:
    """Build the envelope from sweep records over ``amplitude`` and one angle axis.

    Parameters
    ----------
    records : list of dict
        ``metrics.json`` records (``params["sweep"]`` holds the swept values).
    peak_to_peak : float
        max - min of the height map (map units); times the amplitude it is the
        relief height in mesh units.
    wavelength : float
        Dominant wavelength of the relief, mesh units (:func:`height_wavelength`).
    metric : str, optional
        ``"group.key"`` of the error, e.g. ``"image.flip_mean"`` or ``"silhouette.pixels"``
        (default: :data:`DEFAULT_BUDGET`'s).
    threshold : float, optional
        Largest acceptable value of ``metric`` (default: :data:`DEFAULT_BUDGET`'s).
    budget : Budget, optional
        Replaces ``metric`` and ``threshold`` (:func:`parse_budget`).

    Returns
    -------
    Envelope or None
        None unless the records sweep ``amplitude`` and an angle. The first
        angle axis of :data:`ENVELOPE_ANGLES` that is swept gives the rows; any
        other swept axis is reduced to its worst case (see :class:`Envelope`).
    """
    if budget is not None:
        metric, threshold = budget.metric, budget.threshold
    metric = default_budget().metric if metric is None else metric
    threshold = default_budget().threshold if threshold is None else threshold
    if not records:
        return None
    swept = records[0]["params"].get("sweep", {})
    angle_name = next((a for a in ENVELOPE_ANGLES if a in swept), None)
    if "amplitude" not in swept or angle_name is None:
        return None
    amps = sorted({r["params"]["sweep"]["amplitude"] for r in records})
    angles = sorted({r["params"]["sweep"][angle_name] for r in records})
    others = tuple(k for k in swept if k not in ("amplitude", angle_name))
    # several records share an (angle, amplitude) cell when more axes are swept: the cell keeps the
    # worst (largest) error over them, so "valid" means valid wherever those axes are
    cells: dict[tuple[float, float], list[float]] = {}
    for r in records:
        s = r["params"]["sweep"]
        v = metric_value(r, metric)
        cells.setdefault((s[angle_name], s["amplitude"]), []).extend(() if v is None else (v,))
    values = tuple(tuple(max(cells[(a, m)]) if cells.get((a, m)) else None for m in amps) for a in angles)
    valid = tuple(tuple(v is not None and v <= threshold for v in row) for row in values)
    ratio = tuple(m * peak_to_peak / wavelength if math.isfinite(wavelength) and wavelength > 0 else 0.0 for m in amps)
    limits = []
    for row in valid:
        ok = 0
        while ok < len(row) and row[ok]:
            ok += 1
        limits.append(float(amps[ok - 1]) if ok else None)
    return Envelope(
        ratio=ratio,
        angle_name=angle_name,
        angles=tuple(angles),
        metric=metric,
        threshold=float(threshold),
        values=values,
        valid=valid,
        reduced_over=others,
        amplitudes=tuple(float(a) for a in amps),
        max_valid_amplitude=tuple(limits),
        budget=budget,
    )
