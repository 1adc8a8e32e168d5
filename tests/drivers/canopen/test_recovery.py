"""A node that resets, or is lost and comes back, is re-configured by the master;
``reset_faults()`` then brings the rig back without a restart."""

from __future__ import annotations

from typing import Any

import can
import pytest
from canopen_rigs import parse, rig_data, sim_of, with_io_node

from visurf.drivers.canopen import CanopenMaster, RigConfig, State, open_device
from visurf.drivers.canopen._sim import SimRig
from visurf.errors import HeartbeatLostError, NodeResetError
from visurf.messages import VelocityCommand


async def _moving(master: CanopenMaster, stepping: Any, velocity: float) -> None:
    await stepping(master, master.enable())
    master.set_velocity_command(VelocityCommand(0.0, (0.0, velocity, 0.0)))
    for _ in range(60):
        master.step()
    assert sim_of(master).joint_velocities()[1] == pytest.approx(velocity, abs=1e-4)


def _until_fault(master: CanopenMaster, limit: int = 300) -> None:
    for _ in range(limit):
        master.step(wait_s=0.05)
        if master.fault is not None:
            return
    raise AssertionError("no fault")


async def test_a_node_that_resets_is_named_and_recovered_by_reset_faults(
    stepped: CanopenMaster, stepping: Any
) -> None:
    await _moving(stepped, stepping, 0.05)
    sim = sim_of(stepped)
    sim.reset_node("axis_y")  # a brown-out: boot-up, EDS defaults, PRE-OPERATIONAL
    device = sim.nodes["axis_y"]
    assert device.local.nmt.state == "PRE-OPERATIONAL" and device.tpdos == []
    _until_fault(stepped)
    fault = stepped.fault
    assert isinstance(fault, NodeResetError)
    text = str(fault)
    assert text.startswith(
        "node axis_y (id 2 on bus can0) reset: its boot-up (0x702 [00]) was on the bus at cycle "
    )
    assert "the master re-configures it, then reset_faults() brings the rig back" in text
    assert "cabling" not in text
    await stepping(stepped, stepped.reset_faults())
    assert stepped.fault is None
    # everything the boot configured is back: heartbeat, PDOs, mode, the sdo list
    assert device.operational and [p.cob_id for p in device.tpdos] == [0x182]
    assert device.mode == 9 and device.values[(0x6061, 0)] == 9
    assert await stepping(stepped, stepped.sdo_read("axis_y", 0x1017)) == 100
    assert await stepping(stepped, stepped.sdo_read("axis_y", 0x6085)) == 10_000_000
    assert device.consumers == {127: 3.0}  # dead_master again (3 s in these tests)
    await _moving(stepped, stepping, -0.05)


async def test_a_heartbeat_with_no_nmt_state_does_not_break_the_recovery(
    stepped: CanopenMaster, stepping: Any
) -> None:
    # 0x77 is no NMT state: canopen keeps it, and its own NMT command logging
    # then raised KeyError in the recovery (found by tests/nodes/test_bus_fuzz.py)
    await _moving(stepped, stepping, 0.05)
    sim_of(stepped).emcy("axis_x", 0x2310)  # the rig stops: a node may be re-configured now
    _until_fault(stepped)
    with can.Bus(interface="virtual", channel=stepped.rig.buses[0].channel) as injector:
        injector.send(can.Message(arbitration_id=0x702, data=b"\x77", is_extended_id=False))
    for _ in range(20):
        stepped.step(wait_s=0.05)
    await stepping(stepped, stepped.reset_faults())
    assert stepped.fault is None and sim_of(stepped).nodes["axis_y"].operational
    await _moving(stepped, stepping, -0.05)


async def test_a_node_lost_and_back_is_re_configured(rig: RigConfig, stepping: Any) -> None:
    rig = rig.replace(heartbeat_consumer_ms=300, pdo_miss_limit=100_000)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        await _moving(master, stepping, 0.05)
        sim = sim_of(master)
        sim.silence("axis_rx")
        _until_fault(master, limit=2000)
        assert isinstance(master.fault, HeartbeatLostError)
        assert "node axis_rx (id 4 on bus can0) sent no heartbeat for" in str(master.fault)
        with pytest.raises(HeartbeatLostError, match="still silent"):
            await stepping(master, master.reset_faults(timeout_s=0.5))
        sim.reconnect("axis_rx")  # the cable is back: heard again, as it was
        await stepping(master, master.reset_faults())
        assert master.fault is None and sim.nodes["axis_rx"].operational
        await _moving(master, stepping, 0.02)
        assert master.step().drive_states == (State.OPERATION_ENABLED,) * 6


async def test_an_optional_aux_node_may_be_absent_at_boot_and_join_later(
    rig_on_bus: Any, stepping: Any
) -> None:
    rig = rig_on_bus(parse(with_io_node(rig_data(), boot_timeout_s=0.2)))
    with SimRig(rig.replace(nodes=rig.nodes[:-1]), notifier_cycle_s=0.02):  # no io node yet
        master = CanopenMaster(rig, notifier_cycle_s=0.02)
        await master.start(clock=False)
        try:
            absent = "optional node io (id 8 on bus can0) did not boot within 0.2 s"
            assert [w for w in master.boot_warnings if w.startswith(absent)]
            assert [w for w in master.status().warnings if w.startswith(absent)]
            await stepping(master, master.enable())  # the rig runs without it
            # powered on later: its boot-up makes the master configure and start it
            with SimRig(rig.replace(nodes=rig.nodes[-1:]), notifier_cycle_s=0.02) as late:
                io = late.nodes["io"]
                for _ in range(1000):
                    master.step()
                    if io.operational:
                        break
                assert io.operational
                assert await stepping(master, master.sdo_read("io", 0x1017)) == 100
                assert master.fault is None  # an optional node's reset is a warning
                assert master.step().drive_states == (State.OPERATION_ENABLED,) * 6
        finally:
            await master.stop()
