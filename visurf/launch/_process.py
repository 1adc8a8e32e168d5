"""One process of a multi-process launch: its nodes, its bridge, its part of the run.

``visurf node CONFIG --process NAME`` runs this (the supervisor of ``visurf
launch`` starts one child per process with ``--supervised``). In order:

1. the bridge to the other processes comes up (:class:`~visurf.transport.Bridge`);
2. the process's form and tool nodes are spawned and warmed up (every kernel
   compiled where it will run), then it says ``ready`` on ``/system/processes``;
3. a process with a pose source (the device, a script) waits until every
   process of the launch is ready, so no device enables its drives while a
   modeller still compiles; then the source starts;
4. a process with a pose source ends when it is done and idle (it says
   ``done``); one without ends once every process with a source said
   ``done`` and it is idle itself (every deformation applied). A process with a
   source that went away without ``done`` is said in the notes; the forms
   keep their state.

A supervised child reads its launch from the first line of its standard input
(the launch as data), stops cleanly when its input ends (the supervisor
stopped or died: no child outlives it) and writes its outcome as one JSON
line to the protocol stream the supervisor reads.
"""

from __future__ import annotations

import asyncio
import logging
import os
import resource
import time
from array import array
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import msgspec

from visurf import names
from visurf.actors import ActorSystem, QoS, SupervisionPolicy, WallClock, introspect
from visurf.errors import ActorError, AskTimeoutError
from visurf.launch._run import spawn_sources, spawn_warm
from visurf.launch._spec import LaunchSpec
from visurf.messages import FormState, NodeStatus, ProcessState
from visurf.nodes import DeviceNode, FormActor
from visurf.recording import MessageCodec
from visurf.tools import ToolRegistry, default_registry
from visurf.transport import Bridge, Endpoints, default_endpoints, open_session

logger = logging.getLogger(__name__)

#: How long a source process waits for the others to be ready, s.
READY_TIMEOUT_S = 300.0
#: The name the supervisor goes by on the wire (it records and watches).
SUPERVISOR = "launch"


def process_endpoints(spec: LaunchSpec, process: str, folder: Path) -> Endpoints:
    """Where ``process`` listens and connects: its unix socket in ``folder`` and the
    others' (the supervisor's too), plus what ``[processes.<name>]`` names."""
    base = default_endpoints(folder, process, (*spec.process_names(), SUPERVISOR))
    extra = spec.processes.get(process)
    if extra is None:
        return base
    return Endpoints(base.listen + extra.listen, base.connect + extra.connect)


def spec_to_data(spec: LaunchSpec) -> dict[str, Any]:
    """The launch as plain data that :func:`~visurf.launch.parse_launch` reads back
    (without its ``[record]``: the supervisor records)."""
    data: dict[str, Any] = msgspec.to_builtins(msgspec.structs.replace(spec, record=None))
    data.pop("_source", None)
    data.pop("record", None)
    return data


def process_result(
    process: str,
    reason: str,
    system: ActorSystem,
    form_actors: list[FormActor],
    figures: dict[str, Any],
    notes: list[str],
) -> dict[str, Any]:
    """One process's outcome as plain data (the line a child sends its supervisor)."""
    codec = MessageCodec()
    device = next((a for a in system.actors() if isinstance(a, DeviceNode)), None)
    status = None if device is None or device.status is None else device.status
    return {
        "process": process,
        "reason": reason,
        "forms": {a.form_id: codec.encode(a.snapshot()).decode() for a in form_actors},
        "device": None if status is None else codec.encode(status).decode(),
        "failures": [
            {
                "actor": f.actor,
                "where": f.where,
                "kind": type(f.error).__name__,
                "error": str(f.error),
                "action": f.action,
            }
            for f in system.failures
        ],
        "info": msgspec.to_builtins(introspect(system), str_keys=True),
        "figures": figures,
        "notes": notes,
    }


