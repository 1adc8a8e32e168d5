"""What the boot writes and checks per node (identity, sdo list, mode, timeouts), and
the device reactions the simulated drive has as CiA 402 says (quick stop option,
FAULT REACTION ACTIVE, error register, EMCY 0x0000, no SDO in STOPPED)."""

from __future__ import annotations

from typing import Any

import can
import pytest
from canopen_rigs import drain, sim_of

from visurf.drivers.canopen import CanopenMaster, RigConfig, State, open_device
from visurf.drivers.canopen._sim import SimRig
from visurf.errors import ConfigError, NodeTimeoutError
from visurf.messages import VelocityCommand


def _identity(rig: RigConfig, **ids: int) -> RigConfig:
    node = rig.node("axis_x")
    return rig.replace_node("axis_x", identity=type(node.identity)(**{**_ids(node), **ids}))


def _ids(node: Any) -> dict[str, Any]:
    i = node.identity
    return {
        "vendor_id": i.vendor_id,
        "product_code": i.product_code,
        "revision_number": i.revision_number,
        "serial_number": i.serial_number,
    }


async def test_the_sdo_list_is_written_in_order_after_the_mapping(
    rig: RigConfig, stepping: Any
) -> None:
    from visurf.drivers.canopen import SdoWrite

    sdo = (SdoWrite(0x6084, 0, 111), SdoWrite(0x6084, 0, 222), SdoWrite(0x6085, 0, 5_000_000))
    rig = rig.replace_node("axis_z", sdo=sdo)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        assert await stepping(master, master.sdo_read("axis_z", 0x6084)) == 222  # the last wins
        assert await stepping(master, master.sdo_read("axis_z", 0x6085)) == 5_000_000
        # the other drives got the rig file's list
        assert await stepping(master, master.sdo_read("axis_x", 0x6085)) == 10_000_000


async def test_the_whole_identity_is_checked(rig: RigConfig) -> None:
    assert rig.node("axis_x").identity.vendor_id == 0xF5F  # from the EDS
    with pytest.raises(ConfigError) as info:
        async with open_device(_identity(rig, serial_number=4711), clock=False):
            pass
    assert str(info.value) == (
        "node axis_x (id 1 on bus can0) reports serial number 0x00000000 (0x1018:04) but the rig "
        "expects 0x00001267; wrong node id, wrong EDS, or another unit than the rig file's "
        "identity says"
    )
    # the unit the rig file names (its serial in the device's 0x1018:04) boots
    rig = _identity(rig, serial_number=4711, revision_number=0x10000)
    rig = rig.replace(sim=type(rig.sim)(objects={"axis_x": {"0x1018:04": 4711}}))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        assert master.fault is None


