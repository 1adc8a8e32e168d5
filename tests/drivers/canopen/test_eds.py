"""EDS files: the shipped ones import through canopen; broken ones are refused clearly."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from visurf.drivers.canopen import (
    CanopenMaster,
    NodeConfig,
    PdoConfig,
    load_eds,
    load_rig,
    pdo_layouts,
    read_eds,
)
from visurf.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[3] / "configs"
DRIVE_EDS = str(CONFIGS / "eds" / "drive.eds")


def test_shipped_eds_files_import_with_canopen() -> None:
    drive = load_eds(DRIVE_EDS, 3)
    assert drive[0x6041].name == "Statusword" and drive[0x6041].pdo_mappable
    assert drive[0x1400][1].default == 0x203  # $NODEID resolved
    assert drive[0x1401][1].default == 0x80000303  # RPDO2 shipped disabled
    sensor = load_eds(str(CONFIGS / "eds" / "ft_sensor.eds"), 7)
    assert [sensor[0x6130][i].name for i in (1, 2, 3)] == ["Fx", "Fy", "Fz"]
    assert 0x1400 not in sensor  # a sensor has no RPDO


def test_pdo_layouts_follow_the_eds_data_types() -> None:
    rig = load_rig(CONFIGS / "rig.yaml")
    eds = read_eds(DRIVE_EDS, 1)
    (rx,) = pdo_layouts(eds, rig.drives[0], True)
    (tx,) = pdo_layouts(eds, rig.drives[0], False)
    assert rx.codec.format == "<Hi" and rx.size_bytes == 6
    assert tx.mapping_entries() == (0x60410010, 0x60640020)


def _drive(tmp: str, tpdo: tuple[tuple[int, int], ...]) -> NodeConfig:
    rig = load_rig(CONFIGS / "rig.yaml")
    return NodeConfig(
        name="axis_x",
        role="drive",
        bus="can0",
        node_id=1,
        eds_path=tmp,
        rpdos=rig.drives[0].rpdos,
        tpdos=(PdoConfig(1, 0x181, tpdo),),
        joint=rig.drives[0].joint,
    )


@pytest.mark.parametrize(
    ("tpdo", "message"),
    [
        (
            ((0x6041, 0), (0x6064, 0), (0x606C, 0)),
            "need 10 bytes (80 bits) but a classic CAN frame carries 8",
        ),
        (((0x6041, 0), (0x605A, 0)), "is not PDO-mappable"),
        (((0x6041, 0), (0x2222, 0)), "0x2222:00 is not in the EDS"),
    ],
)
def test_a_mapping_the_eds_cannot_carry_is_refused(
    tpdo: tuple[tuple[int, int], ...], message: str
) -> None:
    node = _drive(DRIVE_EDS, tpdo)
    with pytest.raises(ConfigError, match=re.escape(message)):
        pdo_layouts(read_eds(DRIVE_EDS, 1), node, False)


def test_read_only_objects_cannot_go_into_an_rpdo() -> None:
    node = _drive(DRIVE_EDS, ((0x6041, 0),))
    node = NodeConfig(
        **{
            **{f: getattr(node, f) for f in node.__slots__},
            "rpdos": (PdoConfig(1, 0x201, ((0x6041, 0),)),),
        }
    )
    with pytest.raises(ConfigError, match=re.escape("0x6041:00 (statusword) is read-only (ro)")):
        pdo_layouts(read_eds(DRIVE_EDS, 1), node, True)


def test_missing_and_garbage_eds_files_are_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_eds(str(tmp_path / "none.eds"), 1)
    garbage = tmp_path / "garbage.eds"
    garbage.write_text("this is [not an EDS\n=== at all\n")
    with pytest.raises(
        ConfigError, match=r"garbage\.eds: not an EDS file \(an INI file of sections\)"
    ):
        load_eds(str(garbage), 1)


def test_an_eds_without_a_drive_object_is_refused_when_the_rig_file_is_loaded(
    tmp_path: Path,
) -> None:
    text = Path(DRIVE_EDS).read_text()
    cut = text.index("[6060]")
    end = text.index("[6061]")
    (tmp_path / "eds").mkdir()
    (tmp_path / "eds" / "drive.eds").write_text(text[:cut] + text[end:])
    (tmp_path / "eds" / "ft_sensor.eds").write_text((CONFIGS / "eds" / "ft_sensor.eds").read_text())
    (tmp_path / "rig.yaml").write_text((CONFIGS / "rig.yaml").read_text())
    with pytest.raises(ConfigError) as info:
        load_rig(tmp_path / "rig.yaml")
    assert str(info.value) == (
        f"{tmp_path / 'rig.yaml'}: $.nodes.axis_x.eds: drive.eds has no object 0x6060:00 "
        "(modes_of_operation), but the master sets the mode of operation; use the EDS of a "
        "device that can be the rig's drive"
    )


async def test_a_node_that_is_not_the_device_its_eds_describes_is_refused_at_boot(
    tmp_path: Path, rig_on_bus: Any
) -> None:
    from visurf.drivers.canopen._sim import SimRig

    device_rig = rig_on_bus(load_rig(CONFIGS / "rig.yaml"))
    (tmp_path / "eds").mkdir()
    text = Path(DRIVE_EDS).read_text().replace("DefaultValue=0x00020192", "DefaultValue=0x00040192")
    (tmp_path / "eds" / "drive.eds").write_text(text)
    (tmp_path / "eds" / "ft_sensor.eds").write_text((CONFIGS / "eds" / "ft_sensor.eds").read_text())
    (tmp_path / "rig.yaml").write_text((CONFIGS / "rig.yaml").read_text())
    master_rig = load_rig(tmp_path / "rig.yaml").replace(buses=device_rig.buses)
    with SimRig(device_rig, notifier_cycle_s=0.02):
        master = CanopenMaster(master_rig, notifier_cycle_s=0.02)
        with pytest.raises(ConfigError) as info:
            await master.start()
    assert "node axis_x (id 1 on bus can0) reports device type 0x00020192" in str(info.value)
    assert "says 0x00040192; wrong node id or wrong EDS" in str(info.value)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "[6040]\nParameterName=Controlword\nObjectType=0x7\nDataType=0x0006",
            "[6040]\nParameterName=Controlword\nObjectType=0x7\nDataType=word",
            "[6040] DataType: 'word' is not a number; expected a data type index such as 0x0006",
        ),
        (
            "DataType=0x0006\nAccessType=rww",
            "DataType=0x0006\nAccessType=rx",
            "[6040] AccessType: 'rx' is not one of ro, wo, rw, rwr, rww, const",
        ),
        (
            "[6041]\nParameterName=Statusword\nObjectType=0x7\nDataType=0x0006\nAccessType=ro\n"
            "DefaultValue=0",
            "[6041]\nParameterName=Statusword\nObjectType=0x7\nDataType=0x0006\nAccessType=ro\n"
            "DefaultValue=zero",
            "[6041] DefaultValue: 'zero' is not a number (an integer object)",
        ),
        (
            "[1600]\nParameterName=RPDO1 mapping parameter",
            "[1600x]\nParameterName=RPDO1 mapping parameter",
            "[1600sub0] (section): has no parent object [1600]",
        ),
        (
            "VendorNumber=0x00000F5F",
            "VendorNumber=acme",
            "[DeviceInfo] VendorNumber: 'acme' is not a number",
        ),
    ],
)
def test_a_broken_eds_is_named_by_file_section_key_and_reason(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    text = Path(DRIVE_EDS).read_text()
    assert old in text
    (tmp_path / "eds").mkdir()
    (tmp_path / "eds" / "drive.eds").write_text(text.replace(old, new, 1))
    (tmp_path / "eds" / "ft_sensor.eds").write_text((CONFIGS / "eds" / "ft_sensor.eds").read_text())
    with pytest.raises(ConfigError) as info:
        load_eds(str(tmp_path / "eds" / "drive.eds"), 1)
    assert str(info.value) == f"drive.eds: {message}"
    (tmp_path / "rig.yaml").write_text((CONFIGS / "rig.yaml").read_text())
    with pytest.raises(ConfigError) as info:
        load_rig(tmp_path / "rig.yaml")
    assert str(info.value) == f"{tmp_path / 'rig.yaml'}: $.nodes.axis_x.eds: drive.eds: {message}"
