"""The haptic control law against a simulated 1-D plant and a flat surface.

The plant is the handle following the commanded velocity through a first-order
velocity loop (as the drives do); the surface is the plane z = surface_z whose
contact the "tool actor" reports every few cycles with a delay. A surface that
is pushed harder than its hardness gives way (it deforms as pushed), the way
the tool actor deforms the form.
"""

from __future__ import annotations

import math
from dataclasses import replace

import msgspec
import pytest

from visurf.drivers.haptics import (
    AdmittanceController,
    ContactParams,
    ContactSample,
    HapticInput,
    HapticsParams,
    SafetyParams,
    haptics_params_from_mapping,
)
from visurf.errors import ConfigError

CYCLE_S = 0.002
UP = (0.0, 0.0, 1.0)


class Plant:
    """Handle + deformable flat surface, stepped at the cycle rate."""

    def __init__(self, params: HapticsParams, z0_m: float, surface_z_m: float = 0.0) -> None:
        self.params = params
        self.z = z0_m
        self.vz = 0.0
        self.surface_z = surface_z_m
        self.contact: ContactSample | None = None
        self.t = 0.0
        self.noise = 0
        self.velocity_gain_per_s = 150.0

    def tool_actor(self) -> None:
        """Contact as the tool actor computes it (penetration below the surface)."""
        depth = self.surface_z - self.z
        cp = self.params.contact
        if depth > cp.hardness_n / cp.stiffness_n_per_m:
            # Pushed above the hardness: the form deforms as pushed.
            self.surface_z = self.z + cp.hardness_n / cp.stiffness_n_per_m
            depth = self.surface_z - self.z
        self.contact = (
            ContactSample(self.t, max(depth, 0.0), UP, (0.0, 0.0, self.z)) if depth > 0 else None
        )

    def run(
        self, ctrl: AdmittanceController, hand_fz_n: float, seconds: float, contact_every: int = 5
    ):
        out = None
        for k in range(round(seconds / CYCLE_S)):
            if k % contact_every == 0:
                self.tool_actor()
            self.noise += 1
            jitter = 1e-4 * (self.noise % 3)  # a live sensor is never bit-identical
            inp = HapticInput(
                self.t, (0.0, 0.0, self.z), (0.0, 0.0, hand_fz_n + jitter), contact=self.contact
            )
            out = ctrl.step(inp)
            # Drive velocity loop: first-order toward the command.
            self.vz += (out.linear_m_per_s[2] - self.vz) * min(
                1.0, self.velocity_gain_per_s * CYCLE_S
            )
            self.z += self.vz * CYCLE_S
            self.t += CYCLE_S
        return out


def make(**safety) -> tuple[HapticsParams, AdmittanceController]:
    params = HapticsParams(safety=msgspec.structs.replace(SafetyParams(), **safety))
    return params, AdmittanceController(params, CYCLE_S)


def test_handle_moves_freely_in_the_air_at_force_over_damping():
    params, ctrl = make()
    plant = Plant(params, z0_m=0.1)
    out = plant.run(ctrl, hand_fz_n=-2.0, seconds=0.5)
    expected = -2.0 / params.admittance.damping_n_s_per_m  # steady state v = F / D
    assert out.linear_m_per_s[2] == pytest.approx(expected, rel=1e-3)
    assert out.contact_force_n == (0.0, 0.0, 0.0)
    assert not out.quick_stop


def test_handle_stops_at_the_surface_below_the_hardness():
    params, ctrl = make(ramp_s=0.0)  # the start-up ramp softens the first 0.2 s
    plant = Plant(params, z0_m=0.001)  # close: a fast impact would overshoot the hardness
    push_n = 0.5 * params.contact.hardness_n
    out = plant.run(ctrl, hand_fz_n=-push_n, seconds=2.0)
    # At rest the surface pushes back with the hand's force, at depth F / k.
    assert abs(plant.vz) < 1e-4
    assert out.contact_force_n[2] == pytest.approx(push_n, rel=0.02)
    assert plant.surface_z - plant.z == pytest.approx(
        push_n / params.contact.stiffness_n_per_m, rel=0.05
    )
    assert plant.surface_z == 0.0  # the form did not deform


