"""Settings fields that declare their own rules, read by the library, the CLI, batch and the docs.

A stage's settings are a frozen dataclass whose fields carry a :class:`Rule` in
their annotation (PEP 593)::

    @dataclass(frozen=True, kw_only=True)
    class BakeSettings:
        size: Annotated[int, Rule(lo=1, hi=32768, unit="px", help="Map width and height")] = 2048

        def __post_init__(self) -> None:
            check_settings(self)

so that one declaration gives:

- the library's check (:func:`check_settings`: a bad value is an ``InputError``
  naming the field, what it must be and what it got; values given as text, as
  the CLI and job files give them, are converted: ``"2%"`` stays a length,
  ``"z"`` or ``"0,0,1"`` becomes a direction);
- the CLI's options (:func:`cli_parameters`: flag, help with unit, choices and
  default, help panel) and the settings back from them (:func:`from_options`);
- batch's plan-time check (the job's keys build the settings, so the same
  rule refuses the same value);
- the docs (:func:`settings_table`, one row per field).

Kinds of values beyond plain numbers and text: ``length`` (mesh units, or a
percentage of the bounding-box diagonal written ``"N%"``), ``direction``
(an axis name ``x``, ``-y``, ... or three numbers), ``pair`` (two numbers such as
``AZIMUTH,ELEVATION``).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ._choices import AXES
from .errors import InputError, check_choice

__all__ = [
    "Rule",
    "FieldSpec",
    "check_settings",
    "field_specs",
    "cli_parameters",
    "from_options",
    "settings_table",
    "parse_direction",
]


_KINDS = (None, "length", "direction", "pair", "numbers")


@dataclass(frozen=True)
class Rule:
    """What a settings field may be, and how it is shown.

    Parameters
    ----------
    help : str
        One line for ``--help`` and the docs (without the default: that is added).
    unit : str
        The unit of a number (``"px"``, ``"mesh units"``, ``"degrees"``).
    lo, hi : float, optional
        Inclusive bounds; ``lo_open`` / ``hi_open`` make them exclusive.
    choices : tuple of str, optional
        The values a text field may take.
    kind : {None, 'length', 'direction', 'pair', 'numbers'}
        See the module notes; ``numbers`` takes ``count`` numbers.
    count : int
        Numbers in a ``numbers`` field.
    extra : tuple of str
        Words a ``length`` also accepts (``"auto"``).
    default_help : str, optional
        What ``--help`` says the default is, where it is not a single value
        (it depends on other inputs: "0.05; 1 with a vector map").
    flag : str, optional
        The CLI flag (default ``--`` + the name with dashes).
    panel : str, optional
        The ``--help`` panel the option is listed in.
    cli : bool
        Whether the CLI offers it.
    """

    help: str = ""
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    kind: str | None = None
    count: int = 3
    extra: tuple[str, ...] = ()
    default_help: str | None = None
    flag: str | None = None
    panel: str | None = None
    cli: bool = True

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"unknown rule kind {self.kind!r}")

    def bounds(self) -> str:
        """The range in words: ``"between 1 and 64"``, ``"> 0"``, ``"in (0, 180)"``; empty without bounds."""
        lo, hi = self.lo, self.hi
        if lo is None and hi is None:
            return ""
        if hi is None:
            return f"{'>' if self.lo_open else '>='} {lo:g}"
        if lo is None:
            return f"{'<' if self.hi_open else '<='} {hi:g}"
        if not (self.lo_open or self.hi_open):
            return f"between {lo:g} and {hi:g}"
        return f"in {'(' if self.lo_open else '['}{lo:g}, {hi:g}{')' if self.hi_open else ']'}"


@dataclass(frozen=True)
class FieldSpec:
    """One settings field as the CLI, batch and docs see it."""

    name: str
    type: Any
    default: Any
    rule: Rule

    @property
    def flag(self) -> str:
        return self.rule.flag or "--" + self.name.replace("_", "-")

    def help(self) -> str:
        """The rule's help with its unit, range, choices and default."""
        r = self.rule
        parts = [r.help.rstrip(".")] if r.help else []
        if r.unit:
            parts.append(r.unit)
        if r.choices:
            parts.append("one of " + ", ".join(r.choices))
        if r.bounds():
            parts.append(r.bounds())
        if r.kind == "length":
            parts.append("a length in mesh units or N% of the bounding-box diagonal"
                         + (f", or {' or '.join(r.extra)}" if r.extra else ""))
        if r.kind == "direction":
            parts.append("an axis (x, y, z, -x, ...) or three numbers x,y,z")
        text = "; ".join(parts)
        shown = r.default_help if r.default_help is not None else _shown(self.default)
        # in parentheses: square brackets are markup to rich, which would swallow them in --help
        return f"{text} (default: {shown})"


