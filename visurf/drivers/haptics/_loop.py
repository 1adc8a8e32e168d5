"""The haptic loop in the driver's cycle: sample + latest contact -> control law -> command.

:class:`HapticLoop.on_cycle` is the CANopen master's in-cycle hook
(:meth:`~visurf.drivers.canopen.CanopenMaster.set_on_cycle`): it runs on the
cycle clock thread right after the cycle's TPDOs are decoded and before its
RPDOs go out, so the velocity it returns moves the drives in the same cycle.

Threads: the event loop hands the tool node's contact proxies in with
:meth:`HapticLoop.set_proxy` (one reference assignment: atomic in CPython, no
lock on the hot path); the clock thread reads them. A proxy is a local plane
(:class:`~visurf.messages.ContactProxy`) stamped with the pose it was computed
from; the loop keeps the last poses' stamps in a short ring buffer, so the
control law knows the proxy's age in cycle time. A proxy whose pose has left
the ring buffer is too old to use; so is one from a tool node that is gone
(:meth:`HapticLoop.drop_proxy`): its force fades out.

Time in the control law is ``cycle index * cycle_s``: the clock's cycle index
advances with skipped cycles, so this is wall time in cycles, and a test that
steps cycles by hand sees a deterministic age however slow each step is.

On a fault the loop trips the device with a
:class:`~visurf.errors.SafetyStopError` *inside the cycle*, so this cycle's
RPDOs already carry the quick-stop controlword. Faults the driver detects
itself (heartbeat lost, EMCY, drive fault) trip it before the hook runs, in
the same cycle too; the loop then latches them in the controller.
"""

from __future__ import annotations

import logging
import math
from array import array
from collections import deque
from collections.abc import Callable

from visurf.drivers.canopen import DeviceSample
from visurf.drivers.haptics._admittance import (
    AdmittanceController,
    ContactSample,
    HapticInput,
    HapticOutput,
)
from visurf.drivers.haptics._params import HapticsParams
from visurf.messages import ContactProxy, VelocityCommand

logger = logging.getLogger(__name__)

#: Poses kept for looking up a contact's tool position (0.5 s at 500 Hz).
RING_CYCLES = 256
#: Proxy ages kept at most (when recording them), about half an hour at 500 Hz.
PROXY_AGES_CAP = 1_000_000


class PoseRing:
    """The last ``size`` cycles' (stamp -> cycle time, position), for contact look-up.

    Written and read on the clock thread only.
    """

    def __init__(self, size: int = RING_CYCLES) -> None:
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self._order: deque[float] = deque()
        self._by_stamp: dict[float, tuple[float, tuple[float, float, float]]] = {}
        self._size = size

    def add(self, stamp_s: float, t_s: float, position_m: tuple[float, float, float]) -> None:
        """Remember the pose of the cycle stamped ``stamp_s`` (cycle time ``t_s``)."""
        if len(self._order) >= self._size:
            self._by_stamp.pop(self._order.popleft(), None)
        self._order.append(stamp_s)
        self._by_stamp[stamp_s] = (t_s, position_m)

    def get(self, stamp_s: float) -> tuple[float, tuple[float, float, float]] | None:
        """The (cycle time, position) of the cycle stamped ``stamp_s``, or None."""
        return self._by_stamp.get(stamp_s)