def test_surface_deforms_above_the_hardness_while_the_force_stays_at_the_hardness():
    params, ctrl = make(ramp_s=0.0)
    plant = Plant(params, z0_m=0.002)
    hardness = params.contact.hardness_n
    forces = []
    for _ in range(10):
        out = plant.run(ctrl, hand_fz_n=-1.5 * hardness, seconds=0.1)
        forces.append(out.contact_force_n[2])
    assert plant.surface_z < -0.01  # pushed in by more than a centimetre
    # The reaction force stays at the hardness (within 5 %) while sculpting.
    assert all(abs(f - hardness) <= 0.05 * hardness for f in forces[2:])
    # and the handle moves at the excess force over the damping.
    assert plant.vz == pytest.approx(
        -0.5 * hardness / params.admittance.damping_n_s_per_m, rel=0.05
    )


def _hold(ctrl: AdmittanceController, contact: ContactSample, t0: float, seconds: float, **kw):
    """Step the handle held still at 4 mm depth for ``seconds`` from ``t0``; the forces."""
    forces = []
    for k in range(round(seconds / CYCLE_S)):
        jitter = 1e-4 * (k % 3)  # a live sensor is never bit-identical
        inp = HapticInput(
            t0 + k * CYCLE_S, (0.0, 0.0, -0.002), (0.0, 0.0, jitter), contact=contact, **kw
        )
        forces.append(ctrl.step(inp).contact_force_n[2])
    return forces


def test_a_stale_proxy_fades_to_zero_over_fade_s_without_a_jump_and_comes_back():
    params, ctrl = make(ramp_s=0.0)
    cp = params.contact
    plane = ContactSample(0.0, 0.002, UP, (0.0, 0.0, -0.002), stiffness_n_per_m=1000.0)
    fresh = _hold(ctrl, plane, 0.0, cp.max_age_s)  # fresh all the while
    assert fresh[-1] == pytest.approx(2.0)  # 1000 N/m x 2 mm, under the 8 N hardness
    stale = _hold(ctrl, plane, cp.max_age_s, cp.fade_s + 0.05)  # no new proxy comes
    steps = [abs(b - a) for a, b in zip([fresh[-1], *stale], stale, strict=False)]
    # d F per cycle <= F * cycle / fade_s: a linear fade, no jump
    assert max(steps) <= 2.0 * CYCLE_S / cp.fade_s + 1e-9
    zero_at = next(i for i, f in enumerate(stale) if f == 0.0) * CYCLE_S
    assert zero_at <= cp.fade_s + CYCLE_S  # gone within the stated time
    assert all(f == 0.0 for f in stale[round(zero_at / CYCLE_S) :])
    # fresh proxies again: the force comes back the same way, no jump either
    t = cp.max_age_s + cp.fade_s + 0.05
    back = _hold(ctrl, replace(plane, stamp_s=t), t, 0.002)
    back += _hold(ctrl, replace(plane, stamp_s=t + 0.002), t + 0.002, cp.fade_s)
    assert back[0] <= 2.0 * CYCLE_S / cp.fade_s + 1e-9
    assert back[-1] == pytest.approx(2.0, rel=0.05)


def test_a_gone_tool_node_or_a_handle_beyond_the_radius_fades_the_proxy_too():
    _, ctrl = make(ramp_s=0.0)
    plane = ContactSample(0.0, 0.002, UP, (0.0, 0.0, -0.002), stiffness_n_per_m=1000.0)
    live = _hold(ctrl, plane, 0.0, 0.01)
    gone = _hold(ctrl, replace(plane, stamp_s=0.01), 0.01, 0.02, proxy_live=False)
    assert live[-1] == pytest.approx(2.0)
    assert 0.0 < gone[-1] < gone[0] < live[-1]  # fading although the proxy is fresh
    _, ctrl = make(ramp_s=0.0)
    far = replace(plane, tool_position_m=(0.05, 0.0, -0.002), radius_m=0.01)
    beyond = _hold(ctrl, far, 0.0, 0.02)
    assert 0.0 < beyond[-1] < beyond[0] <= 2.0