def _shown(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (tuple, list)):
        return ",".join(_shown(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _rule_and_type(hint: Any) -> tuple[Rule, Any]:
    """The Rule in an ``Annotated[...]`` hint (an empty one without) and the bare type."""
    if typing.get_origin(hint) is typing.Annotated:
        base, *meta = typing.get_args(hint)
        rule = next((m for m in meta if isinstance(m, Rule)), Rule())
        return rule, base
    return Rule(), hint


def field_specs(cls) -> list[FieldSpec]:
    """The init fields of settings class ``cls`` with their rules, in declaration order."""
    hints = _hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        rule, base = _rule_and_type(hints.get(f.name, Any))
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        else:
            default = None
        specs.append(FieldSpec(name=f.name, type=base, default=default, rule=rule))
    return specs


def _optional(tp: Any) -> tuple[bool, tuple]:
    """Whether ``tp`` admits None, and its other members."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        return type(None) in args, tuple(a for a in args if a is not type(None))
    return tp is type(None), (tp,)


def parse_direction(value: Any, name: str = "direction") -> tuple[float, float, float]:
    """An axis name (``"z"``, ``"-y"``) or three numbers (text ``"0,0,1"`` or a sequence) as a unit tuple."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text in AXES:
            return AXES[text]
        parts = text.split(",")
    else:
        parts = list(value) if isinstance(value, (tuple, list)) else [value]
    try:
        v = tuple(float(p) for p in parts)
    except (TypeError, ValueError):
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v) or not any(v):
        raise InputError(f"{name} must be an axis ({', '.join(AXES)}) or three numbers x,y,z, not all zero; "
                         f"got {value!r}")
    n = math.sqrt(sum(x * x for x in v))
    return tuple(float(x / n) for x in v)  # type: ignore[return-value]


def _numbers(value: Any, count: int, name: str, what: str) -> tuple[float, ...]:
    parts = value.split(",") if isinstance(value, str) else list(value) if isinstance(value, (tuple, list)) else []
    try:
        v = tuple(float(p) for p in parts)
    except (TypeError, ValueError):
        v = ()
    if len(v) != count or not all(math.isfinite(x) for x in v):
        raise InputError(f"{name} must be {what}; got {value!r}")
    return v


def _check_range(name: str, value: float, rule: Rule) -> None:
    lo, hi = rule.lo, rule.hi
    if lo is not None and (value < lo or (rule.lo_open and value == lo)):
        raise InputError(f"{name} must be {rule.bounds()}{' ' + rule.unit if rule.unit else ''}, got {value:g}")
    if hi is not None and (value > hi or (rule.hi_open and value == hi)):
        raise InputError(f"{name} must be {rule.bounds()}{' ' + rule.unit if rule.unit else ''}, got {value:g}")


def _convert(name: str, value: Any, tp: Any, rule: Rule) -> Any:
    """``value`` checked against ``tp`` and ``rule`` and converted (text from the CLI or a job file included)."""
    allows_none, members = _optional(tp)
    if value is None:
        if allows_none:
            return None
        raise InputError(f"{name} must be given (it has no 'none')")
    if rule.choices is not None:
        check_choice(name, value, rule.choices)
        return value
    if rule.kind == "direction":
        return parse_direction(value, name)
    if rule.kind == "pair":
        return _numbers(value, 2, name, "two numbers a,b" + (f" ({rule.help})" if rule.help else ""))
    if rule.kind == "numbers":
        return _numbers(value, rule.count, name, f"{rule.count} numbers separated by commas")
    if rule.kind == "length":
        if isinstance(value, str) and value.strip() in rule.extra:
            return value.strip()
        from ._units import parse_length

        percent = isinstance(value, str) and value.strip().endswith("%")
        try:
            parsed = parse_length(value, 1.0, name=name)  # refuses garbage, negatives, NaN
            _check_range(name, parsed * (100.0 if percent else 1.0), rule)
        except InputError:  # one message for every way a length can be wrong, with what it may be
            bounds = f" {rule.bounds()}" if rule.bounds() else ""
            extra = f", or {' or '.join(rule.extra)}" if rule.extra else ""
            raise InputError(f"{name} must be a length{bounds}, in mesh units or N% of the bounding-box diagonal "
                             f"(e.g. 0.01 or 0.5%){extra}; got {value!r}") from None
        return value.strip() if percent else parsed
    if bool in members:
        if isinstance(value, bool):
            return value
        raise InputError(f"{name} must be true or false, got {value!r}")
    if int in members and float not in members:
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise InputError(f"{name} must be a whole number, got {value!r}")
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"{name} must be a whole number, got {value!r}") from None
        if not math.isfinite(number) or number != int(number):
            raise InputError(f"{name} must be a whole number, got {value!r}")
        _check_range(name, number, rule)
        return int(number)
    if float in members:
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise InputError(f"{name} must be a number, got {value!r}")
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"{name} must be a number, got {value!r}") from None
        if not math.isfinite(number):
            raise InputError(f"{name} must be a finite number, got {value!r}")
        _check_range(name, number, rule)
        return number
    return value


