"""``visurf replay REC.mcap``: replay a recording's deformations and check the final form.

Form actors are built from the first recorded state of each form; the deform
requests are fed to them in the order they were applied; the final forms are
compared with the last recorded states (exit 1 if any differs). A
deformation process file (``.json``) is accepted as input too, and
``--export-process`` writes a recording's tool loci as one.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from visurf.cli._args import number_in, output_file
from visurf.recording import export_process, replay_file, replay_process_file

#: The slowest and fastest replay speeds (times the recorded speed).
MIN_SPEED, MAX_SPEED = 0.01, 1000.0
_parse_speed = number_in(MIN_SPEED, MAX_SPEED, "speed")


def _speed(text: str) -> float | None:
    return None if text == "max" else _parse_speed(text)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="replay a recording (or a process file) into form actors",
        description=__doc__,
    )
    parser.add_argument("input", type=Path, help="recording (.mcap) or deformation process (.json)")
    parser.add_argument(
        "--speed",
        type=_speed,
        default=None,
        help=f"1 = original speed, 2 = twice as fast ({MIN_SPEED:g}..{MAX_SPEED:g}), max (default)",
    )
    parser.add_argument(
        "--export-process",
        type=Path,
        metavar="OUT.json",
        help="write the tool loci as a process file",
    )
    parser.add_argument("--form", help="the form to export (when the recording has several)")
    parser.add_argument(
        "--save-form", type=Path, metavar="OUT.json", help="save the replayed final form"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from visurf.forms import save_form

    # outputs checked before the job (a path the user can fix is exit 2, not a late failure)
    if args.save_form:
        output_file(args.save_form, "the form file")
    if args.export_process:
        output_file(args.export_process, "the process file")

    if args.input.suffix == ".json":
        final = asyncio.run(replay_process_file(args.input, form_id=args.form or "form"))
        print(f"process {args.input}: replayed to version {final.version}")
        if args.save_form:
            save_form(args.save_form, final.form)
        return 0
    if args.export_process:
        from visurf.tools import save_process

        save_process(args.export_process, export_process(args.input, args.form))
        print(f"wrote process {args.export_process}")
    report, finals = asyncio.run(replay_file(args.input, speed=args.speed))
    if report.truncated:
        print(f"visurf replay: warning: {report.note}", file=sys.stderr)
    print(
        f"replayed {report.messages} messages: {report.applied} deformations applied, {report.rejected} refused"
    )
    status = 0
    for fid, state in sorted(finals.items()):
        recorded = report.recorded_final.get(fid)
        same = recorded is not None and recorded.form == state.form
        print(
            f"  form {fid}: version {state.version}; final form {'matches' if same else 'DIFFERS from'} the recording{' bit for bit' if same else ''}"
        )
        status = status if same else 1
    if args.save_form and len(finals) == 1:
        save_form(args.save_form, next(iter(finals.values())).form)
    if status:
        differ = sorted(
            fid
            for fid, state in finals.items()
            if (rec := report.recorded_final.get(fid)) is None or rec.form != state.form
        )
        print(
            f"visurf replay: error: the replay of form {', '.join(differ)} does not reproduce "
            "the recorded final form (a recording of another ViSurf version, or an edited file?)",
            file=sys.stderr,
        )
    return status
