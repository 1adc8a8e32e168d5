"""Argument helpers shared by the subcommands: ranges for numbers, outputs checked first.

Every number an option takes has a range (a NaN, an infinity or a value that
would make the job endless or huge is refused by argparse, exit 2), and every
output path is checked before the job starts (:func:`output_file`,
:func:`output_dir`), so a job never runs for minutes to fail at its end on a
path the user can fix.
"""

from __future__ import annotations

import argparse
import math
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from visurf.errors import UsageError
from visurf.exports import DEFAULT_RESOLUTION

#: The most mesh samples per direction an export or render may ask for (16.8M points).
MAX_RESOLUTION = 4096


def add_command(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser], name: str, help: str, doc: str
) -> argparse.ArgumentParser:
    """Add subcommand ``name``, its module docstring ``doc`` as the description (kept as laid out)."""
    return subparsers.add_parser(
        name, help=help, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def int_at_least(minimum: int, what: str, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: a whole number >= ``minimum`` (and <= ``maximum``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{what} must be a whole number, got {text!r}"
            ) from None
        if value < minimum or (maximum is not None and value > maximum):
            bound = f">= {minimum}" if maximum is None else f"{minimum}..{maximum}"
            raise argparse.ArgumentTypeError(f"{what} must be {bound}, got {value}")
        return value

    return parse


def number_in(low: float, high: float, what: str) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in [``low``, ``high``]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(
                f"{what} must be within [{low:g}, {high:g}], got {text}"
            )
        return value

    return parse


def _file_type(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _writable_folder(folder: Path, target: Path, what: str) -> None:
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".visurf-check-"):
            pass
    except OSError as err:
        raise UsageError(
            f"{target}: cannot write {what} into {folder} ({err.strerror or err}); "
            "pick a folder you can write to"
        ) from None


def output_file(path: str | os.PathLike[str], what: str) -> Path:
    """``path``, checked before the job: a file that can be written there (or replaced).

    Raises:
        UsageError: the path is a folder or a device, its folder is missing or
            not a folder, or nothing can be written there.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise UsageError(f"{p}: cannot use it as {what}: {err.strerror or err}") from None
    if mode is not None and not stat.S_ISREG(mode):
        raise UsageError(f"{p}: is {_file_type(mode)}; give a file path for {what}")
    folder = p.parent
    if not folder.exists():
        raise UsageError(f"{p}: the folder {folder} does not exist; create it first")
    if not folder.is_dir():
        raise UsageError(f"{p}: {folder} is not a folder")
    _writable_folder(folder, p, what)
    return p


def output_dir(path: str | os.PathLike[str], what: str) -> Path:
    """``path``, checked (and created) before the job: a folder files can be written into.

    Raises:
        UsageError: it is a file, it cannot be created, or nothing can be written there.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{p}: is a file, not a folder; give a folder for {what}")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(
            f"{p}: cannot create the folder for {what}: {err.strerror or err}"
        ) from None
    _writable_folder(p, p, what)
    return p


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
        type=int_at_least(2, "resolution", MAX_RESOLUTION),
        default=DEFAULT_RESOLUTION,
        help=f"mesh export samples per direction ({DEFAULT_RESOLUTION})",
    )
