"""The ``visurf`` command line.

Each subcommand lives in its own module ``visurf/cli/_<name>.py`` exposing
``register(subparsers) -> None``; the module adds its parser and sets
``func`` (``(args) -> int``, the exit code) with ``parser.set_defaults``.
To add a subcommand, add its module name to :data:`SUBCOMMANDS`.

Exit codes: 0 success, 1 the job failed, 2 a user mistake (bad arguments, bad
file), 130 interrupted. A user mistake prints one clear line, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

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


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="visurf", description="ViSurf: direct, haptic free-form surface modelling."
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in SUBCOMMANDS:
        importlib.import_module(f"visurf.cli.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``visurf`` command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("visurf: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (VisurfError, FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"visurf {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE if isinstance(err, ValueError | OSError) else EXIT_FAILED


__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "SUBCOMMANDS",
    "build_parser",
    "main",
]


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
