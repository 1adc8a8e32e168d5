"""The ``visurf`` command line.

Each subcommand lives in its own module ``visurf/cli/_<name>.py`` exposing
``register(subparsers) -> None``; the module adds its parser and sets
``func`` (``(args) -> int``, the exit code) with ``parser.set_defaults``.
To add a subcommand, add its module name to :data:`SUBCOMMANDS`.

Exit codes, for every subcommand:

* 0: done;
* 1: the job failed (a device fault, a disk that filled up mid-run, a bug):
  one line on stderr saying why;
* 2: a user mistake, anything fixable in what was passed (a bad option or
  value, a bad, missing or unreadable file, an output path that cannot be
  written): one line naming the file, path or option, the reason and what to do;
* 130: interrupted (Ctrl-C at any moment: ``visurf: interrupted``).

No traceback reaches the terminal, from the main thread, other threads or log
records, unless ``--debug`` (or ``VISURF_DEBUG=1``) asks for one.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import logging
import os
import select
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from types import FrameType
from typing import Any

from visurf._atomic import DISK_ERRNOS
from visurf.errors import VisurfError

SUBCOMMANDS: tuple[str, ...] = (
    "_demo",
    "_launch",
    "_record",
    "_replay",
    "_info",
    "_render",
    "_export",
    "_node",
    "_topic",
    "_plot",
    "_can",
    "_experiment",
)

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: The reader of the output went away (``visurf info rec.mcap | head``): ended
#: quietly, as a program that SIGPIPE ends is reported by the shell (128 + 13).
EXIT_OUTPUT_CLOSED = 141
#: Set to 1 for tracebacks, as ``--debug`` does.
DEBUG_ENV = "VISURF_DEBUG"

#: OSError classes that mean "the path you gave" even without an errno.
_PATH_ERRORS = (
    FileNotFoundError,
    NotADirectoryError,
    IsADirectoryError,
    PermissionError,
    FileExistsError,
)
#: OSErrors that mean "the path you gave": a user mistake.
_PATH_ERRNOS = frozenset(
    {errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.EPERM, errno.EEXIST,
     errno.EROFS, errno.ENAMETOOLONG, errno.ELOOP}
)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="visurf", description="ViSurf: direct, haptic free-form surface modelling."
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument(
        "--debug", action="store_true", help=f"show tracebacks (also {DEBUG_ENV}=1)"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in SUBCOMMANDS:
        importlib.import_module(f"visurf.cli.{name}").register(subparsers)
    for sub in subparsers.choices.values():  # after the subcommand too: visurf launch X --debug
        sub.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    return parser


def main(
    argv: Sequence[str] | None = None, *, on_parsed: Callable[[], object] | None = None
) -> int:
    """Run the ``visurf`` command; returns the process exit code (never raises but
    ``SystemExit`` from ``--help``/usage errors, which carries 0 or 2).

    Args:
        argv: the arguments (default ``sys.argv[1:]``).
        on_parsed: called once every command module is imported and the
            arguments are parsed, just before the command runs (the console
            script hands Ctrl-C to the command there).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    command = next((a for a in argv if not a.startswith("-")), "")
    with _quiet_threads(debug):
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            command = args.command
            if on_parsed is not None:
                on_parsed()
            _configure_logging(args.verbose, debug)
            return int(args.func(args))
        except KeyboardInterrupt:
            print("visurf: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        except SystemExit:
            raise
        except BaseException as err:  # every other ending is one line and a code
            if isinstance(err, BrokenPipeError) and _stdout_closed():
                return EXIT_OUTPUT_CLOSED
            code, line = classify(err)
            if debug:
                logging.getLogger("visurf").exception("visurf %s failed", command)
            print(f"visurf {command}: {line}", file=sys.stderr)
            return code


def entry(*, on_parsed: Callable[[], object] | None = None) -> None:
    """The console script: :func:`main` (``on_parsed`` passed on), then exit at once
    with its code.

    The job has closed its files and ended its threads when ``main``
    returns; the interpreter's own shutdown (atexit handlers, module teardown)
    is skipped: it resets SIGINT to the default action while it runs, so a
    Ctrl-C then killed the process silently instead of ending in 130. Worker
    processes still running (a deform worker a stopped run let go without
    waiting) are ended here, as that shutdown would have: none outlives the
    command holding its output open.
    """
    code = main(on_parsed=on_parsed)
    signal.signal(signal.SIGINT, _interrupted_at_exit)
    _end_children()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def classify(err: BaseException) -> tuple[int, str]:
    """The exit code and the one line for an error that ended a command."""
    text = _one_line(err)
    if isinstance(err, VisurfError):
        return (EXIT_USAGE if isinstance(err, ValueError) else EXIT_FAILED), f"error: {text}"
    if isinstance(err, OSError):
        where = f"{err.filename}: " if err.filename else ""
        reason = err.strerror or text
        if err.errno in DISK_ERRNOS:
            return EXIT_FAILED, f"error: {where}{reason} (the disk is full or failing)"
        if err.errno in _PATH_ERRNOS or isinstance(err, _PATH_ERRORS):
            return EXIT_USAGE, f"error: {where}{reason}; check the path"
        return EXIT_FAILED, f"error: {where}{reason}"
    if isinstance(err, MemoryError):
        return EXIT_FAILED, "error: out of memory (the job needs more than this machine has)"
    return EXIT_FAILED, (
        f"internal error: {type(err).__name__}: {text} (a bug; --debug shows the traceback)"
    )


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


class _OneLineFormatter(logging.Formatter):
    """Log records with an exception get its type and message, never the traceback."""

    def formatException(self, ei: Any) -> str:  # noqa: N802 (logging's name)
        return ""

    def format(self, record: logging.LogRecord) -> str:
        exc = record.exc_info
        record.exc_info, record.exc_text = None, None
        try:
            line = super().format(record)
        finally:
            record.exc_info = exc
        if exc and exc[1] is not None:
            line += f" ({type(exc[1]).__name__}: {_one_line(exc[1])})"
        return line


def _configure_logging(verbose: int, debug: bool) -> None:
    handler = logging.StreamHandler()
    pattern = "%(levelname)s %(name)s: %(message)s"
    handler.setFormatter(logging.Formatter(pattern) if debug else _OneLineFormatter(pattern))
    # a no-op where logging is set up already (pytest, an embedding program)
    logging.basicConfig(level=logging.WARNING - 10 * min(verbose, 2), handlers=[handler])


@contextlib.contextmanager
def _quiet_threads(debug: bool) -> Iterator[None]:
    """While a command runs, an exception ending another thread (or an unraisable one)
    prints one line, not a traceback; the hooks are put back afterwards."""
    if debug:
        yield
        return

    def thread_hook(args: threading.ExceptHookArgs) -> None:
        if args.exc_type is SystemExit:
            return
        name = args.thread.name if args.thread is not None else "a thread"
        print(f"visurf: {name} failed: {_one_line(args.exc_value or args.exc_type())}",
              file=sys.stderr)  # fmt: skip

    def unraisable_hook(args: Any) -> None:
        print(f"visurf: ignored: {_one_line(args.exc_value)}", file=sys.stderr)

    saved = threading.excepthook, sys.unraisablehook
    threading.excepthook, sys.unraisablehook = thread_hook, unraisable_hook
    try:
        yield
    finally:
        threading.excepthook, sys.unraisablehook = saved


#: How long a worker process has to end after SIGTERM before it is killed.
CHILD_GRACE_S = 2.0


def _end_children() -> None:
    """Terminate, then kill, the multiprocessing children still alive, then run
    multiprocessing's own exit step (the atexit handler ``os._exit`` skips): it
    releases their queues' semaphores, else the resource tracker would print
    "leaked semaphore" warnings after the command's last line."""
    import multiprocessing  # imported by any job that started one: free here
    import multiprocessing.util

    children = multiprocessing.active_children()
    for child in children:
        child.terminate()
    for child in children:
        child.join(CHILD_GRACE_S)
        if child.is_alive():
            child.kill()
            child.join(CHILD_GRACE_S)
    multiprocessing.util._exit_function()  # type: ignore[attr-defined]


def _stdout_closed() -> bool:
    """Whether standard output is a pipe whose reader is gone; if so, it now goes to
    /dev/null, so the flush on the way out cannot fail again."""
    try:
        fd = sys.stdout.fileno()
        poll = select.poll()
        poll.register(fd, select.POLLOUT)
        gone = any(events & select.POLLERR for _, events in poll.poll(0))
        if gone:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, fd)
            os.close(devnull)
        return gone
    except (OSError, ValueError, AttributeError):  # no real stdout (a test's capture)
        return False


def _interrupted_at_exit(signum: int, frame: FrameType | None) -> None:
    print("visurf: interrupted", file=sys.stderr)
    os._exit(EXIT_INTERRUPTED)


__all__ = [
    "DEBUG_ENV",
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_OUTPUT_CLOSED",
    "EXIT_USAGE",
    "SUBCOMMANDS",
    "build_parser",
    "classify",
    "entry",
    "main",
]


if __name__ == "__main__":  # pragma: no cover
    entry()
