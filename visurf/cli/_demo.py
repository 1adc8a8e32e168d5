"""``visurf demo``: the main job - the whole system sculpting a plate, with every output.

It runs the embedded launch file (``visurf/_data/demo.toml``, the same as
``configs/launch/demo.toml``), in real time: a scripted force hand on the
simulated rig (CiA 402 drives and a force/torque sensor speaking CANopen on
a virtual CAN bus) moves the handle; the CANopen master, the haptic loop in
its cycle and the device node publish the pose; the tool actor presses a
trowel, then a curving tool, then a twisting tool into a B-spline plate and
the form actor deforms it, while the contact force goes back to the hand.
Then it writes, into the output folder (``--out``,
default ``./visurf-out/``):

* ``demo.mcap``: the recording of every topic, with the 3D scene in
  Foxglove's schemas beside (the ``foxglove`` extra), so Foxglove's 3D
  panel shows it;
* ``<form>-initial.json`` and ``<form>.json``: the form before and after
  (``visurf.form`` JSON);
* ``<form>.process.json``: the deformation process (tool loci), which
  replays to the final form bit for bit (checked);
* ``before.png``, ``after.png`` and ``sculpt.gif``: headless renders;
* ``session.png``: force and hardness, penetration, loop rate and skipped
  cycles, deformations over time (as ``visurf plot`` draws them);
* ``<form>.3dm``, ``.igs``, ``.obj``, ``.stl``, ``.ply`` (and ``.step``
  when the ``step`` extra is installed): the exports;

and prints a summary: steps, loop rate achieved, largest force, the final
control net, files.

With a display it opens the viewer window instead and shows the job live
(``--headless`` keeps to files; with a display but no GUI toolkit installed it
says so and works headless); ``--window`` insists on the window.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib.resources
import importlib.util
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from visurf import names
from visurf.actors import ActorSystem
from visurf.cli._args import add_command, add_resolution, image_size, output_dir
from visurf.cli._export import export_all, resolve_formats
from visurf.cli._progress import bar
from visurf.cli._render import DEFAULT_SIZE, render_messages, with_tool_selections
from visurf.errors import ActorError, DisplayError, UsageError
from visurf.exports import DEFAULT_RESOLUTION
from visurf.launch import LaunchSpec, load_launch, make_form, run_launch
from visurf.messages import Contact, DeformRequest, DeviceStatus, ForceCommand, FormState, Pose

logger = logging.getLogger(__name__)

#: The output folder when ``--out`` is not given.
DEFAULT_OUT = Path("visurf-out")

#: The embedded launch file, inside the package.
DEMO_CONFIG = "demo.toml"

#: Exports the demo writes (``step`` only when OpenCASCADE is installed).
DEMO_FORMATS = ("3dm", "iges", "step", "obj", "stl", "ply")

RECORDING_NAME = "demo.mcap"


@contextlib.contextmanager
def demo_config(path: Path | None = None) -> Iterator[Path]:
    """The demo's launch file as a path: ``path``, or the one inside the package."""
    if path is not None:
        yield path
        return
    resource = importlib.resources.files("visurf") / "_data" / DEMO_CONFIG
    with importlib.resources.as_file(resource) as real:
        yield real