def test_force_ramps_in_at_start_and_is_clamped():
    _, ctrl = make(ramp_s=0.1, force_max_n=5.0)
    contact = ContactSample(0.0, 1.0, UP, (0.0, 0.0, 0.0))  # deep: spring force huge
    first = ctrl.step(HapticInput(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), contact=contact))
    assert first.contact_force_n[2] == 0.0
    half = ctrl.step(
        HapticInput(0.05, (0.0, 0.0, 0.0), (0.0, 0.0, 1e-3), contact=replace(contact, stamp_s=0.05))
    )
    assert half.contact_force_n[2] == pytest.approx(2.5)
    full = ctrl.step(
        HapticInput(0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 2e-3), contact=replace(contact, stamp_s=0.2))
    )
    assert full.contact_force_n[2] == pytest.approx(5.0)  # min(hardness 8, clamp 5)


def test_velocity_and_workspace_limits():
    params, ctrl = make(velocity_max_m_per_s=0.05)
    plant = Plant(params, z0_m=0.1)
    out = plant.run(ctrl, hand_fz_n=50.0, seconds=0.3)
    assert math.isclose(out.linear_m_per_s[2], 0.0) or out.linear_m_per_s[2] <= 0.05 + 1e-12
    at_edge = HapticInput(1.0, (0.0, 0.0, params.safety.workspace_max_m[2]), (0.0, 0.0, 10.0))
    assert ctrl.step(at_edge).linear_m_per_s[2] == 0.0  # no motion further out
    back = HapticInput(1.002, (0.0, 0.0, params.safety.workspace_max_m[2]), (0.0, 0.0, -10.0))
    assert ctrl.step(back).linear_m_per_s[2] < 0.0  # back inside is allowed


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("hand_force_n", (0.0, math.nan, 0.0), "non-finite input: hand_force_n"),
        ("position_m", (math.inf, 0.0, 0.0), "non-finite input: position_m"),
        ("hand_force_n", (0.0, 0.0, 1000.0), "force sensor out of range"),
    ],
)
def test_bad_inputs_quick_stop_in_the_same_cycle_and_latch(field, value, reason):
    _, ctrl = make()
    ctrl.step(HapticInput(0.0, (0.0, 0.0, 0.1), (0.0, 0.0, -5.0)))
    bad = replace(HapticInput(0.002, (0.0, 0.0, 0.1), (0.0, 0.0, -5.0)), **{field: value})
    out = ctrl.step(bad)
    assert out.quick_stop and out.reason.startswith(reason)
    assert out.linear_m_per_s == (0.0, 0.0, 0.0)
    later = ctrl.step(HapticInput(0.004, (0.0, 0.0, 0.1), (0.0, 0.0, -5.0)))
    assert later.quick_stop and later.reason.startswith(reason)
    ctrl.reset()
    assert not ctrl.step(HapticInput(0.006, (0.0, 0.0, 0.1), (0.0, 0.0, -5.0))).quick_stop


def test_stuck_sensor_and_overruns_are_faults():
    _, ctrl = make(stuck_cycles=10)
    outs = [
        ctrl.step(HapticInput(k * CYCLE_S, (0.0, 0.0, 0.1), (0.0, 0.0, -1.0))) for k in range(11)
    ]
    assert not outs[9].quick_stop and outs[10].quick_stop
    assert "stuck" in outs[10].reason
    _, ctrl = make(overrun_limit=3)
    outs = [
        ctrl.step(
            HapticInput(k * CYCLE_S, (0.0, 0.0, 0.1), (0.0, 0.0, -1.0 - k * 1e-3), overrun=True)
        )
        for k in range(3)
    ]
    assert [o.quick_stop for o in outs] == [False, False, True]
    assert "overrun" in outs[2].reason


def test_external_fault_stops_on_the_next_cycle_with_its_reason():
    _, ctrl = make()
    ctrl.step(HapticInput(0.0, (0.0, 0.0, 0.1), (0.0, 0.0, -5.0)))
    ctrl.fault("heartbeat lost: node 3 (axis_z) silent for 0.35 s")
    out = ctrl.step(HapticInput(0.002, (0.0, 0.0, 0.1), (0.0, 0.0, -5.0)))
    assert out.quick_stop and out.reason == "heartbeat lost: node 3 (axis_z) silent for 0.35 s"


