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
``AZIMUTH,ELEVATION``), ``names`` (several of ``choices``, as a list or as text
``"normal,height"``; kept in the order given, without repeats, as a tuple).

A field typed with a tuple of numbers among its members, such as ``int | tuple[int, int]``
(a map size ``N`` or ``(H, W)``), takes one value or that many, as a sequence or as
text ``"512,1024"``; each is checked by the field's rule.

Fields whose rules name the same ``flag`` are one CLI option, whose value is
theirs separated by commas in declaration order: ``light_azimuth`` and
``light_elevation`` with ``flag="--light"`` are ``--light AZIMUTH,ELEVATION``
(:func:`shared_flags`); each part is checked by its own field's rule.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import numbers
import types
import typing
from collections.abc import Callable, Iterable, Mapping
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
    "shared_flags",
    "shared_flag_parameter",
]


_KINDS = (None, "length", "direction", "pair", "numbers", "names")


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
        The values a text field may take (each of its names, for ``kind='names'``).
    kind : {None, 'length', 'direction', 'pair', 'numbers', 'names'}
        See the module notes; ``numbers`` takes ``count`` numbers.
    item : str, optional
        What one of a ``names`` field's names is, for its message (``"map"``:
        ``unknown map(s) ['gloss']: choose from ...``); default: the field's name.
    count : int
        Numbers in a ``numbers`` field.
    extra : tuple of str
        Words a ``length`` also accepts (``"auto"``).
    signed : bool
        A ``length`` that may be negative (an amplitude: ``-2%`` inverts the relief).
    default_help : str, optional
        What ``--help`` says the default is, where it is not a single value
        (it depends on other inputs: "0.05; 1 with a vector map").
    flag : str, optional
        The CLI flag (default ``--`` + the name with dashes).
    panel : str, optional
        The ``--help`` panel the option is listed in.
    cli : bool
        Whether the CLI offers it.
    check : callable, optional
        ``check(value) -> value``: the field's own check and conversion, for
        what bounds, choices and kinds cannot say (a colour or an image path, a
        list of pairs), or where the field's message names it as users know it
        (``"image width must be ..."``). It runs on every value but None, before
        the generic conversion (which then sees what it returned), and raises
        ``InputError``. The bounds and choices above stay the declaration that
        ``--help`` and the docs show.
    """

    help: str = ""
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] | None = None
    kind: str | None = None
    signed: bool = False
    count: int = 3
    item: str | None = None
    extra: tuple[str, ...] = ()
    default_help: str | None = None
    flag: str | None = None
    panel: str | None = None
    cli: bool = True
    check: Callable[[Any], Any] | None = None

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
        # in parentheses: square brackets are markup to rich, which would swallow them in --help
        return f"{self.describe()} (default: {self.default_text()})"

    def default_text(self) -> str:
        """The default as ``--help`` shows it (the rule's ``default_help``, else the value)."""
        return self.rule.default_help if self.rule.default_help is not None else _shown(self.default)

    def describe(self) -> str:
        """The rule's help with its unit, range and choices, without the default."""
        r = self.rule
        parts = [r.help.rstrip(".")] if r.help else []
        if r.unit:
            parts.append(r.unit)
        if r.choices and r.kind == "names":
            parts.append("any of " + ", ".join(r.choices) + ", separated by commas")
        elif r.choices:
            parts.append("one of " + ", ".join(r.choices))
        if r.bounds():
            parts.append(r.bounds())
        if r.kind == "length":
            parts.append(
                "a length in mesh units or N% of the bounding-box diagonal"
                + (f", or {' or '.join(r.extra)}" if r.extra else "")
            )
        if r.kind == "direction":
            parts.append("an axis (x, y, z, -x, ...) or three numbers x,y,z")
        return "; ".join(parts)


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


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict[str, Any]:
    # once per class: evaluating the annotations (and the rules in them) costs about a millisecond, and
    # every settings instance (a sweep makes one per point) is checked with them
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
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise InputError(f"{name} must be three finite numbers x,y,z or an axis ({', '.join(AXES)}); got {value!r}")
    if not any(v):
        raise InputError(
            f"{name} must not be the zero vector: give three numbers x,y,z, not all zero, or an axis "
            f"({', '.join(AXES)}); got {value!r}"
        )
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


def _names(name: str, value: Any, rule: Rule) -> tuple[str, ...]:
    """A ``names`` field's value (text ``"a,b"`` or a sequence) as a tuple of known names, in order, once each."""
    parts = value.split(",") if isinstance(value, str) else list(value) if isinstance(value, (tuple, list)) else None
    if parts is None or not all(isinstance(p, str) for p in parts):
        raise InputError(f"{name} must be names separated by commas or a list of names, got {value!r}")
    names = tuple(dict.fromkeys(p.strip() for p in parts if p.strip()))
    unknown = [n for n in names if n not in (rule.choices or ())]
    if unknown:
        what = f"{rule.item}(s)" if rule.item else name
        raise InputError(f"unknown {what} {unknown!r}: choose from {', '.join(rule.choices or ())}")
    return names


def _tuple_member(members: tuple) -> Any:
    """The tuple of numbers among a field type's members (``tuple[int, int]`` in ``int | tuple[int, int]``), or None."""
    return next(
        (
            m
            for m in members
            if typing.get_origin(m) is tuple
            and typing.get_args(m)
            and all(a in (int, float, Ellipsis) for a in typing.get_args(m))
        ),
        None,
    )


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
    if rule.check is not None:
        value = rule.check(value)
    if rule.kind == "names":
        return _names(name, value, rule)
    many = _tuple_member(members)
    if many is not None and (isinstance(value, (tuple, list)) or (isinstance(value, str) and "," in value)):
        parts = value.split(",") if isinstance(value, str) else list(value)
        types_ = typing.get_args(many)
        if types_[-1:] == (Ellipsis,):
            types_ = types_[:1] * len(parts)
        if len(parts) != len(types_):
            raise InputError(f"{name} must be one value or {len(types_)} separated by commas, got {value!r}")
        return tuple(_convert(name, p.strip() if isinstance(p, str) else p, t, rule) for p, t in zip(parts, types_))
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
        negative = rule.signed and (
            value.strip().startswith("-") if isinstance(value, str) else isinstance(value, numbers.Real) and value < 0
        )
        magnitude = (value.strip()[1:] if isinstance(value, str) else -value) if negative else value
        try:
            parsed = parse_length(magnitude, 1.0, name=name)  # refuses garbage, negatives, NaN
            parsed = -parsed if negative else parsed
            _check_range(name, parsed * (100.0 if percent else 1.0), rule)
        except InputError:  # one message for every way a length can be wrong, with what it may be
            bounds = f" {rule.bounds()}" if rule.bounds() else ""
            extra = f", or {' or '.join(rule.extra)}" if rule.extra else ""
            raise InputError(
                f"{name} must be a length{bounds}, in mesh units or N% of the bounding-box diagonal "
                f"(e.g. 0.01 or 0.5%){extra}; got {value!r}"
            ) from None
        return value.strip() if percent else float(parsed)
    if bool in members:
        if isinstance(value, bool):
            return value
        raise InputError(f"{name} must be true or false, got {value!r}")
    # numbers.Real: numpy scalars (an np.int64 read from an array) are numbers too
    if int in members and float not in members:
        if isinstance(value, bool) or not isinstance(value, (numbers.Real, str)):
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
        if isinstance(value, bool) or not isinstance(value, (numbers.Real, str)):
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


def shared_flags(cls) -> dict[str, list[FieldSpec]]:
    """The CLI fields of ``cls`` that share one flag, by flag (``{"--light": [light_azimuth, light_elevation]}``).

    Such a flag is one option taking the fields' values separated by commas, in
    declaration order; its parameter is named after it (:func:`shared_flag_parameter`).
    """
    by_flag: dict[str, list[FieldSpec]] = {}
    for spec in field_specs(cls):
        if spec.rule.cli:
            by_flag.setdefault(spec.flag, []).append(spec)
    return {flag: group for flag, group in by_flag.items() if len(group) > 1}


def shared_flag_parameter(flag: str) -> str:
    """The keyword a shared flag's value comes in: ``"--light"`` -> ``"light"``."""
    return flag.lstrip("-").replace("-", "_")


def _metavar(group: list[FieldSpec]) -> str:
    """``AZIMUTH,ELEVATION`` for light_azimuth, light_elevation: the names less their common words, in capitals."""
    names = [s.name for s in group]
    prefix = names[0]
    for name in names[1:]:
        while not name.startswith(prefix):
            prefix = prefix[:-1]
    prefix = prefix[: prefix.rfind("_") + 1]  # whole words only
    return ",".join(name[len(prefix) :].upper() for name in names)


def _shared_help(group: list[FieldSpec]) -> str:
    """One shared flag's help: what each of its values is, and their defaults."""
    shown = [s.default_text() for s in group]
    plain = not any(" " in d or "," in d for d in shown)
    default = ",".join(shown) if plain else "; ".join(f"{s.name}: {d}" for s, d in zip(group, shown))
    return ". ".join(s.describe() for s in group) + f" (default: {default})"


def _split_shared(flag: str, group: list[FieldSpec], value: Any) -> dict[str, Any]:
    """A shared flag's text as ``{field: part}``, each part for its field's own rule to check."""
    parts = value.split(",") if isinstance(value, str) else list(value) if isinstance(value, (tuple, list)) else [value]
    if len(parts) != len(group):
        units = {s.rule.unit for s in group}
        unit = f" in {units.pop()}" if len(units) == 1 and "" not in units else ""
        raise InputError(
            f"{flag} must be {_metavar(group)}, {len(group)} numbers separated by commas{unit}; got {value!r}"
        )
    return {s.name: p.strip() if isinstance(p, str) else p for s, p in zip(group, parts)}


def cli_parameters(cls, *, skip: Iterable[str] = (), panel: str | None = None) -> list[inspect.Parameter]:
    """Keyword parameters for a typer command, one per CLI field of ``cls`` (not in ``skip``).

    Each option defaults to None, which means "the settings' default" (shown
    in the help), so that :func:`from_options` passes only what was typed.
    Texts of the special kinds (lengths, directions, pairs) are parsed by the
    settings' own check. Fields sharing a flag (:func:`shared_flags`) are one
    text option, where the first of them is declared.
    """
    import typer

    skip = set(skip)
    groups = shared_flags(cls)
    shared = {s.name: flag for flag, group in groups.items() for s in group}
    params = []
    for spec in field_specs(cls):
        if spec.name in skip or not spec.rule.cli:
            continue
        if spec.name in shared:
            flag = shared[spec.name]
            group = groups[flag]
            if spec.name == group[0].name:
                option = typer.Option(
                    None,
                    flag,
                    metavar=_metavar(group),
                    help=_shared_help(group),
                    rich_help_panel=group[0].rule.panel or panel,
                    show_default=False,
                )
                params.append(
                    inspect.Parameter(
                        shared_flag_parameter(flag),
                        inspect.Parameter.KEYWORD_ONLY,
                        default=option,
                        annotation=typing.Optional[str],
                    )
                )
            continue
        _, members = _optional(spec.type)
        # text for what typer cannot parse alone ("2%", "z", "normal,height", a size "512,1024"): the
        # settings' check converts it, with its own one-line message
        if spec.rule.kind is not None or spec.rule.choices is not None or _tuple_member(members) is not None:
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
        option = typer.Option(
            None, *decls, help=spec.help(), rich_help_panel=spec.rule.panel or panel, show_default=False
        )
        params.append(
            inspect.Parameter(spec.name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=annotation)
        )
    return params


def from_options(cls, options: Mapping[str, Any], **fixed: Any):
    """``cls(**...)`` from CLI values: the fields that were given (not None), then ``fixed``.

    A shared flag's value (under :func:`shared_flag_parameter`'s name) gives its fields, one part each.

    Raises
    ------
    InputError
        A shared flag without one part per field (``--light 45``), or what the settings refuse.
    """
    names = {s.name for s in field_specs(cls)}
    given = {k: v for k, v in options.items() if k in names and v is not None}
    for flag, group in shared_flags(cls).items():
        value = options.get(shared_flag_parameter(flag))
        if value is not None:
            given.update(_split_shared(flag, group, value))
    return cls(**{**given, **fixed})


def settings_table(cls) -> str:
    """A Markdown table of the fields of ``cls``: name, CLI flag, meaning with unit, range and default."""
    rows = ["| field | option | meaning |", "| --- | --- | --- |"]
    for spec in field_specs(cls):
        flag = f"`{spec.flag}`" if spec.rule.cli else ""
        rows.append(f"| `{spec.name}` | {flag} | {spec.help().replace('|', '/')} |")
    return "\n".join(rows) + "\n"
