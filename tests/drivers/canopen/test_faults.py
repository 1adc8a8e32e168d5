"""Faults: a drive fault, an EMCY, a silent node, dropped frames, a stuck sensor,
and a failing hook all quick-stop the device with the reason surfaced."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from visurf.drivers.canopen import CanopenMaster, DeviceSample, State, open_device
from visurf.drivers.canopen._sim import ForceScript, SimRig
from visurf.errors import (
    DeviceError,
    DriveFaultError,
    EmergencyError,
    HeartbeatLostError,
    NodeTimeoutError,
    SafetyStopError,
)
from visurf.messages import PositionCommand, VelocityCommand


def sim_of(master: CanopenMaster) -> SimRig:
    return master.backend.sim  # type: ignore[attr-defined, no-any-return]


async def _moving(master: CanopenMaster, stepping: Any) -> None:
    await stepping(master, master.enable())
    master.set_velocity_command(VelocityCommand(0.0, (0.1, 0.1, 0.0)))
    for _ in range(20):
        master.step()


def _until_stopped(master: CanopenMaster, limit: int = 200) -> DeviceSample:
    for _ in range(limit):
        sample = master.step(wait_s=0.05)
        moving = [s for i, s in enumerate(sample.drive_states) if i != 0]
        if all(
            s is not State.OPERATION_ENABLED and s is not State.QUICK_STOP_ACTIVE for s in moving
        ):
            return sample
    raise AssertionError("the drives did not stop")


async def test_a_drive_fault_quick_stops_the_rig_and_reset_recovers(
    stepped: CanopenMaster, stepping: Any
) -> None:
    await _moving(stepped, stepping)
    sim = sim_of(stepped)
    sim.drive_fault("axis_x", 0x2310)
    sample = _until_stopped(stepped)
    fault = stepped.fault
    assert isinstance(fault, DriveFaultError)
    assert "drive axis_x (id 1 on bus can0) is in FAULT" in str(fault)
    assert "EMCY 0x2310 (Current)" in str(fault)  # canopen's name for the 0x2xxx class
    assert fault.code == 0x2310  # the drive's own code, kept on the error
    assert sample.state == "fault" and sample.status().reason == str(fault)
    assert sample.drive_states[0] is State.FAULT
    assert sim.joint_velocities() == (0.0,) * 6  # everything stopped
    with pytest.raises(SafetyStopError, match="call reset_faults"):
        await stepping(stepped, stepped.enable())
    await stepping(stepped, stepped.reset_faults())
    assert stepped.fault is None and stepped.status().state == "operational"
    await stepping(stepped, stepped.enable())
    assert stepped.step().drive_states == (State.OPERATION_ENABLED,) * 6


async def test_an_emcy_is_decoded_and_stops_the_rig(stepped: CanopenMaster, stepping: Any) -> None:
    await _moving(stepped, stepping)
    sim_of(stepped).emcy("ft_sensor", 0x5000, 0x81, b"\x01\x02")
    sample = _until_stopped(stepped)
    fault = stepped.fault
    assert isinstance(fault, EmergencyError)
    assert str(fault) == (
        "node ft_sensor sent EMCY 0x5000 (Device Hardware), error register 0x81, data 0102000000"
    )
    assert (fault.code, fault.register, fault.node) == (0x5000, 0x81, "ft_sensor")
    assert sample.state == "fault"


async def test_a_warning_class_emcy_is_reported_and_does_not_stop_the_rig(
    stepped: CanopenMaster, stepping: Any
) -> None:
    # configs/rig.yaml: emcy_reaction {default: quick_stop, 0x4000-0x4FFF: warn}
    await _moving(stepped, stepping)
    sim = sim_of(stepped)
    sim.emcy("axis_y", 0x4210, data=b"\x2a")
    sim.emcy("axis_y", 0x4210, data=b"\x2b")
    for _ in range(20):
        sample = stepped.step()
    assert stepped.fault is None and sample.state == "enabled"
    assert sample.drive_states == (State.OPERATION_ENABLED,) * 6
    assert sim.joint_velocities()[0] == pytest.approx(0.1, abs=1e-3)  # still moving as commanded
    (line,) = [w for w in stepped.status().warnings if "0x4210" in w]
    assert line.startswith("node axis_y sent EMCY 0x4210 (Temperature), error register 0x09")
    assert "a warning by its emcy_reaction; 2 times" in line
    # the device's error register shows the class too (CiA 301 bit 0 generic, bit 3 temperature)
    assert await stepping(stepped, stepped.sdo_read("axis_y", 0x1001)) == 0x09


async def test_a_silent_node_is_a_lost_heartbeat(rig: Any) -> None:
    # a PDO-miss limit longer than the heartbeat consumer time: the heartbeat trips first
    rig = rig.replace(pdo_miss_limit=100_000)
    async with open_device(rig, notifier_cycle_s=0.02) as master:
        await master.enable()
        master.set_velocity_command(VelocityCommand(0.0, (0.05, 0.0, 0.0)))
        sim_of(master).silence("axis_rz")
        stream = master.subscribe()
        async with asyncio.timeout(5.0):
            async for sample in stream:
                if sample.state == "fault":
                    break
        assert isinstance(master.fault, HeartbeatLostError)
        assert "node axis_rz (id 6 on bus can0) sent no heartbeat for" in sample.reason
        assert "consumer time 1000 ms" in sample.reason
        assert sample.status().state == "fault"
        with pytest.raises(HeartbeatLostError, match="still silent"):
            await master.reset_faults(timeout_s=0.5)


async def test_a_silent_node_also_stops_its_pdos(clocked: CanopenMaster) -> None:
    await clocked.enable()
    sim_of(clocked).silence("ft_sensor")
    stream = clocked.subscribe()
    async with asyncio.timeout(5.0):
        async for sample in stream:
            if sample.state == "fault":
                break
    assert isinstance(clocked.fault, NodeTimeoutError | HeartbeatLostError)
    assert "ft_sensor (id 7 on bus can0)" in sample.reason
    assert not sample.complete


async def test_dropped_frames_make_incomplete_cycles_then_a_timeout(
    rig: Any, stepping: Any
) -> None:
    async with open_device(
        rig.replace(pdo_miss_limit=5), clock=False, notifier_cycle_s=0.02
    ) as master:
        await _moving(master, stepping)
        sim = sim_of(master)
        sim.drop_frames("axis_y", 2)
        samples = [master.step(wait_s=0.05) for _ in range(4)]
        assert [s.complete for s in samples] == [False, False, True, True]
        assert master.fault is None  # two lost frames are tolerated
        sim.drop_frames("axis_y", 10)
        for _ in range(6):
            sample = master.step(wait_s=0.05)
        assert isinstance(master.fault, NodeTimeoutError)
        assert "axis_y (id 2 on bus can0) sent no TPDO for 5 cycles" in sample.reason


async def test_a_stuck_sensor_keeps_reporting_its_last_wrench(
    stepped: CanopenMaster,
) -> None:
    sim = sim_of(stepped)
    sim.hand = ForceScript(((0.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)),))
    for _ in range(5):
        before = stepped.step()
    sim.stick_sensor()
    sim.hand = ForceScript(((0.0, (9.0, 0.0, 0.0), (0.0, 0.0, 0.0)),))
    for _ in range(5):
        stuck = stepped.step()
    assert stuck.force_n == before.force_n  # noise and all: frozen
    sim.stick_sensor(False)
    assert stepped.step().force_n[0] == pytest.approx(9.0, abs=0.1)


async def test_a_raising_hook_faults_the_device(stepped: CanopenMaster, stepping: Any) -> None:
    await _moving(stepped, stepping)

    def broken(sample: DeviceSample) -> None:
        raise ZeroDivisionError("gain / 0")

    stepped.set_on_cycle(broken)
    sample = _until_stopped(stepped)
    assert isinstance(stepped.fault, DeviceError)
    assert "on_cycle hook raised ZeroDivisionError: gain / 0" in sample.reason


async def test_a_hook_returning_the_wrong_command_faults_the_device(
    stepped: CanopenMaster, stepping: Any
) -> None:
    await _moving(stepped, stepping)
    stepped.set_on_cycle(lambda sample: PositionCommand(sample.stamp_s, (0.0, 0.0, 0.0)))
    sample = _until_stopped(stepped)
    assert "hook returned a PositionCommand; in CSV mode it must return a VelocityCommand" in (
        sample.reason
    )


async def test_an_outside_safety_stop_is_latched_like_a_fault(
    stepped: CanopenMaster, stepping: Any
) -> None:
    await _moving(stepped, stepping)
    stepped.trip(SafetyStopError("force above 40 N"))
    sample = _until_stopped(stepped)
    assert isinstance(stepped.fault, SafetyStopError)
    assert sample.state == "fault" and sample.reason == "force above 40 N"
    await stepping(stepped, stepped.reset_faults())
    assert stepped.fault is None
