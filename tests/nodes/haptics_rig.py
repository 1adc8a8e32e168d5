"""The closed haptic loop on the virtual bus, for the loop and fault tests.

:class:`ClosedLoop` runs the real path: the simulated rig speaks CANopen on a
fresh virtual channel, the master's cycle clock runs the haptic loop in its
cycle, the :class:`~visurf.nodes.DeviceNode` publishes the device
topics, a tool actor (a trowel) collides with a plate held by a form actor
and sends its contact back. The test side only watches:

* a *trace*: the master's hook is wrapped (a fake around the real hook, never
  replacing it) to record every cycle's sample, the law's output and the
  SYNCs seen on the wire so far; it can also tamper with a sample or stall
  the cycle, to inject the faults that cannot be sent as CAN frames;
* a *wire* sniffer: one more python-can bus on the rig's virtual channel
  receives every frame (SYNC, TPDO, RPDO, EMCY, heartbeat) with its send time.

The plate lies at z = -10 mm, the handle starts at the origin above it.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
import uuid
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import msgspec

from visurf import names
from visurf.actors import ActorSystem, WallClock
from visurf.drivers.canopen import (
    Command,
    DeviceSample,
    FastVirtualBus,
    ForceScript,
    RigConfig,
    load_rig,
)
from visurf.drivers.haptics import HapticOutput, HapticsParams, load_haptics
from visurf.forms import flat_patch
from visurf.nodes import DeviceNode, FormActor, ToolActor, WarmUp

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
SURFACE_Z_M = -0.01
HARDNESS_N = 3.0
STIFFNESS_N_PER_M = 2000.0
CYCLE_HZ = 250.0
SYNC_ID = 0x080
RPDO1_BASE = 0x200
_Z0 = (0.0, 0.0, 0.0)
#: The hand rests 0.4 s, then pushes down with 4 N (over the plate's 3 N hardness).
PUSH = ForceScript(((0.0, _Z0, _Z0), (0.4, _Z0, _Z0), (0.5, (0.0, 0.0, -4.0), _Z0)))


def make_rig(**changes: Any) -> RigConfig:
    """configs/rig.yaml at 250 Hz on a fresh virtual channel, with timeouts a loaded
    2-core machine cannot trip by accident (tests that want a fault inject one);
    ``changes`` replace more of its settings."""
    rig = load_rig(CONFIGS / "rig.yaml")
    channel = f"visurf-haptics-{uuid.uuid4().hex[:12]}"
    rig = rig.with_bus(rig.buses[0].name, interface="virtual", channel=channel)
    settings: dict[str, Any] = {
        "cycle_hz": CYCLE_HZ,
        "boot_timeout_s": 1.0,
        "state_timeout_s": 1.0,
        "heartbeat_consumer_ms": 1000,
        "pdo_miss_limit": 250,
    }
    return rig.replace(**(settings | changes)).with_dead_master_ms(3000)


@dataclass(slots=True)
class Row:
    """One cycle as the hook saw it."""

    wall_s: float  # time.time() in the hook (the wire's clock)
    sim_t_s: float  # the rig's time: SYNCs sent so far x cycle
    sample: DeviceSample
    out: HapticOutput | None
    quick_stop: bool  # the law faulted in this very cycle


def _key(m: can.Message) -> tuple[int, bytes, float]:
    return (m.arbitration_id, bytes(m.data), m.timestamp)


@dataclass
class Wire:
    """Every frame on the rig's bus, in send order.

    Frames a test injected (see :meth:`ClosedLoop.inject`) are on the wire too,
    but they are not the master's: they never count as a cycle's SYNC or RPDO.
    """

    frames: list[can.Message] = field(default_factory=list)
    injected: set[tuple[int, bytes, float]] = field(default_factory=set)

    def _cycle_start(self, m: can.Message) -> bool:
        """A SYNC the master sent."""
        return m.arbitration_id == SYNC_ID and _key(m) not in self.injected

    def cycle_of(self, index: int) -> int:
        """How many SYNCs went out before frame ``index`` (its cycle on the wire)."""
        return sum(1 for m in self.frames[:index] if self._cycle_start(m))

    def cycle_at(self, wall_s: float) -> int:
        """How many SYNCs went out up to ``wall_s``."""
        return sum(1 for m in self.frames if self._cycle_start(m) and m.timestamp <= wall_s)

    def controlwords(self, cycle: int) -> list[int]:
        """The controlwords of the RPDOs sent after SYNC number ``cycle`` (1-based)."""
        return [word for word, _ in self.commands(cycle)]

    def commands(self, cycle: int) -> list[tuple[int, int]]:
        """(controlword, target velocity counts) of each RPDO sent after SYNC ``cycle``."""
        seen, out = 0, []
        for m in self.frames:
            if self._cycle_start(m):
                seen += 1
                if seen > cycle:
                    break
            elif (
                seen == cycle
                and RPDO1_BASE < m.arbitration_id <= RPDO1_BASE + 0x7F
                and _key(m) not in self.injected
            ):
                data = bytes(m.data)
                target = int.from_bytes(data[2:6], "little", signed=True)
                out.append((int.from_bytes(data[:2], "little"), target))
        return out

    def syncs(self) -> int:
        """How many SYNCs are on the wire."""
        return sum(1 for m in self.frames if self._cycle_start(m))

    def first_quick_stop_cycle(self) -> int | None:
        """The first cycle whose RPDOs command QUICK_STOP."""
        seen = 0
        for m in self.frames:
            if self._cycle_start(m):
                seen += 1
            elif (
                RPDO1_BASE < m.arbitration_id <= RPDO1_BASE + 0x7F
                and int.from_bytes(m.data[:2], "little") == Command.QUICK_STOP
                and _key(m) not in self.injected
            ):
                return seen
        return None

    def first_injected(self, can_id: int, data: bytes) -> int | None:
        """Index of the first 11-bit data frame ``can_id`` [``data``] a test injected."""
        return self.first(
            lambda m: (
                m.arbitration_id == can_id
                and bytes(m.data) == data
                and not (m.is_extended_id or m.is_remote_frame or m.is_error_frame)
                and _key(m) in self.injected
            )
        )

    def first(self, predicate: Callable[[can.Message], bool]) -> int | None:
        """Index of the first frame matching ``predicate``."""
        return next((i for i, m in enumerate(self.frames) if predicate(m)), None)


class ClosedLoop:
    """The running closed loop (see the module docstring)."""

    def __init__(
        self,
        system: ActorSystem,
        rig: RigConfig,
        node: DeviceNode,
        form: FormActor,
        tool: ToolActor,
        sniffer: can.BusABC,
        injector: can.BusABC,
    ) -> None:
        self.system = system
        self.rig = rig
        self.node = node
        self.form = form
        self.tool = tool
        self.sniffer = sniffer
        self.injector = injector
        self.trace: list[Row] = []
        self.tamper: Callable[[DeviceSample], DeviceSample] | None = None
        self.stall_s = 0.0
        self.stalled = 0
        self._syncs = 0
        self.wire = Wire()

    @property
    def sim(self) -> Any:
        """The simulated rig."""
        assert self.node.master is not None
        return self.node.master.backend.sim  # type: ignore[attr-defined]

    def hook(self, sample: DeviceSample) -> Any:
        """The master's in-cycle hook: the node's loop, watched (and tampered with on demand)."""
        loop = self.node.loop
        if self.tamper is not None:
            sample = self.tamper(sample)
        if self.stall_s:
            self.stalled += 1
            time.sleep(self.stall_s)
        before = loop.fault_cycle
        command = loop.on_cycle(sample)
        self.trace.append(
            Row(
                time.time(),
                self.sim.sync_count() * self.rig.cycle_s,
                sample,
                loop.last_output,
                before is None and loop.fault_cycle is not None,
            )
        )
        return command

    def sim_time(self) -> float:
        """The rig's time (SYNCs x cycle), s."""
        return self.sim.sync_count() * self.rig.cycle_s

    async def until(self, t_s: float, timeout_s: float = 30.0) -> None:
        """Wait until the rig's time reaches ``t_s``."""
        deadline = time.monotonic() + timeout_s
        while self.sim_time() < t_s:
            assert time.monotonic() < deadline, f"the rig did not reach t = {t_s} s"
            await asyncio.sleep(0.01)

    async def cycles(self, count: int, timeout_s: float = 30.0) -> None:
        """Wait until the master has run ``count`` more cycles (the rig's time can jump:
        SYNCs from another producer step the simulated drives too)."""
        master = self.node.master
        assert master is not None
        target = master.clock.cycles_run + count
        await self.until_true(lambda: master.clock.cycles_run >= target, timeout_s)

    async def until_true(self, predicate: Callable[[], bool], timeout_s: float = 10.0) -> None:
        """Wait until ``predicate()`` holds (wall time bounded: a failing test ends)."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < deadline, "condition not reached in time"
            await asyncio.sleep(0.01)

    def rows(self, t0_s: float, t1_s: float) -> list[Row]:
        """Trace rows with rig time in [t0, t1]."""
        return [r for r in self.trace if t0_s <= r.sim_t_s <= t1_s]

    def send(self, can_id: int, data: bytes = b"", **flags: Any) -> None:
        """Put a frame on the rig's bus from another device (``flags``: python-can
        Message flags such as ``is_extended_id``, ``is_remote_frame``)."""
        flags.setdefault("is_extended_id", False)
        self.inject(can.Message(arbitration_id=can_id, data=data, **flags))

    def inject(self, msg: can.Message) -> None:
        """Send ``msg`` from another device; the wire knows it is not the master's."""
        msg.timestamp = time.time()
        self.wire.injected.add(_key(msg))
        self.injector.send(msg)

    def drain_wire(self) -> Wire:
        """Everything the sniffer received so far, appended to :attr:`wire`."""
        while True:
            msg = self.sniffer.recv(0.0)
            if msg is None:
                return self.wire
            self.wire.frames.append(msg)


