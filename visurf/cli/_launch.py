"""``visurf launch CONFIG``: run a launch file until done or Ctrl-C, then shut down cleanly."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from visurf.actors import SimClock, format_info
from visurf.cli._args import output_dir, output_file
from visurf.launch import LaunchResult, load_launch, run_launch


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "launch", help="run a launch file (nodes, parameters, topic wiring)", description=__doc__
    )
    parser.add_argument(
        "config", help="launch file (.toml/.yaml), e.g. configs/launch/push_trowel_curving"
    )
    parser.add_argument("--record", metavar="OUT.mcap", help="record the topics to this MCAP file")
    parser.add_argument(
        "--sim", action="store_true", help="run on a simulated clock (as fast as possible)"
    )
    parser.add_argument("--info", action="store_true", help="print nodes and topics at the end")
    parser.add_argument(
        "--save-forms", metavar="DIR", type=Path, help="save every final form as DIR/<id>.json"
    )
    parser.set_defaults(func=run)


def print_result(result: LaunchResult, show_info: bool) -> None:
    """Print the outcome of a launch run."""
    print(f"finished: {result.reason}" if result.problem() is None else "finished: failed")
    for fid, state in sorted(result.forms.items()):
        print(f"  form {fid}: version {state.version}")
    for f in result.failures:
        print(
            f"  failure: {f.actor} in {f.where}: {type(f.error).__name__}: {f.error} ({f.action})"
        )
    if result.recording:
        print(f"recording: {result.recording}")
    if show_info and result.info is not None:
        print(format_info(result.info))


def exit_code(result: LaunchResult, command: str) -> int:
    """The exit code of a finished run: 130 stopped, 1 failed (one line on stderr), else 0."""
    if result.reason == "stopped":
        print("visurf: interrupted", file=sys.stderr)
        return 130
    problem = result.problem()
    if problem is not None:
        print(f"visurf {command}: failed: {problem}", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    spec = load_launch(args.config)
    # outputs checked before the run: a path the user can fix is exit 2, not a failed run
    record = args.record or (spec.record.path if spec.record is not None else None)
    if record:
        output_file(record, "the recording")
    if args.save_forms:
        output_dir(args.save_forms, "the final forms")
    clock = SimClock() if args.sim else None
    result = asyncio.run(run_launch(spec, clock=clock, record_path=args.record, handle_sigint=True))
    if args.save_forms:
        from visurf.forms import save_form

        args.save_forms.mkdir(parents=True, exist_ok=True)
        for fid, state in result.forms.items():
            save_form(args.save_forms / f"{fid}.json", state.form)
    print_result(result, args.info)
    return exit_code(result, "launch")
