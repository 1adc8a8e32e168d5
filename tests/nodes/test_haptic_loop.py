"""The closed haptic loop through the real path (see conftest): free air, a wall, a yielding form.

Sim rig CANopen frames -> master -> device node topics -> tool actor contact ->
control law in the cycle -> RPDOs -> simulated axes. The simulated drives'
velocity loops give way under the hand (the sim's handle mass times loop gain
is 120 N s/m, against a virtual damping of 40 N s/m); the law's position
tracking makes up for it, which is what the free-air and wall tests check.
"""

from __future__ import annotations

import statistics

import numpy as np
import pytest
from haptics_rig import HARDNESS_N, STIFFNESS_N_PER_M, SURFACE_Z_M, closed_loop

from visurf.drivers.canopen import ForceScript, TrajectoryHand

Z0 = (0.0, 0.0, 0.0)


async def test_handle_moves_freely_in_the_air_at_force_over_damping() -> None:
    push = (1.5, -1.0, 1.2)  # N: up and sideways, away from the plate
    hand = ForceScript(
        (
            (0.0, Z0, Z0),
            (0.5, Z0, Z0),
            (0.55, push, Z0),
            (1.3, push, Z0),
            (1.35, Z0, Z0),
        )
    )
    async with closed_loop(hand) as rig:
        damping = rig.node.params.admittance.damping_n_s_per_m
        await rig.until(1.9)
        steady = rig.rows(0.8, 1.3)
        assert len(steady) > 50
        for axis in range(3):
            v = statistics.fmean(r.sample.linear_m_per_s[axis] for r in steady)
            f = statistics.fmean(r.sample.force_n[axis] for r in steady)
            # v = F / D within 5 % (the measured force includes the sensor's noise)
            assert abs(v - f / damping) <= 0.05 * abs(f / damping), (axis, v, f / damping)
        resting = rig.rows(1.6, 1.9)
        assert max(abs(r.sample.linear_m_per_s[2]) for r in resting) < 1e-3  # let go: it stops
        assert all(r.out is not None and r.out.contact_force_n == Z0 for r in rig.trace)
        assert rig.form.version == 0


async def test_the_handle_stops_at_the_surface_below_the_hardness_and_deforms_it_above() -> None:
    # A hand dragging the handle through a 200 N/m grip: down through the air,
    # resting with ~1.8 N (below the 3 N hardness), then pushing on slowly.
    grip_n_per_m = 200.0
    push_speed_m_per_s = 0.0075
    hand = TrajectoryHand(
        (
            (0.0, Z0),
            (0.4, Z0),
            (1.2, (0.0, 0.0, -0.02)),
            (2.2, (0.0, 0.0, -0.02)),
            (4.2, (0.0, 0.0, -0.02 - 2.0 * push_speed_m_per_s)),
        ),
        stiffness_n_per_m=grip_n_per_m,
        damping_n_s_per_m=0.0,
        max_force_n=6.0,
    )
    async with closed_loop(hand) as rig:
        damping = rig.node.params.admittance.damping_n_s_per_m
        # (1) below the hardness the handle stops at the surface
        await rig.until(2.2)
        resting = rig.rows(1.9, 2.2)
        z = [r.sample.position_m[2] for r in resting]
        push = statistics.fmean(-r.sample.force_n[2] for r in resting)
        assert 1.5 < push < HARDNESS_N  # the hand pushes, below the hardness
        assert max(abs(r.sample.linear_m_per_s[2]) for r in resting) < 2e-3
        # it rests where the surface's spring balances the push: depth = F / k (+-0.2 mm)
        assert abs(statistics.fmean(z) - (SURFACE_Z_M - push / STIFFNESS_N_PER_M)) < 2e-4
        rendered = statistics.fmean(r.out.contact_force_n[2] for r in resting if r.out)
        assert abs(rendered - push) < 0.1  # the surface pushes back with the hand's force
        assert rig.form.version == 0  # and the form did not yield

        # (2) above the hardness the form deforms as pushed, the hand feels the hardness
        await rig.until(4.2)
        yielding = rig.rows(3.4, 4.2)
        v = statistics.fmean(-r.sample.linear_m_per_s[2] for r in yielding)
        assert v > 0.5 * push_speed_m_per_s  # the handle goes on into the plate
        measured = [-r.sample.force_n[2] for r in yielding]
        expected = HARDNESS_N + damping * v  # the hardness plus the damping felt while moving
        # Tolerance: the mean hand force within 0.15 N (5 % of the hardness) of it,
        # every cycle within 0.4 N (sensor noise, the hand's grip dynamics).
        assert abs(statistics.fmean(measured) - expected) < 0.15, (
            statistics.fmean(measured),
            expected,
        )
        assert all(abs(m - expected) < 0.4 for m in measured)
        rendered_all = [np.linalg.norm(r.out.contact_force_n) for r in yielding if r.out]
        assert np.mean(np.abs(np.array(rendered_all) - HARDNESS_N) < 0.02 * HARDNESS_N) > 0.95
        handle_z = rig.trace[-1].sample.position_m[2]
        assert handle_z < SURFACE_Z_M - 0.004  # pushed in by more than 4 mm
        assert rig.form.version > 0
        # the plate under the blade followed the handle: its centre is within
        # the blade's yield depth (H / k = 1.5 mm) + 1 mm of the handle
        center = float(rig.form.form.evaluate(np.array(0.5), np.array(0.5))[2])
        assert center < SURFACE_Z_M - 0.003
        assert abs(center - handle_z) < HARDNESS_N / STIFFNESS_N_PER_M + 1e-3


