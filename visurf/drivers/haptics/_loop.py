"""The haptic loop in the driver's cycle: sample + latest contact -> control law -> command.

:class:`HapticLoop.on_cycle` is the CANopen master's in-cycle hook
(:meth:`~visurf.drivers.canopen.CanopenMaster.set_on_cycle`): it runs on the
cycle clock thread right after the cycle's TPDOs are decoded and before its
RPDOs go out, so the velocity it returns moves the drives in the same cycle.

Threads: the event loop hands contacts in with :meth:`HapticLoop.set_contact`
(one reference assignment: atomic in CPython, no lock on the hot path); the
clock thread reads them. A contact is stamped with the pose it was computed
from; the loop keeps the last poses in a short ring buffer keyed by their
stamp, so the control law knows the tool position the penetration was
measured at (it carries the depth forward from there) and the contact's age
in cycles. A contact whose pose has left the ring buffer is too old to use.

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
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from visurf.drivers.canopen import DeviceSample
from visurf.drivers.haptics._admittance import (
    AdmittanceController,
    ContactSample,
    HapticInput,
    HapticOutput,
)
from visurf.drivers.haptics._params import HapticsParams
from visurf.messages import Contact, VelocityCommand

logger = logging.getLogger(__name__)

#: Poses kept for looking up a contact's tool position (0.5 s at 500 Hz).
RING_CYCLES = 256


@dataclass(frozen=True, slots=True)
class _PendingContact:
    contact: Contact
    stiffness_n_per_m: float | None
    hardness_n: float | None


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
        self._pending: _PendingContact | None = None
        self._used: _PendingContact | None = None
        self._contact: ContactSample | None = None
        self._enabled = False
        self._last_cycle: int | None = None
        self.last_output: HapticOutput | None = None
        self.fault_cycle: int | None = None
        self.fault_reason = ""
        self.cycles = 0

    # -- event-loop side ------------------------------------------------------------

    def set_contact(
        self,
        contact: Contact,
        *,
        stiffness_n_per_m: float | None = None,
        hardness_n: float | None = None,
    ) -> None:
        """Hand in the tool actor's latest contact (any thread; latest value wins).

        Args:
            contact: the contact, stamped with the pose it was computed from.
            stiffness_n_per_m: the tool's contact stiffness (None: the rig file's).
            hardness_n: the touched form's hardness (None: the rig file's).
        """
        self._pending = _PendingContact(contact, stiffness_n_per_m, hardness_n)

    def fault(self, reason: str) -> None:
        """Latch an external fault; the next cycle quick-stops with ``reason``."""
        self.controller.fault(reason)

    # -- clock-thread side ----------------------------------------------------------

    def _contact_sample(self) -> ContactSample | None:
        pending = self._pending
        if pending is self._used:
            return self._contact
        self._used = pending
        self._contact = None
        if pending is not None and pending.contact.in_contact:
            c = pending.contact
            found = self._ring.get(c.stamp_s)
            if found is not None:
                t_s, position = found
                self._contact = ContactSample(
                    t_s,
                    c.penetration_m,
                    c.normal,
                    position,
                    pending.stiffness_n_per_m,
                    pending.hardness_n,
                )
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
        out = self.controller.step(
            HapticInput(
                t_s,
                sample.position_m,
                sample.force_n,
                sample.torque_nm,
                self._contact_sample(),
                overrun,
            )
        )
        self.last_output = out
        if out.quick_stop:
            logger.error("haptic loop: quick stop: %s", out.reason)
            self.record_fault(sample.cycle, out.reason)
            self._trip(out.reason)
            return None
        return VelocityCommand(sample.stamp_s, out.linear_m_per_s, out.angular_rad_per_s)
