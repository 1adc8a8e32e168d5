"""``visurf launch CONFIG``: run a launch file until done or Ctrl-C, then shut down cleanly."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from visurf.actors import ActorSystem, SimClock, format_info
from visurf.cli._args import output_dir, output_file
from visurf.errors import UsageError
from visurf.foxglove import DEFAULT_HOST, DEFAULT_PORT
from visurf.launch import FOXGLOVE_NODE, LaunchResult, load_launch, run_launch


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
    add_foxglove(parser)
    parser.add_argument(
        "--window",
        action="store_true",
        help="open the viewer window (needs a display and a GUI toolkit); without a pose "
        "source in the file, its mouse stand-in is the device",
    )
    parser.set_defaults(func=run)


def add_foxglove(parser: argparse.ArgumentParser) -> None:
    """The ``--foxglove [HOST:PORT]`` option (the live 3D view)."""
    parser.add_argument(
        "--foxglove",
        nargs="?",
        const=f"{DEFAULT_HOST}:{DEFAULT_PORT}",
        metavar="HOST:PORT",
        help=(
            "serve the live 3D view to Foxglove (default 127.0.0.1:8765; port 0: any free one); "
            "other machines reach it only if HOST is not a loopback address"
        ),
    )


def announce(result_url: str | None) -> None:
    """Tell the user where the Foxglove view is served."""
    if result_url:
        print(
            f"foxglove: serving the 3D view at {result_url} "
            "(Foxglove: Open connection > Foxglove WebSocket)",
            flush=True,
        )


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


def started(system: ActorSystem) -> None:
    """Print the Foxglove view's address once the nodes run (an ``on_started`` callback)."""
    names = {a.name for a in system.actors()}
    if FOXGLOVE_NODE in names:
        announce(getattr(system.actor(FOXGLOVE_NODE), "url", None))


def run(args: argparse.Namespace) -> int:
    spec = load_launch(args.config)
    # outputs checked before the run: a path the user can fix is exit 2, not a failed run
    record = args.record or (spec.record.path if spec.record is not None else None)
    if record:
        output_file(record, "the recording")
    if args.save_forms:
        output_dir(args.save_forms, "the final forms")
    if args.window:
        return _run_window(args, spec)
    clock = SimClock() if args.sim else None
    result = asyncio.run(
        run_launch(
            spec,
            clock=clock,
            record_path=args.record,
            handle_sigint=True,
            foxglove=args.foxglove,
            on_started=started,
        )
    )
    if args.save_forms:
        from visurf.forms import save_form

        args.save_forms.mkdir(parents=True, exist_ok=True)
        for fid, state in result.forms.items():
            save_form(args.save_forms / f"{fid}.json", state.form)
    print_result(result, args.info)
    return exit_code(result, "launch")


def _run_window(args: argparse.Namespace, spec: Any) -> int:
    from visurf.cli._launch_window import run_launch_window
    from visurf.viz import display_available

    if not display_available():
        raise UsageError(
            "--window needs a display (DISPLAY / WAYLAND_DISPLAY unset); run without it"
        )
    if args.sim:
        raise UsageError("--window runs in real time: drop --sim")
    result, closed = run_launch_window(
        spec, record_path=args.record, foxglove=args.foxglove, on_started=started
    )
    if closed and result.reason == "stopped" and result.problem() is None:
        result.reason = "window closed"
    print_result(result, args.info)
    return exit_code(result, "launch")
