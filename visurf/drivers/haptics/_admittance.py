"""The haptic control law: admittance control with contact force, hardness and safety.

Runs once per driver cycle inside the driver's clock thread, so it is plain
scalar Python (no numpy: its call overhead would dominate a 2 ms cycle) and
never blocks. Per cycle::

    contact force  F_c = min(k * depth, hardness, force_max) * ramp(t) * n
    admittance     M dv/dt + D v = F_hand + F_c      (semi-implicit Euler)
    limits         |v| <= v_max, no motion further out of the workspace box

``depth`` comes from the tool node's last contact proxy (Mark et al. 1996): a
local plane, the penetration it measured carried forward to the current
handle position along the plane's normal, so the wall stays stiff between the
modeller's slower updates, whatever its rate. The plane holds within its
validity radius of the position it was computed at. A proxy older than
``max_age_s``, a handle that left its radius, or a tool node that is gone
(``HapticInput.proxy_live`` False) fades the force: a gain falls linearly from
where it was to zero over ``fade_s`` (the force follows the last plane times
the gain, never a jump), and rises again the same way once fresh proxies come. Pushing harder than the hardness makes
the form deform as pushed (the tool actor does that), while the user keeps
feeling the hardness: once the spring force reaches the hardness the surface
is *yielding*, and the law remembers a plastic surface ``hardness / k`` in
front of the deepest handle position (it follows the handle in, never back
out). A tool's deformation pushes the form out of the tool, so the next
contact reports almost no penetration; without that memory the force would
drop to zero after every deformation step and the user would feel a sawtooth
instead of the hardness. The memory ends when the handle retreats past the
plastic surface or the contact ends. The contact may carry its own stiffness
and hardness (the tool's and the form's parameters); the rig file's values
are the defaults.

The commanded velocity is the mass-damper's velocity plus
``tracking_gain * (x_virtual - x)``, with ``x_virtual`` the mass-damper's
integrated position: a drive whose velocity loop yields to the hand (finite
velocity-loop stiffness, as the simulated rig's) then still moves at
``force / damping`` and stops dead at a wall.

Any fault (non-finite input, sensor out of range or stuck, loop overruns, or
one reported by the driver: heartbeat lost, EMCY, drive fault) latches: the
output is zero velocity with ``quick_stop`` set and the reason, until
:meth:`AdmittanceController.reset`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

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
        stiffness_n_per_m: the tool's contact stiffness; None: the rig file's.
        hardness_n: the touched form's hardness; None: the rig file's.
        radius_m: the plane holds within this distance of ``tool_position_m``.
    """

    stamp_s: float
    penetration_m: float
    normal: Vec3
    tool_position_m: Vec3
    stiffness_n_per_m: float | None = None
    hardness_n: float | None = None
    radius_m: float = math.inf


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
        proxy_live: False once the tool node that sent the proxies is gone: the
            force fades out as for a stale proxy.
    """

    stamp_s: float
    position_m: Vec3
    hand_force_n: Vec3
    hand_torque_nm: Vec3 = ZERO3
    contact: ContactSample | None = None
    overrun: bool = False
    proxy_live: bool = True


@dataclass(frozen=True, slots=True)
class HapticOutput:
    """One cycle's outputs.

    Attributes:
        stamp_s: the cycle's clock time.
        linear_m_per_s: commanded linear velocity.
        angular_rad_per_s: commanded angular velocity.
        contact_force_n: the force the surface renders on the handle.
        depth_m: the carried-forward penetration used this cycle.
        proxy_gain: the fade gain on the contact force (1: fresh proxies,
            falling to 0 over ``fade_s`` once they are stale or gone).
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
    proxy_gain: float = 1.0


def _finite(values: tuple[float, ...]) -> bool:
    return all(math.isfinite(v) for v in values)