def _norm(v: tuple[float, float, float]) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@dataclass(slots=True)
class DemoStats:
    """What the demo saw on the bus (fed every message by a tap).

    Attributes:
        poses: device poses published (haptic loop steps seen by the tools).
        first_pose_s: stamp of the first pose, seconds (None before it).
        last_pose_s: stamp of the last pose, seconds.
        max_force_n: largest force on the hand: the rendered force command
            when a device node publishes one, else the contact's resisting force.
        device_cycle_hz: the device's own measured cycle rate (DeviceStatus),
            None when the poses come from a script.
        device_state: the device's last reported state ("" without a device).
        device_reason: why it is in that state (a fault's reason), "" when nominal.
        skipped_cycles: cycles the device skipped after stalls.
        requests: deform requests the forms handled.
        states: form states published after the initial ones (changes applied).
        contacts: poses at which the tool touched a form.
    """

    poses: int = 0
    first_pose_s: float | None = None
    last_pose_s: float = 0.0
    max_force_n: float = 0.0
    device_cycle_hz: float | None = None
    device_state: str = ""
    device_reason: str = ""
    skipped_cycles: int = 0
    requests: int = 0
    states: int = 0
    contacts: int = 0

    def tap(self, topic: names.Topic[Any], msg: Any) -> None:
        """Take one published message (a :meth:`TopicBus.add_tap` callback)."""
        if isinstance(msg, Pose) and topic.name == names.POSE.name:
            self.poses += 1
            if self.first_pose_s is None:
                self.first_pose_s = msg.stamp_s
            self.last_pose_s = msg.stamp_s
        elif isinstance(msg, Contact):
            if msg.in_contact:
                self.contacts += 1
                self.max_force_n = max(self.max_force_n, _norm(msg.resisting_force_n))
        elif isinstance(msg, ForceCommand):
            self.max_force_n = max(self.max_force_n, _norm(msg.force_n))
        elif isinstance(msg, DeviceStatus):
            if msg.cycle_hz > 0:
                self.device_cycle_hz = float(msg.cycle_hz)
            if self.device_reason == "" or msg.reason:  # keep a fault's reason once seen
                self.device_state, self.device_reason = msg.state, msg.reason
            self.skipped_cycles = max(self.skipped_cycles, msg.skipped_cycles)
        elif isinstance(msg, DeformRequest):
            self.requests += 1
        elif isinstance(msg, FormState) and msg.version > 0:
            self.states += 1

    @property
    def loop_rate_hz(self) -> float | None:
        """The loop rate achieved: the device's measured cycle rate, else :attr:`poses_per_s`."""
        return self.device_cycle_hz if self.device_cycle_hz is not None else self.poses_per_s

    @property
    def poses_per_s(self) -> float | None:
        """Poses the tools got per second (latest value wins: a busy tool skips some)."""
        if self.first_pose_s is None or self.poses < 2 or self.last_pose_s <= self.first_pose_s:
            return None
        return (self.poses - 1) / (self.last_pose_s - self.first_pose_s)


@dataclass(slots=True)
class DemoResult:
    """What a demo run did.

    Attributes:
        out: the output folder.
        stats: what was seen on the bus.
        versions: final state version per form.
        nets: final control net size per form (``"31x40"``), and knot counts.
        files: every file written, in order.
        replay_matches: per form, whether the process file replays to the final form.
        notes: lines worth telling the user (a skipped optional export, ...).
        run_s: wall time of the live part, seconds.
        total_s: wall time of the whole job, seconds.
        processes: per process of a multi-process launch, its figures.
    """

    out: Path
    stats: DemoStats
    versions: dict[str, int] = field(default_factory=dict)
    nets: dict[str, str] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    replay_matches: dict[str, bool] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    run_s: float = 0.0
    total_s: float = 0.0
    processes: dict[str, dict[str, Any]] = field(default_factory=dict)


def _script_length_s(spec: LaunchSpec) -> float | None:
    ends = [s.waypoints[-1].t_s for s in spec.scripted]
    return max(ends) if ends else None


def _pose_source(spec: LaunchSpec) -> str:
    if spec.device is None:
        return "scripted poses" if spec.scripted else "none"
    backend, hz = _rig_summary(spec.device.rig)
    where = "simulated rig over virtual CAN" if backend == "sim" else "the rig"
    return f"CANopen device, {where}, {hz:.0f} Hz cycle"


def _rig_summary(path: str) -> tuple[str, float]:
    from visurf.drivers.canopen import load_rig

    rig = load_rig(path)
    return rig.backend, float(rig.cycle_hz)


def _asked_hz(spec: LaunchSpec) -> list[float]:
    if spec.device is not None:
        return [_rig_summary(spec.device.rig)[1]]
    return [sc.rate_hz for sc in spec.scripted]


def _event_tools(spec: LaunchSpec) -> set[str]:
    events = [e for s in spec.scripted for e in s.events]
    if spec.device is not None:
        events.extend(spec.device.events)
    return {e.tool.kind for e in events}