def _figures(system: ActorSystem, wall0: float, cpu0: float) -> dict[str, Any]:
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    out: dict[str, Any] = {
        "wall_s": wall,
        "cpu_s": cpu,
        "cpu_fraction": cpu / wall if wall > 0 else 0.0,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }
    for actor in system.actors():
        if isinstance(actor, FormActor):
            out[f"{actor.form_id}.deformations"] = actor.version
        if isinstance(actor, DeviceNode) and actor.master is not None:
            engine, clock = actor.master.engine, actor.master.clock
            total = engine.cycles_total + clock.skipped
            out["device.cycle_hz"] = actor.rig.cycle_hz
            out["device.cycles"] = total
            out["device.cycles_complete_fraction"] = (
                engine.cycles_complete / total if total else 0.0
            )
            out["device.skipped_cycles"] = clock.skipped
            out["device.realtime_priority"] = actor.realtime_granted
            ages = sorted(actor.loop.proxy_ages_s or ())
            if ages:
                out["device.proxy_age_p50_s"] = ages[len(ages) // 2]
                out["device.proxy_age_p99_s"] = ages[min(len(ages) - 1, int(0.99 * len(ages)))]
                out["device.proxy_age_max_s"] = ages[-1]
    return out


class _States:
    """What the other processes said on ``/system/processes``, and which went away."""

    def __init__(self, system: ActorSystem, process: str) -> None:
        self.process = process
        self.last: dict[str, str] = {}
        self.done: set[str] = set()
        self.changed = asyncio.Event()
        self.gone: list[tuple[str, str]] = []  # each node of another process that went
        self.back: set[tuple[str, str]] = set()  # and those of them that came back
        self._states = system.bus.subscribe(names.PROCESSES, QoS(256), notify=self._notify)
        self._nodes = system.bus.subscribe(names.NODES, QoS(256), notify=self._notify)

    def _notify(self, _sub: Any) -> None:
        self.changed.set()

    def take(self) -> None:
        for state in self._states.drain():
            if state.process != self.process:
                self.last[state.process] = state.state
                if state.state == "done":
                    self.done.add(state.process)
        for status in self._nodes.drain():
            if not isinstance(status, NodeStatus):
                continue
            node = (status.process, status.node)
            if not status.alive:
                self.gone.append(node)
                self.back.discard(node)
            elif node in self.gone:
                self.back.add(node)
                logger.warning("%s: process %s: node %s is back", self.process, *node)

    async def until(self, check: Callable[[], bool], system: ActorSystem) -> bool:
        """Wait until ``check()`` (True) or the system stops (False)."""
        while True:
            self.take()
            if check():
                return True
            if system.stopping:
                return False
            self.changed.clear()
            waiter = asyncio.ensure_future(self.changed.wait())
            stopped = asyncio.ensure_future(system.wait_stopped())
            try:
                await asyncio.wait((waiter, stopped), return_when=asyncio.FIRST_COMPLETED)
            finally:
                waiter.cancel()
                stopped.cancel()


async def run_process(
    spec: LaunchSpec,
    process: str,
    endpoints: Endpoints,
    *,
    registry: ToolRegistry | None = None,
    stop_when: Callable[[ActorSystem], Any] | None = None,
    resume: Mapping[str, FormState] | None = None,
) -> dict[str, Any]:
    """Run ``process``'s part of ``spec`` until its part is done (see the module docstring).

    Args:
        spec: the whole launch (the other processes' names and sources come from it).
        process: which process this is.
        endpoints: where this process listens and connects.
        registry: the tool registry.
        stop_when: called with the running system; it stops the system when
            the supervisor says so (a supervised child watches its input).
        resume: states to start this process's forms from, by form id (a
            restarted modeller goes on from the last state it published).

    Returns:
        The outcome as plain data (see :func:`process_result`).

    Raises:
        ConfigError: a node cannot be built or the transport cannot open.
    """
    mine = spec.only(process)
    others = [p for p in spec.process_names() if p != process]
    waiting = [p for p in spec.process_names() if spec.has_sources(p) and p != process]
    policy = SupervisionPolicy(spec.strategy, spec.max_restarts, spec.window_s)  # type: ignore[arg-type]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    session = open_session(endpoints)
    notes: list[str] = []
    reason = "stopped"
    form_actors: list[FormActor] = []
    system = ActorSystem(clock=WallClock(), supervision=policy)
    bridge = Bridge(system, session, process)
    try:
        async with system:
            bridge.start()
            watcher = None if stop_when is None else asyncio.ensure_future(stop_when(system))
            states = _States(system, process)

            def say(state: str, why: str = "") -> None:
                system.bus.publish(
                    names.PROCESSES,
                    ProcessState(system.clock.now_s(), process, state, why, os.getpid()),
                )

            try:
                for name, value in spec.params.items():
                    system.params.preset(name, value)
                form_actors = await spawn_warm(
                    system, spec, mine, registry or default_registry(), resume
                )
                say("ready")
                if mine.scripted or mine.device is not None:
                    reason = await _run_sources(system, spec, mine, states, others, say)
                else:
                    say("running")
                    done = await states.until(
                        lambda: all(p in states.done for p in waiting), system
                    )
                    if done:
                        await system.wait_idle(timeout_s=float("inf"))
                        reason = "stopped" if system.stopping else "done"
            finally:
                if watcher is not None:
                    watcher.cancel()
                say("stopping", reason)
                states.take()
                for p, n in dict.fromkeys(states.gone):
                    if (p, n) in states.back:
                        notes.append(f"process {p}: node {n} was lost and came back")
                        continue
                    if p in states.done:  # its normal end: nothing to note
                        logger.info("%s: process %s: node %s went away", process, p, n)
                        continue
                    notes.append(f"process {p}: node {n} went away before it was done")
                    logger.warning(
                        "%s: process %s: node %s went away before it was done", process, p, n
                    )
                bridge.close()
    except ActorError as err:  # supervision stopped this process: its failures say why
        logger.error("%s: %s", process, err)
    finally:
        bridge.close()
        session.close()
    figures = _figures(system, wall0, cpu0)
    figures["bridge.refused"] = bridge.refused
    return process_result(process, reason, system, form_actors, figures, notes)


async def _run_sources(
    system: ActorSystem,
    spec: LaunchSpec,
    mine: LaunchSpec,
    states: _States,
    others: list[str],
    say: Callable[..., None],
) -> str:
    """Wait until every other process is warm, run the pose sources until done; the reason."""
    ready = await asyncio.wait_for(
        states.until(
            lambda: all(states.last.get(p) in ("ready", "running", "done") for p in others),
            system,
        ),
        READY_TIMEOUT_S,
    )
    if not ready:
        return "stopped"
    spawn_sources(system, mine)
    for actor in system.actors():
        if isinstance(actor, DeviceNode):
            actor.loop.proxy_ages_s = array("d")  # the outcome's proxy_age figures
    say("running")
    timeout = spec.duration_s if spec.duration_s is not None else float("inf")
    try:
        await system.wait_idle(timeout_s=timeout)
    except AskTimeoutError:
        return "duration"
    if system.stopping:
        return "stopped"
    say("done")
    return "done"
