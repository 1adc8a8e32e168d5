"""The ``visurf`` console script and ``python -m visurf``: Ctrl-C from the first moment.

A Ctrl-C while the command's modules are still loading (numpy, vispy,
canopen: about a second) would print a KeyboardInterrupt traceback from the
import machinery. This module is the first thing the script loads (the
package's ``__init__`` imports nothing): until the command starts, SIGINT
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


def entry() -> None:
    """Run the command (Ctrl-C is a KeyboardInterrupt again from here on)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    _entry()


if __name__ == "__main__":
    entry()
