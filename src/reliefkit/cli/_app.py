"""The typer application and the error boundary.

Each command lives in its own module with a ``register(app)`` function; this
module only joins them, and imports a command's module only when that command
runs or shows its help (``relief --help`` lists them from their docstrings), so
that neither has to import every stage first. Library errors
(:class:`reliefkit.ReliefError`) become one line on stderr and the exit code
they carry (2 bad input, 1 failure); an interrupt becomes
:data:`INTERRUPTED` and exit code 130.

The ``relief`` console script enters through :mod:`reliefkit.cli._entry`,
which handles Ctrl-C and SIGTERM before this module is imported; :func:`main`
is the same boundary for in-process use (the tests, ``reliefkit.cli.main``).
"""

from __future__ import annotations

import ast
import difflib
import errno
import importlib
import importlib.util
import sys

import typer
from typer.core import TyperCommand, TyperGroup

from .. import _interrupt
from ..errors import ReliefError
from ._entry import INTERRUPTED, INTERRUPTED_EXIT

# command name -> the module whose register(app) defines it, in the order `relief --help` lists them
_COMMANDS = {
    "displace": "_displace",
    "demo": "_demo",
    "bake": "_bake",
    "unwrap": "_unwrap",
    "lowpoly": "_unwrap",
    "render": "_render",
    "envmap": "_render",
    "compare": "_compare",
    "batch": "_batch",
}
_LISTING = "reliefkit.listing"  # ctx.meta key: set while the root's help lists the commands
# commands that catch KeyboardInterrupt themselves and write their records after it (see reliefkit._interrupt)
_OWN_INTERRUPTS = {"batch"}
# an OSError with one of these is about the path itself (fix the path: exit code 2, as for bad input)
_LOCATION_ERRNOS = {errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOTDIR, errno.EISDIR, errno.ENOENT}


class _LazyGroup(TyperGroup):
    """The root group: a command's module is imported when the command is looked up to run.

    While the root's own help is formatted, a command not yet imported is
    listed by a stand-in carrying its docstring (read from its module's source,
    see `_docstrings`), so ``relief --help`` imports no stage at all.
    """

    def list_commands(self, ctx) -> list[str]:
        return list(_COMMANDS)

    def get_command(self, ctx, cmd_name: str):
        if cmd_name in _COMMANDS and cmd_name not in self.commands:
            if ctx.meta.get(_LISTING):
                doc = _docstrings(_COMMANDS[cmd_name]).get(cmd_name)
                if doc is not None:
                    return TyperCommand(name=cmd_name, help=doc)
            self.commands.update(_load(_COMMANDS[cmd_name]))
            if cmd_name in _OWN_INTERRUPTS:
                _interrupt.answered_by_command()
        return self.commands.get(cmd_name)

    def resolve_command(self, ctx, args):
        try:
            return super().resolve_command(ctx, args)
        except Exception as exc:
            # typer suggests close names from the commands loaded so far (none, here): suggest from all
            message = getattr(exc, "message", None)
            if isinstance(message, str) and args and self.suggest_commands and "Did you mean" not in message:
                matches = difflib.get_close_matches(args[0], list(_COMMANDS))
                if matches:
                    exc.message = f"{message.rstrip('.')}. Did you mean {', '.join(map(repr, matches))}?"
            raise

    def format_help(self, ctx, formatter) -> None:
        ctx.meta[_LISTING] = True
        try:
            super().format_help(ctx, formatter)
        finally:
            del ctx.meta[_LISTING]


def _load(module: str) -> dict:
    """The click commands that ``module``'s ``register`` defines, by name."""
    sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    importlib.import_module(f"{__package__}.{module}").register(sub)
    return dict(typer.main.get_group(sub).commands)


def _docstrings(module: str) -> dict[str, str]:
    """Command name -> docstring of its function, read from ``module``'s source without importing it.

    Only the plain form ``app.command("NAME")(FUNCTION)`` in ``register`` is
    read; a command registered any other way is missing here, and is then
    imported to be listed (slower, same help).
    """
    spec = importlib.util.find_spec(f"{__package__}.{module}")
    if spec is None or spec.origin is None:
        return {}
    try:
        with open(spec.origin, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
    except (OSError, SyntaxError, ValueError):
        return {}
    functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    found = {}
    register = functions.get("register")
    for node in ast.walk(register) if register is not None else ():
        if (
            isinstance(node, ast.Call)
            and len(node.args) == 1
            and isinstance(node.args[0], ast.Name)
            and isinstance(node.func, ast.Call)
            and isinstance(node.func.func, ast.Attribute)
            and node.func.func.attr == "command"
            and len(node.func.args) == 1
            and isinstance(node.func.args[0], ast.Constant)
            and isinstance(node.func.args[0].value, str)
        ):
            function = functions.get(node.args[0].id)
            doc = ast.get_docstring(function) if function is not None else None
            if doc:
                found[node.func.args[0].value] = doc
    return found


app = typer.Typer(
    name="relief",
    cls=_LazyGroup,
    help="reliefkit: displacement mapping, baking, rendering and bump-vs-displacement comparison.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """reliefkit: displacement mapping, baking, rendering and bump-vs-displacement comparison."""


def run(argv: list[str] | None = None) -> tuple[int, str | None]:
    """Run ``relief ARGV``; return its exit code and the line to print on stderr (None: nothing).

    Raises
    ------
    KeyboardInterrupt
        An interrupt outside the command (while typer starts); one inside it
        comes back as ``(130, INTERRUPTED)``.
    Exception
        Anything that is neither a ReliefError nor a usage error: a bug, whose
        traceback is the report.
    """
    try:
        # without standalone mode typer returns (not raises) the code of typer.Exit, and 130 for a
        # KeyboardInterrupt in a command (typer turns it into Exit(130) and prints nothing)
        rc = app(args=argv, standalone_mode=False)
    except ReliefError as exc:
        return exc.exit_code, f"relief: error: {exc}"
    except typer.Exit as exc:
        return exc.exit_code, None
    except Exception as exc:
        # usage errors of the click that typer carries (typer vendors its own copy)
        if callable(getattr(exc, "format_message", None)) and hasattr(exc, "exit_code"):
            if _shows_help(exc):  # `relief` or `relief CMD` alone: the help is the answer
                exc.show()
                return exc.exit_code, None
            return 2, f"relief: error: {usage_line(exc)}"
        if type(exc).__name__ == "Abort":  # click's answer to Ctrl-C or Ctrl-D at a prompt
            return INTERRUPTED_EXIT, INTERRUPTED
        if isinstance(exc, OSError):
            # a file-system failure that no stage turned into its own message: still one line, naming the
            # path (outputs are atomic: nothing half-written is left); exit code 2 when the path itself is
            # unusable (read-only, permission denied, not a folder), 1 otherwise, as for outputs
            where = f"{exc.filename}: " if exc.filename is not None else ""
            reason = (exc.strerror or str(exc)).lower()
            return (
                2 if exc.errno in _LOCATION_ERRNOS else 1,
                f"relief: error: {where}{reason} (check this path and its file system, then re-run)",
            )
        raise
    if rc == INTERRUPTED_EXIT:
        return INTERRUPTED_EXIT, INTERRUPTED
    return (rc if isinstance(rc, int) else 0), None


def main(argv: list[str] | None = None) -> None:
    """Run ``relief ARGV`` in this process: print its one line, if any, and exit with its code (0: return)."""
    try:
        code, line = run(argv)
    except KeyboardInterrupt:
        code, line = INTERRUPTED_EXIT, INTERRUPTED
    if line is not None:
        print(line, file=sys.stderr)
    if code:
        sys.exit(code)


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
