"""The supervisor of a multi-process launch: one child per process, and what they did.

``visurf launch`` (and ``visurf demo``) on a launch file whose nodes name
more than one process starts, in a fresh private runtime folder, one child
``visurf node - --process NAME --supervised`` per process (each in a session
of its own, so a terminal's Ctrl-C reaches the supervisor only, which then
stops them in order). Each child reads the launch from its standard input
and stops when that input ends: a supervisor that dies takes every child
with it, no orphan is left.

The supervisor is a process on the wire too (``launch``): it records every
topic (``[record]``), sees every message (``on_started``'s system: the demo's
summary, a viewer) and forwards each child's log lines to its own standard
error, prefixed with the process's name.

Supervision, per the launch file's ``[system.supervision]``: a child that dies
(or fails) is restarted under ``restart``, up to ``max_restarts`` within
``window_s``, its forms going on from the last state they published (the
supervisor keeps it and hands it to the new child); past that, or under ``stop``, every child is stopped and the run
fails, naming the process and how it ended. Ctrl-C (``handle_sigint``) or
``system.duration_s`` stops every child too. The outcome is a
:class:`~visurf.launch.LaunchResult` as a single-process run gives, with
:attr:`~visurf.launch.LaunchResult.processes` telling each process's end.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import shutil
import signal
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from visurf import names
from visurf.actors import (
    ActorSystem,
    Failure,
    QoS,
    Subscription,
    SupervisionPolicy,
    WallClock,
    introspect,
)
from visurf.errors import ProcessError
from visurf.launch._process import READY_TIMEOUT_S, SUPERVISOR, spec_to_data
from visurf.launch._run import LaunchResult, ProcessOutcome, spawn_observers
from visurf.launch._spec import LaunchSpec
from visurf.messages import FormState
from visurf.recording import MessageCodec
from visurf.transport import Bridge, Endpoints, new_runtime_dir, open_session, socket_endpoint

logger = logging.getLogger(__name__)

#: How long a child may take to stop after its input ended, s (then SIGTERM, then SIGKILL).
STOP_GRACE_S = 15.0
#: After a fatal death, the others run this long before they are stopped, s: they
#: see the dead process's nodes go and say so (a modeller keeps its forms).
DEATH_GRACE_S = 1.0
#: Log lines kept per process for the outcome.
LOG_TAIL = 200
#: The longest line a child may send (its outcome holds its final forms), bytes.
LINE_LIMIT = 1 << 28


@dataclass(slots=True)
class _Child:
    name: str
    proc: asyncio.subprocess.Process | None = None
    result: dict[str, Any] | None = None
    outcome: ProcessOutcome = field(default_factory=lambda: ProcessOutcome(""))
    restart_times: deque[float] = field(default_factory=deque)
    tasks: list[asyncio.Task[Any]] = field(default_factory=list)
    #: the latest published state of each of its forms (a restart goes on from it)
    forms: list[Subscription[FormState]] = field(default_factory=list)


async def _start_child(child: _Child, spec: LaunchSpec, folder: Path) -> None:
    level = logging.getLogger().getEffectiveLevel()
    verbose = ["-v"] * (level <= logging.INFO) + ["-v"] * (level <= logging.DEBUG)
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "visurf",
        *verbose,
        "node",
        "-",
        "--process",
        child.name,
        "--runtime-dir",
        str(folder),
        "--supervised",
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        start_new_session=True,  # a terminal's Ctrl-C is the supervisor's to handle
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        limit=LINE_LIMIT,
    )
    child.proc = proc
    child.result = None
    child.outcome.pid = proc.pid
    child.outcome.exit_code = None
    assert proc.stdin is not None
    codec = MessageCodec()
    states = [state for sub in child.forms if (state := sub.latest()) is not None]
    payload = {
        "source": spec.source,
        "launch": spec_to_data(spec),
        "resume": {s.form_id: codec.encode(s).decode() for s in states},
    }
    proc.stdin.write(json.dumps(payload).encode() + b"\n")
    await proc.stdin.drain()
    child.tasks = [
        asyncio.ensure_future(_read_results(child, proc)),
        asyncio.ensure_future(_read_log(child, proc)),
    ]


async def _read_results(child: _Child, proc: asyncio.subprocess.Process) -> None:
    assert proc.stdout is not None
    async for line in proc.stdout:
        try:
            message = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(message, dict) and message.get("event") == "result":
            child.result = message.get("result")


async def _read_log(child: _Child, proc: asyncio.subprocess.Process) -> None:
    assert proc.stderr is not None
    async for raw in proc.stderr:
        line = raw.decode(errors="replace").rstrip("\n")
        child.outcome.log.append(line)
        del child.outcome.log[:-LOG_TAIL]
        print(f"[{child.name}] {line}", file=sys.stderr, flush=True)


def _end_input(child: _Child) -> None:
    proc = child.proc
    if proc is not None and proc.stdin is not None and not proc.stdin.is_closing():
        proc.stdin.close()


async def _reap(child: _Child) -> None:
    """Wait for a child whose input ended; SIGTERM, then SIGKILL, if it lingers."""
    proc = child.proc
    if proc is None:
        return
    for sig in (None, signal.SIGTERM, signal.SIGKILL):
        if sig is not None and proc.returncode is None:
            logger.warning("process %s did not stop; sending %s", child.name, sig.name)
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(sig)
        try:
            await asyncio.wait_for(proc.wait(), STOP_GRACE_S)
            break
        except TimeoutError:
            continue
    for task in child.tasks:
        with contextlib.suppress(Exception):
            await asyncio.wait_for(task, 5.0)
    child.outcome.exit_code = proc.returncode


async def run_processes(
    spec: LaunchSpec,
    *,
    record_path: str | None = None,
    handle_sigint: bool = False,
    on_started: Callable[[ActorSystem], Any] | None = None,
    foxglove: str | None = None,
) -> LaunchResult:
    """Run every process of ``spec`` as a supervised child (see the module docstring).

    The recorder and the Foxglove view run here, where every topic is seen.

    Raises:
        ConfigError: the transport could not open, or the Foxglove view cannot
            serve at its address.
    """
    policy = SupervisionPolicy(spec.strategy, spec.max_restarts, spec.window_s)  # type: ignore[arg-type]
    result = LaunchResult(duration_s=spec.duration_s, end=spec.end)
    folder = new_runtime_dir(Path(spec.source).stem or "launch")
    processes = spec.process_names()
    session = open_session(
        Endpoints(
            listen=(socket_endpoint(folder, SUPERVISOR),),
            connect=tuple(socket_endpoint(folder, p) for p in processes),
        )
    )
    children = {name: _Child(name, outcome=ProcessOutcome(name)) for name in processes}
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    system = ActorSystem(clock=WallClock(), supervision=policy)
    try:
        async with system:
            bridge = Bridge(system, session, SUPERVISOR, import_all=True)
            bridge.start()
            if handle_sigint:
                loop.add_signal_handler(signal.SIGINT, stop.set)
            try:
                spawn_observers(system, spec, result, record_path, foxglove)
                running = asyncio.Event()  # a pose source started: the run proper began
                watch = system.bus.subscribe(
                    names.PROCESSES,
                    QoS(256),
                    notify=lambda sub: (
                        running.set()
                        if any(s.state in ("running", "done") for s in sub.drain())
                        else None
                    ),
                )
                for child in children.values():
                    child.forms = [
                        system.bus.subscribe(names.form_state(f.id), QoS.latest())
                        for f in spec.only(child.name).forms
                    ]
                    await _start_child(child, spec, folder)
                if on_started is not None:
                    on_started(system)
                result.reason = await _supervise(
                    spec, children, folder, stop, policy, result, running
                )
                system.bus.unsubscribe(watch)
                for child in children.values():
                    _end_input(child)
                await asyncio.gather(*(_reap(c) for c in children.values()))
                await asyncio.sleep(0.2)  # the last messages in flight reach the recorder
                result.info = introspect(system)
            finally:
                if handle_sigint:
                    loop.remove_signal_handler(signal.SIGINT)
                for child in children.values():
                    _end_input(child)
                    if child.proc is not None and child.proc.returncode is None:
                        with contextlib.suppress(ProcessLookupError):
                            child.proc.kill()
                        await child.proc.wait()  # reaped here: no zombie, no late transport
                    for task in child.tasks:
                        task.cancel()
                bridge.close()
    finally:
        session.close()
        shutil.rmtree(folder, ignore_errors=True)
    result.failures = [*system.failures, *result.failures]
    _collect(children, result)
    return result


async def _supervise(
    spec: LaunchSpec,
    children: dict[str, _Child],
    folder: Path,
    stop: asyncio.Event,
    policy: SupervisionPolicy,
    result: LaunchResult,
    running: asyncio.Event,
) -> str:
    """Wait until every child ended as it should, a stop, the cap or a fatal death.

    The ``system.duration_s`` cap counts from ``running`` (a pose source
    started, every process warm), as in one process: start-up, cold kernel
    compilation above all (tens of seconds on a fresh install), is not the run's.
    :data:`READY_TIMEOUT_S` bounds the wait for it.
    """
    loop = asyncio.get_running_loop()
    deadline: float | None = None
    start_by = loop.time() + READY_TIMEOUT_S
    stopper = asyncio.ensure_future(stop.wait())
    try:
        while True:
            if deadline is None and spec.duration_s is not None and running.is_set():
                deadline = loop.time() + spec.duration_s
            alive = {
                asyncio.ensure_future(c.proc.wait()): c
                for c in children.values()
                if c.proc is not None and c.proc.returncode is None
            }
            if not alive:
                return "done"
            waiting = not running.is_set()  # for the start: bounded by start_by
            started = asyncio.ensure_future(running.wait())
            end = start_by if waiting else deadline  # None: no cap once running
            finished, _ = await asyncio.wait(
                {*alive, stopper, *([started] if waiting else [])},
                timeout=None if end is None else max(0.0, end - loop.time()),
                return_when=asyncio.FIRST_COMPLETED,
            )
            for fut in (*alive, started):
                if fut not in finished:
                    fut.cancel()
            if stopper in finished:
                return "stopped"
            if not finished:
                return "duration"
            finished.discard(started)
            for fut in finished:
                child = alive[fut]
                for task in child.tasks:  # the outcome line and the last log lines
                    with contextlib.suppress(Exception):
                        await asyncio.wait_for(task, 2.0)
                child.outcome.exit_code = child.proc.returncode if child.proc else None
                if _ended_well(child):
                    continue
                how = _how_it_ended(child)
                if not await _restart(spec, child, folder, policy, how, result):
                    return "failed"
    finally:
        stopper.cancel()


def _ended_well(child: _Child) -> bool:
    res = child.result
    return (
        child.outcome.exit_code == 0
        and res is not None
        and res.get("reason") == "done"
        and not any(f.get("action") == "stopped system" for f in res.get("failures", ()))
    )


def _how_it_ended(child: _Child) -> str:
    code = child.outcome.exit_code
    if child.result is not None:
        fatal = [f for f in child.result.get("failures", ()) if f.get("action") == "stopped system"]
        if fatal:
            f = fatal[0]
            return f"{f['actor']} failed in {f['where']}: {f['kind']}: {f['error']}"
        return f"it ended {child.result.get('reason')!r} with exit code {code}"
    if code is not None and code < 0:
        return f"it died of signal {signal.Signals(-code).name}"
    return f"it died with exit code {code} and no outcome"


async def _restart(
    spec: LaunchSpec,
    child: _Child,
    folder: Path,
    policy: SupervisionPolicy,
    how: str,
    result: LaunchResult,
) -> bool:
    """Restart ``child`` if the policy allows; False: the run stops."""
    error = ProcessError(f"process {child.name}: {how}")
    now = time.monotonic()
    times = child.restart_times
    while times and now - times[0] > policy.window_s:
        times.popleft()
    if policy.strategy.value == "restart" and len(times) < policy.max_restarts:
        times.append(now)
        child.outcome.restarts += 1
        result.failures.append(Failure(child.name, "process", error, "restarted"))
        logger.warning("%s; restarting it (%d/%d)", error, len(times), policy.max_restarts)
        await _start_child(child, spec, folder)
        return True
    result.failures.append(Failure(child.name, "process", error, "stopped system"))
    logger.error("%s; stopping the launch", error)
    await asyncio.sleep(DEATH_GRACE_S)  # the others see it go (liveliness) and say so
    return False


def _collect(children: dict[str, _Child], result: LaunchResult) -> None:
    """Fill the result from each child's outcome."""
    codec = MessageCodec()
    for name, child in children.items():
        result.processes[name] = child.outcome
        res = child.result
        if res is None:
            continue
        child.outcome.figures = dict(res.get("figures", {}))
        child.outcome.notes = list(res.get("notes", ()))
        for fid, text in res.get("forms", {}).items():
            result.forms[fid] = codec.decode("FormState", text.encode())
        if res.get("device"):
            result.device = codec.decode("DeviceStatus", res["device"].encode())
        for f in res.get("failures", ()):
            error = ProcessError(f"{f['kind']}: {f['error']}", kind=f["kind"])
            result.failures.append(Failure(f"{name}/{f['actor']}", f["where"], error, f["action"]))
