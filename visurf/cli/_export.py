"""``visurf export FORM --format FMT``: write a form to CAD and mesh formats.

FORM is a ``visurf.form`` JSON file, or an ``.mcap`` recording (its last
state of ``--form``). Formats: 3dm (Rhino, exact NURBS), iges (exact NURBS,
entity 128 / 126), step (exact, needs the optional extra ``visurf[step]``),
obj, stl, ply (triangle meshes sampled at ``--resolution`` points per
direction). ``--format`` may be repeated or given as ``all``; each file is
named after FORM (``plate.json`` -> ``plate.3dm``) in ``--out-dir`` (default:
beside FORM), or ``-o`` names the one file of a single format. Files are
written whole or not at all.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from visurf.cli._args import add_command, add_resolution, output_dir, output_file
from visurf.cli._progress import track
from visurf.errors import ExportError, OutputError, RecordingError, UsageError
from visurf.exports import (
    DEFAULT_RESOLUTION,
    EXPORT_FORMATS,
    ExportFormat,
    export_form,
    find_format,
)

#: What ``--format all`` means.
ALL = "all"


def load_export_form(path: Path, form_id: str | None = None) -> Any:
    """The form to export: a form file's form, or a recording's last state of ``form_id``.

    Raises:
        FormatError / RecordingError: for an unreadable file, or a recording
            without that form (or with several forms and no ``form_id``).
    """
    if path.suffix.lower() != ".mcap":
        from visurf.forms import load_form

        return load_form(path)
    from visurf.recording import recorded_form_states

    _first, last, _reader = recorded_form_states(path)
    if form_id is None:
        if len(last) != 1:
            raise RecordingError(
                f"{path}: the recording has {len(last)} forms ({', '.join(sorted(last)) or 'none'}); "
                "choose one with --form ID"
            )
        return next(iter(last.values())).form
    if form_id not in last:
        raise RecordingError(
            f"{path}: no form {form_id!r} recorded; recorded forms: {', '.join(sorted(last)) or 'none'}"
        )
    return last[form_id].form


def resolve_formats(names: Sequence[str]) -> list[ExportFormat]:
    """The formats named (``all`` for every one), in the order given, without repeats.

    Raises:
        ExportError: for an unknown name (the message lists the known ones).
    """
    chosen: list[ExportFormat] = []
    for name in names:
        group = list(EXPORT_FORMATS) if name.strip().lower() == ALL else [find_format("", name)]
        chosen.extend(f for f in group if f not in chosen)
    return chosen


def export_all(
    form: Any,
    formats: Sequence[ExportFormat],
    folder: Path,
    stem: str,
    *,
    resolution: int = DEFAULT_RESOLUTION,
) -> list[Path]:
    """Write ``form`` as ``folder/<stem><suffix>`` in each format, all or nothing.

    Each file is written into a staging folder beside the targets; only when
    every format is written are they moved into place. A failure (or Ctrl-C)
    removes the staging folder and leaves the targets as they were.

    Raises:
        ExportError / OutputError: from the format that failed, naming its file.
    """
    targets = [folder / f"{stem}{fmt.suffixes[0]}" for fmt in formats]
    with tempfile.TemporaryDirectory(dir=folder, prefix=".visurf-export-") as stage:
        staged = []
        for fmt, target in track(
            zip(formats, targets, strict=True), "exporting", total=len(formats), unit="file"
        ):
            try:
                staged.append(
                    export_form(form, Path(stage) / target.name, fmt.name, resolution=resolution)
                )
            except (ExportError, OutputError) as err:
                raise type(err)(
                    f"{target.name}: {err}; none of this export's {len(targets)} files was written"
                ) from err
        for path, target in zip(staged, targets, strict=True):
            os.replace(path, target)
    return targets


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    formats = "; ".join(f"{f.name}: {f.summary}" for f in EXPORT_FORMATS)
    parser = add_command(
        subparsers,
        "export",
        "export a form to Rhino 3dm, IGES, STEP, OBJ, STL or PLY",
        __doc__ or "",
    )
    parser.epilog = f"formats - {formats}"
    parser.add_argument("input", type=Path, help="form file (.json) or recording (.mcap)")
    parser.add_argument(
        "-f",
        "--format",
        action="append",
        default=[],
        metavar="FMT",
        help=f"{', '.join(f.name for f in EXPORT_FORMATS)} or {ALL} (repeat for several)",
    )
    parser.add_argument("-o", "--out", type=Path, help="the file to write (one format only)")
    parser.add_argument("--out-dir", type=Path, help="folder for the files (default: beside FORM)")
    parser.add_argument("--form", help="the form of a recording to export")
    add_resolution(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.out is not None and args.out_dir is not None:
        raise UsageError("give -o/--out (one file) or --out-dir (a folder), not both")
    if not args.format and args.out is None:
        raise UsageError("say which format: --format FMT (or -o FILE with a known extension)")
    formats = (
        resolve_formats(args.format) if args.format else [find_format(args.out)]  # by extension
    )
    if args.out is not None and len(formats) != 1:
        raise UsageError(f"-o names one file, but {len(formats)} formats were asked for")
    if args.out is not None:
        output_file(args.out, "the export")
        folder = args.out.parent
    else:
        folder = args.out_dir if args.out_dir is not None else args.input.parent
        if not folder.is_dir():
            raise UsageError(f"output folder {os.fspath(folder)!r} does not exist; create it first")
        output_dir(folder, "the exports")
    form = load_export_form(args.input, args.form)
    if args.out is not None:
        written = [export_form(form, args.out, formats[0].name, resolution=args.resolution)]
    else:
        written = export_all(form, formats, folder, args.input.stem, resolution=args.resolution)
    for path in written:
        print(f"wrote {path}")
    return 0
