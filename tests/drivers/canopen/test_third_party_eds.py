"""Every real EDS of tests/data/eds either boots, enables and moves the rig (its drives
simulated from that EDS) or is refused when the rig file is loaded, in one line
naming the file, the object and the reason."""

from __future__ import annotations

import logging
from typing import Any

import pytest
from canopen_rigs import (
    DS301,
    E35,
    FAKE_402,
    IPOS,
    drives,
    parse,
    refusal,
    rig_data,
    sim_of,
    with_io_node,
)

from visurf.drivers.canopen import CanopenMaster, State, open_device
from visurf.errors import ConfigError
from visurf.messages import PositionCommand, VelocityCommand

# -- refused at load ------------------------------------------------------------------


def test_the_ros2_canopen_fake_slave_is_refused_for_csv_it_does_not_list() -> None:
    data = drives(rig_data(), eds=FAKE_402, dead_master={"consumer_ms": 350}, sdo=[])
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.eds: ros2_canopen_fake_cia402_slave.eds: 0x6502 (supported "
        "drive modes) = 0x000000A5 lists PP (profile position), PV (profile velocity), HM "
        "(homing), CSP (cyclic synchronous position), not CSV (cyclic synchronous velocity); "
        "use a mode it lists (rig.mode), or set rig.force_mode: true when the device's "
        "firmware does more than its EDS says"
    )


@pytest.mark.parametrize("mode", ["csv", "csp"])
def test_the_ipos_is_refused_for_csv_and_csp_unless_force_mode(
    mode: str, caplog: pytest.LogCaptureFixture
) -> None:
    data = drives(rig_data(), eds=IPOS, dead_master=None)
    data["rig"]["mode"] = mode
    target = "target_velocity" if mode == "csv" else "target_position"
    data["defaults"]["drive"]["rpdo"] = [["controlword", target]]
    text = refusal(data)
    assert text.startswith(
        "test.yaml: $.nodes.axis_x.eds: ros2_canopen_cia402_slave_technosoft_ipos.eds: 0x6502 "
        "(supported drive modes) = 0x001F0065 lists PP (profile position), PV (profile "
        "velocity), HM (homing), IP (interpolated position), manufacturer-specific bits 0x001F, "
        f"not {mode.upper()}"
    )
    data["rig"]["force_mode"] = True
    with caplog.at_level(logging.WARNING):
        rig = parse(data)
    assert rig.force_mode and "rig.force_mode is set, so the master will try it" in caplog.text


def test_the_ipos_cannot_watch_the_masters_heartbeat() -> None:
    data = drives(rig_data(), eds=IPOS)
    data["rig"]["force_mode"] = True
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.dead_master: ros2_canopen_cia402_slave_technosoft_ipos.eds "
        "has no object 0x1016:01 (consumer heartbeat time): the device cannot be told how to "
        "treat a dead master this way; remove dead_master (and know that a dead master leaves "
        "it running)"
    )


def test_the_canopennode_ds301_device_is_not_a_drive(caplog: pytest.LogCaptureFixture) -> None:
    data = drives(rig_data(), eds=DS301)
    with caplog.at_level(logging.WARNING):
        text = refusal(data)
    assert text == (
        "test.yaml: $.nodes.axis_x.eds: canopennode_DS301_profile.eds has no object 0x6040:00 "
        "(controlword), but a CiA 402 drive takes its controlword; its device type 0x00000000 "
        "is profile 0; use the EDS of a device that can be the rig's drive"
    )
    # its empty [DeviceInfo] numbers are not the reason: they are named and tolerated
    assert "canopennode_DS301_profile.eds: [DeviceInfo] VendorNumber is empty; ignored" in (
        caplog.text
    )


def test_the_e35_drive_without_0x605a_cannot_take_a_quick_stop_option() -> None:
    data = drives(rig_data(), eds=E35, dead_master=None)
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.quick_stop_option: canopen_lib_e35.eds: object 0x605A:00 is "
        "not in the EDS"
    )


# -- boots, enables and moves ------------------------------------------------------------


async def _enable_and_move(master: CanopenMaster, stepping: Any, command: object) -> None:
    await stepping(master, master.enable())
    sample = master.step()
    assert sample.drive_states == (State.OPERATION_ENABLED,) * 6
    if isinstance(command, VelocityCommand):
        master.set_velocity_command(command)
    else:
        assert isinstance(command, PositionCommand)
        master.set_position_command(command)
    for _ in range(150):
        sample = master.step()
    assert master.fault is None, master.fault


