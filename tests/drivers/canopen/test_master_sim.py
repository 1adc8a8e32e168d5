"""The master against the simulated rig on the bus: boot, PDO configuration,
CiA 402 enable, velocity and position following, the hand's wrench, samples."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from visurf.drivers.canopen import (
    CanopenMaster,
    DeviceSample,
    State,
    backend_class,
    load_rig,
    open_device,
    parse_rig,
)
from visurf.drivers.canopen._sim import ForceScript, SimRig, TrajectoryHand
from visurf.errors import ConfigError, DeviceError, NodeTimeoutError
from visurf.messages import DeviceStatus, Pose, PositionCommand, VelocityCommand, Wrench

CONFIGS = Path(__file__).resolve().parents[3] / "configs"
#: The cycle clock's threads: the primary, and its backup when the primary is late.
CLOCK_THREADS = {"visurf-cycle", "visurf-cycle-backup"}


def sim_of(master: CanopenMaster) -> SimRig:
    return master.backend.sim  # type: ignore[attr-defined, no-any-return]


async def test_boot_brings_every_node_to_operational_with_the_masters_mapping(
    stepped: CanopenMaster,
) -> None:
    sim = sim_of(stepped)
    assert all(node.operational for node in sim.nodes.values())
    # the PDO mapping in the devices is what the master wrote over SDO
    drive = sim.nodes["axis_x"]
    assert [p.cob_id for p in drive.tpdos] == [0x181] and [p.cob_id for p in drive.rpdos] == [0x201]
    assert drive.tpdos[0].objects == [(0x6041, 0), (0x6064, 0)]
    assert drive.values[(0x6060, 0)] == 9  # CSV
    assert await stepped.sdo_read("axis_x", 0x1017) == stepped.rig.heartbeat_producer_ms
    sample = stepped.step()
    assert sample.complete and sample.state == "operational"
    assert sample.drive_states == (State.SWITCH_ON_DISABLED,) * 6


async def test_a_remapped_tpdo_is_honoured_by_the_device(rig_on_bus: Any, stepping: Any) -> None:
    data = yaml.safe_load((CONFIGS / "rig.yaml").read_text())
    data["nodes"]["axis_y"]["tpdo"] = [
        ["statusword", "position_actual_value"],
        ["velocity_actual_value"],
    ]
    data["rig"]["cycle_hz"] = 400  # the extra TPDO does not fit at 500 Hz
    rig = rig_on_bus(parse_rig(data, source="remap.yaml", base_dir=str(CONFIGS)))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        device = sim_of(master).nodes["axis_y"]
        assert [p.objects for p in device.tpdos] == [[(0x6041, 0), (0x6064, 0)], [(0x606C, 0)]]
        await stepping(master, master.enable())
        master.set_velocity_command(VelocityCommand(0.0, (0.0, 0.02, 0.0)))
        for _ in range(100):
            sample = master.step()
        # measured velocity straight from 0x606C, equal to the true one
        assert sample.joint_velocity[1] == pytest.approx(0.02, abs=1e-5)


async def test_pdos_are_ignored_outside_operational(stepped: CanopenMaster) -> None:
    sim = sim_of(stepped)
    stepped.step()
    net = stepped._networks["can0"]
    net.nmt.send_command(0x80)  # every node back to PRE-OPERATIONAL
    count = sim.sync_count()
    net.send_message(0x201, bytes([0x06, 0, 0x10, 0x27, 0, 0]))
    sample = stepped.step(wait_s=0.05)
    assert not sample.complete  # no TPDO outside OPERATIONAL
    assert sim.nodes["axis_x"].values[(0x60FF, 0)] == 0  # and the RPDO was not taken
    assert sim.sync_count() == count + 1


async def test_enable_quick_stop_and_enable_again(clocked: CanopenMaster) -> None:
    await clocked.enable()
    assert clocked.status().state == "enabled"
    assert clocked.latest is not None
    assert clocked.latest.drive_states == (State.OPERATION_ENABLED,) * 6
    clocked.set_velocity_command(VelocityCommand(0.0, (0.2, 0.0, 0.0)))
    await asyncio.sleep(0.1)
    clocked.quick_stop("operator pressed stop")
    stream = clocked.subscribe()
    async with asyncio.timeout(5.0):
        async for sample in stream:
            if all(s is State.SWITCH_ON_DISABLED for s in sample.drive_states):
                break
    assert sample.state == "quick_stop" and sample.reason == "operator pressed stop"
    status = sample.status()
    assert isinstance(status, DeviceStatus)
    assert (status.state, status.reason) == ("quick_stop", "operator pressed stop")
    assert status.cycle_hz == pytest.approx(500.0, rel=0.5)  # measured, not configured
    assert sim_of(clocked).joint_velocities() == (0.0,) * 6
    await clocked.enable()
    assert clocked.status().state == "enabled"
    await clocked.disable()
    assert clocked.engine.states() == [State.SWITCH_ON_DISABLED] * 6


async def test_the_rig_follows_velocity_commands(stepped: CanopenMaster, stepping: Any) -> None:
    await stepping(stepped, stepped.enable())
    sim = sim_of(stepped)
    start = sim.joint_positions()
    command = VelocityCommand(0.0, (0.05, -0.02, 0.01), (0.0, 0.0, 0.5))
    stepped.set_velocity_command(command)
    for _ in range(250):  # 0.5 s
        sample = stepped.step()
    assert sample.linear_m_per_s == pytest.approx((0.05, -0.02, 0.01), abs=1e-4)
    assert sample.angular_rad_per_s == pytest.approx((0.0, 0.0, 0.5), abs=1e-3)
    moved = [b - a for a, b in zip(start, sim.joint_positions(), strict=True)]
    # 0.5 s at speed minus the velocity loop's lag (1/K = 6.7 ms)
    assert moved[0] == pytest.approx(0.05 * (0.5 - 1 / 150), rel=0.02)
    assert moved[5] == pytest.approx(0.5 * (0.5 - 1 / 150), rel=0.02)
    # the pose the master reports is the simulator's true pose, to the count
    assert sample.position_m == pytest.approx(sim.joint_positions()[:3], abs=1e-7)
    twist = sample.twist()
    assert twist.linear_m_per_s == sample.linear_m_per_s and twist.stamp_s == sample.stamp_s
    pose = sample.pose()
    assert isinstance(pose, Pose) and pose.stamp_s == sample.stamp_s
    assert math.isclose(
        2 * math.atan2(pose.orientation_xyzw[2], pose.orientation_xyzw[3]),
        sim.joint_positions()[5],
        abs_tol=1e-5,
    )
    stepped.set_velocity_command(VelocityCommand(0.0))
    for _ in range(50):
        sample = stepped.step()
    assert sample.linear_m_per_s == pytest.approx((0, 0, 0), abs=1e-6)


async def test_velocity_limits_and_position_limits_hold(
    stepped: CanopenMaster, stepping: Any
) -> None:
    await stepping(stepped, stepped.enable())
    stepped.set_velocity_command(VelocityCommand(0.0, (5.0, 0.0, 0.0)))  # 10x velocity_max
    for _ in range(300):
        sample = stepped.step()
        assert abs(sample.joint_velocity[0]) <= 0.5 + 1e-6
    assert sample.position_m[0] == pytest.approx(0.15)  # stopped at position_max
    assert sample.drive_states[0] is State.OPERATION_ENABLED


async def test_motion_needs_the_enabled_state(stepped: CanopenMaster) -> None:
    stepped.set_velocity_command(VelocityCommand(0.0, (0.1, 0.0, 0.0)))
    for _ in range(50):
        stepped.step()
    assert sim_of(stepped).joint_positions() == (0.0,) * 6
    with pytest.raises(DeviceError, match="CSV mode"):
        stepped.set_position_command(PositionCommand(0.0, (0.0, 0.0, 0.0)))
    with pytest.raises(TypeError, match="expected a VelocityCommand"):
        stepped.set_velocity_command("fast")  # type: ignore[arg-type]


async def test_the_scripted_hands_wrench_is_reported_in_the_world_frame(
    stepped: CanopenMaster, stepping: Any
) -> None:
    await stepping(stepped, stepped.enable())
    sim = sim_of(stepped)
    stepped.set_velocity_command(VelocityCommand(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    for _ in range(400):  # turn the handle 0.8 rad about z: the sensor frame rotates
        stepped.step()
    stepped.set_velocity_command(VelocityCommand(0.0))
    sim.hand = ForceScript(((0.0, (4.0, -2.0, 3.0), (0.1, 0.0, -0.05)),))
    samples = [stepped.step() for _ in range(200)]
    force = [sum(s.force_n[i] for s in samples[-100:]) / 100 for i in range(3)]
    torque = [sum(s.torque_nm[i] for s in samples[-100:]) / 100 for i in range(3)]
    assert force == pytest.approx([4.0, -2.0, 3.0], abs=0.02)
    assert torque == pytest.approx([0.1, 0.0, -0.05], abs=0.002)
    wrench = samples[-1].wrench()
    assert isinstance(wrench, Wrench) and wrench.force_n == samples[-1].force_n
    # the force pushes the handle through the velocity loop's finite stiffness
    assert samples[-1].joint_velocity[0] == pytest.approx(4.0 / (0.8 * 150), rel=0.1)


async def test_the_on_cycle_hook_closes_a_loop_inside_the_cycle(
    stepped: CanopenMaster, stepping: Any
) -> None:
    sim = sim_of(stepped)
    sim.hand = TrajectoryHand(((0.0, (0.0, 0.0, 0.0)), (1.0, (0.05, 0.0, 0.0))), max_force_n=10.0)
    seen: list[DeviceSample] = []

    def admittance(sample: DeviceSample) -> VelocityCommand:
        seen.append(sample)
        gain = 0.05  # m/s per N
        return VelocityCommand(sample.stamp_s, tuple(gain * f for f in sample.force_n))  # type: ignore[arg-type]

    await stepping(stepped, stepped.enable())
    stepped.set_on_cycle(admittance)
    for _ in range(600):
        sample = stepped.step()
    assert len(seen) == 600 and seen[-1].cycle == sample.cycle
    # the handle followed the hand to 5 cm: admittance control in the loop
    assert sample.position_m[0] == pytest.approx(0.05, abs=0.005)


async def test_samples_stream_latest_value_wins(clocked: CanopenMaster) -> None:
    stream = clocked.subscribe()
    first = await stream.get()
    await asyncio.sleep(0.05)  # ~25 cycles pass unread
    second = await stream.get()
    assert second.cycle > first.cycle + 5
    clocked.unsubscribe(stream)
    assert [s async for s in stream] == []


async def test_csp_mode_follows_position_commands(rig_on_bus: Any, stepping: Any) -> None:
    data = yaml.safe_load((CONFIGS / "rig.yaml").read_text())
    data["rig"]["mode"] = "csp"
    data["defaults"]["drive"]["rpdo"] = [["controlword", "target_position"]]
    rig = rig_on_bus(parse_rig(data, source="csp.yaml", base_dir=str(CONFIGS)))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        assert sim_of(master).nodes["axis_x"].values[(0x6060, 0)] == 8
        await stepping(master, master.enable())
        target = PositionCommand(
            0.0, (0.02, -0.01, 0.03), (0.0, 0.0, math.sin(0.15), math.cos(0.15))
        )
        master.set_position_command(target)
        for _ in range(500):
            sample = master.step()
        assert sample.position_m == pytest.approx((0.02, -0.01, 0.03), abs=1e-5)
        assert sample.joint_position[5] == pytest.approx(0.3, abs=1e-5)


async def test_split_rig_runs_on_two_buses(rig_on_bus: Any, bus_kind: str, stepping: Any) -> None:
    if bus_kind == "vcan":
        pytest.skip("the split rig needs two SocketCAN interfaces")
    rig = rig_on_bus(load_rig(CONFIGS / "rig_split.yaml"))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        await stepping(master, master.enable())
        master.set_velocity_command(VelocityCommand(0.0, (0.01, 0.0, 0.0), (0.2, 0.0, 0.0)))
        for _ in range(100):
            sample = master.step()
        assert sample.complete
        # velocity by position difference: one 0.1 um count per cycle of resolution
        assert sample.linear_m_per_s[0] == pytest.approx(0.01, abs=1e-7 / rig.cycle_s)
        assert sample.angular_rad_per_s[0] == pytest.approx(0.2, abs=1e-3)
        sim = sim_of(master)
        assert sim.sync_count("can0") == sim.sync_count("can1")


async def test_boot_without_the_device_times_out_naming_the_nodes(rig: Any) -> None:
    master = CanopenMaster(rig.replace(boot_timeout_s=0.2), notifier_cycle_s=0.02)
    with pytest.raises(NodeTimeoutError) as info:
        await master.start()
    assert "no boot-up after reset from axis_x (id 1 on bus can0)" in str(info.value)
    assert "ft_sensor (id 7 on bus can0)" in str(info.value)


def test_backends_are_registered_by_name_and_imported_lazily() -> None:
    assert backend_class("sim").__name__ == "SimBackend"
    assert backend_class("canopen").__name__ == "HardwareBackend"
    with pytest.raises(ConfigError, match="unknown device backend 'ethercat'"):
        backend_class("ethercat")


def test_the_simulator_is_imported_only_when_used() -> None:
    import subprocess
    import sys

    code = (
        "import sys, visurf.drivers.canopen as c\n"
        "assert 'visurf.drivers.canopen._sim' not in sys.modules\n"
        "c.backend_class('canopen')\n"
        "assert 'visurf.drivers.canopen._sim' not in sys.modules\n"
        "assert c.TrajectoryHand.__name__ == 'TrajectoryHand'\n"
        "assert 'visurf.drivers.canopen._sim' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


async def test_sdo_works_while_the_clock_reads_the_bus_and_after_it_stops(
    clocked: CanopenMaster,
) -> None:
    # one bus: the cycle thread owns the bus and dispatches SDO answers itself
    assert clocked.engine.direct_receive
    assert await clocked.sdo_read("axis_x", 0x1017) == clocked.rig.heartbeat_producer_ms
    await clocked.sdo_write("axis_y", 0x1017, 0, 90)
    assert await clocked.sdo_read("axis_y", 0x1017) == 90
    clocked.stop_clock()  # the Notifier takes the bus back
    assert not clocked.engine.direct_receive
    assert await clocked.sdo_read("ft_sensor", 0x1017) == clocked.rig.heartbeat_producer_ms
    assert clocked.step().complete


async def test_the_simulator_answers_sync_in_the_clock_thread_until_the_clock_stops(
    clocked: CanopenMaster,
) -> None:
    import threading

    sim = clocked.backend.sim  # type: ignore[attr-defined]
    stepped_on: list[str] = []

    class RecordingHand:
        def wrench(self, t_s: float, q: Any, qdot: Any) -> tuple[Any, Any]:
            stepped_on.append(threading.current_thread().name)
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)

    sim.hand = RecordingHand()
    stream = clocked.subscribe()
    samples = []
    async for sample in stream:
        samples.append(sample)
        if len(samples) == 20:
            break
    clocked.unsubscribe(stream)
    # lockstep: the rig's frames are serviced by the cycle thread, its Notifiers paused
    assert sim.lockstep
    assert all(network.notifier is None for network in sim.networks.values())
    assert set(stepped_on) <= CLOCK_THREADS
    assert samples[-1].complete
    # SDO is answered at the next SYNC
    assert await clocked.sdo_read("axis_z", 0x1017) == clocked.rig.heartbeat_producer_ms
    clocked.stop_clock()  # the rig's Notifier threads take its buses back
    assert not sim.lockstep
    stepped_on.clear()
    assert await clocked.sdo_read("ft_sensor", 0x1017) == clocked.rig.heartbeat_producer_ms
    assert clocked.step().complete
    assert stepped_on and not set(stepped_on) & CLOCK_THREADS


async def test_the_hook_runs_in_the_clock_thread(clocked: CanopenMaster) -> None:
    import threading

    threads: set[str] = set()
    done = asyncio.Event()
    loop = asyncio.get_running_loop()

    def hook(sample: DeviceSample) -> None:
        threads.add(threading.current_thread().name)
        if sample.cycle > 10:
            loop.call_soon_threadsafe(done.set)

    clocked.set_on_cycle(hook)
    await asyncio.wait_for(done.wait(), 5.0)
    clocked.set_on_cycle(None)
    assert threads and threads <= CLOCK_THREADS


async def test_an_unknown_interface_is_the_user_s_to_fix(rig: Any) -> None:
    """A typo in the interface name is a config error (exit 2), named, with the choices."""
    from visurf.errors import ConfigError

    master = CanopenMaster(rig.with_bus("can0", interface="no_such_can_interface"))
    with pytest.raises(ConfigError) as info:
        await master.start()
    assert "bus can0: unknown python-can interface 'no_such_can_interface'" in str(info.value)
    assert "socketcan" in str(info.value)
