"""A simulated CiA 402 axis drive: device-side state machine, modes, reactions and dynamics.

What it does as CiA 402 says, and a real drive would refuse or do:

* **modes**: it runs the modes its 0x6502 lists (from its EDS, or the rig
  file's ``sim.objects``); an SDO write of another mode to 0x6060 is aborted
  with 0x06090030 (value range), one in an RPDO is ignored (0x6061 keeps the
  mode it runs). It simulates CSV and CSP; any other listed mode is accepted
  but holds the axis (v_ref 0).
* **quick stop** (0x605A): 0 stops at once; 1 and 5 ramp at the slow-down
  deceleration (0x6084), 2 and 6 at the quick stop deceleration (0x6085), 3,
  4, 7 and 8 at ``accel_max``; 1..4 end in SWITCH ON DISABLED, 5..8 stay in
  QUICK STOP ACTIVE, from which ENABLE OPERATION returns to OPERATION ENABLED.
* **faults**: a fault goes through FAULT REACTION ACTIVE (ramp by 0x605E: 0
  stop at once, 1 slow down, 2 quick stop) to FAULT, with 0x603F and the
  error register (0x1001) set and the EMCY sent; a fault reset clears 0x603F
  and 0x1001 and sends EMCY 0x0000.
* **a dead master** (the heartbeat consumer of 0x1016 expires): 0x6007's
  reaction: 1 fault, 2 disable voltage, 3 quick stop; 0 none.

Decelerations in 0x6084 / 0x6085 are in velocity units per second (the
joint's ``velocity_counts_per_unit_per_s`` per s); 0 or absent means
``accel_max``.
"""

from __future__ import annotations

import logging

from canopen.sdo import SdoAbortedError

from .. import _od
from .._cia402 import (
    STATUSWORD_OF,
    STATUSWORD_TARGET_REACHED,
    Command,
    State,
    device_transition,
)
from .._eds import Eds
from .._rigmodel import JointConfig, NodeConfig, SimConfig
from ._node import ABORT_VALUE_RANGE, EMCY_HEARTBEAT_ERROR, SimNode

logger = logging.getLogger(__name__)