class HapticLoop:
    """The per-cycle haptic loop around an :class:`AdmittanceController`.

    Args:
        params: the haptics parameters.
        cycle_s: the driver's cycle period.
        trip: called on the clock thread with the reason when the control law
            faults; it must quick-stop the drives now (the device node passes
            ``lambda r: master.engine.trip(SafetyStopError(r))``).
        check_timing: count a cycle as overrun when the previous one ran past
            the next cycle's start, so the clock skipped cycles (off when a test
            steps cycles by hand: a step has no deadline). A cycle that merely
            starts late, or waits the driver's 85 % of a period for a missing
            TPDO, is jitter, not an overrun.
        ring_cycles: how many poses to keep for contact look-up.

    Attributes:
        controller: the control law.
        last_output: the latest cycle's output (read from any thread).
        fault_cycle: the cycle index at which the loop first saw a fault, or None.
        fault_reason: that fault's reason ("" when none).
    """

    def __init__(
        self,
        params: HapticsParams,
        cycle_s: float,
        trip: Callable[[str], None],
        *,
        check_timing: bool = True,
        ring_cycles: int = RING_CYCLES,
    ) -> None:
        self.params = params
        self.cycle_s = cycle_s
        self.controller = AdmittanceController(params, cycle_s)
        self._trip = trip
        self.check_timing = check_timing
        self._ring = PoseRing(ring_cycles)
        self._pending: ContactProxy | None = None
        self._used: ContactProxy | None = None
        self._contact: ContactSample | None = None
        self._gone: str | None = None
        #: When set, every enabled cycle's proxy age (cycle time since the pose the
        #: proxy in use was computed from) is appended, s, up to PROXY_AGES_CAP.
        self.proxy_ages_s: array[float] | None = None
        self._enabled = False
        self._last_cycle: int | None = None
        self.last_output: HapticOutput | None = None
        self.fault_cycle: int | None = None
        self.fault_reason = ""
        self.cycles = 0
        self._age_t_s = 0.0

    # -- event-loop side ------------------------------------------------------------

    def set_proxy(self, proxy: ContactProxy) -> None:
        """Hand in the tool node's latest contact proxy (any thread; latest value wins).

        Args:
            proxy: the local plane, stamped with the pose it was computed from;
                a stiffness or hardness of 0 means the rig file's.
        """
        self._pending = proxy
        if self._gone == proxy.tool:
            self._gone = None

    def drop_proxy(self, tool: str) -> None:
        """The tool node ``tool`` is gone: the force of its proxy fades out (any thread)."""
        pending = self._pending
        if pending is not None and pending.tool == tool:
            self._gone = tool

    def fault(self, reason: str) -> None:
        """Latch an external fault; the next cycle quick-stops with ``reason``."""
        self.controller.fault(reason)

    # -- clock-thread side ----------------------------------------------------------

    def _contact_sample(self) -> ContactSample | None:
        pending = self._pending
        if pending is self._used:
            return self._contact
        self._used = pending
        if pending is not None:
            found = self._ring.get(pending.stamp_s)
            if found is None:
                return self._contact  # from before the ring: keep the last plane (it ages)
            if pending.valid:
                t_s, _position = found
                n, p, a = pending.normal, pending.point_m, pending.anchor_m
                self._contact = ContactSample(
                    t_s,
                    max(0.0, (p[0] - a[0]) * n[0] + (p[1] - a[1]) * n[1] + (p[2] - a[2]) * n[2]),
                    n,
                    a,
                    pending.stiffness_n_per_m or None,
                    pending.hardness_n or None,
                    pending.radius_m if pending.radius_m > 0 else math.inf,
                )
            else:
                self._contact = None
            self._age_t_s = found[0]
        return self._contact

    def record_fault(self, cycle: int, reason: str) -> None:
        """Note the cycle in which the drives were quick-stopped and why (first fault only)."""
        if self.fault_cycle is None:
            self.fault_cycle = cycle
            self.fault_reason = reason
            logger.info("haptic loop: drives quick-stopped in cycle %d: %s", cycle, reason)

    def on_cycle(self, sample: DeviceSample) -> VelocityCommand | None:
        """The in-cycle hook: the velocity command for this cycle's RPDOs, or None.

        Never raises for bad data: a fault quick-stops through ``trip``.
        """
        self.cycles += 1
        t_s = sample.cycle * self.cycle_s
        self._ring.add(sample.stamp_s, t_s, sample.position_m)
        previous, self._last_cycle = self._last_cycle, sample.cycle
        if sample.state == "fault" or sample.state == "quick_stop":
            # the driver stopped the drives in this cycle already; latch its reason
            self.controller.fault(sample.reason or sample.state)
            self.record_fault(sample.cycle, self.controller.reason)
            self._enabled = False
            return None
        if sample.state != "enabled":
            self._enabled = False
            return None
        if not self._enabled:
            self.controller.reset(t_s)  # the force ramp starts when the drives do
            self._enabled = True
        # the clock skips the cycles a long one ran into: the cycle index jumps
        overrun = self.check_timing and previous is not None and sample.cycle - previous > 1
        contact = self._contact_sample()
        ages = self.proxy_ages_s
        if ages is not None and self._pending is not None and len(ages) < PROXY_AGES_CAP:
            ages.append(t_s - self._age_t_s)
        out = self.controller.step(
            HapticInput(
                t_s,
                sample.position_m,
                sample.force_n,
                sample.torque_nm,
                contact,
                overrun,
                proxy_live=self._gone is None,
            )
        )
        self.last_output = out
        if out.quick_stop:
            logger.error("haptic loop: quick stop: %s", out.reason)
            self.record_fault(sample.cycle, out.reason)
            self._trip(out.reason)
            return None
        return VelocityCommand(sample.stamp_s, out.linear_m_per_s, out.angular_rad_per_s)
