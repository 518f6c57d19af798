"""Error budgets of the validity envelope, in the terms a user thinks in (``outline=1px``).

Imports nothing heavy: ``relief compare --help`` shows the budgets and the default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

__all__ = ["BUDGETS", "DEFAULT_BUDGET", "Budget", "parse_budget", "default_budget"]

#: Error budgets in the terms a user thinks in: name -> (metric, unit, factor from the unit to the metric's
#: value, description). ``--budget outline=1px`` bounds the outline's largest offset to 1 pixel.
BUDGETS = {
    "outline": ("silhouette.contour_hausdorff_px", "px", 1.0, "the outline off by at most {value:g} px"),
    "shadow": ("cast_shadow.area_error_percent", "%", 1.0, "the cast shadow's area off by at most {value:g}%"),
    "self-shadow": ("self_shadow.rate", "%", 0.01, "at most {value:g}% of lit pixels missing their self-shadow"),
    "flip": ("image.flip_object", "", 1.0, "mean FLIP on the object and its shadow at most {value:g}"),
}

#: The budget of an envelope when none is given.
DEFAULT_BUDGET = "flip=0.05"


@dataclass(frozen=True, kw_only=True)
class Budget:
    """An error budget: the envelope keeps the points where ``metric`` <= ``threshold``.

    Attributes
    ----------
    name : str
        A key of :data:`BUDGETS`, or ``"metric"`` for a ``group.key`` given as such.
    metric : str
        ``group.key`` of docs/metrics.md.
    threshold : float
        In the metric's own units (a % budget on a rate is divided by 100).
    value : float
        As the user gave it, in ``unit``.
    unit : str
        ``px``, ``%`` or empty.
    label : str
        The budget in words ("the outline off by at most 1 px").
    """

    name: str
    metric: str
    threshold: float
    value: float
    unit: str
    label: str

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "metric": self.metric,
            "threshold": self.threshold,
            "value": self.value,
            "unit": self.unit,
            "label": self.label,
        }


def parse_budget(text: str) -> Budget:
    """``NAME=VALUE[UNIT]`` (``outline=1px``, ``shadow=5%``, ``self-shadow=2%``, ``flip=0.05``) as a :class:`Budget`.

    Raises
    ------
    InputError
        An unknown name, a unit that is not the budget's, or a value that is
        not a finite number >= 0.
    """
    name, sep, raw = str(text).partition("=")
    name = name.strip().lower()
    if not sep or name not in BUDGETS:
        raise InputError(
            f"budget {text!r}: use NAME=VALUE with NAME one of {', '.join(BUDGETS)} "
            "(e.g. outline=1px, shadow=5%, self-shadow=2%, flip=0.05)"
        )
    metric, unit, factor, words = BUDGETS[name]
    number = raw.strip()
    if unit and number.lower().endswith(unit):
        number = number[: -len(unit)].strip()
    try:
        value = float(number)
    except ValueError:
        raise InputError(
            f"budget {text!r}: {name} takes a number{' in ' + unit if unit else ''}, e.g. {name}=1{unit}"
        ) from None
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"budget {text!r}: the value must be a finite number >= 0")
    return Budget(
        name=name, metric=metric, threshold=value * factor, value=value, unit=unit, label=words.format(value=value)
    )


def default_budget() -> Budget:
    """:data:`DEFAULT_BUDGET` parsed: the envelope's metric and threshold when none is given."""
    return parse_budget(DEFAULT_BUDGET)
