"""``visurf info``: what is in a recording, or which nodes and topics a launch file runs.

``visurf info REC.mcap`` lists topics, types, counts and rates (like
``ros2 bag info``) and says whether the file was cut short.
``visurf info --launch CONFIG`` runs the launch file on a simulated clock and
prints its nodes (mailbox depths, restarts), topics (rates, subscribers and
their queue depths), services and parameters, like ``ros2 node list`` /
``ros2 topic hz``.
"""

from __future__ import annotations

import argparse
import asyncio
from pathlib import Path

from visurf.actors import SimClock, format_info
from visurf.errors import UsageError
from visurf.launch import load_launch, run_launch
from visurf.recording import format_recording_info, recording_info


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "info", help="describe a recording or a launch file's nodes and topics", description=__doc__
    )
    parser.add_argument("recording", nargs="?", type=Path, help="an MCAP recording")
    parser.add_argument(
        "--launch", metavar="CONFIG", help="run this launch file (simulated clock) and describe it"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if (args.recording is None) == (args.launch is None):
        raise UsageError(
            "give a recording (visurf info REC.mcap) or a launch file (visurf info --launch "
            "CONFIG), one of the two"
        )
    if args.recording is not None:
        print(format_recording_info(recording_info(args.recording)))
        return 0
    result = asyncio.run(run_launch(load_launch(args.launch), clock=SimClock()))
    if result.info is not None:
        print(format_info(result.info))
    return 0