async def test_a_mode_the_drive_takes_but_never_shows_times_out(
    rig: RigConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    rig = rig.replace(mode_timeout_s=0.1)
    rig = rig.replace(sim=type(rig.sim)(objects={"axis_ry": {"0x6060": 0}}))  # powers up in no mode
    original = SimRig.__init__

    def deaf_drive(self: SimRig, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        # a firmware that acknowledges 0x6060 but never switches (0x6061 stays 0)
        monkeypatch.setattr(self.nodes["axis_ry"], "on_write", lambda *a: None)

    monkeypatch.setattr(SimRig, "__init__", deaf_drive)
    with pytest.raises(NodeTimeoutError) as info:
        async with open_device(rig, clock=False, notifier_cycle_s=0.02):
            pass
    assert str(info.value) == (
        "drive axis_ry (id 5 on bus can0) took 0x6060 = 9 (CSV (cyclic synchronous velocity)) "
        "but 0x6061 still shows 0 (no mode) after 0.1 s (rig.mode_timeout_s); the drive does "
        "not run the mode"
    )


async def test_each_node_has_its_own_sdo_timeout_and_retries(rig: RigConfig) -> None:
    rig = rig.replace_node("axis_ry", sdo_timeout_s=0.05, sdo_retries=2)
    sniffer = can.Bus(interface="virtual", channel=rig.buses[0].channel)
    sim = SimRig(rig, notifier_cycle_s=0.02)
    sim.start()
    try:
        sim.mute_sdo("axis_ry")
        with pytest.raises(NodeTimeoutError) as info:
            await CanopenMaster(rig, notifier_cycle_s=0.02).start(clock=False)
        assert str(info.value).startswith(
            "node axis_ry (id 5 on bus can0) did not answer the SDO read of 0x1000:00"
        )
        assert str(info.value).endswith("(timeout 0.05 s, 2 retries)")
        uploads = [m for m in drain(sniffer) if m.arbitration_id == 0x605 and m.data[0] == 0x40]
        assert len(uploads) == 3  # the request and its 2 retries
    finally:
        sim.stop()
        sniffer.shutdown()


async def test_each_node_has_its_own_boot_timeout(rig: RigConfig) -> None:
    rig = rig.replace_node("axis_ry", boot_timeout_s=0.25)
    with SimRig(rig, notifier_cycle_s=0.02) as sim:
        sim.silence("axis_ry")
        with pytest.raises(NodeTimeoutError) as info:
            await CanopenMaster(rig, notifier_cycle_s=0.02).start(clock=False)
    assert str(info.value) == (
        "no boot-up after reset from axis_ry (id 5 on bus can0) within 0.25 s (last seen: no "
        "heartbeat yet); check power, node id, bitrate and cabling"
    )


async def test_quick_stop_option_6_ramps_and_stays_in_quick_stop_active(
    rig: RigConfig, stepping: Any
) -> None:
    rig = rig.replace_node("axis_x", quick_stop_option=6)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        assert await stepping(master, master.sdo_read("axis_x", 0x605A)) == 6
        await stepping(master, master.enable())
        master.set_velocity_command(VelocityCommand(0.0, (0.1, 0.1, 0.0)))
        for _ in range(40):
            master.step()
        master.quick_stop("test")
        for _ in range(60):
            sample = master.step()
        drives = sim_of(master).drives
        assert drives[0].state is State.QUICK_STOP_ACTIVE and drives[0].v == 0.0  # option 6
        assert drives[1].state is State.SWITCH_ON_DISABLED  # option 2, the rig file's
        assert sample.drive_states[0] is State.QUICK_STOP_ACTIVE
        await stepping(master, master.enable())  # and back
        assert master.step().drive_states == (State.OPERATION_ENABLED,) * 6


async def test_a_fault_goes_through_its_reaction_and_a_reset_clears_it(
    stepped: CanopenMaster, stepping: Any
) -> None:
    sim = sim_of(stepped)
    sniffer = can.Bus(interface="virtual", channel=stepped.rig.buses[0].channel)
    try:
        await stepping(stepped, stepped.enable())
        stepped.set_velocity_command(VelocityCommand(0.0, (0.1, 0.0, 0.0)))
        for _ in range(40):
            stepped.step()
        sim.drive_fault("axis_x", 0x2310)
        states = [stepped.step(wait_s=0.05).drive_states[0] for _ in range(30)]
        assert State.FAULT_REACTION_ACTIVE in states and states[-1] is State.FAULT
        drive = sim.drives[0]
        assert drive.values[(0x603F, 0)] == 0x2310 and drive.values[(0x1001, 0)] == 0x03
        await stepping(stepped, stepped.reset_faults())
        assert drive.values[(0x603F, 0)] == 0 and drive.values[(0x1001, 0)] == 0
        emcy = [bytes(m.data) for m in drain(sniffer) if m.arbitration_id == 0x081]
        assert emcy[0][:3] == bytes([0x10, 0x23, 0x03])  # 0x2310, register: generic + current
        assert emcy[-1] == bytes(8)  # 0x0000: error reset, register cleared
    finally:
        sniffer.shutdown()


async def test_a_stopped_node_answers_no_sdo(rig: RigConfig, stepping: Any) -> None:
    rig = rig.replace_node("axis_rz", sdo_timeout_s=0.05, sdo_retries=0)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        assert await stepping(master, master.sdo_read("axis_rz", 0x1017)) == 100
        sim_of(master).nodes["axis_rz"].local.nmt.send_command(0x02)  # NMT STOPPED
        # (no cycle meanwhile: the master would start the node again)
        with pytest.raises(NodeTimeoutError, match="did not answer the SDO read of 0x1017:00"):
            await master.sdo_read("axis_rz", 0x1017)
