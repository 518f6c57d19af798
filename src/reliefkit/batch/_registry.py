"""Job types: a name, the stage function it runs, and what its options may be.

A job type maps one name of the job file (``type = "bake"``) to one ``*_files``
function of a stage. The options a job may set are that function's parameters;
their types come from its annotations (``inspect.signature`` and
``typing.get_type_hints``), so a job file is checked against the same signature
the CLI calls, before anything runs.

The stages register lazily, by import path: ``reliefkit.batch`` does not import
Open3D (or a stage still being written) until a job of that type is planned.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import os
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .._choices import solid_texture_help
from ..errors import InputError
from ._call import settings_class
from ._tiles import TILE_OPTIONS, Tiling

__all__ = ["JobType", "register_job", "get_job_type", "job_types", "check_value", "describe_type", "describe_job_type"]

# options a job file can never set: the library's own progress callback
_NOT_OPTIONS = frozenset({"progress"})


@dataclass(frozen=True, kw_only=True)
class JobType:
    """What a job of one type runs and which options it accepts.

    Parameters
    ----------
    name : str
        The ``type`` of the job in a job file.
    func : callable
        The stage function, called as ``func(**args)`` in a worker process. It
        must be importable by its module and name there (a module-level
        function), since it travels to other processes by reference.
    outputs : dict of str to str or None
        Output parameters and their default, a template relative to the batch
        output folder (``{name}`` is the job's name), e.g. ``{"outdir": "{name}"}``.
        A parameter whose default has no suffix is a folder: every file the job
        writes in it is an output. ``None``: an optional output file, passed
        only when the job sets it.
    inputs : tuple of str
        Parameters that name input files; their content is hashed into the
        job's key, so a changed input reruns the job.
    options : dict of str to type
        Every parameter a job may set (inputs and outputs included) and its
        annotation (``Any`` where it has none).
    required : frozenset of str
        Parameters without a default (the outputs get theirs from ``outputs``).
    aliases : dict of str to str
        Other names a job file may use for a parameter (the CLI's, e.g.
        ``scale`` for compare's ``amplitude``).
    settings : type or None
        The stage's settings dataclass; `check` builds it from a job's options
        so that its own checks (ranges, known names) run before the batch does.
    tiling : Tiling or None
        How a job of this type splits into tile tasks and a stitch task
        (``tiles`` / ``tile_rows`` options, see `reliefkit.batch._tiles`);
        None: it cannot be split.
    precheck : callable or None
        ``precheck(options)`` raises `InputError` for options the stage would
        refuse that `settings` does not check (run by `check`, at plan time;
        it must not load meshes or images).
    companions : callable or None
        ``companions(args)`` gives the files a job writes beside its outputs
        (a preview, a JSON sidecar) as ``{label: absolute path}``, from its
        arguments with output paths filled in; they are checked and recorded
        as outputs (see `JobType.companions_of`).
    references : callable or None
        ``references(param, path)`` gives the files an input file names in turn
        (a scene file's meshes and textures) as ``{label: path}``; they are
        hashed into the job's key and linked to the jobs writing them like the
        input itself (see `JobType.references_of`).
    option_help : dict of str to callable
        ``--list-types``' meaning of options that are no settings field, as
        ``help()`` gives it (the CLI's help of the same option), instead of their type.
    """

    name: str
    func: Callable[..., Mapping[str, Any]]
    outputs: dict[str, str | None]
    inputs: tuple[str, ...]
    options: dict[str, Any] = field(repr=False)
    required: frozenset[str]
    aliases: dict[str, str] = field(default_factory=dict)
    settings: type | None = None
    tiling: Tiling | None = None
    precheck: Callable[[Mapping[str, Any]], None] | None = None
    companion_files: Callable[[Mapping[str, Any]], Mapping[str, str]] | None = field(default=None, repr=False)
    references: Callable[[str, str], Mapping[str, str]] | None = field(default=None, repr=False)
    option_help: dict[str, Callable[[], str]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        unknown = (set(self.outputs) | set(self.inputs)) - set(self.options)
        if unknown:
            raise InputError(
                f"job type {self.name!r}: {sorted(unknown)} are not parameters of "
                f"{_qualname(self.func)}; name inputs and outputs by its parameter names"
            )
        bad_alias = {a: p for a, p in self.aliases.items() if p not in self.options or a in self.options}
        if bad_alias:
            raise InputError(f"job type {self.name!r}: aliases {bad_alias} must map new names to parameters")
        if not self.outputs:
            raise InputError(
                f"job type {self.name!r} declares no output parameter: pass outputs={{'out': '{{name}}/file.ext'}}"
            )
        if self.tiling is not None and self.tile_folder_param is None:
            raise InputError(
                f"job type {self.name!r} is tiled but has no folder output for its tiles: "
                "give it one, e.g. outputs={'outdir': '{name}'}"
            )

    def key_name(self, param: str) -> str:
        """How job files and messages spell parameter ``param``: its alias where it has one (the CLI's name,
        ``disp_from`` for compare's ``high``), else the parameter itself; a label ``param: what`` (a file a
        scene names) keeps its ``what``."""
        head, sep, rest = param.partition(": ")
        shown = {p: a for a, p in self.aliases.items()}
        return shown.get(head, head) + sep + rest

    @property
    def keys(self) -> list[str]:
        """Every key a job may set, spelled as :meth:`key_name` spells it, in the parameters' order."""
        return [self.key_name(p) for p in self.options]

    @property
    def length_options(self) -> frozenset[str]:
        """Options that are lengths of the settings (a number of mesh units or ``N%`` of the diagonal)."""
        if self.settings is None:
            return frozenset()
        from .._settings import field_specs

        return frozenset(s.name for s in field_specs(self.settings) if s.rule.kind == "length")

    def references_of(self, param: str, path: str) -> dict[str, str]:
        """The files input ``param`` (an existing file at ``path``) names in turn: ``{label: absolute path}``.

        Raises `InputError` when the input cannot be read for them (a malformed scene file).
        """
        if self.references is None:
            return {}
        return {label: str(Path(ref).resolve()) for label, ref in self.references(param, path).items()}

    @property
    def tile_folder_param(self) -> str | None:
        """The folder output whose hidden ``.tiles`` folder holds a tiled job's tiles (the first one)."""
        return next((p for p in self.outputs if self.is_folder_output(p)), None)

    @property
    def path_params(self) -> set[str]:
        """Input and output parameters (passed to tile and stitch functions only if they name them)."""
        return set(self.inputs) | set(self.outputs)

    @property
    def function_name(self) -> str:
        """``module:qualname`` of the stage function (part of every job's key)."""
        return _qualname(self.func)

    def check(self, options: Mapping[str, Any]) -> None:
        """Build `settings` from the options that are its fields, then run `precheck`; raises
        `InputError` as they do."""
        try:
            if self.settings is not None:
                names = {f.name for f in dataclasses.fields(self.settings) if f.init}
                self.settings(**{k: v for k, v in options.items() if k in names})
            if self.precheck is not None:
                self.precheck(options)
        except (ValueError, TypeError) as exc:  # InputError is a ValueError
            raise InputError(str(exc)) from None

    def companions(self, args: Mapping[str, Any]) -> dict[str, str]:
        """The files a job with arguments ``args`` writes beside its outputs, ``{label: path}``.

        Labels are ``<output parameter>.<what>`` (``out.preview``), never a parameter.
        """
        return {} if self.companion_files is None else {k: str(v) for k, v in self.companion_files(args).items()}

    def is_folder_output(self, param: str) -> bool:
        """Whether output ``param`` (a parameter or a companion label) is a folder (its default has no suffix)."""
        default = self.outputs.get(param)
        return default is not None and not Path(default).suffix


class _Registry:
    """Job types by name; the built-in stages resolve on first use."""

    def __init__(self) -> None:
        self._types: dict[str, JobType] = {}
        self._lazy: dict[str, tuple[str, str, dict[str, Any]]] = {}

    def add(self, job_type: JobType) -> None:
        self._types[job_type.name] = job_type
        self._lazy.pop(job_type.name, None)

    def add_lazy(self, name: str, module: str, func: str, **spec: Any) -> None:
        """Register ``module.func`` on first use; a str ``options`` names a settings class there."""
        self._lazy[name] = (module, func, spec)

    def names(self) -> list[str]:
        return sorted(set(self._types) | set(self._lazy))

    def get(self, name: str) -> JobType:
        if name in self._types:
            return self._types[name]
        if name not in self._lazy:
            raise InputError(f"unknown job type {name!r}: use one of {', '.join(self.names())}")
        module, func, spec = self._lazy[name]
        try:
            stage = importlib.import_module(module)
            function = getattr(stage, func)
            spec = dict(spec)
            for key in ("options", "settings"):
                if isinstance(spec.get(key), str):
                    spec[key] = getattr(stage, spec[key])
            if "tiling" in spec:
                spec["tiling"] = _lazy_tiling(stage, spec)
            for hook in ("companions", "references"):  # a function of this module, by name
                if isinstance(spec.get(hook), str):
                    spec[hook] = getattr(importlib.import_module(__name__), spec[hook])
        except (ImportError, AttributeError) as exc:
            raise InputError(
                f"job type {name!r} is not available: {module}.{func} cannot be imported ({exc}); "
                "install or update reliefkit with that stage"
            ) from None
        # strict: a built-in declaring a name its function no longer has is a bug to see, not to drop
        register_job(name, function, **spec)
        return self._types[name]


_REGISTRY = _Registry()


def _lazy_tiling(stage: types.ModuleType, spec: dict[str, Any]) -> Tiling | None:
    """The `Tiling` of a built-in from the names of its functions; None where the stage lacks them."""
    names = spec["tiling"]
    if not all(hasattr(stage, n) for n in names.values()):
        return None  # an older stage: its jobs cannot be split, `tiles` is an unknown key
    size_default = 1024
    settings = spec.get("settings") or spec.get("options")
    if dataclasses.is_dataclass(settings):
        by_name = {f.name: f for f in dataclasses.fields(settings)}
        if "size" in by_name and by_name["size"].default is not dataclasses.MISSING:
            size_default = by_name["size"].default
    return Tiling(**{k: getattr(stage, n) for k, n in names.items()}, size_default=size_default)


def register_job(
    name: str,
    func: Callable[..., Mapping[str, Any]],
    *,
    outputs: Mapping[str, str | None],
    inputs: tuple[str, ...] | None = None,
    options: Mapping[str, Any] | type | None = None,
    aliases: Mapping[str, str] | None = None,
    settings: type | None = None,
    tiling: Tiling | None = None,
    precheck: Callable[[Mapping[str, Any]], None] | None = None,
    companions: Callable[[Mapping[str, Any]], Mapping[str, str]] | None = None,
    references: Callable[[str, str], Mapping[str, str]] | None = None,
    option_help: Mapping[str, Callable[[], str]] | None = None,
    strict: bool = True,
) -> JobType:
    """Register (or replace) the job type ``name`` running ``func``.

    Parameters
    ----------
    name : str
        The job type as written in job files.
    func : callable
        A module-level function ``func(*paths, **options) -> dict``.
    outputs : mapping of str to str or None
        Output parameters and their default template, relative to the batch
        output folder; ``{name}`` is the job's name. No suffix means a folder;
        ``None`` an optional output file.
    inputs : tuple of str, optional
        Parameters naming input files. Default: every parameter annotated with
        a path type (``os.PathLike``, ``Path``) that is not an output.
    options : mapping of str to type, a dataclass or a function, optional
        An explicit schema, parameter name to annotation. Default: the
        parameters of ``func`` (less ``progress``) and their type hints. A
        dataclass (e.g. ``BakeSettings``) or function (``quick_scene``) adds its
        fields or defaulted parameters, for a ``func`` that passes
        ``**options`` on to it.
    aliases : mapping of str to str, optional
        Other names for parameters in job files, e.g. ``{"scale": "amplitude"}``.
    settings : dataclass, optional
        Settings class checked at plan time (default: ``options`` if that is
        a dataclass), see `JobType.check`.
    tiling : Tiling, optional
        Lets jobs of this type be split into tile tasks and a stitch task;
        adds the options ``tiles`` and ``tile_rows``.
    precheck : callable, optional
        ``precheck(options)``: the stage's own checks of options that are not
        `settings` fields, run at plan time (see `JobType.precheck`).
    companions : callable, optional
        ``companions(args) -> {label: path}``: files written beside the outputs
        (see `JobType.companions`).
    option_help : mapping of str to callable, optional
        ``help()`` of options that are no settings field (see `JobType.option_help`).
    strict : bool
        Whether naming an input, alias or optional output that is not a
        parameter is an error (True) or ignored (False, for the built-ins).

    Returns
    -------
    JobType
    """
    params = inspect.signature(func).parameters
    if settings is None and isinstance(options, type) and dataclasses.is_dataclass(options):
        settings = options
    takes_settings = settings_class(func)  # the one stage pattern: func(paths..., *, settings=Settings())
    if takes_settings is not None:
        settings = settings or takes_settings
        options = options if options is not None else takes_settings
    if options is None or callable(options):
        source = options
        hints = _hints(func)
        options = {
            p.name: hints.get(p.name, Any)
            for p in params.values()
            if p.name not in _NOT_OPTIONS
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
            and not (p.name == "settings" and takes_settings is not None)
        }
        if dataclasses.is_dataclass(source):
            hints = _hints(source)
            for f in dataclasses.fields(source):
                if f.init and f.name not in options:
                    options[f.name] = hints.get(f.name, Any)
        elif source is not None:  # a function the stage passes **options on to
            hints = _hints(source)
            for p in inspect.signature(source).parameters.values():
                if p.default is not p.empty and p.name not in options:
                    options[p.name] = hints.get(p.name, Any)
    options = dict(options)
    if tiling is not None:
        clash = sorted(set(TILE_OPTIONS) & set(options))
        if clash:
            raise InputError(
                f"job type {name!r}: {clash} are parameters of {_qualname(func)} and tiling options; "
                "rename the parameters or register it without tiling"
            )
        options.update(TILE_OPTIONS)
    outputs = dict(outputs)
    aliases = dict(aliases or {})
    if not strict:
        inputs = None if inputs is None else tuple(p for p in inputs if p in options)
        aliases = {a: p for a, p in aliases.items() if p in options and a not in options}
        outputs = {p: d for p, d in outputs.items() if p in options or d is not None}
    if inputs is None:
        inputs = tuple(p for p, t in options.items() if p not in outputs and _is_path_type(t))
    required = frozenset(
        p.name for p in params.values() if p.default is p.empty and p.name in options and p.name not in outputs
    )
    job_type = JobType(
        name=name,
        func=func,
        outputs=outputs,
        inputs=tuple(inputs),
        options=options,
        required=required,
        aliases=aliases,
        settings=settings,
        tiling=tiling,
        precheck=precheck,
        companion_files=companions,
        references=references,
        option_help=dict(option_help or {}),
    )
    _REGISTRY.add(job_type)
    return job_type


def describe_job_type(name: str) -> list[tuple[str, str, str]]:
    """Every key a job of type ``name`` takes: ``(key, kind, meaning with its default)``, for ``--list-types``.

    ``kind`` is ``input`` (a file, hashed into the job's key), ``output`` (with
    its default path relative to the batch folder; a folder when it has no
    suffix) or ``option``. Options that are settings fields read their rule's
    help (units, range, default); the stage function's own keyword options read
    its signature.
    """
    from .._settings import field_specs

    job_type = get_job_type(name)
    specs = {s.name: s for s in field_specs(job_type.settings)} if job_type.settings is not None else {}
    params = inspect.signature(job_type.func).parameters
    rows = []
    for key in job_type.options:
        label = job_type.key_name(key)
        if key in job_type.inputs:
            rows.append((label, "input", "required" if key in job_type.required else "optional"))
        elif key in job_type.outputs:
            default = job_type.outputs[key]
            what = "folder" if job_type.is_folder_output(key) else "file"
            rows.append((label, "output", f"{what}, default {default!r}" if default else f"optional {what}"))
        elif key in specs:
            rows.append((label, "option", specs[key].help()))
        elif key in job_type.option_help:
            rows.append((label, "option", job_type.option_help[key]()))
        elif key in TILE_OPTIONS:
            rows.append((label, "option", "split the job into this many tile tasks and a stitch (or tile_rows = N)"))
        else:
            p = params.get(key)
            default = (
                "required"
                if p is not None and p.default is p.empty
                else f"default {p.default!r}"
                if p is not None
                else ""
            )
            rows.append((label, "option", f"{describe_type(job_type.options[key])}; {default}".rstrip("; ")))
        # a job file written with the library's names (or an older one) still reads: say which others it takes
        others = [a for a, p in job_type.aliases.items() if p == key and a != label] + ([key] if key != label else [])
        if others:
            rows[-1] = (*rows[-1][:2], f"{rows[-1][2]} (also: {', '.join(others)})")
    return rows


def get_job_type(name: str) -> JobType:
    """The job type ``name``; raises `InputError` naming the known ones if unknown."""
    return _REGISTRY.get(name)


def job_types() -> list[str]:
    """Names of every job type (built-in stages included, imported or not)."""
    return _REGISTRY.names()


def _hints(obj: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(obj)
    except Exception:  # annotations naming what only type checkers import
        return {}


def _qualname(func: Callable) -> str:
    return f"{func.__module__}:{func.__qualname__}"


def _is_path_type(tp: Any) -> bool:
    if tp is Path or tp is os.PathLike or (isinstance(tp, type) and issubclass(tp, os.PathLike)):
        return True
    if typing.get_origin(tp) is os.PathLike:
        return True
    if _is_union(tp):
        return any(_is_path_type(a) for a in typing.get_args(tp))
    return False


def _is_union(tp: Any) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType)


def check_value(value: Any, tp: Any) -> tuple[bool, Any]:
    """Check a TOML value against an annotation and convert it for the call.

    Parameters
    ----------
    value : object
        What the job file holds (str, int, float, bool, list, dict).
    tp : annotation
        The parameter's type hint: ``int``, ``float``, ``bool``, ``str``,
        path types, ``None``, ``Literal[...]``, unions, ``tuple[X, ...]``,
        ``list[X]``, ``Sequence[X]``; anything else accepts any value.

    Returns
    -------
    ok : bool
    converted : object
        The value as the function expects it (a list becomes a tuple for a
        tuple parameter, an int becomes a float for a float one).
    """
    if tp is Any or tp is inspect.Parameter.empty:
        return True, value
    if tp is None or tp is type(None):
        return value is None, value
    if _is_union(tp):
        for arg in typing.get_args(tp):
            ok, converted = check_value(value, arg)
            if ok:
                return True, converted
        return False, value
    origin = typing.get_origin(tp)
    if origin is Literal:
        # compare types too: True == 1 but a flag is not a count
        return any(value == a and type(value) is type(a) for a in typing.get_args(tp)), value
    if tp is bool:
        return isinstance(value, bool), value
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if tp is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        return ok, float(value) if ok else value
    if tp is str:
        return isinstance(value, str), value
    if _is_path_type(tp):
        return isinstance(value, (str, os.PathLike)), value
    if origin in (tuple, list) or (origin is not None and _is_sequence_origin(origin)):
        if not isinstance(value, (list, tuple)):
            return False, value
        args = typing.get_args(tp)
        if origin is tuple and args and (len(args) != 2 or args[1] is not Ellipsis):
            if len(args) != len(value):
                return False, value
            item_types = args
        else:
            item_types = (args[0] if args else Any,) * len(value)
        converted = []
        for item, item_tp in zip(value, item_types):
            ok, conv = check_value(item, item_tp)
            if not ok:
                return False, value
            converted.append(conv)
        return True, list(converted) if origin is list else tuple(converted)
    if tp in (tuple, list):  # unparametrised: any items
        return isinstance(value, (list, tuple)), tp(value) if isinstance(value, (list, tuple)) else value
    if origin in (dict, Mapping) or tp in (dict, Mapping):
        return isinstance(value, dict), value
    if isinstance(tp, type):
        return isinstance(value, tp), value
    return True, value


def _is_sequence_origin(origin: Any) -> bool:
    import collections.abc as cabc

    return origin in (cabc.Sequence, cabc.Iterable, cabc.Collection)


def describe_type(tp: Any) -> str:
    """A short human name of an annotation for error messages."""
    if tp is Any:
        return "any value"
    if tp is type(None) or tp is None:
        return "none"
    if _is_union(tp):
        return " or ".join(describe_type(a) for a in typing.get_args(tp) if a is not type(None))
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if _is_path_type(tp):
        return "a path (string)"
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
    if tp in names:
        return names[tp]
    origin = typing.get_origin(tp)
    if origin is not None:
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        return f"a list of {_plural(args[0]) if args else 'values'}"
    return getattr(tp, "__name__", str(tp))


def _plural(tp: Any) -> str:
    """What a list's items must be, in the plural ("integers", "numbers or strings")."""
    if _is_union(tp):
        return " or ".join(_plural(a) for a in typing.get_args(tp) if a is not type(None))
    names = {bool: "true or false values", int: "integers", float: "numbers", str: "strings", Any: "values"}
    if tp in names:
        return names[tp]
    if _is_path_type(tp):
        return "paths (strings)"
    if typing.get_origin(tp) is Literal:
        return "values among " + ", ".join(repr(a) for a in typing.get_args(tp))
    if typing.get_origin(tp) is not None:
        return "lists"
    return f"{getattr(tp, '__name__', str(tp))} values"


# the stages, registered by import path so that planning a displace batch does not need bake
def _displace_companions(args: Mapping[str, Any]) -> dict[str, str]:
    """A displace job's preview mesh, when it asks for one (``displace_files``'s own naming)."""
    from ..displace import preview_output

    return {"out.preview": str(preview_output(Path(args["out"])))} if args.get("preview_faces") else {}


def _render_companions(args: Mapping[str, Any]) -> dict[str, str]:
    """A render job's JSON sidecar (``render_files``'s own naming)."""
    from ..render import sidecar_path

    return {"out.json": str(sidecar_path(args["out"]))}


def _render_references(param: str, path: str) -> dict[str, str]:
    """The meshes, maps and environments a render job's scene file names (none for a mesh)."""
    from ..render import SCENE_SUFFIXES, scene_file_paths

    if param != "scene_or_mesh" or Path(path).suffix.lower() not in SCENE_SUFFIXES:
        return {}
    return scene_file_paths(path)


def _check_displace_options(options: Mapping[str, Any]) -> None:
    """What ``displace_files`` refuses beyond `DisplaceSettings` without reading a file: a solid texture's name,
    by the texture registry's own lookup."""
    solid = options.get("solid")
    if solid is not None:
        from ..textures import procedural_dims

        try:
            procedural_dims(solid)
        except InputError as exc:
            raise InputError(f"key 'solid': {exc}") from None


_REGISTRY.add_lazy(
    "displace",
    "reliefkit.displace",
    "displace_files",
    # binary PLY: welded, with per-corner UVs, 1/4 of an OBJ's size and read 2x faster by our reader
    outputs={"out": "{name}/displaced.ply"},
    aliases={"address": "address_mode", "preview": "preview_faces"},
    precheck=_check_displace_options,
    companions="_displace_companions",
    option_help={"solid": solid_texture_help},
)
_REGISTRY.add_lazy(
    "bake",
    "reliefkit.bake",
    "bake_files",
    # settings named here too: the tiling reads its size default before bake_files' signature is looked at
    outputs={"outdir": "{name}", "gltf": None},
    aliases={"out": "outdir"},  # the CLI's -o/--out
    settings="BakeSettings",
    tiling={"split": "tile_rows", "tile": "bake_tile_files", "stitch": "stitch_tiles"},
)


def _check_render_options(options: Mapping[str, Any]) -> None:
    """What ``render_files`` refuses beyond `RenderSettings`' rules (the output's and the source's kind, the maps,
    quick-form options with a scene), by render's own `check_render_options`, imported when a render job is
    planned (not with this module)."""
    from ..render import check_render_options

    check_render_options(options)


# its options are RenderSettings' fields, read from render_files' `settings` annotation
_REGISTRY.add_lazy(
    "render",
    "reliefkit.render",
    "render_files",
    outputs={"out": "{name}/render.png", "aov_dir": None},
    inputs=("scene_or_mesh", "normal_map", "height_map", "bump_map"),
    aliases={"scene": "scene_or_mesh", "mesh": "scene_or_mesh"},
    precheck=_check_render_options,
    companions="_render_companions",
    references="_render_references",
)


def _check_compare_options(options: Mapping[str, Any]) -> None:
    """What ``compare_files`` refuses beyond `CompareSettings`, checked with compare's own functions.

    The sweep axes (`parse_sweep`) and their render count (`check_sweep_size`), the metric names (`get_metric`), the
    envelope's budget (`resolve_budget`) and the maps each path needs
    (`check_sources`, spelled as job-file keys) are compare's own checks.
    """
    from ..compare import (
        check_sources,
        check_swept_settings,
        check_sweep_size,
        get_metric,
        parse_sweep,
        resolve_budget,
    )

    axes = [parse_sweep(axis) for axis in options.get("sweep", ()) if isinstance(axis, str)]
    check_sweep_size(axes, terminator_fix=bool(options.get("terminator_fix", False)))
    check_swept_settings(axes, options.get("amplitude"), spelling={"amplitude": "'scale'", "sweep": "'sweep'"})
    metrics = options.get("metrics")
    for name in metrics or ():
        get_metric(name)
    resolve_budget(
        options.get("budget"), options.get("envelope_metric"), options.get("envelope_threshold"), metrics=metrics
    )
    check_sources(
        options.get("height"),
        options.get("normal_map"),
        options.get("high"),
        spelling={"height": "height = MAP", "normal_map": "normal_map = MAP", "high": "disp_from = MESH"},
    )


# its options are CompareSettings' fields, read from compare_files' `settings` annotation; the keys are the
# CLI's names: `scale` (--scale) for the amplitude, `bump_from` and `disp_from` (--bump-from, --disp-from) for
# the meshes of the two paths, `out` (-o/--out) for the report folder
_REGISTRY.add_lazy(
    "compare",
    "reliefkit.compare",
    "compare_files",
    outputs={"outdir": "{name}"},
    aliases={"scale": "amplitude", "bump_from": "low", "disp_from": "high", "out": "outdir"},
    precheck=_check_compare_options,
)
