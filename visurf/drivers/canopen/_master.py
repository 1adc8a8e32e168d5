"""The CANopen master for the haptic rig, with an asyncio face.

Threads: python-can's Notifier thread per bus (callbacks only copy frames), the
cycle clock thread (SYNC, decoding, the ``on_cycle`` hook, RPDOs) and worker
threads for blocking SDO/NMT (one lock per node). The event loop sees samples
through latest-value-wins subscriptions and drives the CiA 402 state machine
with async waits on those samples.

Typical use (see also :func:`~visurf.drivers.canopen.open_device`)::

    async with open_device(load_rig("configs/rig.yaml")) as master:
        await master.enable()
        master.set_velocity_command(VelocityCommand(0.0, (0.01, 0.0, 0.0)))
        async for sample in master.subscribe():
            ...
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import Sequence

import can

from visurf.errors import CanBusError, DeviceError, HeartbeatLostError, SafetyStopError
from visurf.messages import DeviceStatus, PositionCommand, VelocityCommand

from . import _boot, _link, _rigcheck
from ._asyncio_bridge import LatestValue, NodeLocks
from ._busload import BusLoad, bus_loads
from ._cia402 import State, drive_to
from ._clock import CycleClock
from ._cycle import CycleEngine, CycleHook
from ._eds import Eds, EdsFiles
from ._network import GuardedNetwork, close_network, open_network
from ._recovery import Recovery, recovery_error
from ._rigmodel import RigConfig
from ._sample import DeviceSample

logger = logging.getLogger(__name__)


class _Port:
    """The :class:`~._cia402.AxisPort` of a master."""

    def __init__(self, master: CanopenMaster, engine: CycleEngine) -> None:
        self._engine = engine
        self._names = [d.where() for d in engine.drives]
        self.stream = master.subscribe()

    def axis_names(self) -> Sequence[str]:
        return self._names

    def states(self) -> Sequence[State]:
        return self._engine.states()

    def controlwords(self) -> Sequence[int]:
        return list(self._engine.controlwords)

    def set_controlword(self, axis: int, controlword: int) -> None:
        self._engine.set_controlword(axis, controlword)

    async def next_cycle(self) -> None:
        await self.stream.get()


class CanopenMaster:
    """The rig's CANopen master. Construction validates EDS files and bus load.

    Args:
        rig: the validated rig.
        on_cycle: hook run inside the clock thread every cycle with the fresh
            :class:`DeviceSample`; a returned VelocityCommand / PositionCommand is
            carried by this cycle's RPDOs (the haptic control law goes here). It
            must be quick; if it raises, the device faults and quick-stops.
        notifier_cycle_s: receive timeout of the Notifier threads, s.
        record_starts: record every cycle's start time (for the bench).
        realtime_priority: raise the process's threads (the clock and Notifier
            threads among them) to SCHED_FIFO at this priority (1..99) when
            permitted (see ``_realtime`` for why the whole process); None: off.

    Raises:
        ConfigError: an EDS is missing or cannot carry the rig's configuration
            (the checks :func:`~visurf.drivers.canopen.load_rig` made, again: a
            rig changed with ``replace`` is checked too), or the PDO
            configuration exceeds the bus-load ceiling (a ``BusLoadError``).
    """

    def __init__(
        self,
        rig: RigConfig,
        *,
        on_cycle: CycleHook | None = None,
        notifier_cycle_s: float = 0.05,
        record_starts: bool = False,
        realtime_priority: int | None = None,
    ) -> None:
        self.rig = rig
        self.realtime_priority = realtime_priority
        self._hook = on_cycle
        self.notifier_cycle_s = notifier_cycle_s
        files = EdsFiles()
        self._edses: dict[str, Eds] = {n.name: files.get(n.eds_path, n.node_id) for n in rig.nodes}
        self._layouts = _rigcheck.check_against_eds(rig, self._edses)
        self.bus_loads: tuple[BusLoad, ...] = bus_loads(rig, self._layouts)
        self._locks = NodeLocks()
        self._networks: dict[str, GuardedNetwork] = {}
        self._links: list[_link.NodeLink] = []
        self._recovery = Recovery(rig, self._locks, self._recovered)
        #: Warnings of the boot (absent optional nodes, forced modes), one line each.
        self.boot_warnings: list[str] = []
        self._engine: CycleEngine | None = None
        self._clock = CycleClock(
            rig.cycle_s,
            self._clock_cycle,
            on_error=self._clock_failed,
            record_starts=record_starts,
            realtime_priority=realtime_priority,
        )
        self._streams: tuple[LatestValue[DeviceSample], ...] = ()
        self._streams_lock = threading.Lock()
        self._step_index = 0
        self.latest: DeviceSample | None = None
        self.backend: object | None = None

    # -- blocking lifecycle (worker thread or tests) -----------------------------------

    @property
    def engine(self) -> CycleEngine:
        """The cycle engine (after :meth:`open`).

        Raises:
            DeviceError: the master is not open.
        """
        if self._engine is None:
            raise DeviceError("the CANopen master is not open; call start() or open() first")
        return self._engine

    def open(self) -> None:
        """Open every bus and attach the remote nodes (blocking).

        Raises:
            CanBusError: a bus could not be opened; nothing stays open.
        """
        try:
            for bus in self.rig.buses:
                self._networks[bus.name] = open_network(bus, notifier_cycle_s=self.notifier_cycle_s)
            for node in self.rig.nodes:
                rx, tx = self._layouts[node.name]
                self._links.append(
                    _link.NodeLink(node, self._edses[node.name], self._networks[node.bus], rx, tx)
                )
            drives = [link for link in self._links if link.config.role == "drive"]
            sensor = next(link for link in self._links if link.config.role == "ft_sensor")
            self._engine = CycleEngine(
                self.rig,
                drives,
                sensor,
                list(self._networks.values()),
                self._hook,
                links=self._links,
                request_recovery=self._recovery.request,
            )
        except BaseException:
            self.close()
            raise

    def boot(self) -> None:
        """NMT/SDO boot sequence; afterwards every node is OPERATIONAL (blocking).

        Raises:
            NodeTimeoutError: a node did not boot or answer in time.
            ConfigError: a node is the wrong device or refused the configuration.
        """
        engine = self.engine
        self.boot_warnings = _boot.boot(self.rig, self._links, self._locks)
        for i, line in enumerate(self.boot_warnings):
            engine.watch.note(f"boot:{i}", line)
        self._recovery.start()
        engine.set_state("operational")
        engine.armed = True

    def _recovered(self, link: _link.NodeLink, warnings: list[str]) -> None:
        for i, line in enumerate(warnings):
            self.engine.watch.note(f"recovered:{link.name}:{i}", line)

    def step(self, wait_s: float = 1.0, *, start_s: float | None = None) -> DeviceSample:
        """Run one cycle now on this thread (tests, tools, simulated time; not with the clock running).

        Args:
            wait_s: wait up to this long for the cycle's TPDOs, so stepping is
                deterministic however loaded the machine is.
            start_s: the cycle's start time, the sample's stamp (default: the
                monotonic clock; a simulated run passes its simulated time).

        Raises:
            DeviceError: the clock thread is running.
        """
        if self._clock.running:
            raise DeviceError("step() while the cycle clock runs; stop the clock first")
        start = time.monotonic() if start_s is None else start_s
        sample = self.engine.run_cycle(self._step_index, start, wait_s)
        self._step_index += 1
        self._publish(sample)
        return sample

    def start_clock(self) -> None:
        """Start the cycle clock thread (SYNC at ``rig.cycle_hz``).

        On a one-bus rig the clock thread then reads the bus itself (its
        Notifier thread is paused): a cycle needs one thread hand-off less, which
        measured here halves the median cycle (1.0 -> 0.6 ms) and its CPU. Other
        frames (heartbeat, EMCY, SDO answers) are dispatched once per cycle.

        A backend with ``start_lockstep()`` (the simulator; hardware has none) is
        put in lockstep: the callable it returns runs on the clock thread right
        after each SYNC, so the device side answers without a thread hand-off.
        """
        self.start_stepping()
        self._clock.start()

    def start_stepping(self, *, simulated: bool = False) -> None:
        """Lockstep and direct receive as under the clock thread, but no thread: :meth:`step` cycles.

        For simulated time: each :meth:`step` then sends SYNC, has the
        simulated rig answer on this thread and reads its TPDOs, with no
        thread hand-off and no wall-clock wait. :meth:`stop_clock` undoes it.

        Args:
            simulated: the steps' ``start_s`` are simulated time: the simulated
                rig beats on SYNCs and the heartbeat consumer counts the steps'
                times, so no wall clock is left in the cycle.
        """
        engine = self.engine
        start_lockstep = getattr(self.backend, "start_lockstep", None)
        if start_lockstep is not None and engine.service is None:
            engine.service = start_lockstep(beats_on_sync=True) if simulated else start_lockstep()
            if simulated:
                engine.time_heartbeats_by_cycle()
        if len(self._networks) == 1:
            for network in self._networks.values():
                if network.notifier is not None:
                    network.notifier.stop(network.NOTIFIER_SHUTDOWN_TIMEOUT)
                    network.notifier = None
            engine.direct_receive = True

    def stop_clock(self, *, restart_notifier: bool = True) -> None:
        """Stop the cycle clock thread and give the bus back to a Notifier (idempotent).

        Args:
            restart_notifier: restart the paused Notifier (False when closing).
        """
        self._clock.stop()
        engine = self._engine
        if engine is not None and engine.service is not None:
            engine.service = None
            stop_lockstep = getattr(self.backend, "stop_lockstep", None)
            if stop_lockstep is not None:
                stop_lockstep()
            if engine.heartbeats_by_cycle:
                engine.time_heartbeats_by_monotonic()
        if engine is not None and engine.direct_receive:
            engine.direct_receive = False
            for network in self._networks.values():
                if restart_notifier and network.bus is not None:
                    network.notifier = can.Notifier(
                        network.bus, network.listeners, network.NOTIFIER_CYCLE
                    )

    def close(self) -> None:
        """Stop the clock, end subscriptions and close every bus (idempotent)."""
        self.stop_clock(restart_notifier=False)
        self._recovery.stop()
        if self._engine is not None:
            self._engine.detach()
        for link in self._links:
            link.close()
        for network in self._networks.values():
            close_network(network)
        self._networks.clear()
        self._links.clear()
        with self._streams_lock:
            streams, self._streams = self._streams, ()
        for stream in streams:
            stream.close()

    @property
    def clock(self) -> CycleClock:
        """The cycle clock (its counters: ``cycles_run``, ``skipped``)."""
        return self._clock

    # -- async lifecycle ---------------------------------------------------------------

    async def start(self, *, clock: bool = True) -> None:
        """Open, boot (in a worker thread) and start the cycle clock.

        Args:
            clock: start the clock thread; False leaves cycles to :meth:`step`.

        Raises:
            CanBusError, NodeTimeoutError, ConfigError: see :meth:`open` and
                :meth:`boot`; on failure everything is closed again.
        """
        try:
            await asyncio.to_thread(self.open)
            await asyncio.to_thread(self.boot)
        except BaseException:
            await asyncio.to_thread(self.close)
            raise
        if clock:
            self.start_clock()

    async def stop(self) -> None:
        """Quick-stop the drives if moving, then stop the clock and close."""
        if self._engine is not None and self._clock.running and self._engine.state == "enabled":
            self._engine.quick_stop("master stopping", planned=True)
            await self._cycles(3)
        await asyncio.to_thread(self.close)

    async def __aenter__(self) -> CanopenMaster:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # -- samples ------------------------------------------------------------------------

    def subscribe(self) -> LatestValue[DeviceSample]:
        """A latest-value-wins async iterator of samples, for the running loop.

        Close it with ``.close()`` when done; :meth:`close` ends them all.
        """
        stream: LatestValue[DeviceSample] = LatestValue(asyncio.get_running_loop())
        with self._streams_lock:
            self._streams = (*self._streams, stream)
        return stream

    def unsubscribe(self, stream: LatestValue[DeviceSample]) -> None:
        """Stop feeding ``stream`` and end its iteration."""
        with self._streams_lock:
            self._streams = tuple(s for s in self._streams if s is not stream)
        stream.close()

    def _publish(self, sample: DeviceSample) -> None:
        self.latest = sample
        for stream in self._streams:
            stream.publish(sample)

    def _clock_cycle(self, index: int, start_s: float) -> None:
        engine = self.engine
        engine.skipped_cycles = self._clock.skipped
        self._publish(engine.run_cycle(index, start_s))

    def _clock_failed(self, err: BaseException) -> None:
        """The clock thread is ending: its last cycle's quick stop may not be out, send it."""
        if self._engine is not None:
            self._engine.trip(CanBusError(f"the cycle clock stopped: {type(err).__name__}: {err}"))
            self._engine.send_quick_stop_now()

    async def _cycles(self, count: int) -> None:
        stream = self.subscribe()
        try:
            for _ in range(count):
                await asyncio.wait_for(stream.get(), 10 * self.rig.cycle_s + 1.0)
        finally:
            self.unsubscribe(stream)

    # -- commands -----------------------------------------------------------------------

    def set_on_cycle(self, hook: CycleHook | None) -> None:
        """Install (or remove) the in-cycle hook; takes effect at the next cycle."""
        self._hook = hook
        if self._engine is not None:
            self._engine.hook = hook

    def set_velocity_command(self, command: VelocityCommand) -> None:
        """The Cartesian velocity the next cycle's RPDOs carry (CSV; any thread).

        Raises:
            TypeError: ``command`` is not a VelocityCommand.
            DeviceError: the rig runs in CSP mode.
        """
        self._set_command(command, VelocityCommand, "csv")

    def set_position_command(self, command: PositionCommand) -> None:
        """The Cartesian pose the next cycle's RPDOs carry (CSP; any thread).

        Raises:
            TypeError: ``command`` is not a PositionCommand.
            DeviceError: the rig runs in CSV mode.
        """
        self._set_command(command, PositionCommand, "csp")

    def _set_command(self, command: object, kind: type, mode: str) -> None:
        if not isinstance(command, kind):
            raise TypeError(f"expected a {kind.__name__} (got {type(command).__name__})")
        if self.rig.mode != mode:
            raise DeviceError(
                f"the rig runs in {self.rig.mode.upper()} mode, which takes no {kind.__name__}"
            )
        self.engine.set_command(command)  # type: ignore[arg-type]

    def quick_stop(self, reason: str = "quick stop commanded") -> None:
        """Quick-stop every drive now; the device stays stopped until :meth:`enable`."""
        self.engine.quick_stop(reason)

    def trip(self, error: DeviceError) -> None:
        """Latch ``error`` as the device fault and quick-stop every drive (any thread).

        For callers outside the driver that detect a safety problem (the haptic
        loop's checks). The first fault wins; clear it with :meth:`reset_faults`.
        """
        self.engine.trip(error)

    @property
    def fault(self) -> DeviceError | None:
        """The fault that stopped the device, or None."""
        return None if self._engine is None else self._engine.fault

    def status(self) -> DeviceStatus:
        """The device state as a :class:`~visurf.messages.DeviceStatus`."""
        engine = self._engine
        stamp = self.latest.stamp_s if self.latest else time.monotonic()
        if engine is None:
            return DeviceStatus(stamp, "offline")
        monitor = engine.monitor
        return DeviceStatus(
            stamp,
            engine.state,
            engine.reason,
            engine.measured_hz,
            self._clock.skipped,
            monitor.malformed_total,
            engine.warnings(),
        )

    # -- CiA 402 ------------------------------------------------------------------------

    async def enable(self, *, timeout_s: float | None = None) -> None:
        """Bring every drive to OPERATION_ENABLED; then commands move the device.

        Raises:
            SafetyStopError: the device is in fault; call :meth:`reset_faults` first.
            DriveFaultError: a drive faulted on the way.
            NodeTimeoutError: a drive did not follow within ``timeout_s``
                (default ``rig.state_timeout_s``).
        """
        engine = self.engine
        if engine.fault is not None:
            raise SafetyStopError(
                f"cannot enable: the device is in fault ({engine.reason}); call reset_faults() "
                "after removing the cause"
            )
        engine.set_command(None)
        engine.set_state("operational")
        await self._drive_to(State.OPERATION_ENABLED, timeout_s, fault_reset=False)
        if not engine.set_state("enabled"):
            raise SafetyStopError(f"the device faulted while enabling: {engine.reason}")

    async def disable(self, *, timeout_s: float | None = None) -> None:
        """Bring every drive to SWITCH_ON_DISABLED (motors off, no motion)."""
        engine = self.engine
        engine.set_command(None)
        if engine.state == "enabled":
            engine.set_state("operational")
        await self._drive_to(State.SWITCH_ON_DISABLED, timeout_s, fault_reset=False)

    async def reset_faults(self, *, timeout_s: float | None = None) -> None:
        """Reset faulted drives (controlword bit 7 edge) and clear the device fault.

        Nodes that reset or came back are re-configured first (the recovery
        worker may be on it already; a node whose re-configuration failed is
        tried once more), so a rig whose node reset comes back without a
        restart. The drives end in SWITCH_ON_DISABLED; call :meth:`enable` to
        move again.

        Raises:
            DeviceError: a node could not be re-configured (the reason is named).
            HeartbeatLostError: a node is still silent, so the fault stays.
            NodeTimeoutError: a drive did not leave FAULT in time.
        """
        engine = self.engine
        waiting = [link for link in self._links if link.needs_config]
        for link in waiting:
            if link.config_error:  # failed before: once more
                self._recovery.request(link)
        if waiting:
            budget_s = sum(
                link.config.boot_timeout_s + 50 * link.config.sdo_timeout_s for link in waiting
            )
            await asyncio.to_thread(self._recovery.wait_idle, budget_s)
            failed = recovery_error([link for link in waiting if link.mandatory])
            if failed is not None:
                raise failed
        # a node re-configured (now or just before) sends its TPDOs from the next SYNC
        deadline = time.monotonic() + (self.rig.state_timeout_s if timeout_s is None else timeout_s)
        silent = engine.silent_nodes()
        while silent and time.monotonic() < deadline:
            await self._cycles(1)
            silent = engine.silent_nodes()
        if silent:
            raise HeartbeatLostError(
                f"node {', '.join(silent)} is still silent; the fault stays until it is back"
            )
        await self._drive_to(State.SWITCH_ON_DISABLED, timeout_s, fault_reset=True)
        engine.clear_fault()
        await self._cycles(2)

    async def _drive_to(self, target: State, timeout_s: float | None, *, fault_reset: bool) -> None:
        port = _Port(self, self.engine)
        try:
            await drive_to(
                port,
                target,
                timeout_s=self.rig.state_timeout_s if timeout_s is None else timeout_s,
                fault_reset=fault_reset,
            )
        finally:
            self.unsubscribe(port.stream)

    # -- SDO ------------------------------------------------------------------------------

    def _node_link(self, name: str) -> _link.NodeLink:
        for link in self._links:
            if link.name == name:
                return link
        raise KeyError(f"no node {name!r} (nodes: {', '.join(n.name for n in self.rig.nodes)})")

    async def sdo_read(self, node: str, index: int, subindex: int = 0) -> int:
        """Read an object of ``node`` over SDO, off the loop (one lock per node).

        Raises:
            KeyError: no such node. CanBusError / NodeTimeoutError: see ``_boot.sdo_read``.
        """
        link = self._node_link(node)
        return await asyncio.to_thread(_link.sdo_read, link, self._locks, index, subindex)

    async def sdo_write(self, node: str, index: int, subindex: int, value: int) -> None:
        """Write an object of ``node`` over SDO, off the loop (one lock per node)."""
        link = self._node_link(node)
        await asyncio.to_thread(_link.sdo_write, link, self._locks, index, subindex, value)
