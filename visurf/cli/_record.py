"""``visurf record CONFIG -o OUT.mcap``: run a launch file and record topics to MCAP (rosbag-style).

The bus is in-process, so recording runs the system it records: the launch
file's nodes, with a recorder node tapping the chosen topics (all by default).
"""

from __future__ import annotations

import argparse
import asyncio

import msgspec

from visurf import names
from visurf.actors import SimClock
from visurf.cli._args import output_file
from visurf.cli._launch import exit_code, print_result
from visurf.errors import UsageError
from visurf.launch import RecordSpec, load_launch, run_launch


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "record", help="run a launch file, recording topics to MCAP", description=__doc__
    )
    parser.add_argument("config", help="launch file (.toml/.yaml)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.mcap", help="recording file")
    parser.add_argument(
        "-t", "--topic", action="append", default=[], help="a topic to record (repeat); default all"
    )
    parser.add_argument("--sim", action="store_true", help="run on a simulated clock")
    parser.add_argument("--info", action="store_true", help="print nodes and topics at the end")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    spec = load_launch(args.config)
    try:
        topics = tuple(names.topic(t) for t in args.topic)
    except ValueError as err:
        raise UsageError(f"--topic: {err}") from err
    output_file(args.output, "the recording")
    record = spec.record or RecordSpec(path=args.output)  # keeps the file's foxglove switch
    spec = msgspec.structs.replace(
        spec, record=msgspec.structs.replace(record, path=args.output, topics=topics)
    )
    clock = SimClock() if args.sim else None
    result = asyncio.run(run_launch(spec, clock=clock, handle_sigint=True))
    print_result(result, args.info)
    return exit_code(result, "record")
