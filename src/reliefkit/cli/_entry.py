"""The ``relief`` console script: Ctrl-C and SIGTERM answered from the first moment.

Importing typer, numpy and a stage takes from a fraction of a second to several
seconds, and a Ctrl-C meanwhile used to end in a KeyboardInterrupt traceback
(or, inside Open3D's import, in "ImportError: initialization failed"). This
module imports only the standard library: :func:`main` installs its handlers
first and imports the application inside the ``try`` that turns an interrupt
into the one line :data:`INTERRUPTED` and exit code 130.

A run that saw SIGINT or SIGTERM exits 130 however it ended: whatever error the
interrupt caused on its way out (an import cut short, a library that wrapped the
KeyboardInterrupt) is the interrupt, not a failure of its own. Outputs are
atomic (``reliefkit._atomic``), so nothing half-written is left behind.
"""

from __future__ import annotations

import os
import signal
import sys

from .. import _interrupt

__all__ = ["main", "INTERRUPTED", "INTERRUPTED_EXIT"]

#: The one line an interrupted command prints; its exit code is 130, as a shell reports SIGINT.
INTERRUPTED = "relief: interrupted; no partial output was left"
INTERRUPTED_EXIT = 130
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Interrupts:
    """The SIGINT/SIGTERM handler of one run: it notes the signal (``reliefkit._interrupt``) and raises KeyboardInterrupt.

    Once the run's outcome is settled (:meth:`settle`) both signals are ignored:
    the one line is being printed, and Python's finalisation would otherwise
    put back the default action and let a late Ctrl-C kill the process.
    """

    def __init__(self) -> None:
        self.settled = False
        _interrupt.forget()

    @property
    def seen(self) -> int | None:
        """The first signal's number, None if none came."""
        return _interrupt.requested()

    def __call__(self, signum: int, frame: object) -> None:
        _interrupt.note_signal(signum)  # kept even if a library swallows the KeyboardInterrupt
        if not self.settled:
            raise KeyboardInterrupt

    def install(self) -> None:
        for sig in _SIGNALS:
            signal.signal(sig, self)

    def settle(self) -> None:
        self.settled = True
        for sig in _SIGNALS:
            signal.signal(sig, signal.SIG_IGN)


def main(argv: list[str] | None = None) -> int:
    """Run ``relief ARGV`` (default: the command line) and return its exit code.

    Returns
    -------
    int
        0, 2 (bad input or usage), 1 (failure while working).

    Notes
    -----
    An interrupted run (SIGINT or SIGTERM) does not return: it prints
    :data:`INTERRUPTED` and ends the process with exit code 130 at once
    (``os._exit``, after flushing stdout and stderr), skipping the interpreter's
    teardown, which has nothing left to do for it (``relief batch``, which answers
    interrupts itself, returns its 130 instead). A run that returns leaves
    SIGINT and SIGTERM ignored: the process is about to exit. In-process use
    (tests) wants :func:`reliefkit.cli.main` instead.
    """
    interrupts = _Interrupts()
    try:
        interrupts.install()
        from ._app import run  # typer, rich and the command modules: after the handlers

        code, line = run(argv)
        interrupts.settle()
    except BaseException as exc:
        interrupts.settle()  # first: a second Ctrl-C must not cut this report short
        if interrupts.seen is not None or isinstance(exc, KeyboardInterrupt):
            code, line = INTERRUPTED_EXIT, INTERRUPTED
        elif isinstance(exc, SystemExit):
            code, line = (exc.code if isinstance(exc.code, int) else 1 if exc.code else 0), None
        else:
            raise  # a bug: its traceback is the report
    if interrupts.seen is not None and not (code == INTERRUPTED_EXIT and line is not None):
        # the signal is why the run failed, or it was swallowed on the way and the run went on: either
        # way this run was interrupted (a command's own interrupt line, as batch's, is kept)
        code, line = INTERRUPTED_EXIT, INTERRUPTED
    if line is not None:
        try:
            print(line, file=sys.stderr, flush=True)
        except (OSError, ValueError):  # stderr closed or a broken pipe: the exit code still tells
            pass
    interrupted = interrupts.seen is not None or (code == INTERRUPTED_EXIT and line == INTERRUPTED)
    if interrupted and _interrupt.raises_again():
        # end now: the outputs are already cleaned up, and the teardown of a library whose import the
        # interrupt cut short can misbehave (Open3D's then prints a memory report and exits 1); not for a
        # command that answers interrupts itself (batch), whose clean-up may still be due at exit
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(code)
    return code