#: Statusword bit 11: internal limit active (a position limit stopped the axis).
STATUSWORD_INTERNAL_LIMIT = 0x0800
#: What the simulated drive can run without 0x6502 in its EDS.
_SIMULATED_MODES = (1 << (_od.MODE_CSP - 1)) | (1 << (_od.MODE_CSV - 1))
#: 0x6007 abort connection option codes.
_ABORT_FAULT, _ABORT_DISABLE_VOLTAGE, _ABORT_QUICK_STOP = 1, 2, 3
_QUICK_STOP_DEFAULT = 2
_FAULT_REACTION_DEFAULT = 2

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
    QUICK STOP ACTIVE and FAULT REACTION ACTIVE ramp down as the module says; in
    every other state the brake holds the axis still.
    """

    def __init__(
        self,
        config: NodeConfig,
        eds: Eds,
        sim: SimConfig,
        cycle_s: float,
        **node_options: object,
    ) -> None:
        super().__init__(config.name, config.node_id, eds, list(_PROCESS_OBJECTS), **node_options)  # type: ignore[arg-type]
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
        self.mode = self._valid_mode(int(self.values[(_od.MODES_OF_OPERATION, 0)]))
        self._publish()

    # -- modes -------------------------------------------------------------------

    @property
    def supported_modes(self) -> int:
        """The 0x6502 value the drive runs by (its EDS's, or ``sim.objects``)."""
        if self.eds.variable(_od.SUPPORTED_DRIVE_MODES, 0) is None:
            return _SIMULATED_MODES
        return self._read_int(_od.SUPPORTED_DRIVE_MODES, 0)

    def _valid_mode(self, mode: int) -> int:
        return mode if mode > 0 and _od.supports_mode(self.supported_modes, mode) else 0

    def on_write(self, index: int, subindex: int, value: float) -> None:
        """Refuse (abort 0x06090030) a mode 0x6502 does not list; take one it does."""
        if index == _od.MODES_OF_OPERATION and subindex == 0:
            mode = int(value)
            if mode != 0 and not _od.supports_mode(self.supported_modes, mode):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
            with self.lock:
                self.mode = mode
                self._publish()

    def on_rpdo(self) -> None:
        """A mode mapped into an RPDO that the drive does not list is ignored."""
        requested = int(self.values[(_od.MODES_OF_OPERATION, 0)])
        if requested != self.mode:
            valid = self._valid_mode(requested)
            if valid or requested == 0:
                self.mode = valid
            self.values[(_od.MODES_OF_OPERATION, 0)] = self.mode

    # -- lifecycle ----------------------------------------------------------------

    def on_reset(self) -> None:
        """NMT reset node: power-on state; the (absolute) position is kept."""
        self.state = State.SWITCH_ON_DISABLED
        self.v = 0.0
        self.values[(_od.ERROR_CODE, 0)] = 0
        self.values[(_od.ERROR_REGISTER, 0)] = 0
        self.values[(_od.CONTROLWORD, 0)] = 0
        self.previous_controlword = 0
        default = self.eds.default(_od.MODES_OF_OPERATION, 0) or 0
        self.values[(_od.MODES_OF_OPERATION, 0)] = default
        self.mode = self._valid_mode(default)
        self._publish()

    def inject_fault(self, code: int) -> None:
        """Fault injection: the drive faults at the next SYNC and sends EMCY ``code``."""
        with self.lock:
            self.pending_fault = code

    def on_communication_error(self) -> None:
        """The master's heartbeat is lost: 0x6007's reaction (CiA 402)."""
        option = 0
        if self.eds.variable(_od.ABORT_CONNECTION_OPTION_CODE, 0) is not None:
            option = self._read_int(_od.ABORT_CONNECTION_OPTION_CODE, 0)
        with self.lock:
            if option == _ABORT_FAULT:
                self._fault(EMCY_HEARTBEAT_ERROR, send=False)
            elif option == _ABORT_DISABLE_VOLTAGE:
                self.state = device_transition(self.state, int(Command.DISABLE_VOLTAGE), 0)
            elif option == _ABORT_QUICK_STOP:
                self.state = device_transition(self.state, int(Command.QUICK_STOP), 0)
            else:
                return
            logger.warning(
                "%s: master lost, 0x6007 = %d: now %s", self.name, option, self.state.name
            )
            self._publish()

    def _fault(self, code: int, *, send: bool = True) -> None:
        if self.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return
        self.state = State.FAULT_REACTION_ACTIVE
        self.values[(_od.ERROR_CODE, 0)] = code
        if send:
            self.send_emcy(code)

    # -- the cycle ------------------------------------------------------------------

    def step(self, effort: float) -> None:
        """Advance one SYNC period under the hand's ``effort`` (N or N·m along the axis)."""
        with self.lock:
            controlword = int(self.values[(_od.CONTROLWORD, 0)])
            if self.pending_fault is not None:
                code, self.pending_fault = self.pending_fault, None
                self._fault(code)
            else:
                before = self.state
                self.state = device_transition(
                    self.state,
                    controlword,
                    self.previous_controlword,
                    quick_stop_option=self._option(_od.QUICK_STOP_OPTION_CODE, _QUICK_STOP_DEFAULT),
                )
                if before is State.FAULT and self.state is not State.FAULT:
                    self.values[(_od.ERROR_CODE, 0)] = 0
                    self.send_emcy(0x0000)  # CiA 301: error reset, register cleared
            self.previous_controlword = controlword
            self._dynamics(effort)
            self._publish()

    def _option(self, index: int, default: int) -> int:
        if self.eds.variable(index, 0) is None:
            return default
        return self._read_int(index, 0)  # INTEGER16: decoded signed

    def _deceleration(self, index: int) -> float:
        """A deceleration object in units/s² (0 or absent: ``accel_max``)."""
        counts = self._read_int(index, 0) if self.eds.variable(index, 0) is not None else 0
        if counts <= 0:
            return self.joint.accel_max
        return counts / self.joint.velocity_counts_per_unit_per_s

    def _ramp(self, deceleration: float) -> bool:
        """Decelerate one step; True once at rest."""
        step = deceleration * self.cycle_s
        self.v = 0.0 if abs(self.v) <= step else self.v - step * (1 if self.v > 0 else -1)
        return self.v == 0.0

    def _stop_by(self, option: int) -> bool:
        """One step of the stop an option code (0x605A / 0x605E) asks for; True at rest."""
        if option in (1, 5):
            return self._ramp(self._deceleration(_od.PROFILE_DECELERATION))
        if option in (2, 6) or option < 0:
            return self._ramp(self._deceleration(_od.QUICK_STOP_DECELERATION))
        if option in (3, 4, 7, 8):
            return self._ramp(self.joint.accel_max)
        self.v = 0.0
        return True

    def _reference_velocity(self) -> float:
        j = self.joint
        if self.mode == _od.MODE_CSV:
            counts = self.values[(_od.TARGET_VELOCITY, 0)]
            v_ref = j.direction * counts / j.velocity_counts_per_unit_per_s
        elif self.mode == _od.MODE_CSP:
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
            option = self._option(_od.QUICK_STOP_OPTION_CODE, _QUICK_STOP_DEFAULT)
            at_rest = self._stop_by(option)
            if at_rest and not 5 <= option <= 8:  # 5..8 stay in QUICK STOP ACTIVE
                self.state = State.SWITCH_ON_DISABLED
        elif self.state is State.FAULT_REACTION_ACTIVE:
            option = self._option(_od.FAULT_REACTION_OPTION_CODE, _FAULT_REACTION_DEFAULT)
            if self._stop_by(option):
                self.state = State.FAULT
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
        self.values[(_od.STATUSWORD, 0)] = statusword
        self.values[(_od.MODES_OF_OPERATION_DISPLAY, 0)] = self.mode
        self.values[(_od.POSITION_ACTUAL_VALUE, 0)] = round(
            j.direction * self.q * j.position_counts_per_unit
        )
        self.values[(_od.VELOCITY_ACTUAL_VALUE, 0)] = round(
            j.direction * self.v * j.velocity_counts_per_unit_per_s
        )
