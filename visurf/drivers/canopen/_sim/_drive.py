"""A simulated CiA 402 axis drive: device-side state machine and axis dynamics."""

from __future__ import annotations

import logging

from canopen import objectdictionary

from .. import _od
from .._cia402 import STATUSWORD_OF, STATUSWORD_TARGET_REACHED, State, device_transition
from .._eds import od_default
from .._rigfile import JointConfig, NodeConfig, SimConfig
from ._node import SimNode

logger = logging.getLogger(__name__)

#: Statusword bit 11: internal limit active (a position limit stopped the axis).
STATUSWORD_INTERNAL_LIMIT = 0x0800

_PROCESS_OBJECTS = [
    (_od.CONTROLWORD, 0),
    (_od.STATUSWORD, 0),
    (_od.TARGET_VELOCITY, 0),
    (_od.TARGET_POSITION, 0),
    (_od.POSITION_ACTUAL_VALUE, 0),
    (_od.VELOCITY_ACTUAL_VALUE, 0),
    (_od.ERROR_CODE, 0),
    (_od.MODES_OF_OPERATION, 0),
    (_od.MODES_OF_OPERATION_DISPLAY, 0),
]


class SimDrive(SimNode):
    """One axis: CiA 402 device state machine plus a velocity loop on the handle.

    Dynamics per SYNC of period ``dt`` (SI units, world direction, see module
    :mod:`visurf.drivers.canopen._sim`): in OPERATION_ENABLED the motor
    acceleration is ``clip(K (v_ref - v), ±accel_max)`` with ``K`` the velocity
    loop gain; the hand's effort adds ``effort / mass``; the velocity is clipped to
    ``velocity_max`` and the position stops hard at its limits (statusword bit 11).
    CSV takes ``v_ref`` from target_velocity; CSP uses ``v_ref = K/5 (q_ref - q)``.
    In QUICK_STOP_ACTIVE the axis ramps to rest at ``accel_max`` and then goes to
    SWITCH_ON_DISABLED (quick stop option code 2). In every other state the brake
    holds the axis still.
    """

    def __init__(
        self,
        config: NodeConfig,
        od: objectdictionary.ObjectDictionary,
        sim: SimConfig,
        cycle_s: float,
    ) -> None:
        super().__init__(config.name, config.node_id, od, list(_PROCESS_OBJECTS))
        if config.joint is None:
            raise ValueError(f"drive {config.name} has no joint configuration")
        self.joint: JointConfig = config.joint
        self.cycle_s = cycle_s
        self.gain_per_s = sim.velocity_loop_gain_per_s
        self.mass = sim.handle_mass_kg if self.joint.kind == "linear" else sim.handle_inertia_kg_m2
        self.q = 0.0
        self.v = 0.0
        self.state = State.SWITCH_ON_DISABLED
        self.previous_controlword = 0
        self.limit_active = False
        self.pending_fault: int | None = None
        self.values[(_od.MODES_OF_OPERATION, 0)] = od_default(od, _od.MODES_OF_OPERATION, 0) or 0
        self._publish()

    def on_reset(self) -> None:
        """NMT reset node: power-on state; the (absolute) position is kept."""
        self.state = State.SWITCH_ON_DISABLED
        self.v = 0.0
        self.values[(_od.ERROR_CODE, 0)] = 0
        self._publish()

    def inject_fault(self, code: int) -> None:
        """Fault injection: the drive faults at the next SYNC and sends EMCY ``code``."""
        with self.lock:
            self.pending_fault = code

    def step(self, effort: float) -> None:
        """Advance one SYNC period under the hand's ``effort`` (N or N·m along the axis)."""
        with self.lock:
            controlword = self.values[(_od.CONTROLWORD, 0)]
            if self.pending_fault is not None:
                code, self.pending_fault = self.pending_fault, None
                self.state = State.FAULT
                self.values[(_od.ERROR_CODE, 0)] = code
                self.send_emcy(code, 0x01, b"")
            else:
                self.state = device_transition(self.state, controlword, self.previous_controlword)
            self.previous_controlword = controlword
            self._dynamics(effort)
            self._publish()

    def _reference_velocity(self) -> float:
        j = self.joint
        mode = self.values[(_od.MODES_OF_OPERATION, 0)]
        if mode == _od.MODE_CSV:
            counts = self.values[(_od.TARGET_VELOCITY, 0)]
            v_ref = j.direction * counts / j.velocity_counts_per_unit_per_s
        elif mode == _od.MODE_CSP:
            counts = self.values[(_od.TARGET_POSITION, 0)]
            q_ref = j.direction * counts / j.position_counts_per_unit
            v_ref = self.gain_per_s / 5.0 * (q_ref - self.q)
        else:
            v_ref = 0.0
        return max(-j.velocity_max, min(j.velocity_max, v_ref))

    def _dynamics(self, effort: float) -> None:
        j, dt = self.joint, self.cycle_s
        if self.state is State.OPERATION_ENABLED:
            a_motor = self.gain_per_s * (self._reference_velocity() - self.v)
            a_motor = max(-j.accel_max, min(j.accel_max, a_motor))
            self.v += (a_motor + effort / self.mass) * dt
            self.v = max(-j.velocity_max, min(j.velocity_max, self.v))
        elif self.state is State.QUICK_STOP_ACTIVE:
            step = j.accel_max * dt
            self.v = 0.0 if abs(self.v) <= step else self.v - step * (1 if self.v > 0 else -1)
            if self.v == 0.0:
                self.state = State.SWITCH_ON_DISABLED
        else:
            self.v = 0.0
        self.q += self.v * dt
        self.limit_active = False
        if self.q > j.position_max or self.q < j.position_min:
            self.q = max(j.position_min, min(j.position_max, self.q))
            self.v = 0.0
            self.limit_active = True

    def _publish(self) -> None:
        j = self.joint
        statusword = STATUSWORD_OF[self.state]
        if self.limit_active:
            statusword |= STATUSWORD_INTERNAL_LIMIT
        if self.state is State.OPERATION_ENABLED and abs(self.v) < 1e-9:
            statusword |= STATUSWORD_TARGET_REACHED
        mode = self.values[(_od.MODES_OF_OPERATION, 0)]
        self.values[(_od.STATUSWORD, 0)] = statusword
        self.values[(_od.MODES_OF_OPERATION_DISPLAY, 0)] = (
            mode if mode in (_od.MODE_CSP, _od.MODE_CSV) else 0
        )
        self.values[(_od.POSITION_ACTUAL_VALUE, 0)] = round(
            j.direction * self.q * j.position_counts_per_unit
        )
        self.values[(_od.VELOCITY_ACTUAL_VALUE, 0)] = round(
            j.direction * self.v * j.velocity_counts_per_unit_per_s
        )
