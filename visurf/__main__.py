"""The ``visurf`` console script and ``python -m visurf``: Ctrl-C from the first moment.

A Ctrl-C while the command's modules are still loading (numpy, numba, scipy:
about a second) must not reach them as a KeyboardInterrupt: the import
machinery prints a traceback, and some packages lose it (numba reports an
ImportError or a RuntimeError, importlib's module-lock callback swallows it
and the command then runs to its end and exits 0). This module is the first
thing the script loads (the package's ``__init__`` imports nothing): until
the command's arguments are parsed (every command module imported), SIGINT
ends the process at once with the documented line and code; then
:func:`visurf.cli.main` takes over (its own handling, then
:func:`visurf.cli.entry`).
"""

import os
import signal
import sys


def _interrupted(signum: int, frame: object) -> None:
    sys.stderr.write("visurf: interrupted\n")
    os._exit(130)


signal.signal(signal.SIGINT, _interrupted)

from visurf.cli import entry as _entry  # noqa: E402 (after the handler, on purpose)


def _command_starts() -> None:
    """Ctrl-C is a KeyboardInterrupt again from here on: the command handles it."""
    signal.signal(signal.SIGINT, signal.default_int_handler)


def entry() -> None:
    """Run the command; Ctrl-C ends it at once until its arguments are parsed."""
    _entry(on_parsed=_command_starts)


if __name__ == "__main__":
    entry()
