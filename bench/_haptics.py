"""Haptic loop benchmark: ``python -m bench haptics [--seconds S] [--json OUT.json]``.

Cases ``loop_500hz`` and ``loop_250hz`` run the whole closed loop for 30 s each
(``--seconds`` shortens, ``--quick`` runs 5 s): the simulated rig of
configs/rig.yaml on a virtual bus, the master's cycle (SYNC -> TPDOs ->
control law with the latest contact from the tool actor -> RPDOs), the
device node publishing the device topics, a trowel tool actor colliding with
a 32x32 bicubic plate and a form actor deforming it. The scripted hand
presses the handle into the plate at spot after spot (harder than its 3 N
hardness, so the plate yields) and lifts it between presses.

Figures:

* ``cycles_complete_fraction``: cycles whose TPDOs all arrived and whose RPDOs
  went out before the next SYNC, over all cycles due (skipped ones included).
* ``period_error_p50_s`` / ``_p99_s``: ``|t[k+1] - t[k] - period|`` between
  consecutive cycle starts.
* ``latency_p50_s`` / ``_p99_s``: on the wire (a sniffer bus on the channel,
  frame send times), from the force/torque sensor's last TPDO of a cycle to
  the first RPDO carrying the velocity command computed from it.
* ``backup_clock_cycles``: cycles the cycle clock's backup thread ran because
  the primary had not started them half a period after their deadline.
* ``cpu_fraction``: process CPU time / wall time (rig, master, actors; both
  cores count, so up to 2.0 on this machine).
* ``contacts_per_s``, ``deformations``: the tool actor's work meanwhile.

Peer, same run (``min(seconds, 10)`` s): the same control law run on the event
loop instead of in the cycle (each sample handed to asyncio, the command set
with ``set_velocity_command`` for the next cycle's RPDOs), as a design that
clocks the law with asyncio would. ``ratio_vs_event_loop_latency_p50`` is the
peer's latency / ViSurf's (larger is better for ViSurf).

Floor, same run: the drivers suite's idle clock (a thread that only sleeps to
the same deadlines, after the case), ``idle_clock_*``; and, during the
measured seconds, the same in a separate idle process (``idle_process_*``;
``idle_process_late_over_period_fraction`` is the share of deadlines that
process woke a whole period late: cycles the host took away from any process).
On a shared VM they bound what any in-process loop can reach.

Then the layout cases (``two_process_500hz``, ``two_process_split``; see
:mod:`bench._layout`): the device in its own process and the modeller in
another, as ``visurf launch`` runs them, against the same launch in one process.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import queue
import time
import uuid
from array import array
from pathlib import Path
from typing import Any

from bench._drivers import _idle_clock, _idle_process, _pct
from bench._layout import run_cases
from visurf.actors import ActorSystem, WallClock
from visurf.drivers.canopen import FastVirtualBus, RigConfig, TrajectoryHand, load_rig
from visurf.drivers.haptics import load_haptics
from visurf.forms import flat_patch
from visurf.nodes import DeviceNode, FormActor, ToolActor, WarmUp

RIG = Path(__file__).resolve().parents[1] / "configs" / "rig.yaml"
DEFAULT_SECONDS = 30.0
CASES = (("loop_500hz", 500.0), ("loop_250hz", 250.0))
SYNC_ID = 0x080
SURFACE_Z_M = -0.01


def _hand(seconds: float) -> TrajectoryHand:
    """Presses at spots on a 5 x 5 grid, 1.2 s each: over the spot, down 15 mm past the
    surface (the 200 N/m grip then pulls with up to 6 N), back up."""
    spots = [(0.02 * (i % 5 - 2), 0.02 * (i // 5 % 5 - 2)) for i in range(int(seconds / 1.2) + 2)]
    points: list[tuple[float, tuple[float, float, float]]] = [(0.0, (0.0, 0.0, 0.0))]
    t = 0.3
    for x, y in spots:
        points += [
            (t, (x, y, 0.0)),
            (t + 0.3, (x, y, 0.0)),
            (t + 0.7, (x, y, SURFACE_Z_M - 0.015)),
            (t + 0.9, (x, y, SURFACE_Z_M - 0.015)),
        ]
        t += 1.2
    return TrajectoryHand(tuple(points), stiffness_n_per_m=200.0, max_force_n=6.0)


class _Wire:
    """Sensor-frame-to-RPDO latencies from a sniffer bus, drained as the run goes.

    With ``lag`` 0 the command of cycle k leaves with cycle k's RPDOs (the law in
    the cycle); with ``lag`` 1 it leaves with cycle k+1's at the earliest (the
    law on the event loop), so the latency runs from the previous cycle's frame.
    """

    def __init__(self, rig: RigConfig) -> None:
        # python-can's virtual bus would share a Queue lock with the cycle thread
        self.bus = FastVirtualBus(channel=rig.buses[0].channel)
        sensor = rig.sensor.node_id
        self.sensor_ids = {0x180 + sensor, 0x280 + sensor}
        self.rpdo_ids = {0x200 + d.node_id for d in rig.drives}
        self.latencies: list[float] = []
        self.recording = False
        self.lag = 0
        self._sensor_ts: list[float | None] = [None, None]  # this cycle's, the previous one's
        self._rpdo_seen = True

    def drain(self) -> None:
        # straight from the bus's receive queue: BusABC.recv's filtering and
        # logging per frame would make the instrument a load on the event loop
        get = self.bus.queue.get_nowait
        while True:
            try:
                msg = get()
            except queue.Empty:
                return
            cid = msg.arbitration_id
            if cid == SYNC_ID:
                self._sensor_ts = [None, self._sensor_ts[0]]
                self._rpdo_seen = False
            elif cid in self.sensor_ids:
                self._sensor_ts[0] = msg.timestamp
            elif cid in self.rpdo_ids and not self._rpdo_seen:
                self._rpdo_seen = True
                cause = self._sensor_ts[self.lag]
                if self.recording and cause is not None:
                    self.latencies.append(msg.timestamp - cause)


async def _drain(wire: _Wire, stop: asyncio.Event) -> None:
    while not stop.is_set():
        wire.drain()
        await asyncio.sleep(0.01)  # short bursts: ~150 frames at 500 Hz


async def _measure(node: DeviceNode, wire: _Wire, seconds: float) -> dict[str, Any]:
    master = node.master
    assert master is not None
    engine, clock = master.engine, master.clock
    clock.starts_s = starts = array("d")
    done0, total0, skipped0 = engine.cycles_complete, engine.cycles_total, clock.skipped
    backup0 = clock.backup_cycles
    contacts0 = node.loop.cycles
    wire.drain()
    wire.latencies.clear()
    wire.recording = True
    wall0, cpu0 = time.perf_counter(), time.process_time()
    floor = asyncio.create_task(_idle_process(master.rig.cycle_s, seconds))
    await asyncio.sleep(seconds)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    done = engine.cycles_complete - done0
    total = engine.cycles_total - total0 + clock.skipped - skipped0
    skipped = clock.skipped - skipped0
    backup = clock.backup_cycles - backup0
    wire.drain()
    wire.recording = False
    clock.starts_s = None
    idle = await floor
    errors = [abs(b - a - master.rig.cycle_s) for a, b in itertools.pairwise(starts)]
    return {
        "complete": done / total if total else 0.0,
        "p50": _pct(errors, 0.5),
        "p99": _pct(errors, 0.99),
        "latency_p50": _pct(wire.latencies, 0.5),
        "latency_p99": _pct(wire.latencies, 0.99),
        "cpu": cpu / wall,
        "wall": wall,
        "cycles": total,
        "skipped": skipped,
        "backup": backup,
        "hook_cycles": node.loop.cycles - contacts0,
        "idle_over_half": idle["over_half_period"],
        "idle_over_period": idle["over_period"],
    }


async def _event_loop_peer(
    system: ActorSystem, node: DeviceNode, wire: _Wire, seconds: float
) -> dict[str, Any]:
    """The same law, run on the event loop; its command goes out with a later cycle's RPDOs."""
    master = node.master
    assert master is not None
    loop = node.loop
    stream = master.subscribe()
    master.set_on_cycle(None)
    loop.check_timing = False  # the event loop skips samples: that is not the cycle overrunning

    async def run_law() -> None:
        async for sample in stream:
            command = loop.on_cycle(sample)
            if command is not None:
                master.set_velocity_command(command)

    task = system.add_task(run_law(), "bench:event-loop-law", daemon=True)
    try:
        figures = await _measure_peer(wire, seconds)
    finally:
        master.unsubscribe(stream)
        await task
        loop.check_timing = True
        master.set_on_cycle(loop.on_cycle)
    return figures