def _distance(a: Vec3, b: Vec3) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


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
        self._virtual: Vec3 | None = None
        self._yield_point: Vec3 | None = None
        self._yield_contact: ContactSample | None = None
        self._yield_normal: Vec3 = ZERO3
        self._start_s = start_s
        self._gain = 1.0
        self._gain_s: float | None = None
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
        self._virtual = self._yield_point = self._yield_contact = None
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

    def _fade(self, inp: HapticInput, fresh: bool) -> float:
        """The proxy gain this cycle: toward 1 when ``fresh``, else toward 0, at 1 / fade_s."""
        fade_s = self.params.contact.fade_s
        last, self._gain_s = self._gain_s, inp.stamp_s
        if fade_s <= 0.0:
            self._gain = 1.0 if fresh else 0.0
            return self._gain
        dt = 0.0 if last is None else max(0.0, inp.stamp_s - last)
        step = dt / fade_s
        self._gain = min(1.0, self._gain + step) if fresh else max(0.0, self._gain - step)
        return self._gain

    def contact_force(self, inp: HapticInput) -> tuple[Vec3, float]:
        """The rendered contact force and the carried-forward depth for this cycle.

        Updates the yield memory and the fade gain (see the module docstring).
        """
        c = inp.contact
        cp = self.params.contact
        x = inp.position_m
        stale = c is not None and (
            inp.stamp_s - c.stamp_s > cp.max_age_s or _distance(x, c.tool_position_m) > c.radius_m
        )
        gain = self._fade(inp, inp.proxy_live and not stale)
        if c is None or ((stale or not inp.proxy_live) and gain <= 0.0):
            # A deformation leaves the tool just touching, so the tool node may
            # report no contact for a moment; the yield memory outlives that.
            kept = self._yield_contact if self._yield_point is not None else None
            if c is None and kept is not None and inp.stamp_s - kept.stamp_s <= cp.max_age_s:
                c = replace(kept, penetration_m=0.0)
            else:
                self._yield_point = self._yield_contact = None
                return ZERO3, 0.0
        n = c.normal
        k = cp.stiffness_n_per_m if c.stiffness_n_per_m is None else c.stiffness_n_per_m
        hardness = cp.hardness_n if c.hardness_n is None else c.hardness_n
        moved = sum((x[i] - c.tool_position_m[i]) * n[i] for i in range(3))
        depth = c.penetration_m - moved
        yield_depth = hardness / k if k > 0 else 0.0
        y = self._yield_point
        if y is not None and c.penetration_m > 0.0:
            self._yield_contact = c
        if y is not None:
            ny = self._yield_normal  # along the normal it yielded on: contact normals jitter
            plastic = sum((y[i] - x[i]) * ny[i] for i in range(3))
            if plastic <= 0.0:
                self._yield_point = y = self._yield_contact = None  # retreated past it
            else:
                depth = max(depth, min(plastic, yield_depth))
        if depth <= 0.0:
            return ZERO3, 0.0
        if k * depth >= hardness and (y is None or depth >= yield_depth):
            # yielding: the plastic surface follows the handle in, hardness / k ahead
            self._yield_point = (
                x[0] + yield_depth * n[0],
                x[1] + yield_depth * n[1],
                x[2] + yield_depth * n[2],
            )
            self._yield_contact, self._yield_normal = c, n
        magnitude = min(k * depth, hardness, self.params.safety.force_max_n) * gain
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
        x = inp.position_m
        lin3 = self._inside(x, lin3)
        self._lin, self._ang = lin3, ang3
        return HapticOutput(
            inp.stamp_s,
            self._inside(x, self._track(x, lin3)),
            ang3,
            fc,
            depth,
            proxy_gain=self._gain,
        )

    def _inside(self, x: Vec3, v: Vec3) -> Vec3:
        """``v`` without the components that would leave the workspace box at ``x``."""
        lo, hi = self.params.safety.workspace_min_m, self.params.safety.workspace_max_m
        return (
            0.0 if (x[0] <= lo[0] and v[0] < 0) or (x[0] >= hi[0] and v[0] > 0) else v[0],
            0.0 if (x[1] <= lo[1] and v[1] < 0) or (x[1] >= hi[1] and v[1] > 0) else v[1],
            0.0 if (x[2] <= lo[2] and v[2] < 0) or (x[2] >= hi[2] and v[2] > 0) else v[2],
        )

    def _track(self, x: Vec3, v: Vec3) -> Vec3:
        """The mass-damper velocity plus the pull toward its integrated position."""
        ap = self.params.admittance
        gain = ap.tracking_gain_per_s
        if gain <= 0.0:
            return v
        prev = self._virtual or x
        dt, cap = self.cycle_s, ap.tracking_error_max_m
        # x_virtual integrates the (limited) command; further off than ``cap``
        # something else moved the handle (a limit, a stop): start again from it
        xv = (prev[0] + v[0] * dt, prev[1] + v[1] * dt, prev[2] + v[2] * dt)
        if any(abs(xv[i] - x[i]) > cap for i in range(3)):
            xv = x
        self._virtual = xv
        out = tuple(v[i] + gain * (xv[i] - x[i]) for i in range(3))
        return _clip_norm((out[0], out[1], out[2]), self.params.safety.velocity_max_m_per_s)
