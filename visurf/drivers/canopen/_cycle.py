"""One control cycle: SYNC out, every TPDO in, sample and hook, RPDOs out.

A cycle never raises: whatever fails inside it (a handler, the hook, the bus)
trips the device, and the RPDOs of that same cycle carry the quick-stop
controlword to every drive. Frames are checked before they are used (see
:mod:`._frames` and :class:`~._busmonitor.BusMonitor`): a TPDO whose length is
not its mapping's is no fresh data.

:class:`CycleEngine` runs on the clock thread (or on the caller's thread when a
test steps it). TPDO callbacks on the Notifier threads only copy the frame bytes
into a slot and count arrivals; all decoding happens on the cycle thread. A
frame that arrives after its cycle's deadline is used in the next cycle.

While the clock runs on a one-bus rig, the cycle thread reads the bus itself
(``direct_receive``) and calls the same TPDO callbacks, handing every other
frame to canopen; the Notifier thread is paused meanwhile (see
:meth:`CanopenMaster.start_clock`). With a simulated backend in lockstep the
cycle thread also services the device side right after SYNC (:attr:`CycleEngine.service`).
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from array import array
from collections.abc import Callable, Sequence

import can
import canopen

from visurf.errors import CanBusError, DeviceError
from visurf.messages import PositionCommand, VelocityCommand

from . import _kinematics as kin
from . import _od
from ._busmonitor import BusMonitor
from ._cia402 import Command, State, decode_statusword
from ._health import NodeWatch
from ._link import NodeLink
from ._network import GuardedNetwork
from ._pdo import DUMMY_INDICES
from ._rigmodel import RigConfig
from ._sample import DeviceSample, Joints

logger = logging.getLogger(__name__)

DeviceCommand = VelocityCommand | PositionCommand
CycleHook = Callable[[DeviceSample], DeviceCommand | None]
#: canopen's subscriber signature: ``(can_id, data, timestamp)``.
FrameCallback = Callable[[int, bytearray, float], None]

_I32_MIN, _I32_MAX = -(1 << 31), (1 << 31) - 1
#: Fraction of the period the cycle waits for TPDOs before it goes on without them.
WAIT_FRACTION = 0.85


class CycleEngine:
    """The per-cycle logic of the master; see the module docstring.

    Args:
        rig: the validated rig.
        drives: the six drive links in kinematic order.
        sensor: the sensor link.
        networks: every bus's network (SYNC goes out on each).
        hook: ``on_cycle(sample) -> command | None``, run inside the cycle after
            the sample is built; a returned command is what this cycle's RPDOs
            carry. Exceptions from it trip a fault.
        links: every node's link (drives, sensor and aux nodes); by default the
            drives and the sensor.
        request_recovery: asks the master's recovery worker to re-configure a node.
    """

    def __init__(
        self,
        rig: RigConfig,
        drives: Sequence[NodeLink],
        sensor: NodeLink,
        networks: Sequence[GuardedNetwork],
        hook: CycleHook | None = None,
        *,
        links: Sequence[NodeLink] | None = None,
        request_recovery: Callable[[NodeLink], None] | None = None,
    ) -> None:
        self.rig = rig
        self.drives = list(drives)
        self.sensor = sensor
        self.links = list(links) if links is not None else [*self.drives, sensor]
        self.networks = list(networks)
        self.hook = hook
        self.joints = [d.config.joint for d in self.drives]
        self._lock = threading.Lock()
        self._all_in = threading.Event()
        self._frames: dict[tuple[int, int], bytes] = {}
        self._fresh: set[tuple[int, int]] = set()
        self._expected = {(id(link.network), t.cob_id) for link in self.links for t in link.tx}
        self.controlwords = [int(Command.DISABLE_VOLTAGE)] * len(self.drives)
        self.command: DeviceCommand | None = None
        self.state = "offline"
        self.reason = ""
        self.fault: DeviceError | None = None
        self.armed = False
        self.cycles_complete = 0
        self.cycles_total = 0
        self.skipped_cycles = 0
        #: When set (bench), every cycle's SYNC-to-RPDO duration is appended, s.
        self.durations_s: array[float] | None = None
        #: Cycle rate measured from the cycle start times (moving average), Hz.
        self.measured_hz = rig.cycle_hz
        self._measured_period_s = rig.cycle_s
        self._last_start_s: float | None = None
        self._previous_q: Joints | None = None
        self._previous_cycle = 0
        self._q: list[float] = [0.0] * 6
        self._states: list[State] = [State.UNKNOWN] * len(self.drives)
        self._wrench: list[float] = [0.0] * 6
        #: (index, subindex) -> (wrench axis, SI per count) of the sensor's six objects.
        self._wrench_axes = {
            axis.object: (i, axis.si_per_count) for i, axis in enumerate(sensor.config.wrench)
        }
        #: The master's own heartbeat frame, and when it last went out.
        self._heartbeat_id = _od.HEARTBEAT_BASE_ID + rig.master_node_id
        self._heartbeat_s = rig.master_heartbeat_ms / 1000.0
        self._heartbeat_due_s = 0.0
        #: While True the cycle thread reads the (single) bus itself instead of
        #: waiting for the Notifier thread: one thread hand-off less per cycle.
        self.direct_receive = False
        #: Called on the cycle thread right after SYNC goes out, before the TPDOs
        #: are awaited: a simulated device side in lockstep answers there (see
        #: ``SimRig.start_lockstep``). None (hardware, and the default): nothing.
        self.service: Callable[[], None] | None = None
        #: Heartbeats stamped with and judged on the cycles' start times (see
        #: :meth:`time_heartbeats_by_cycle`) instead of the monotonic clock.
        self.heartbeats_by_cycle = False
        self._rebase_heartbeats = False
        self._cycle_start_s = 0.0
        self._last_sample: DeviceSample | None = None
        self._tpdo_callbacks: dict[int, FrameCallback] = {}
        for link in self.links:
            for layout in link.tx:
                callback = self._tpdo_callback(link.network, layout.size_bytes)
                self._tpdo_callbacks[layout.cob_id] = callback
                link.network.subscribe(layout.cob_id, callback)
        #: The watch on the nodes: states, EMCY, heartbeats, resets (see ``_health``).
        self.watch = NodeWatch(
            self.drives,
            self.links,
            consumer_ms=rig.heartbeat_consumer_ms,
            pdo_miss_limit=rig.pdo_miss_limit,
            trip=self.trip,
            cycle_count=lambda: self.cycles_total,
            request_recovery=request_recovery,
        )
        #: The watch on the buses: malformed frames, other producers (see ``_busmonitor``).
        self.monitor = BusMonitor(
            {(link.config.bus, link.config.node_id): link.name for link in self.links},
            {
                (link.config.bus, layout.cob_id): link.name
                for link in self.links
                for layout in link.rx
            },
            self.trip,
            lambda: self.cycles_total,
            cycle_hz=rig.cycle_hz,
            foreign_sync=rig.foreign_sync,
        )
        self.monitor.attach(self.networks)

    # -- Notifier-thread callbacks ----------------------------------------------------

    def _tpdo_callback(self, network: canopen.Network, size: int) -> FrameCallback:
        key_net = id(network)
        bus = getattr(network, "name", "?")

        def on_tpdo(can_id: int, data: bytearray, timestamp: float) -> None:
            if len(data) != size:  # CiA 301: not processed; the node counts as silent
                self.monitor.on_bad_pdo(bus, can_id, bytes(data), size)
                return
            key = (key_net, can_id)
            payload = bytes(data)  # copy: the bytearray belongs to python-can's message
            with self._lock:
                self._frames[key] = payload
                self._fresh.add(key)
                if len(self._fresh) >= len(self._expected):
                    self._all_in.set()

        return on_tpdo

    def detach(self) -> None:
        """Unsubscribe the TPDO callbacks and the bus monitor (the networks are closing)."""
        for link in self.links:
            for layout in link.tx:
                link.network.subscribers.pop(layout.cob_id, None)
        self.monitor.detach()

    # -- commands (any thread) ----------------------------------------------------------

    def set_command(self, command: DeviceCommand | None) -> None:
        """Set the command the next cycle's RPDOs carry (None: stop / hold)."""
        with self._lock:
            self.command = command

    def set_controlword(self, axis: int, controlword: int) -> None:
        """Set the controlword of drive ``axis`` for the next RPDO."""
        with self._lock:
            self.controlwords[axis] = controlword

    def set_state(self, state: str) -> bool:
        """Set the device state (not while faulted); clears the reason.

        Returns:
            False when a fault holds the state at ``"fault"``.
        """
        with self._lock:
            if self.fault is not None:
                return False
            self.state = state
            self.reason = ""
            return True

    def states(self) -> list[State]:
        """The latest decoded drive states."""
        return list(self._states)

    def quick_stop(self, reason: str, *, planned: bool = False) -> None:
        """Quick-stop every drive on command; the cause is kept as the reason.

        ``planned`` marks an orderly stop (shutdown), logged at INFO, not WARNING.
        """
        with self._lock:
            self.command = None
            self.controlwords = [int(Command.QUICK_STOP)] * len(self.drives)
            if self.fault is None:
                self.state = "quick_stop"
                self.reason = reason
        logger.log(logging.INFO if planned else logging.WARNING, "quick stop: %s", reason)

    def trip(self, error: DeviceError) -> None:
        """Record the first fault and quick-stop every drive."""
        with self._lock:
            if self.fault is not None:
                return
            self.fault = error
            self.state = "fault"
            self.reason = str(error)
            self.command = None
            self.controlwords = [int(Command.QUICK_STOP)] * len(self.drives)
        logger.error("device fault, quick stop: %s", error)

    def clear_fault(self) -> None:
        """Forget the fault (after the cause is gone); the device is not enabled."""
        with self._lock:
            self.fault = None
            self.state = "operational"
            self.reason = ""
        self.watch.clear()

    # -- the cycle ----------------------------------------------------------------------

    def run_cycle(self, index: int, start_s: float, wait_s: float | None = None) -> DeviceSample:
        """Run cycle ``index`` whose SYNC goes out now; returns its sample. Never raises.

        Args:
            index: the cycle index.
            start_s: monotonic time of the cycle's start.
            wait_s: how long to wait for the TPDOs; by default until
                ``WAIT_FRACTION`` of the period has passed since ``start_s``.

        An exception anywhere in the cycle trips the device (the first fault
        wins) and this cycle's RPDOs still go out, carrying QUICK_STOP; the
        sample returned then repeats the last good values, marked incomplete,
        with the fault as its state.
        """
        try:
            sample = self._run_cycle(index, start_s, wait_s)
        except Exception as err:
            return self._failed_cycle(index, start_s, err)
        self._last_sample = sample
        return sample

    def _failed_cycle(self, index: int, start_s: float, err: Exception) -> DeviceSample:
        logger.error("cycle %d failed", index, exc_info=True)
        self.trip(DeviceError(f"cycle {index} failed: {type(err).__name__}: {err}"))
        try:
            self._send_rpdos()
        except Exception:  # _send_rpdos wraps bus errors; anything else is logged once more
            logger.exception("cycle %d: cannot send the quick-stop RPDOs", index)
        self.cycles_total += 1
        return self._fallback_sample(index, start_s)

    def send_quick_stop_now(self) -> None:
        """Send every drive's RPDO with QUICK_STOP now, outside the cycle (never raises).

        For a cycle clock that stopped: its last cycle's quick stop may not
        have gone out. Trips first if the device is not faulted yet.
        """
        if self.fault is None:
            self.trip(DeviceError("the cycle stopped"))
        try:
            self._send_rpdos()
        except Exception:
            logger.exception("cannot send the quick-stop RPDOs")

    def _fallback_sample(self, index: int, start_s: float) -> DeviceSample:
        """The last good sample again, for a cycle that failed: incomplete, in fault."""
        last = self._last_sample
        if last is None:
            zero = (0.0, 0.0, 0.0)
            q: Joints = (self._q[0], self._q[1], self._q[2], self._q[3], self._q[4], self._q[5])
            last = DeviceSample(
                cycle=index,
                stamp_s=start_s,
                complete=False,
                joint_position=q,
                joint_velocity=(0.0,) * 6,
                position_m=(q[0], q[1], q[2]),
                orientation_xyzw=kin.orientation(q[3], q[4], q[5]),
                linear_m_per_s=zero,
                angular_rad_per_s=zero,
                force_n=zero,
                torque_nm=zero,
                drive_states=tuple(self._states),
                state=self.state,
            )
        return dataclasses.replace(
            last,
            cycle=index,
            stamp_s=start_s,
            complete=False,
            state=self.state,
            reason=self.reason,
            skipped_cycles=self.skipped_cycles,
            cycle_hz=self.measured_hz,
        )

    def time_heartbeats_by_cycle(self) -> None:
        """Stamp and judge heartbeats on the cycles' start times, not on the monotonic clock.

        For simulated time, where each cycle's start is the simulated clock's
        and the simulated rig beats on SYNCs: the consumer then counts
        simulated time, so a stall of the machine is no lost heartbeat and a
        silent node is found after the same cycles on every run. Every node
        counts as heard at the first cycle after this.
        """
        self.heartbeats_by_cycle = True
        self._rebase_heartbeats = True
        for link in self.links:
            link.clock = self._heartbeat_clock

    def time_heartbeats_by_monotonic(self) -> None:
        """Back to the monotonic clock (undoes :meth:`time_heartbeats_by_cycle`)."""
        self.heartbeats_by_cycle = self._rebase_heartbeats = False
        now = time.monotonic()
        for link in self.links:
            link.clock = time.monotonic
            with link.condition:
                link.heartbeat_at = now

    def _heartbeat_clock(self) -> float:
        return self._cycle_start_s

    def _run_cycle(self, index: int, start_s: float, wait_s: float | None) -> DeviceSample:
        period = self.rig.cycle_s
        self._cycle_start_s = start_s
        if self._rebase_heartbeats:
            self._rebase_heartbeats = False
            for link in self.links:
                with link.condition:
                    link.heartbeat_at = start_s
        if self._last_start_s is not None and start_s > self._last_start_s:
            # an exponential average over ~50 cycles of the start-to-start period
            # (averaging 1/dt would over-weight the short gap after a late start)
            self._measured_period_s += 0.02 * (
                start_s - self._last_start_s - self._measured_period_s
            )
            self.measured_hz = 1.0 / self._measured_period_s
        self._last_start_s = start_s
        with self._lock:
            self._fresh.clear()
            self._all_in.clear()
        try:
            for network in self.networks:
                network.send_message(_od.SYNC_ID, b"")
            if self._heartbeat_s and start_s >= self._heartbeat_due_s:
                # from the cycle itself: a master whose cycle hangs falls silent, and
                # every drive watching it (dead_master) reacts within its consumer time
                self._heartbeat_due_s = start_s + self._heartbeat_s
                for network in self.networks:
                    network.send_message(self._heartbeat_id, b"\x05")
        except (can.CanError, OSError, RuntimeError) as err:
            self.trip(CanBusError(f"cannot send SYNC: {err}"))
        if self.service is not None:
            self._run_service()
        if wait_s is None:
            wait_s = start_s + WAIT_FRACTION * period - time.monotonic()
        if self.direct_receive:
            complete = self._receive(time.monotonic() + wait_s)
        else:
            complete = self._all_in.wait(max(0.0, wait_s))
        with self._lock:
            frames = dict(self._frames)
            fresh = set(self._fresh)
        sample = self._build_sample(index, start_s, frames, fresh, complete)
        if self.hook is not None and self.fault is None:
            try:
                command = self.hook(sample)
            except Exception as err:
                self.trip(DeviceError(f"the on_cycle hook raised {type(err).__name__}: {err}"))
            else:
                expected = VelocityCommand if self.rig.mode == "csv" else PositionCommand
                if isinstance(command, expected):
                    self.set_command(command)
                elif command is not None:
                    self.trip(
                        DeviceError(
                            f"the on_cycle hook returned a {type(command).__name__}; in "
                            f"{self.rig.mode.upper()} mode it must return a {expected.__name__} "
                            "or None"
                        )
                    )
        self._send_rpdos()
        if self.direct_receive:
            self._receive(None)
        self.cycles_total += 1
        if self.durations_s is not None:
            self.durations_s.append(time.monotonic() - start_s)
        if complete and (time.monotonic() < start_s + period or wait_s > period):
            self.cycles_complete += 1
        return sample

    def _run_service(self) -> None:
        service = self.service
        if service is None:
            return
        try:
            service()
        except Exception as err:
            self.service = None
            self.trip(DeviceError(f"the cycle service raised {type(err).__name__}: {err}"))

    def _receive(self, until_s: float | None) -> bool:
        """Read the bus on this thread (direct receive) until every TPDO is in.

        With ``until_s`` None, only what is queued now is read. TPDOs take the
        same path as the Notifier callback; every other frame (heartbeat, EMCY,
        SDO) is handed to canopen as its Notifier would.

        Returns:
            Whether every TPDO of the cycle has arrived.
        """
        network = self.networks[0]
        bus = network.bus
        if bus is None:
            return False
        callbacks = self._tpdo_callbacks
        while not (until_s is not None and self._all_in.is_set()):
            # past the deadline, frames already queued still count (they were on
            # the wire in time; only this thread was late), but none is awaited
            timeout = 0.0 if until_s is None else max(0.0, until_s - time.monotonic())
            try:
                msg = bus.recv(timeout)
            except (can.CanError, OSError) as err:
                self.trip(CanBusError(f"cannot receive from the bus: {err}"))
                break
            if msg is None:
                break
            callback = callbacks.get(msg.arbitration_id)
            if callback is None or msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
                network.receive(msg)  # checked and dispatched as the Notifier would (never raises)
            else:
                callback(msg.arbitration_id, msg.data, msg.timestamp)
        return self._all_in.is_set()

    def _build_sample(
        self,
        index: int,
        start_s: float,
        frames: dict[tuple[int, int], bytes],
        fresh: set[tuple[int, int]],
        complete: bool,
    ) -> DeviceSample:
        velocities: list[float | None] = [None] * 6
        for axis, link in enumerate(self.drives):
            joint = self.joints[axis]
            if joint is None:
                continue
            values = self._decode(link, frames, fresh)
            if _od.STATUSWORD in values:
                self._states[axis] = decode_statusword(int(values[_od.STATUSWORD]))
            if _od.POSITION_ACTUAL_VALUE in values:
                self._q[axis] = (
                    joint.direction
                    * values[_od.POSITION_ACTUAL_VALUE]
                    / joint.position_counts_per_unit
                )
            if _od.VELOCITY_ACTUAL_VALUE in values:
                velocities[axis] = (
                    joint.direction
                    * values[_od.VELOCITY_ACTUAL_VALUE]
                    / joint.velocity_counts_per_unit_per_s
                )
        self._decode(self.sensor, frames, fresh, wrench=True)
        q: Joints = (self._q[0], self._q[1], self._q[2], self._q[3], self._q[4], self._q[5])
        qdot = self._velocity(index, q, velocities)
        rotation = kin.rotation_matrix(q[3], q[4], q[5])
        w = self._wrench
        force = (w[0], w[1], w[2])
        torque = (w[3], w[4], w[5])
        if self.sensor.config.sensor_frame == "tool":
            force = kin.rotate(rotation, force)
            torque = kin.rotate(rotation, torque)
        if self.armed:
            self._check_faults(start_s)
        return DeviceSample(
            cycle=index,
            stamp_s=start_s,
            complete=complete,
            joint_position=q,
            joint_velocity=qdot,
            position_m=(q[0], q[1], q[2]),
            orientation_xyzw=kin.orientation(q[3], q[4], q[5]),
            linear_m_per_s=(qdot[0], qdot[1], qdot[2]),
            angular_rad_per_s=kin.angular_velocity(q, qdot),
            force_n=(force[0], force[1], force[2]),
            torque_nm=(torque[0], torque[1], torque[2]),
            drive_states=tuple(self._states),
            state=self.state,
            reason=self.reason,
            skipped_cycles=self.skipped_cycles,
            cycle_hz=self.measured_hz,
        )

    def _decode(
        self,
        link: NodeLink,
        frames: dict[tuple[int, int], bytes],
        fresh: set[tuple[int, int]],
        wrench: bool = False,
    ) -> dict[int, float]:
        """Unpack the node's TPDOs; counts consecutive cycles with a TPDO missing."""
        values: dict[int, float] = {}
        missing = False
        net = id(link.network)
        axes = self._wrench_axes
        for layout in link.tx:
            key = (net, layout.cob_id)
            frame = frames.get(key)
            if key not in fresh:
                missing = True
            if frame is None or len(frame) < layout.size_bytes:
                continue
            for obj, value in zip(layout.objects, layout.codec.unpack_from(frame), strict=True):
                if wrench and obj in axes:
                    axis, scale = axes[obj]
                    self._wrench[axis] = value * scale
                elif obj[1] == 0 and obj[0] not in DUMMY_INDICES:
                    values[obj[0]] = value
        misses = self.watch.misses
        misses[link.name] = misses[link.name] + 1 if missing else 0
        return values

    def _velocity(self, index: int, q: Joints, measured: list[float | None]) -> Joints:
        """Measured velocities where mapped, else the position difference per cycle."""
        previous = self._previous_q
        cycles = max(1, index - self._previous_cycle)
        self._previous_q, self._previous_cycle = q, index
        dt = cycles * self.rig.cycle_s
        out = [
            m if m is not None else (0.0 if previous is None else (q[i] - previous[i]) / dt)
            for i, m in enumerate(measured)
        ]
        return (out[0], out[1], out[2], out[3], out[4], out[5])

    def _check_faults(self, now_s: float) -> None:
        self.watch.check(self._states, self.state == "enabled")
        for fault in self.monitor.drain_faults():
            self.trip(fault)

    def silent_nodes(self) -> list[str]:
        """Mandatory nodes whose heartbeat is overdue or whose TPDO was missing last cycle."""
        return self.watch.silent_nodes()

    def warnings(self) -> tuple[str, ...]:
        """What the bus monitor and the node watch have seen, one line each."""
        return (*self.watch.warnings(), *self.monitor.warnings())

    # -- RPDOs ----------------------------------------------------------------------------

    def _send_rpdos(self) -> None:
        with self._lock:
            command = self.command
            words = list(self.controlwords)
        active = (
            self.state == "enabled"
            and self.fault is None
            and all(s is State.OPERATION_ENABLED for s in self._states)
        )
        targets = self._targets(command if active else None)
        try:
            for axis, link in enumerate(self.drives):
                values = {_od.CONTROLWORD: words[axis], targets[0]: targets[1][axis]}
                for layout in link.rx:
                    data = layout.codec.pack(
                        *(values.get(obj[0], 0) if obj[1] == 0 else 0 for obj in layout.objects)
                    )
                    link.network.send_message(layout.cob_id, data)
        except (can.CanError, OSError, RuntimeError) as err:
            self.trip(CanBusError(f"cannot send RPDO: {err}"))

    def _targets(self, command: DeviceCommand | None) -> tuple[int, list[int]]:
        """The target object and per-drive counts; zero velocity / hold when inactive."""
        q = self._q
        if self.rig.mode == "csv":
            qdot: Sequence[float] = (0.0,) * 6
            if isinstance(command, VelocityCommand):
                try:
                    qdot = kin.joint_velocity(q, command.linear_m_per_s, command.angular_rad_per_s)
                except ValueError:
                    qdot = (0.0,) * 6
            counts = []
            for axis, joint in enumerate(self.joints):
                if joint is None:
                    counts.append(0)
                    continue
                v = max(-joint.velocity_max, min(joint.velocity_max, qdot[axis]))
                counts.append(_i32(joint.direction * v * joint.velocity_counts_per_unit_per_s))
            return _od.TARGET_VELOCITY, counts
        target: Sequence[float] = q
        if isinstance(command, PositionCommand):
            try:
                target = kin.joints_from_pose(command.position_m, command.orientation_xyzw)
            except ValueError:
                target = q
        counts = []
        for axis, joint in enumerate(self.joints):
            if joint is None:
                counts.append(0)
                continue
            p = max(joint.position_min, min(joint.position_max, target[axis]))
            counts.append(_i32(joint.direction * p * joint.position_counts_per_unit))
        return _od.TARGET_POSITION, counts


def _i32(value: float) -> int:
    return max(_I32_MIN, min(_I32_MAX, round(value)))