def check_settings(obj: Any) -> None:
    """Check and convert every field of settings instance ``obj`` by its rule (call from ``__post_init__``).

    Raises
    ------
    InputError
        The first field that breaks its rule, named as the field.
    """
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        rule, base = _rule_and_type(hints.get(f.name, Any))
        value = getattr(obj, f.name)
        converted = _convert(f.name, value, base, rule)
        if converted is not value:
            object.__setattr__(obj, f.name, converted)


def cli_parameters(cls, *, skip: Iterable[str] = (), panel: str | None = None) -> list[inspect.Parameter]:
    """Keyword parameters for a typer command, one per CLI field of ``cls`` (not in ``skip``).

    Each option defaults to None, which means "the settings' default" (shown
    in the help), so that :func:`from_options` passes only what was typed.
    Texts of the special kinds (lengths, directions, pairs) are parsed by the
    settings' own check.
    """
    import typer

    skip = set(skip)
    params = []
    for spec in field_specs(cls):
        if spec.name in skip or not spec.rule.cli:
            continue
        _, members = _optional(spec.type)
        if spec.rule.kind is not None or spec.rule.choices is not None:
            annotation: Any = typing.Optional[str]
        elif bool in members:
            annotation = typing.Optional[bool]
        elif int in members and float not in members:
            annotation = typing.Optional[int]
        elif float in members:
            annotation = typing.Optional[float]
        else:
            annotation = typing.Optional[str]
        flag = spec.flag
        decls = [f"{flag}/--no-{flag[2:]}"] if bool in members and spec.rule.kind is None else [flag]
        option = typer.Option(None, *decls, help=spec.help(), rich_help_panel=spec.rule.panel or panel,
                              show_default=False)
        params.append(inspect.Parameter(spec.name, inspect.Parameter.KEYWORD_ONLY, default=option,
                                        annotation=annotation))
    return params


def from_options(cls, options: Mapping[str, Any], **fixed: Any):
    """``cls(**...)`` from CLI values: the fields that were given (not None), then ``fixed``."""
    names = {s.name for s in field_specs(cls)}
    given = {k: v for k, v in options.items() if k in names and v is not None}
    return cls(**{**given, **fixed})


def settings_table(cls) -> str:
    """A Markdown table of the fields of ``cls``: name, CLI flag, meaning with unit, range and default."""
    rows = ["| field | option | meaning |", "| --- | --- | --- |"]
    for spec in field_specs(cls):
        flag = f"`{spec.flag}`" if spec.rule.cli else ""
        rows.append(f"| `{spec.name}` | {flag} | {spec.help().replace('|', '/')} |")
    return "\n".join(rows) + "\n"