async def test_the_fake_slave_boots_enables_and_moves_in_csp(
    rig_on_bus: Any, stepping: Any
) -> None:
    data = drives(
        rig_data(),
        eds=FAKE_402,
        rpdo=[["controlword", "target_position"]],
        dead_master={"consumer_ms": 350, "communication_error": "pre_operational"},
        sdo=[{"index": 0x6085, "value": 10_000_000}],  # its 0x605E is read-only
    )
    data["rig"]["mode"] = "csp"
    rig = rig_on_bus(parse(data))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        drive = sim_of(master).drives[0]
        assert drive.mode == 8 and drive.values[(0x6061, 0)] == 8  # CSP, shown in 0x6061
        assert [p.objects for p in drive.rpdos] == [[(0x6040, 0), (0x607A, 0)]]
        # its COB-IDs keep bit 30 (no RTR) of the EDS; the id is the rig's
        assert await stepping(master, master.sdo_read("axis_x", 0x1800, 1)) == 0x4000_0181
        await _enable_and_move(master, stepping, PositionCommand(0.0, (0.02, -0.01, 0.0)))
        q = sim_of(master).joint_positions()
        assert q[0] == pytest.approx(0.02, abs=2e-4) and q[1] == pytest.approx(-0.01, abs=2e-4)


async def test_the_ipos_boots_with_force_mode_when_its_firmware_runs_csv_and_its_rpdo4_as_is(
    rig_on_bus: Any, stepping: Any, caplog: pytest.LogCaptureFixture
) -> None:
    data = drives(rig_data(), eds=IPOS, dead_master=None, use_existing_mapping=True, rpdo=[4])
    data["rig"]["force_mode"] = True
    # the simulated iPOS runs a firmware that does CSV (bit 8), which its EDS does not list
    names = ["axis_x", "axis_y", "axis_z", "axis_rx", "axis_ry", "axis_rz"]
    data["sim"]["objects"] = {name: {"0x6502": 0x001F0165} for name in names}
    rig = rig_on_bus(parse(data))
    (rpdo,) = rig.drives[0].rpdos
    assert (rpdo.number, rpdo.cob_id, rpdo.existing) == (4, 0x501, True)
    assert rpdo.objects == ((0x6040, 0), (0x60FF, 0))  # the drive's pre-mapped RPDO4
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        drive = sim_of(master).drives[0]
        assert [p.cob_id for p in drive.rpdos] == [0x501]  # RPDO4 only, as mapped
        assert drive.tpdos[0].inhibit_s == 0.0  # its 30 ms inhibit time was cleared
        assert drive.tpdos[0].transmission_type == 1  # and 255 (event) made synchronous
        await _enable_and_move(master, stepping, VelocityCommand(0.0, (0.01, 0.0, 0.0)))
        assert sim_of(master).joint_velocities()[0] == pytest.approx(0.01, abs=1e-4)


async def test_the_ipos_firmware_that_really_lacks_csv_refuses_it_at_boot(
    rig_on_bus: Any,
) -> None:
    data = drives(rig_data(), eds=IPOS, dead_master=None, use_existing_mapping=True, rpdo=[4])
    data["rig"]["force_mode"] = True
    rig = rig_on_bus(parse(data))
    with pytest.raises(ConfigError) as info:
        async with open_device(rig, clock=False, notifier_cycle_s=0.02):
            pass
    text = str(info.value)
    assert text.startswith(
        "node axis_x (id 1 on bus can0) refused the SDO write 0x6060:00 (Modes of Operation) = "
        "0x9: Code 0x06090030"
    )
    assert text.endswith("the drive refuses CSV (cyclic synchronous velocity) (rig.mode csv)")


async def test_the_e35_drive_boots_enables_and_moves_in_csv(rig_on_bus: Any, stepping: Any) -> None:
    data = drives(
        rig_data(),
        eds=E35,
        dead_master=None,
        quick_stop_option=None,
        sdo=[{"index": 0x6085, "value": 10_000_000}],
    )
    rig = rig_on_bus(parse(data))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        # the sdo list was written (the EDS's default is 0x30D40)
        assert await stepping(master, master.sdo_read("axis_x", 0x6085)) == 10_000_000
        assert await stepping(master, master.sdo_read("axis_x", 0x1800, 1)) == 0x4000_0181
        await _enable_and_move(master, stepping, VelocityCommand(0.0, (0.0, 0.0, 0.02)))
        assert sim_of(master).joint_velocities()[2] == pytest.approx(0.02, abs=1e-4)


async def test_the_ds301_device_boots_as_an_optional_aux_node(
    rig_on_bus: Any, stepping: Any
) -> None:
    rig = rig_on_bus(parse(with_io_node(rig_data())))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        io = sim_of(master).nodes["io"]
        assert io.operational
        assert await stepping(master, master.sdo_read("io", 0x1017)) == rig.heartbeat_producer_ms
        assert io.tpdos == [] and io.rpdos == []  # its PDOs are all disabled