def device_fault(stats: DemoStats) -> str | None:
    """The device's fault reason, if it quick-stopped during the run."""
    if stats.device_state in ("fault", "quick_stop") and stats.device_reason:
        return stats.device_reason
    return None


async def _live(
    spec: LaunchSpec,
    recording: Path,
    stats: DemoStats,
    extra_tap: Callable[[names.Topic[Any], Any], None] | None,
    on_system: Callable[[ActorSystem], None] | None,
    handle_sigint: bool,
) -> Any:
    """Run the launch file, recording, with the stats tap and a progress bar."""
    length = _script_length_s(spec)
    with bar(length, "sculpting", "s", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s") as prog:

        def tap(topic: names.Topic[Any], msg: Any) -> None:
            stats.tap(topic, msg)
            if extra_tap is not None:
                extra_tap(topic, msg)
            if isinstance(msg, Pose) and stats.first_pose_s is not None and stats.poses % 20 == 0:
                prog.n = min(msg.stamp_s - stats.first_pose_s, length or math.inf)
                prog.refresh()

        def started(system: ActorSystem) -> None:
            system.bus.add_tap(tap)
            if extra_tap is not None:  # the first states went out before the tap
                for channel in system.bus.topics():
                    if channel.last is not None:
                        extra_tap(channel.topic, channel.last)
            if on_system is not None:
                on_system(system)

        return await run_launch(
            spec, record_path=str(recording), handle_sigint=handle_sigint, on_started=started
        )


def run_demo(
    spec: LaunchSpec,
    out: Path,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    gif: bool = True,
    resolution: int = DEFAULT_RESOLUTION,
    render: bool = True,
    tap: Callable[[names.Topic[Any], Any], None] | None = None,
    on_system: Callable[[ActorSystem], None] | None = None,
    handle_sigint: bool = True,
) -> DemoResult:
    """Run the demo job on ``spec`` and write its outputs into ``out``.

    Args:
        spec: the launch file (the embedded demo, or another).
        out: the output folder (created if missing).
        size: image size, pixels.
        gif: whether to write the animation too.
        resolution: mesh samples per direction for the mesh exports.
        render: whether to write the PNG/GIF snapshots (False in window mode,
            where vispy drives a window instead of the headless backend).
        tap: also called with every message published (``(topic, message)``,
            on the event loop's thread), e.g. to feed a viewer.
        on_system: called with the running actor system.
        handle_sigint: make Ctrl-C stop the run cleanly (main thread only).

    Raises:
        KeyboardInterrupt: if the run was stopped (Ctrl-C); the recording so far stays.
        ActorError: if the run failed (see :meth:`LaunchResult.problem`: the
            device stopped on a fault, the recorder failed, supervision stopped
            the system, or the run did not finish within ``duration_s``).
    """
    from visurf.forms import save_form
    from visurf.recording import export_process
    from visurf.tools import default_registry, replay_process, save_process

    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    result = DemoResult(out=out, stats=DemoStats())
    spec = _without_missing_foxglove(spec, result.notes)
    initial = {f.id: make_form(f, spec.source) for f in spec.forms}
    recording = out / RECORDING_NAME
    launch = asyncio.run(_live(spec, recording, result.stats, tap, on_system, handle_sigint))
    result.run_s = time.perf_counter() - start
    if launch.reason == "stopped":
        raise KeyboardInterrupt
    problem = launch.problem()
    if problem is not None:
        raise ActorError(f"the demo failed: {problem}; the recording so far is {recording}")
    for failure in launch.failures:
        result.notes.append(f"{failure.actor} failed in {failure.where}: {failure.error}")
    for name, outcome in launch.processes.items():
        result.processes[name] = outcome.figures
        result.notes.extend(f"{name}: {note}" for note in outcome.notes)
    result.files.append(recording)
    registry = default_registry()
    for fid, state in sorted(launch.forms.items()):
        result.versions[fid] = state.version
        result.nets[fid] = _net_size(state.form)
        result.files.append(save_form(out / f"{fid}-initial.json", initial[fid]))
        result.files.append(save_form(out / f"{fid}.json", state.form))
        process = export_process(recording, fid)
        process_path = out / f"{fid}.process.json"
        save_process(process_path, process)
        result.files.append(process_path)
        result.replay_matches[fid] = replay_process(process, registry) == state.form
    if render:
        _render_snapshots(spec, initial, recording, out, size, gif, result)
    from visurf.cli._plot import session_from_recording, write_plots

    result.files.extend(write_plots(session_from_recording(recording), out, each=False))
    formats = [f for f in DEMO_FORMATS if f != "step" or importlib.util.find_spec("OCP")]
    if "step" not in formats:
        result.notes.append("STEP skipped: install the extra `pip install visurf[step]`")
    for fid, state in sorted(launch.forms.items()):
        result.files.extend(
            export_all(state.form, resolve_formats(formats), out, fid, resolution=resolution)
        )
    result.total_s = time.perf_counter() - start
    return result


def _without_missing_foxglove(spec: LaunchSpec, notes: list[str]) -> LaunchSpec:
    """``spec`` without the recording's Foxglove channels when the SDK is missing (with a note)."""
    record = spec.record
    if record is None or not record.foxglove or importlib.util.find_spec("foxglove"):
        return spec
    notes.append("Foxglove channels not recorded: install the extra `pip install visurf[foxglove]`")
    return msgspec.structs.replace(spec, record=msgspec.structs.replace(record, foxglove=False))


def _net_size(form: Any) -> str:
    """``"31x40 control points, 35x44 knots"`` (a curve: ``"40 control points, 44 knots"``)."""
    shape = getattr(form, "shape", None)
    if shape is not None:
        ku, kv = form.knots
        return f"{shape[0]}x{shape[1]} control points, {ku.size}x{kv.size} knots"
    return f"{form.n_control} control points, {form.knots.size} knots"


def _render_snapshots(
    spec: LaunchSpec,
    initial: dict[str, Any],
    recording: Path,
    out: Path,
    size: tuple[int, int],
    gif: bool,
    result: DemoResult,
) -> None:
    from visurf.recording import read_recording
    from visurf.viz import OffscreenRenderer

    hardness = spec.forms[0].hardness_n if spec.forms else None
    records, _reader = read_recording(recording)
    messages = list(with_tool_selections(r.message for r in records))
    before = [FormState(0.0, fid, 0, form) for fid, form in initial.items()]
    renderer = OffscreenRenderer(size)  # one canvas per process: EGL never frees one
    try:
        for name, msgs in (("before.png", before), ("after.png", messages)):
            result.files.append(render_messages(renderer, msgs, out / name, hardness_n=hardness))
        if gif:
            result.files.append(
                render_messages(renderer, messages, out / "sculpt.gif", hardness_n=hardness)
            )
    finally:
        renderer.close()


def format_summary(spec: LaunchSpec, result: DemoResult) -> str:
    """The lines ``visurf demo`` prints at the end."""
    s = result.stats
    tools = sorted({t.tool.kind for t in spec.tools} | _event_tools(spec))
    rate = "--" if s.loop_rate_hz is None else f"{s.loop_rate_hz:.0f} Hz"
    asked = [f"{hz:.0f} Hz" for hz in _asked_hz(spec)]
    lines = [
        f"visurf demo: {', '.join(result.versions) or 'no form'} sculpted with "
        f"{', '.join(tools)} (pose source: {_pose_source(spec)}, {spec.clock} clock)",
        f"  steps      {s.poses} poses, {s.contacts} in contact, {s.states} deformations "
        f"applied ({s.requests} requested)",
        f"  loop rate  {rate} achieved" + (f" ({', '.join(asked)} asked)" if asked else ""),
        f"  max force  {s.max_force_n:.2f} N",
    ]
    if s.device_state:
        fault = device_fault(s)
        state = f"QUICK STOP: {fault}" if fault else "ran to the end"
        pps = "--" if s.poses_per_s is None else f"{s.poses_per_s:.0f}"
        lines.append(
            f"  device     {state} ({s.skipped_cycles} cycles skipped; {pps} poses/s to the tools)"
        )
    for i, (name, figures) in enumerate(sorted(result.processes.items())):
        lines.append(f"  {'processes' if i == 0 else '':<10} {name}: {process_figures(figures)}")
    for fid, net in sorted(result.nets.items()):
        lines.append(f"  form       {fid}: {net}")
    for fid, ok in sorted(result.replay_matches.items()):
        verdict = "replays to the final form bit for bit" if ok else "DOES NOT replay to it"
        lines.append(f"  process    {fid}: version {result.versions[fid]}; {verdict}")
    lines.append(f"  took       {result.run_s:.1f} s live, {result.total_s:.1f} s in all")
    lines.append(f"  wrote {len(result.files)} files into {result.out}{os.sep}:")
    names = [p.name for p in result.files]
    for i in range(0, len(names), 4):
        lines.append("    " + "  ".join(names[i : i + 4]))
    lines.extend(f"  note: {n}" for n in result.notes)
    return "\n".join(lines)


def process_figures(figures: dict[str, Any]) -> str:
    """One process's figures in a line: CPU, and the device's cycles or the deformations."""
    parts = [f"CPU {100 * figures.get('cpu_fraction', 0.0):.0f} % of a core"]
    if "device.cycles" in figures:
        parts.append(
            f"{figures['device.cycles']} cycles at {figures['device.cycle_hz']:.0f} Hz, "
            f"{100 * figures['device.cycles_complete_fraction']:.2f} % complete, "
            f"{figures['device.skipped_cycles']} skipped"
        )
        parts.append(f"scheduling {figures.get('device.realtime_priority', 'off')}")
        if "device.proxy_age_p99_s" in figures:
            parts.append(
                f"contact proxy age p50 {1e3 * figures['device.proxy_age_p50_s']:.1f} ms, "
                f"p99 {1e3 * figures['device.proxy_age_p99_s']:.1f} ms"
            )
    for key in sorted(k for k in figures if k.endswith(".deformations")):
        parts.append(f"{key.removesuffix('.deformations')} {figures[key]} versions")
    return "; ".join(parts)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        subparsers,
        "demo",
        "the main job: sculpt a plate with the whole system and write every output",
        __doc__ or "",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder ({DEFAULT_OUT}/)"
    )
    parser.add_argument(
        "--config", type=Path, help="another launch file to run (default: the embedded demo)"
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--window", action="store_true", help="open the viewer window (needs a display)"
    )
    mode.add_argument(
        "--headless", action="store_true", help="write files only, even with a display"
    )
    parser.add_argument(
        "--size", type=image_size, default=DEFAULT_SIZE, metavar="WxH", help="image size"
    )
    parser.add_argument("--no-gif", action="store_true", help="skip the animation")
    add_resolution(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from visurf.viz import display_available

    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {os.fspath(args.out)!r} is a file; give a folder")
    if args.window and not display_available():
        raise UsageError(
            "--window needs a display (DISPLAY / WAYLAND_DISPLAY unset); "
            "run without it to write the files headless"
        )
    with demo_config(args.config) as path:
        spec = load_launch(path)
    output_dir(args.out, "the demo's files")  # after every other check: nothing made for a mistake
    result = None
    if args.window or (display_available() and not args.headless):
        from visurf.cli._demo_window import run_with_window

        try:
            result = run_with_window(spec, args.out, resolution=args.resolution)
        except DisplayError as err:
            if args.window:
                raise
            # a display but no GUI toolkit (a fresh clone installs none): do the job headless
            print(f"visurf demo: no window ({err}); writing the files headless", file=sys.stderr)
    if result is None:
        result = run_demo(
            spec, args.out, size=args.size, gif=not args.no_gif, resolution=args.resolution
        )
    print(format_summary(spec, result))
    fault = device_fault(result.stats)
    if fault is not None:
        print(
            f"visurf demo: error: the device quick-stopped ({fault}); the files show the form as it was",
            file=sys.stderr,
        )
        return 1
    if not all(result.replay_matches.values()):
        print(
            "visurf demo: error: a process file does not replay to its final form",
            file=sys.stderr,
        )
        return 1
    return 0
