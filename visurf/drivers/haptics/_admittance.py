"""The haptic control law: admittance control with contact force, hardness and safety.

Runs once per driver cycle inside the driver's clock thread, so it is plain
scalar Python (no numpy: its call overhead would dominate a 2 ms cycle) and
never blocks. Per cycle::

    contact force  F_c = min(k * depth, hardness, force_max) * ramp(t) * n
    admittance     M dv/dt + D v = F_hand + F_c      (semi-implicit Euler)
    limits         |v| <= v_max, no motion further out of the workspace box

``depth`` is the tool actor's last penetration, carried forward to the
current handle position along the contact normal (a local plane model), so
the wall stays stiff between the slower contact updates. A contact older than
``max_age_s`` counts as no contact. Pushing harder than the hardness makes
the form deform as pushed (the tool actor does that), while the user keeps
feeling the hardness.

Any fault (non-finite input, sensor out of range or stuck, loop overruns, or
one reported by the driver: heartbeat lost, EMCY, drive fault) latches: the
output is zero velocity with ``quick_stop`` set and the reason, until
:meth:`AdmittanceController.reset`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from visurf.drivers.haptics._params import HapticsParams

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class ContactSample:
    """The latest contact from the tool actor, as the control law needs it.

    Attributes:
        stamp_s: clock time of the pose the contact was computed from.
        penetration_m: depth along ``normal`` at that pose (>= 0).
        normal: unit normal out of the form toward the tool.
        tool_position_m: the tool position the depth was measured at.
    """

    stamp_s: float
    penetration_m: float
    normal: Vec3
    tool_position_m: Vec3


@dataclass(frozen=True, slots=True)
class HapticInput:
    """One cycle's inputs.

    Attributes:
        stamp_s: clock time of this cycle.
        position_m: handle (tool) position.
        hand_force_n: measured hand force in the world frame.
        hand_torque_nm: measured hand torque in the world frame.
        contact: latest contact, or None.
        overrun: whether the previous cycle overran its period.
    """

    stamp_s: float
    position_m: Vec3
    hand_force_n: Vec3
    hand_torque_nm: Vec3 = ZERO3
    contact: ContactSample | None = None
    overrun: bool = False


@dataclass(frozen=True, slots=True)
class HapticOutput:
    """One cycle's outputs.

    Attributes:
        stamp_s: the cycle's clock time.
        linear_m_per_s: commanded linear velocity.
        angular_rad_per_s: commanded angular velocity.
        contact_force_n: the force the surface renders on the handle.
        depth_m: the carried-forward penetration used this cycle.
        quick_stop: the drives must quick-stop now.
        reason: why (empty when nominal).
    """

    stamp_s: float
    linear_m_per_s: Vec3
    angular_rad_per_s: Vec3
    contact_force_n: Vec3
    depth_m: float
    quick_stop: bool = False
    reason: str = ""


def _finite(values: tuple[float, ...]) -> bool:
    return all(math.isfinite(v) for v in values)


def _clip_norm(v: Vec3, limit: float) -> Vec3:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n <= limit:
        return v
    s = limit / n
    return (v[0] * s, v[1] * s, v[2] * s)


class AdmittanceController:
    """The per-cycle control law with latched safety faults.

    Args:
        params: the haptics parameters.
        cycle_s: the nominal cycle period.

    Not thread-safe by design: one clock thread calls :meth:`step`;
    :meth:`fault` may be called from another thread (a single attribute
    write, atomic in CPython) and takes effect on the next step.
    """

    def __init__(self, params: HapticsParams, cycle_s: float) -> None:
        if not (math.isfinite(cycle_s) and cycle_s > 0):
            raise ValueError(f"cycle_s must be a positive number of seconds, got {cycle_s!r}")
        self.params = params
        self.cycle_s = cycle_s
        self._pending_fault = ""
        self.reset()

    def reset(self, start_s: float | None = None) -> None:
        """Clear a latched fault and the state; the force ramp restarts."""
        self._lin: Vec3 = ZERO3
        self._ang: Vec3 = ZERO3
        self._start_s = start_s
        self._overruns = 0
        self._last_wrench: tuple[float, ...] | None = None
        self._same_wrench = 0
        self._reason = ""
        self._pending_fault = ""

    @property
    def faulted(self) -> bool:
        """Whether a fault is latched."""
        return bool(self._reason or self._pending_fault)

    @property
    def reason(self) -> str:
        """The latched fault's reason ("" when nominal)."""
        return self._reason or self._pending_fault

    def fault(self, reason: str) -> None:
        """Latch an external fault (heartbeat lost, EMCY, drive fault, ...)."""
        if not self._pending_fault:
            self._pending_fault = reason or "fault"

    def _stop(self, stamp_s: float, reason: str) -> HapticOutput:
        if not self._reason:
            self._reason = reason
        self._lin, self._ang = ZERO3, ZERO3
        return HapticOutput(stamp_s, ZERO3, ZERO3, ZERO3, 0.0, True, self._reason)

    def _check(self, inp: HapticInput) -> str:
        sp = self.params.safety
        for name, values in (
            ("position_m", inp.position_m),
            ("hand_force_n", inp.hand_force_n),
            ("hand_torque_nm", inp.hand_torque_nm),
        ):
            if not _finite(values):
                return f"non-finite input: {name}={values}"
        if not math.isfinite(inp.stamp_s):
            return f"non-finite input: stamp_s={inp.stamp_s}"
        c = inp.contact
        if c is not None and not _finite(
            (c.stamp_s, c.penetration_m, *c.normal, *c.tool_position_m)
        ):
            return f"non-finite input: contact={c}"
        f = inp.hand_force_n
        if math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) > sp.wrench_max_n:
            return f"force sensor out of range: |F|={math.hypot(*f):.1f} N > {sp.wrench_max_n} N"
        wrench = (*inp.hand_force_n, *inp.hand_torque_nm)
        self._same_wrench = self._same_wrench + 1 if wrench == self._last_wrench else 0
        self._last_wrench = wrench
        if self._same_wrench >= sp.stuck_cycles:
            return f"force sensor stuck: {self._same_wrench + 1} identical readings in a row"
        self._overruns = self._overruns + 1 if inp.overrun else 0
        if self._overruns >= sp.overrun_limit:
            return f"control loop overrun: {self._overruns} cycles in a row missed the {self.cycle_s * 1e3:.1f} ms period"
        return ""

    def contact_force(self, inp: HapticInput) -> tuple[Vec3, float]:
        """The rendered contact force and the carried-forward depth for this cycle."""
        c = inp.contact
        cp = self.params.contact
        if c is None or inp.stamp_s - c.stamp_s > cp.max_age_s:
            return ZERO3, 0.0
        n = c.normal
        moved = sum((inp.position_m[i] - c.tool_position_m[i]) * n[i] for i in range(3))
        depth = c.penetration_m - moved
        if depth <= 0.0:
            return ZERO3, 0.0
        magnitude = min(cp.stiffness_n_per_m * depth, cp.hardness_n, self.params.safety.force_max_n)
        ramp_s = self.params.safety.ramp_s
        if ramp_s > 0 and self._start_s is not None:
            magnitude *= min(1.0, max(0.0, (inp.stamp_s - self._start_s) / ramp_s))
        return (magnitude * n[0], magnitude * n[1], magnitude * n[2]), depth

    def step(self, inp: HapticInput) -> HapticOutput:
        """Run one cycle of the control law."""
        if self._start_s is None:
            self._start_s = inp.stamp_s
        if self._pending_fault and not self._reason:
            return self._stop(inp.stamp_s, self._pending_fault)
        if self._reason:
            return self._stop(inp.stamp_s, self._reason)
        problem = self._check(inp)
        if problem:
            return self._stop(inp.stamp_s, problem)
        ap, sp = self.params.admittance, self.params.safety
        fc, depth = self.contact_force(inp)
        hand = inp.hand_force_n
        if math.sqrt(hand[0] ** 2 + hand[1] ** 2 + hand[2] ** 2) < ap.deadband_n:
            hand = ZERO3
        torque = inp.hand_torque_nm
        if math.sqrt(torque[0] ** 2 + torque[1] ** 2 + torque[2] ** 2) < ap.deadband_nm:
            torque = ZERO3
        dt = self.cycle_s
        # Semi-implicit Euler of M dv/dt = F - D v: v' = (v + dt/M F) / (1 + dt D / M).
        kl = dt / ap.mass_kg
        dl = 1.0 + dt * ap.damping_n_s_per_m / ap.mass_kg
        lin = tuple((self._lin[i] + kl * (hand[i] + fc[i])) / dl for i in range(3))
        ka = dt / ap.inertia_kg_m2
        da = 1.0 + dt * ap.damping_nm_s_per_rad / ap.inertia_kg_m2
        ang = tuple((self._ang[i] + ka * torque[i]) / da for i in range(3))
        lin3: Vec3 = _clip_norm((lin[0], lin[1], lin[2]), sp.velocity_max_m_per_s)
        ang3: Vec3 = _clip_norm((ang[0], ang[1], ang[2]), sp.angular_velocity_max_rad_per_s)
        lo, hi, x = sp.workspace_min_m, sp.workspace_max_m, inp.position_m
        lin3 = (
            0.0 if (x[0] <= lo[0] and lin3[0] < 0) or (x[0] >= hi[0] and lin3[0] > 0) else lin3[0],
            0.0 if (x[1] <= lo[1] and lin3[1] < 0) or (x[1] >= hi[1] and lin3[1] > 0) else lin3[1],
            0.0 if (x[2] <= lo[2] and lin3[2] < 0) or (x[2] >= hi[2] and lin3[2] > 0) else lin3[2],
        )
        self._lin, self._ang = lin3, ang3
        return HapticOutput(inp.stamp_s, lin3, ang3, fc, depth)
