"""Argument helpers shared by the ``render``, ``export`` and ``demo`` subcommands."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from visurf.exports import DEFAULT_RESOLUTION


def add_command(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser], name: str, help: str, doc: str
) -> argparse.ArgumentParser:
    """Add subcommand ``name``, its module docstring ``doc`` as the description (kept as laid out)."""
    return subparsers.add_parser(
        name, help=help, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse ``type``: a whole number >= ``minimum`` (``what`` names it in the error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{what} must be a whole number, got {text!r}"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{what} must be >= {minimum}, got {value}")
        return value

    return parse


def image_size(text: str) -> tuple[int, int]:
    """An argparse ``type``: ``WIDTHxHEIGHT`` in pixels, each 16..4096."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"size must be WIDTHxHEIGHT in pixels, e.g. 800x600, got {text!r}"
        ) from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"size must be 16..4096 pixels each way, got {text!r}")
    return w, h


def add_resolution(parser: argparse.ArgumentParser) -> None:
    """The ``--resolution`` option of the mesh exports (samples per direction, >= 2)."""
    parser.add_argument(
        "--resolution",
        type=int_at_least(2, "resolution"),
        default=DEFAULT_RESOLUTION,
        help=f"mesh export samples per direction ({DEFAULT_RESOLUTION})",
    )
