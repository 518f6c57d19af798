"""The typer application and the error boundary.

Each command lives in its own module with a ``register(app)`` function; this
module only joins them. Library errors (:class:`reliefkit.ReliefError`) become
one line on stderr and the exit code they carry (2 bad input, 1 failure).
"""

from __future__ import annotations

import importlib
import sys

import typer

from ..errors import ReliefError

app = typer.Typer(
    name="relief",
    help="reliefkit: displacement mapping, baking, rendering and bump-vs-displacement comparison.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# one module per command group, each with register(app)
_COMMAND_MODULES = ("_displace", "_demo", "_bake", "_unwrap", "_render", "_compare", "_batch")


@app.callback()
def _root() -> None:
    """reliefkit: displacement mapping, baking, rendering and bump-vs-displacement comparison."""


for _name in _COMMAND_MODULES:
    importlib.import_module(f"{__package__}.{_name}").register(app)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``relief`` console script."""
    try:
        # without standalone mode typer returns (not raises) the code of typer.Exit / Ctrl-C
        rc = app(args=argv, standalone_mode=False)
        if isinstance(rc, int) and rc:
            sys.exit(rc)
    except ReliefError as exc:
        print(f"relief: error: {exc}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        print("relief: interrupted; no partial output was left", file=sys.stderr)
        sys.exit(130)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except Exception as exc:
        # usage errors of the click that typer carries (typer vendors its own copy)
        if callable(getattr(exc, "format_message", None)) and hasattr(exc, "exit_code"):
            if _shows_help(exc):  # `relief` or `relief CMD` alone: the help is the answer
                exc.show()
                sys.exit(exc.exit_code)
            print(f"relief: error: {usage_line(exc)}", file=sys.stderr)
            sys.exit(2)
        if type(exc).__name__ == "Abort":
            sys.exit(130)
        raise


def _shows_help(exc: Exception) -> bool:
    """Whether ``exc`` is click's "no arguments, so print the help" (no_args_is_help), not a mistake."""
    return type(exc).__name__ == "NoArgsIsHelpError"


def usage_line(exc: Exception) -> str:
    """One line for a click usage error: its message and where the help is.

    Click prints Usage / Try --help / blank / Error, four lines where the
    project's rule is one; this keeps its message (which names the option
    and the bad value) and points at the command's --help.
    """
    message = " ".join(exc.format_message().split())  # click's messages may wrap
    ctx = getattr(exc, "ctx", None)
    names = []
    while ctx is not None and ctx.parent is not None:  # the root's name is the script's, not 'relief'
        names.append(ctx.info_name)
        ctx = ctx.parent
    command = " ".join(["relief", *reversed(names)])
    return f"{message.rstrip('.')} (see {command} --help)"
