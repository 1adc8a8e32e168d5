"""``visurf node``: run one process of a launch file, or list the nodes of every process.

``visurf node CONFIG --process NAME`` runs the nodes of CONFIG that name
process NAME (``process = "device"``), alone: the device on the rig's
computer, the modeller elsewhere. Processes of one launch file on one
machine find each other through unix sockets in a runtime folder they share;
across machines, through the endpoints CONFIG names in
``[processes.<name>]``. A process with the device waits until every other
process of the file is warm, then enables the drives.

``visurf node list`` shows the nodes of every running ViSurf process on this
machine (or those reachable at ``--connect LOCATOR``), as ``ros2 node list`` does.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import sys
from pathlib import Path
from typing import Any

from visurf.cli._wire import add_connect, observer
from visurf.errors import UsageError

#: The signals that stop ``visurf node CONFIG --process NAME`` cleanly (exit 130).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "node",
        help="run one process of a launch file (--process NAME), or `node list`",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("config", help="launch file (.toml/.yaml), or `list`")
    parser.add_argument("--process", metavar="NAME", help="the process of the file to run")
    parser.add_argument("--runtime-dir", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--supervised", action="store_true", help=argparse.SUPPRESS)
    add_connect(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.config == "list":
        return asyncio.run(_list(args.connect))
    if not args.process:
        raise UsageError("give the process to run: visurf node CONFIG --process NAME")
    if args.supervised:
        return _supervised(args)
    from visurf.launch import load_launch, process_endpoints, run_process
    from visurf.transport import shared_runtime_dir

    spec = load_launch(args.config)
    _check_process(spec, args.process)
    folder = args.runtime_dir or shared_runtime_dir(Path(spec.source).stem)
    endpoints = process_endpoints(spec, args.process, folder)

    async def until_signalled(system: Any) -> None:
        # Ctrl-C, or a service manager's SIGTERM: stop in order (a device quick-stops
        # its drives and closes the bus) rather than die with the drives enabled
        loop = asyncio.get_running_loop()
        for sig in STOP_SIGNALS:
            loop.add_signal_handler(sig, system.stop)
        try:
            await system.wait_stopped()
        finally:
            for sig in STOP_SIGNALS:
                loop.remove_signal_handler(sig)

    result = asyncio.run(run_process(spec, args.process, endpoints, stop_when=until_signalled))
    return _report(result)


def _check_process(spec: Any, process: str) -> None:
    if process not in spec.process_names():
        raise UsageError(
            f"{spec.source}: no node runs in process {process!r}; "
            f"processes: {', '.join(spec.process_names())}"
        )


def _report(result: dict[str, Any]) -> int:
    for note in result.get("notes", ()):
        print(f"  note: {note}")
    fatal = [f for f in result.get("failures", ()) if f.get("action") == "stopped system"]
    print(f"process {result['process']}: {result['reason']}")
    for f in fatal:
        print(
            f"visurf node: failed: {f['actor']} in {f['where']}: {f['kind']}: {f['error']}",
            file=sys.stderr,
        )
    if result["reason"] == "stopped":
        return 130
    return 1 if fatal or result["reason"] == "duration" else 0


def _supervised(args: argparse.Namespace) -> int:
    """A child of ``visurf launch``: the launch on stdin, the outcome as one JSON line."""
    from visurf.launch import parse_launch, process_endpoints, run_process
    from visurf.recording import MessageCodec

    protocol = os.fdopen(os.dup(sys.stdout.fileno()), "w", buffering=1)
    sys.stdout = sys.stderr  # stray prints must not garble the protocol
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the supervisor stops us through stdin
    first = sys.stdin.buffer.readline()
    if not first:
        return 130  # the supervisor is gone before it said anything
    payload = json.loads(first)
    spec = parse_launch(payload["launch"], payload["source"])
    _check_process(spec, args.process)
    endpoints = process_endpoints(spec, args.process, args.runtime_dir)
    codec = MessageCodec()
    resume = {
        form_id: codec.decode("FormState", state.encode())
        for form_id, state in payload.get("resume", {}).items()
    }

    async def until_input_ends(system: Any) -> None:
        loop = asyncio.get_running_loop()
        reader = asyncio.StreamReader()
        transport, _ = await loop.connect_read_pipe(
            lambda: asyncio.StreamReaderProtocol(reader), sys.stdin
        )
        try:
            while await reader.readline():
                pass
        finally:
            transport.close()
        system.stop()

    result = asyncio.run(
        run_process(spec, args.process, endpoints, stop_when=until_input_ends, resume=resume)
    )
    protocol.write(json.dumps({"event": "result", "result": result}) + "\n")
    protocol.close()
    return 0


async def _list(connect: list[str]) -> int:
    from visurf.transport import process_info

    async with observer(connect) as session:
        infos = await process_info(session)
    if not infos:
        print("no ViSurf process is running (or reachable)")
        return 0
    for info in infos:
        print(f"process {info['process']}:")
        for node in info["nodes"]:
            print(
                f"  {node['name']:<20} {node['kind']:<18} {node['state']:<9} "
                f"processed {node['processed']}"
            )
    return 0