def test_params_from_rig_file_section_are_validated():
    params = haptics_params_from_mapping(
        {"contact": {"hardness_n": 12.0}, "safety": {"workspace_min_m": [-0.1, -0.1, -0.2]}}
    )
    assert params.contact == msgspec.structs.replace(ContactParams(), hardness_n=12.0)
    assert params.safety.workspace_min_m == (-0.1, -0.1, -0.2)
    with pytest.raises(ConfigError, match=r"\$\.haptics\.contact\.hardnes: unknown key"):
        haptics_params_from_mapping({"contact": {"hardnes": 3}})
    with pytest.raises(
        ConfigError,
        match=r"\$\.haptics\.admittance\.mass_kg: expected a number > 0 and <= 1000000000, got 0",
    ):
        haptics_params_from_mapping({"admittance": {"mass_kg": 0}})
    with pytest.raises(
        ConfigError,
        match=r"\$\.haptics\.safety\.overrun_limit: expected an integer in \[1, 1000000000\], got 2\.5",
    ):
        haptics_params_from_mapping({"safety": {"overrun_limit": 2.5}})
    with pytest.raises(
        ConfigError,
        match=r"rig\.yaml: \$\.haptics\.contact\.max_age_s: expected a number > 0 and <= 1000000000, got Infinity",
    ):
        haptics_params_from_mapping({"contact": {"max_age_s": math.inf}}, source="rig.yaml")
    with pytest.raises(ConfigError, match="workspace_min_m must be below workspace_max_m"):
        haptics_params_from_mapping({"safety": {"workspace_max_m": [0.1, 0.1, -0.2]}})


def test_a_yielding_form_is_felt_at_its_hardness_even_when_a_deformation_clears_the_contact():
    # The tool actor's deformation pushes the form out of the tool: the next
    # contact reports (almost) no penetration, or none at all. The plastic yield
    # memory keeps the force at the hardness while the hand pushes on.
    params, ctrl = make(ramp_s=0.0)
    k, hardness = params.contact.stiffness_n_per_m, params.contact.hardness_n
    z = -2.0 * hardness / k  # deep enough to yield
    out = ctrl.step(
        HapticInput(
            0.0, (0.0, 0.0, z), (0.0, 0.0, -12.0), contact=ContactSample(0.0, -z, UP, (0.0, 0.0, z))
        )
    )
    assert out.contact_force_n[2] == pytest.approx(hardness)
    forces = []
    for i in range(1, 20):
        z -= 1e-4  # the hand pushes on
        t = i * CYCLE_S
        # every other cycle the deformation has cleared the contact
        after = None if i % 2 else ContactSample(t, 0.0, UP, (0.0, 0.0, z))
        forces.append(
            ctrl.step(
                HapticInput(t, (0.0, 0.0, z), (0.0, 0.0, -12.0 - 1e-3 * i), contact=after)
            ).contact_force_n[2]
        )
    assert forces == pytest.approx([hardness] * len(forces))
    # pulling back past the plastic surface ends the memory: no force in the air
    t = 20 * CYCLE_S  # the memory is still fresh: it is the retreat that ends it
    free = ctrl.step(HapticInput(t, (0.0, 0.0, z + 2 * hardness / k), (0.0, 0.0, 1.0)))
    assert free.contact_force_n == (0.0, 0.0, 0.0)


def test_position_tracking_makes_up_for_a_compliant_drive():
    # The drive's velocity loop gives way under the hand: v = v_cmd + F / (m K)
    # (the simulated rig: m K = 120 N s/m). Without tracking the handle runs
    # 33 % faster than F / D; with it, at F / D.
    def run(gain):
        params = HapticsParams(
            admittance=msgspec.structs.replace(HapticsParams().admittance, tracking_gain_per_s=gain)
        )
        ctrl = AdmittanceController(params, CYCLE_S)
        z, v, force = -0.1, 0.0, 2.0  # up from below: stays inside the workspace
        for k in range(500):
            out = ctrl.step(
                HapticInput(k * CYCLE_S, (0.0, 0.0, z), (0.0, 0.0, force + 1e-4 * (k % 3)))
            )
            v += (out.linear_m_per_s[2] + force / 120.0 - v) * 0.3  # first-order drive loop
            z += v * CYCLE_S
        return v, params.admittance.damping_n_s_per_m

    v_plain, damping = run(0.0)
    v_tracked, _ = run(30.0)
    assert v_plain == pytest.approx(2.0 / damping + 2.0 / 120.0, rel=0.02)
    assert v_tracked == pytest.approx(2.0 / damping, rel=0.02)
