"""``visurf launch CONFIG``: run a launch file until done or Ctrl-C, then shut down cleanly."""

from __future__ import annotations

import argparse
import asyncio
from pathlib import Path

from visurf.actors import SimClock, format_info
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
    print(f"finished: {result.reason}")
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


def run(args: argparse.Namespace) -> int:
    spec = load_launch(args.config)
    clock = SimClock() if args.sim else None
    result = asyncio.run(run_launch(spec, clock=clock, record_path=args.record, handle_sigint=True))
    if args.save_forms:
        from visurf.forms import save_form

        args.save_forms.mkdir(parents=True, exist_ok=True)
        for fid, state in result.forms.items():
            save_form(args.save_forms / f"{fid}.json", state.form)
    print_result(result, args.info)
    return 130 if result.reason == "stopped" else 0