async def test_hardness_is_controllable_while_the_hand_rests_on_the_form() -> None:
    # Resting with ~1.8 N on a 3 N plate; the designer softens it to 1 N: now the
    # same push is above the hardness, the plate yields and the hand feels 1 N.
    hand = TrajectoryHand(
        ((0.0, Z0), (0.4, Z0), (1.2, (0.0, 0.0, -0.02))),
        stiffness_n_per_m=200.0,
        damping_n_s_per_m=0.0,
        max_force_n=6.0,
    )
    async with closed_loop(hand) as rig:
        await rig.until(2.0)
        assert rig.form.version == 0
        z_rest = rig.trace[-1].sample.position_m[2]
        rig.system.params.set("/forms/plate/hardness_n", 1.0)
        await rig.until(3.0)
        yielding = [r for r in rig.rows(2.4, 3.0) if r.out is not None]
        rendered = [float(np.linalg.norm(r.out.contact_force_n)) for r in yielding]  # type: ignore[union-attr]
        assert np.mean(np.abs(np.array(rendered) - 1.0) < 0.02) > 0.9
        assert rig.form.version > 0
        assert rig.trace[-1].sample.position_m[2] < z_rest - 0.002  # the hand pushed on in


def test_the_thread_switch_interval_follows_the_backend_unless_given() -> None:
    from haptics_rig import CONFIGS

    from visurf.drivers.canopen import load_rig
    from visurf.nodes import DeviceNode
    from visurf.nodes._device import HARDWARE_SWITCH_INTERVAL_S, SIM_SWITCH_INTERVAL_S

    rig = load_rig(CONFIGS / "rig.yaml").replace(cycle_hz=500.0)
    # sim: shorter than the cycle, so a busy event loop lets the clock in on time
    assert DeviceNode("device", rig).switch_interval_s == SIM_SWITCH_INTERVAL_S < rig.cycle_s
    hardware = rig.replace(backend="canopen")
    assert DeviceNode("device", hardware).switch_interval_s == HARDWARE_SWITCH_INTERVAL_S
    assert DeviceNode("device", hardware, switch_interval_s=0.001).switch_interval_s == 0.001
    assert DeviceNode("device", rig, switch_interval_s=None).switch_interval_s is None


async def test_the_node_freezes_the_gc_and_sets_the_switch_interval_only_while_it_runs() -> None:
    import gc
    import sys

    original = sys.getswitchinterval()
    gc.unfreeze()
    async with closed_loop(ForceScript(((0.0, Z0, Z0),))) as rig:
        await rig.until(0.2)
        # what existed when the drives came up is out of the collector's way
        assert gc.get_freeze_count() > 10_000
        assert sys.getswitchinterval() == pytest.approx(rig.node.switch_interval_s)
    assert gc.get_freeze_count() == 0
    assert sys.getswitchinterval() == original