async def _measure_peer(wire: _Wire, seconds: float) -> dict[str, Any]:
    wire.drain()
    wire.latencies.clear()
    wire.lag, wire.recording = 1, True
    await asyncio.sleep(seconds)
    wire.drain()
    wire.lag, wire.recording = 0, False
    return {"latency_p50": _pct(wire.latencies, 0.5), "latency_p99": _pct(wire.latencies, 0.99)}


async def _run_case(rig: RigConfig, seconds: float, peer_seconds: float) -> dict[str, Any]:
    params = load_haptics(RIG)
    wire = _Wire(rig)
    stop = asyncio.Event()
    try:
        async with ActorSystem(clock=WallClock()) as system:
            plate = flat_patch(32, 32, size_m=(0.2, 0.2), center_m=(0.0, 0.0, SURFACE_Z_M))
            form = FormActor("plate", plate, hardness_n=3.0)
            system.spawn(form)
            tool = ToolActor(
                "hand",
                {"kind": "trowel", "length_m": 0.03, "width_m": 0.03},
                ["plate"],
                stiffness_n_per_m=2000.0,
            )
            system.spawn(tool)
            await system.wait_idle()
            await tool.ask(WarmUp(), timeout_s=120.0)
            node = DeviceNode("device", rig, params, hand=_hand(seconds + peer_seconds + 2.0))
            system.spawn(node)
            while node.status is None or node.status.state != "enabled":
                if node.error is not None:
                    raise node.error
                await asyncio.sleep(0.01)
            system.add_task(_drain(wire, stop), "bench:wire", daemon=True)
            contacts0 = _published(system, "/tool/contact")
            figures = await _measure(node, wire, seconds)
            contacts = _published(system, "/tool/contact") - contacts0
            deformations = form.version
            peer = await _event_loop_peer(system, node, wire, peer_seconds)
            stop.set()
            fault = str(node.error) if node.error else ""
            system.stop()
        idle = await asyncio.to_thread(_idle_clock, rig.cycle_s, peer_seconds)
    finally:
        wire.bus.shutdown()
    out: dict[str, Any] = {
        "cycles_complete_fraction": figures["complete"],
        "period_error_p50_s": figures["p50"],
        "period_error_p99_s": figures["p99"],
        "latency_p50_s": figures["latency_p50"],
        "latency_p99_s": figures["latency_p99"],
        "cpu_fraction": figures["cpu"],
        "cycles": figures["cycles"],
        "skipped_cycles": figures["skipped"],
        "backup_clock_cycles": figures["backup"],
        "contacts_per_s": contacts / figures["wall"],
        "deformations": deformations,
        "seconds": figures["wall"],
        "event_loop_latency_p50_s": peer["latency_p50"],
        "event_loop_latency_p99_s": peer["latency_p99"],
        "ratio_vs_event_loop_latency_p50": peer["latency_p50"] / figures["latency_p50"]
        if figures["latency_p50"] > 0
        else float("nan"),
        "idle_clock_late_p99_s": idle["p99"],
        "idle_clock_late_over_half_period_fraction": idle["over_half_period"],
        "idle_process_late_over_half_period_fraction": figures["idle_over_half"],
        "idle_process_late_over_period_fraction": figures["idle_over_period"],
    }
    if fault:
        out["fault"] = fault
    return out


def _published(system: ActorSystem, topic: str) -> int:
    return next((t.published for t in system.bus.topics() if t.name == topic), 0)


def run(args: argparse.Namespace) -> dict[str, Any]:
    seconds = getattr(args, "seconds", None) or (
        5.0 if getattr(args, "quick", False) else DEFAULT_SECONDS
    )
    peer_seconds = min(seconds, 10.0)
    base = load_rig(RIG)
    cases: dict[str, Any] = {}
    for name, hz in CASES:
        rig = base.replace(cycle_hz=hz).with_bus(
            "can0", interface="virtual", channel=f"bench-{uuid.uuid4().hex[:8]}"
        )
        cases[name] = asyncio.run(_run_case(rig, seconds, peer_seconds))
    cases.update(run_cases(_hand(seconds), seconds))
    return {"suite": "haptics", "cases": cases}
