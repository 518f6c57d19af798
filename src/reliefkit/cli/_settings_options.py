"""Commands whose options come from a stage's settings dataclass (``reliefkit._settings``).

``@with_settings(DisplaceSettings)`` adds one ``--option`` per CLI field of the
settings, with the help, unit, choices, range and default its rule declares, in
its help panel, and calls the command with ``settings=`` built from what was
typed (unset options keep the settings' defaults). A rule changed in the
settings is thereby changed in the CLI too.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Iterable

from .._settings import cli_parameters, field_specs, from_options, shared_flag_parameter, shared_flags

__all__ = ["with_settings"]


def with_settings(
    settings_cls,
    *,
    skip: Iterable[str] = (),
    panel: str = "Options",
    fixed: Callable[[dict], dict] | None = None,
    precheck: Callable[[dict, dict], None] | None = None,
):
    """Decorator of a command taking ``settings`` (keyword) and its own parameters.

    Parameters
    ----------
    settings_cls : type
        A settings dataclass whose fields carry rules.
    skip : iterable of str
        Fields the command sets itself (or that make no sense on the command line).
    panel : str
        The help panel of the fields without one of their own.
    fixed : callable, optional
        ``fixed(kwargs) -> dict``: settings computed from the command's own
        parameters (e.g. ``up`` from a scene), merged over the options.
    precheck : callable, optional
        ``precheck(kwargs, given)``: runs first, with the command's own
        parameters and the settings options that were typed (``{name: value}``,
        unset ones left out), to refuse combinations before any value is
        checked (e.g. options that a scene file sets instead).
    """
    # the fields, and the flags several fields share (--light AZIMUTH,ELEVATION), come in as options
    names = [s.name for s in field_specs(settings_cls)] + [shared_flag_parameter(f) for f in shared_flags(settings_cls)]

    def wrap(func):
        sig = inspect.signature(func, eval_str=True)  # typer reads the annotations of __signature__ as they are
        own = [p for p in sig.parameters.values() if p.name != "settings"]
        extra = [p for p in cli_parameters(settings_cls, skip=skip, panel=panel) if p.name not in sig.parameters]

        @functools.wraps(func)
        def command(**kwargs):
            options = {k: kwargs.pop(k) for k in list(kwargs) if k in names and k not in sig.parameters}
            if precheck is not None:
                precheck(kwargs, {k: v for k, v in options.items() if v is not None})
            more = fixed(kwargs) if fixed is not None else {}
            return func(settings=from_options(settings_cls, options, **more), **kwargs)

        command.__signature__ = sig.replace(parameters=[*own, *extra])
        return command

    return wrap
