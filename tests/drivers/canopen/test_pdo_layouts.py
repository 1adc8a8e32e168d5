"""PDO layouts the rig file asks for: any PDO number, dummies, single bits, capacity,
checked at load and honoured by the device (the simulated drive built from the EDS)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from canopen_rigs import DRIVE_EDS, FAKE_402, drives, parse, refusal, rig_data, sim_of

from visurf.drivers.canopen import CanopenMaster, open_device
from visurf.messages import VelocityCommand

#: A vendor object of the drive: "brake engaged", one bit.
BRAKE = """
[2100]
ParameterName=Brake engaged
ObjectType=0x7
DataType=0x0001
AccessType=ro
DefaultValue=1
PDOMapping=1
"""


def _eds(tmp_path: Path, *, granularity: int = 8, dummies: bool = False, extra: str = "") -> Path:
    text = DRIVE_EDS.read_text()
    text = text.replace("Granularity=8", f"Granularity={granularity}")
    if dummies:
        text = text.replace("Dummy0005=0", "Dummy0005=1").replace("Dummy0006=0", "Dummy0006=1")
    path = tmp_path / "drive.eds"
    path.write_text(text + extra)
    return path


def _at_400_hz(rig_on_bus: Any, eds: Path, tpdo: list[list[str]]) -> Any:
    """The rig with ``tpdo`` on the drive, at 400 Hz (a byte more per TPDO does not fit
    at 500 Hz), on the test's bus."""
    data = drives(rig_data(), eds=eds, tpdo=tpdo)
    data["rig"]["cycle_hz"] = 400
    return rig_on_bus(parse(data))


async def _moves(master: CanopenMaster, stepping: Any) -> None:
    await stepping(master, master.enable())
    master.set_velocity_command(VelocityCommand(0.0, (0.02, 0.0, 0.0)))
    for _ in range(80):
        sample = master.step()
    assert sample.complete and master.fault is None
    assert sample.joint_velocity[0] == pytest.approx(0.02, abs=2e-4)


async def test_any_pdo_number_the_device_has(rig_on_bus: Any, stepping: Any) -> None:
    data = drives(rig_data(), rpdo=[{"number": 2, "objects": ["controlword", "target_velocity"]}])
    rig = rig_on_bus(parse(data))
    assert rig.drives[0].rpdos[0].number == 2 and rig.drives[0].rpdos[0].cob_id == 0x301
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        assert [p.cob_id for p in sim_of(master).drives[0].rpdos] == [0x301]  # RPDO1 is off
        await _moves(master, stepping)


def test_a_pdo_number_the_device_lacks_is_refused() -> None:
    data = drives(rig_data(), rpdo=[{"number": 3, "objects": ["controlword", "target_velocity"]}])
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.rpdo[0]: drive.eds: the EDS has no object 0x1402, so the "
        "device has no RPDO3; use a RPDO number it has"
    )


def test_a_mapping_longer_than_the_device_takes_is_refused_with_its_capacity() -> None:
    data = drives(
        rig_data(),
        eds=FAKE_402,
        dead_master=None,
        sdo=[],
        rpdo=[["controlword", "target_position", "modes_of_operation", "0x6081:00"]],
    )
    data["rig"]["mode"] = "csp"
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.rpdo[0]: ros2_canopen_fake_cia402_slave.eds: RPDO1 maps at "
        "most 3 objects (0x1600 has sub-indices 1..3 in the EDS) but the rig maps 4; move one "
        "to another RPDO"
    )


def test_dummy_entries_need_the_devices_dummy_usage(tmp_path: Path) -> None:
    tpdo = [["statusword", "dummy8", "position_actual_value"]]
    data = drives(rig_data(), eds=_eds(tmp_path), tpdo=tpdo)
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.tpdo[0]: drive.eds: dummy entry 0x0005:00 (UNSIGNED8): the "
        "device does not take it ([DummyUsage] Dummy0005=0 in its EDS)"
    )


async def test_a_dummy_entry_is_mapped_and_skipped(
    tmp_path: Path, rig_on_bus: Any, stepping: Any
) -> None:
    tpdo = [["statusword", "dummy8", "position_actual_value"]]
    rig = _at_400_hz(rig_on_bus, _eds(tmp_path, dummies=True), tpdo)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        device = sim_of(master).drives[0]
        assert device.tpdos[0].codec.size == 7  # 16 + 8 + 32 bits
        assert device.tpdos[0].objects == [(0x6041, 0), (0x0005, 0), (0x6064, 0)]
        await _moves(master, stepping)  # status and position decoded around the gap


def test_a_boolean_is_one_bit_which_a_byte_granular_device_cannot_map(tmp_path: Path) -> None:
    tpdo = [["statusword", "0x2100:00", "position_actual_value"]]
    data = drives(rig_data(), eds=_eds(tmp_path, extra=BRAKE), tpdo=tpdo)
    assert refusal(data) == (
        "test.yaml: $.nodes.axis_x.tpdo[0]: drive.eds: object 0x2100:00 is a 1-bit BOOLEAN but "
        "the device maps whole 8-bit units only (Granularity=8 in its EDS)"
    )


async def test_a_boolean_on_a_bit_granular_device_takes_one_bit(
    tmp_path: Path, rig_on_bus: Any, stepping: Any
) -> None:
    tpdo = [["statusword", "0x2100:00", "position_actual_value"]]
    rig = _at_400_hz(rig_on_bus, _eds(tmp_path, granularity=1, extra=BRAKE), tpdo)
    layout = rig.drives[0].tpdos[0]
    assert layout.objects == ((0x6041, 0), (0x2100, 0), (0x6064, 0))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        device = sim_of(master).drives[0]
        assert device.tpdos[0].codec.size == 7  # 16 + 1 + 32 = 49 bits
        # the mapping entry the master wrote says 1 bit
        entry = await stepping(master, master.sdo_read("axis_x", 0x1A00, 2))
        assert entry == 0x2100_0001
        await _moves(master, stepping)
