"""A hung or killed master: the drives notice it (their heartbeat consumer of the
master, 0x1016) and react as the rig file says (0x6007, 0x1029), within the
consumer time; the master produces its heartbeat from its cycle, so a frozen
cycle is a silent master."""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

import can
from canopen_rigs import drain, sim_of

from visurf.drivers.canopen import DeviceSample, RigConfig, State, open_device
from visurf.errors import DeviceError
from visurf.messages import VelocityCommand

MASTER_HEARTBEAT = 0x700 + 127


class FakeClock:
    """The devices' heartbeat-consumer clock, moved by the test."""

    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def _strict(rig: RigConfig) -> RigConfig:
    """The rig file's own dead-master settings (the fixtures lengthen them), a quick
    master heartbeat so stepping sends one every few cycles."""
    return rig.with_dead_master_ms(350).replace(master_heartbeat_ms=10)


async def test_boot_tells_every_drive_to_watch_the_master(rig: RigConfig, stepping: Any) -> None:
    async with open_device(_strict(rig), clock=False, notifier_cycle_s=0.02) as master:
        for drive in sim_of(master).drives:
            assert drive.consumers == {127: 0.35}  # 0x1016:01 = master id 127, 350 ms
        for obj, value in (((0x1016, 1), 0x007F_015E), ((0x6007, 0), 3), ((0x1029, 1), 0)):
            assert await stepping(master, master.sdo_read("axis_rz", *obj)) == value
        assert await stepping(master, master.sdo_read("axis_rz", 0x605A)) == 2


async def test_the_master_heartbeat_comes_from_its_cycle(rig: RigConfig) -> None:
    rig = _strict(rig)
    sniffer = can.Bus(interface="virtual", channel=rig.buses[0].channel)
    try:
        async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
            # the boot took longer than the 10 ms period, but ran no cycle: no heartbeat
            booted = drain(sniffer)
            assert any(m.arbitration_id == 0x000 for m in booted)  # its NMT commands
            assert not [m for m in booted if m.arbitration_id == MASTER_HEARTBEAT]
            deadline = time.monotonic() + 5.0
            beats: list[can.Message] = []
            while not beats and time.monotonic() < deadline:
                master.step()
                beats = [m for m in drain(sniffer) if m.arbitration_id == MASTER_HEARTBEAT]
            assert beats and bytes(beats[0].data) == b"\x05"  # OPERATIONAL
    finally:
        sniffer.shutdown()


async def test_a_frozen_master_puts_every_drive_into_its_reaction_within_the_consumer_time(
    rig: RigConfig, stepping: Any
) -> None:
    clock = FakeClock()
    rig = _strict(rig)
    async with open_device(
        rig, clock=False, notifier_cycle_s=0.02, heartbeat_clock=clock
    ) as master:
        sim = sim_of(master)
        await stepping(master, master.enable())
        master.set_velocity_command(VelocityCommand(0.0, (0.05, 0.0, 0.0)))
        for _ in range(30):
            master.step()
        assert all(127 in d.heard for d in sim.drives)  # each has heard the master
        heard_s = max(d.heard[127] for d in sim.drives)
        # the master freezes: no cycle, so no SYNC and no heartbeat any more
        clock.now_s = heard_s + 0.349
        sim.check_heartbeats()
        assert all(d.state is State.OPERATION_ENABLED for d in sim.drives)
        clock.now_s = heard_s + 0.351
        sim.check_heartbeats()
        # 0x6007 = 3: quick stop; 0x1029:01 = 0: PRE-OPERATIONAL (its PDOs stop);
        # EMCY 0x8130 (heartbeat error), error register bit 4 (communication)
        for drive in sim.drives:
            assert drive.state is State.QUICK_STOP_ACTIVE, drive.name
            assert drive.local.nmt.state == "PRE-OPERATIONAL"
            assert drive.communication_errors == 1
            assert drive.values[(0x1001, 0)] == 0x11
        # the drives stop by their quick stop option code (2: ramp, then SWITCH ON DISABLED)
        for _ in range(60):
            sample = master.step(wait_s=0.02)
        assert all(d.state is State.SWITCH_ON_DISABLED for d in sim.drives)
        assert sim.joint_velocities() == (0.0,) * 6
        # and the master, cycling again, reports what happened
        assert isinstance(master.fault, DeviceError)
        assert sample.state == "fault"
        assert any("0x8130" in str(r) for r in master.engine.watch.last_emcy.values())


async def test_a_master_whose_cycle_hangs_is_dead_to_its_drives_and_the_rig_comes_back(
    rig: RigConfig,
) -> None:
    rig = _strict(rig).replace(master_heartbeat_ms=50)
    frozen = threading.Event()
    release = threading.Event()

    def hook(sample: DeviceSample) -> None:
        if frozen.is_set():
            release.wait(20.0)  # the cycle thread hangs here (and the backup's too)

    async with open_device(rig, on_cycle=hook, notifier_cycle_s=0.02) as master:
        sim = sim_of(master)
        await master.enable()
        master.set_velocity_command(VelocityCommand(0.0, (0.0, 0.05, 0.0)))
        await _until(lambda: abs(sim.joint_velocities()[1] - 0.05) < 1e-3)
        frozen.set()
        try:
            # the devices' own timers see the master's heartbeat stop
            await _until(lambda: all(d.state is not State.OPERATION_ENABLED for d in sim.drives))
            assert all(d.communication_errors == 1 for d in sim.drives)
        finally:
            release.set()
        frozen.clear()
        await _until(lambda: master.fault is not None)
        # the master starts the drives that went PRE-OPERATIONAL again and resets the fault
        await master.reset_faults(timeout_s=2.0)
        assert all(d.operational for d in sim.drives)
        await master.enable()
        master.set_velocity_command(VelocityCommand(0.0, (0.0, -0.05, 0.0)))
        await _until(lambda: abs(sim.joint_velocities()[1] + 0.05) < 1e-3)


async def _until(predicate: Any, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "condition not reached in time"
        await asyncio.sleep(0.005)