@contextlib.asynccontextmanager
async def closed_loop(
    hand: Any,
    *,
    params: HapticsParams | None = None,
    surface_z_m: float = SURFACE_Z_M,
    hardness_n: float = HARDNESS_N,
    rig: RigConfig | None = None,
) -> AsyncIterator[ClosedLoop]:
    """Boot the closed loop with ``hand`` on the handle; yields once the drives are enabled.

    ``rig`` (default :func:`make_rig`) must be on a channel no other test uses.
    """
    rig = rig or make_rig()
    params = params or load_haptics(CONFIGS / "rig.yaml")
    sniffer = FastVirtualBus(rig.buses[0].channel)  # no Queue lock shared with the cycle thread
    injector = FastVirtualBus(rig.buses[0].channel, preserve_timestamps=True)
    try:
        async with ActorSystem(clock=WallClock()) as system:
            plate = flat_patch(32, 32, size_m=(0.2, 0.2), center_m=(0.0, 0.0, surface_z_m))
            form = FormActor("plate", plate, hardness_n=hardness_n)
            system.spawn(form)
            tool = ToolActor(
                "hand",
                {"kind": "trowel", "length_m": 0.03, "width_m": 0.03},
                ["plate"],
                stiffness_n_per_m=STIFFNESS_N_PER_M,
            )
            system.spawn(tool)
            await system.wait_idle()
            await tool.ask(WarmUp(), timeout_s=120.0)  # compile the kernels before the rig moves
            node = DeviceNode("device", rig, params, hand=hand, notifier_cycle_s=0.02)
            loop = ClosedLoop(system, rig, node, form, tool, sniffer, injector)
            system.spawn(node)
            await loop.until_true(
                lambda: node.status is not None and node.status.state == "enabled", 20.0
            )
            assert node.master is not None
            node.master.set_on_cycle(loop.hook)
            try:
                yield loop
            finally:
                loop.drain_wire()
                system.stop()
    finally:
        sniffer.shutdown()
        injector.shutdown()


def with_safety(params: HapticsParams, **changes: Any) -> HapticsParams:
    """``params`` with some safety limits changed."""
    return msgspec.structs.replace(params, safety=msgspec.structs.replace(params.safety, **changes))


def published(rig: ClosedLoop, topic: names.Topic[Any]) -> int:
    """How many messages the closed loop's system published on ``topic``."""
    channel = rig.system.bus.get(topic)
    return 0 if channel is None else channel.published
