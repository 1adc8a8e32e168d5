"""Run a launch file: build the nodes, wire topics, run until done, shut down cleanly.

"Done" means every scripted input node has played its trajectory and every
actor is idle (all deformations applied); ``system.duration_s`` caps the run,
and a stop request (Ctrl-C in ``visurf launch``) ends it early. Leaving
:func:`run_launch` every task has ended and every file is closed.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import msgspec

from visurf import forms, names
from visurf.actors import (
    ActorSystem,
    Clock,
    Failure,
    SimClock,
    Strategy,
    SupervisionPolicy,
    SystemInfo,
    WallClock,
    introspect,
)
from visurf.drivers.canopen import load_rig
from visurf.drivers.haptics import hand_from_spec, load_haptics, merge_haptics
from visurf.errors import ActorStoppedError, AskTimeoutError, ConfigError
from visurf.foxglove import DEFAULT_HOST, DEFAULT_PORT, FoxgloveViewNode, parse_endpoint
from visurf.launch._spec import DeviceSpec, FormSpec, LaunchSpec
from visurf.messages import DeviceStatus, FormState
from visurf.nodes import DeviceNode, FormActor, ScriptedPoseSource, ToolActor, WarmUp
from visurf.recording import RecorderActor
from visurf.tools import ToolRegistry, default_registry

logger = logging.getLogger(__name__)

WARM_UP_TIMEOUT_S = 120.0
#: The node name of the Foxglove view.
FOXGLOVE_NODE = "foxglove"


def make_form(spec: FormSpec, source: str = "<launch>") -> Any:
    """Build a form node's initial form from its ``shape`` or ``file``.

    Raises:
        ConfigError: for an unknown shape kind or bad factory arguments.
    """
    if spec.file is not None:
        try:
            return forms.load_form(spec.file)
        except (OSError, ValueError) as err:
            raise ConfigError(f"{source}: forms[{spec.id}].file: {err}") from err
    shape = spec.shape
    if shape is None:  # FormSpec holds exactly one of shape and file
        raise ConfigError(f"{source}: $.forms[{spec.id!r}]: give a shape or a file")
    try:
        return forms.flat_patch(
            shape.n_u, shape.n_v, shape.degree, size_m=shape.size_m, center_m=shape.center_m
        )
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{source}: $.forms[{spec.id!r}].shape: {err}") from err


@dataclass(slots=True)
class ProcessOutcome:
    """How one process of a multi-process launch ended.

    Attributes:
        name: the process's name in the launch file.
        pid: its last process id.
        exit_code: its exit status (negative: the signal that ended it), None if running.
        restarts: how often supervision restarted it.
        figures: what it measured (CPU, cycles, deformations...), by name.
        notes: what it said about its peers (a device that went away, ...).
        log: the last lines it logged.
    """

    name: str
    pid: int = 0
    exit_code: int | None = None
    restarts: int = 0
    figures: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    log: list[str] = field(default_factory=list)


@dataclass(slots=True)
class LaunchResult:
    """The outcome of a run.

    Attributes:
        forms: the final state of every form.
        info: introspection snapshot taken just before shutdown.
        failures: every failure supervision saw.
        reason: why the run ended (``"done"``, ``"duration"``, ``"stopped"``).
        recording: the recording written, if any.
        device: the ``[device]`` node's last status (state ``"fault"`` and the
            reason when a fault stopped it), or None without a device.
        processes: per process of a multi-process launch, how it ended.
    """

    forms: dict[str, FormState] = field(default_factory=dict)
    info: SystemInfo | None = None
    failures: list[Failure] = field(default_factory=list)
    reason: str = ""
    recording: str | None = None
    device: DeviceStatus | None = None
    duration_s: float | None = None
    end: str = "done"
    recorder: str | None = None
    processes: dict[str, ProcessOutcome] = field(default_factory=dict)
    foxglove_url: str | None = None

    def problem(self) -> str | None:
        """Why the run did not end as it should, in one line; None when it did.

        A run fails when the device stopped on a fault or quick stop, the
        recorder failed (the recording is incomplete), supervision stopped the
        system, or it reached its ``duration_s`` cap where the launch file's
        ``system.end`` is ``"done"``. A stopped run (Ctrl-C) is no failure here.
        """
        device = self.device
        if device is not None and device.state in ("fault", "quick_stop"):
            return f"the device stopped: {device.reason or device.state}"
        for f in self.failures:
            if f.actor == self.recorder:
                return (
                    f"the recorder failed in {f.where}: {type(f.error).__name__}: {f.error}; "
                    f"the recording {self.recording} is incomplete"
                )
        for f in self.failures:
            if f.action == "stopped system":
                return f"{f.actor} failed in {f.where}: {type(f.error).__name__}: {f.error}"
        if self.reason == "duration" and self.end != "duration":
            return (
                f"the run did not finish within system.duration_s = {self.duration_s:g} s, its "
                'safety cap (write system.end = "duration" where the duration is the run\'s '
                "normal end)"
            )
        return None


async def _spawn_nodes(
    system: ActorSystem, spec: LaunchSpec, registry: ToolRegistry
) -> list[FormActor]:
    # the rig file and hand first: a bad one is said before any worker process starts
    device = _device_node(spec, simulated=isinstance(system.clock, SimClock))
    form_actors = await spawn_warm(system, spec, spec, registry)
    if not system.stopping:
        spawn_sources(system, spec, device)
    return form_actors


async def spawn_warm(
    system: ActorSystem,
    spec: LaunchSpec,
    mine: LaunchSpec,
    registry: ToolRegistry,
    resume: Mapping[str, FormState] | None = None,
) -> list[FormActor]:
    """Spawn the form and tool nodes of ``mine`` (one process's part of ``spec``) and
    warm them up: every kernel they will run compiled, before any pose source starts.

    ``resume``: states to start forms from instead of the launch file's shapes,
    by form id (a restarted modeller goes on from its forms' last published state).

    Returns:
        The form nodes.
    """
    simulated = isinstance(system.clock, SimClock)
    form_actors = []
    for f in mine.forms:
        state = (resume or {}).get(f.id)
        form = make_form(f, spec.source) if state is None else state.form
        actor = FormActor(
            f.id,
            form,
            version=0 if state is None else state.version,
            registry=registry,
            history_limit=f.history_limit,
            hardness_n=f.hardness_n,
            history_limit_mb=f.history_limit_mb,
            compaction_tol_m=f.compaction_tol_m,
            # with a device, deform in a worker: beside it its cycle thread would wait
            # for the interpreter lock; in a modeller process of its own, the tool
            # node's contact proxies would (measured in the two-process demo: proxy
            # age p99 190 ms deforming in process, over the 100 ms max_age). In
            # simulated time the cycle is a task of this loop: deforming here keeps it exact
            offload=spec.device is not None and not simulated,
        )
        form_actors.append(actor)
        system.spawn(actor)
    for t in mine.tools:
        try:
            tool_actor = ToolActor(
                t.name,
                t.tool,
                t.forms,
                registry=registry,
                stiffness_n_per_m=t.stiffness_n_per_m,
                mailbox_capacity=t.mailbox_capacity,
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"{spec.source}: $.tools[{t.name!r}].tool: {err}") from err
        system.spawn(tool_actor)
    # prime every tool a script will use before the device moves (numba compiles on first use)
    await system.wait_idle()
    for t in mine.tools:
        if system.stopping:  # stopped (Ctrl-C) while starting: start nothing more
            return form_actors
        extra = _switched_to(spec, t.name)
        try:
            await system.actor(t.name).ask(WarmUp(extra), timeout_s=WARM_UP_TIMEOUT_S)
        except ActorStoppedError:
            if not system.stopping:
                raise
            return form_actors
    # and every form node where it deforms (its worker process beside a device)
    for f in mine.forms:
        if system.stopping:
            return form_actors
        specs = tuple(
            tool
            for t in spec.tools
            if f.id in t.forms
            for tool in (t.tool, *_switched_to(spec, t.name))
        )
        try:
            await system.actor(names.form_node(f.id)).ask(
                WarmUp(specs), timeout_s=WARM_UP_TIMEOUT_S
            )
        except ActorStoppedError:
            if not system.stopping:
                raise
            return form_actors
    return form_actors


def spawn_sources(system: ActorSystem, mine: LaunchSpec, device: DeviceNode | None = None) -> None:
    """Spawn the pose sources of ``mine``: its scripted nodes and its device
    (``device`` when built already, else built here)."""
    for s in mine.scripted:
        system.spawn(
            ScriptedPoseSource(
                s.name,
                s.waypoints,
                rate_hz=s.rate_hz,
                events=s.events,
            )
        )
    device = (
        device
        if device is not None
        else _device_node(mine, simulated=isinstance(system.clock, SimClock))
    )
    if device is not None:
        system.spawn(device)


def _device_node(mine: LaunchSpec, *, simulated: bool = False) -> DeviceNode | None:
    """The ``[device]`` node of ``mine``, built (its rig file read and checked), or None."""
    if mine.device is None:
        return None
    alone = not (mine.forms or mine.tools or mine.scripted)
    return make_device_node(mine.device, mine.source, alone=alone, simulated=simulated)


def foxglove_endpoint(spec: LaunchSpec, override: str | None = None) -> str | None:
    """The ``HOST:PORT`` the Foxglove view serves on: ``override``, else ``[viewer] foxglove``."""
    if override is not None:
        return override
    wanted = spec.viewer.foxglove if spec.viewer is not None else False
    if wanted is True:
        return f"{DEFAULT_HOST}:{DEFAULT_PORT}"
    return wanted or None


def make_view_node(spec: LaunchSpec, endpoint: str) -> FoxgloveViewNode:
    """The Foxglove view node of a launch: its forms, first tool and hardness, at ``endpoint``.

    Raises:
        ConfigError: for a malformed endpoint.
    """
    host, port = parse_endpoint(endpoint)
    return FoxgloveViewNode(
        FOXGLOVE_NODE,
        form_ids=[f.id for f in spec.forms],
        host=host,
        port=port,
        rate_hz=spec.viewer.rate_hz if spec.viewer is not None else 30.0,
        hardness_n=spec.forms[0].hardness_n,
        tool_spec=spec.tools[0].tool if spec.tools else None,
    )


def _switched_to(spec: LaunchSpec, tool_node: str) -> tuple[Any, ...]:
    """The tools a timed switch (of a scripted pose source or the device) gives ``tool_node``."""
    events = [e for s in spec.scripted for e in s.events]
    if spec.device is not None:
        events.extend(spec.device.events)
    return tuple(e.tool for e in events if e.tool_actor == tool_node)


#: The SCHED_FIFO priority of a device's process (every thread), when granted.
DEVICE_REALTIME_PRIORITY = 50


def make_device_node(
    spec: DeviceSpec, source: str = "<launch>", *, alone: bool = False, simulated: bool = False
) -> DeviceNode:
    """Build the ``[device]`` node: rig file, its ``haptics`` section plus overrides, hand.

    ``alone``: the node has its process to itself (no form or tool node beside
    it); the rig file's ``realtime_priority: auto`` then asks for SCHED_FIFO.
    ``simulated``: the node runs in simulated time (a SimClock): backend ``sim`` only.

    Raises:
        ConfigError: for an unreadable or invalid rig file, hand or override, or
            simulated time on a rig that is not simulated.
    """
    rig = load_rig(spec.rig)
    if simulated and rig.backend != "sim":
        raise ConfigError(
            f"{source}: $.system.clock: simulated time needs the simulated rig (backend sim); "
            f'{spec.rig} has backend {rig.backend!r}: use clock = "wall"'
        )
    if spec.seed is not None:
        rig = msgspec.structs.replace(rig, sim=msgspec.structs.replace(rig.sim, seed=spec.seed))
    params = merge_haptics(
        load_haptics(spec.rig), spec.haptics, source=source, path="$.device.haptics"
    )
    hand, end_s = None, None
    if spec.hand is not None:
        try:
            hand, end_s = hand_from_spec(spec.hand)
        except ValueError as err:
            raise ConfigError(f"{source}: $.device.hand: {err}") from err
    # in simulated time the cycle is a task of the event loop: no real-time thread to raise
    wanted = not simulated and (
        rig.realtime_priority == "on" or (rig.realtime_priority == "auto" and alone)
    )
    if rig.realtime_priority == "auto" and not alone and not simulated:
        logger.info(
            "%s: realtime_priority auto: normal scheduling, the device shares its process "
            "with the modeller's nodes",
            spec.name,
        )
    try:
        return DeviceNode(
            spec.name,
            rig,
            params,
            hand=hand,
            run_s=None if end_s is None else end_s + spec.settle_s,
            events=spec.events,
            realtime_priority=DEVICE_REALTIME_PRIORITY if wanted else None,
            realtime_required=rig.realtime_priority == "on" and not simulated,
        )
    except ValueError as err:
        raise ConfigError(f"{source}: $.device: {err}") from err


def spawn_observers(
    system: ActorSystem,
    spec: LaunchSpec,
    result: LaunchResult,
    record_path: str | None,
    foxglove: str | None,
) -> None:
    """Spawn the recorder (``record_path`` or ``[record]``) and the Foxglove view
    (``foxglove`` or ``[viewer]``) of a launch, where every topic is seen; note
    them in ``result``.

    Raises:
        ConfigError: the Foxglove view cannot serve at its address.
    """
    path = record_path or (spec.record.path if spec.record else None)
    if path:
        record = spec.record
        recorder = RecorderActor(
            path,
            record.topics if record else (),
            foxglove=record is not None and record.foxglove,
            foxglove_rate_hz=record.foxglove_rate_hz if record else 30.0,
            hardness_n=spec.forms[0].hardness_n,
            tool_spec=spec.tools[0].tool if spec.tools else None,
        )
        # a recorder that failed is not restarted: it would start the file anew
        system.spawn(recorder, SupervisionPolicy(Strategy.STOP, 0, 60.0))
        result.recording = path
        result.recorder = recorder.name
    endpoint = foxglove_endpoint(spec, foxglove)
    if endpoint is not None:
        view = make_view_node(spec, endpoint)
        result.foxglove_url = view.serve()  # a bad address fails here, in one line
        system.spawn(view)


async def run_launch(
    spec: LaunchSpec,
    clock: Clock | None = None,
    record_path: str | None = None,
    registry: ToolRegistry | None = None,
    handle_sigint: bool = False,
    on_started: Callable[[ActorSystem], Any] | None = None,
    foxglove: str | None = None,
    until_stopped: bool = False,
) -> LaunchResult:
    """Run ``spec`` until done, ``duration_s``, or a stop request.

    Args:
        spec: the validated launch file.
        clock: override the file's clock choice.
        record_path: record to this file (overrides ``[record].path``).
        registry: tool registry (default ``visurf.tools.default_registry()``),
            one for every node, so each tool is built once.
        handle_sigint: make Ctrl-C stop the system cleanly instead of cancelling it.
        on_started: called with the running system once every node is spawned
            (with several processes: the supervisor's own system, which sees
            every topic of every process).
        foxglove: serve the Foxglove view at this ``HOST:PORT`` (overrides
            ``[viewer] foxglove``).
        until_stopped: run until something stops the system (a window closed,
            Ctrl-C), not until the nodes are done; the reason is then ``"stopped"``.

    A launch whose nodes name more than one process runs each in a child
    process, supervised (see :mod:`visurf.launch._supervise`).

    Raises:
        ConfigError: if a node cannot be built from the file, or the Foxglove
            view cannot serve at its address.
        ActorError: if supervision stopped the system after a failure.
    """
    if len(spec.process_names()) > 1:
        from visurf.launch._supervise import run_processes

        if spec.clock == "sim" or isinstance(clock, SimClock):
            raise ConfigError(
                f"{spec.source}: $.system.clock: simulated time is one event loop's clock and "
                f"runs every node in one process; this launch names {len(spec.process_names())} "
                "(drop the nodes' process keys, or use the wall clock)"
            )

        if until_stopped:
            raise ConfigError(
                f"{spec.source}: a launch in several processes runs until its nodes are "
                "done; give it a pose source (a [device] or [[scripted]]), or one process"
            )
        return await run_processes(
            spec,
            record_path=record_path,
            handle_sigint=handle_sigint,
            on_started=on_started,
            foxglove=foxglove,
        )
    if clock is None:
        clock = SimClock() if spec.clock == "sim" else WallClock()
    policy = SupervisionPolicy(spec.strategy, spec.max_restarts, spec.window_s)  # type: ignore[arg-type]
    result = LaunchResult(duration_s=spec.duration_s, end=spec.end)
    system = ActorSystem(clock=clock, supervision=policy, auto_advance=isinstance(clock, SimClock))
    loop = asyncio.get_running_loop()
    async with system:
        if handle_sigint:
            loop.add_signal_handler(signal.SIGINT, system.stop)
        try:
            for name, value in spec.params.items():
                system.params.preset(name, value)
            spawn_observers(system, spec, result, record_path, foxglove)
            form_actors = await _spawn_nodes(
                system, spec, registry if registry is not None else default_registry()
            )
            if on_started is not None:
                on_started(system)
            timeout = spec.duration_s if spec.duration_s is not None else float("inf")
            try:
                if until_stopped:
                    cap = None if spec.duration_s is None else spec.duration_s
                    await asyncio.wait_for(system.wait_stopped(), cap)
                    result.reason = "stopped"
                else:
                    await system.wait_idle(timeout_s=timeout)
                    result.reason = "stopped" if system.stopping else "done"
            except (AskTimeoutError, TimeoutError):
                result.reason = "duration"
            result.info = introspect(system)
            result.forms = {a.form_id: a.snapshot() for a in form_actors}
            if spec.device is not None and any(a.name == spec.device.name for a in system.actors()):
                node = system.actor(spec.device.name)
                result.device = getattr(node, "status", None)
        finally:
            if handle_sigint:
                loop.remove_signal_handler(signal.SIGINT)
            result.failures = system.failures
    return result
