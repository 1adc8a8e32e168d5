"""Rig files: the shipped ones load; bad ones are refused with a precise message."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from visurf.drivers.canopen import load_rig, parse_rig
from visurf.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def _data() -> dict[str, Any]:
    return yaml.safe_load((CONFIGS / "rig.yaml").read_text())


def _parse(data: dict[str, Any]) -> Any:
    return parse_rig(data, source="test.yaml", base_dir=str(CONFIGS))


def test_default_rig_is_six_csv_drives_and_a_sensor_at_500_hz() -> None:
    rig = load_rig(CONFIGS / "rig.yaml")
    assert rig.cycle_hz == 500 and rig.cycle_s == pytest.approx(0.002)
    assert rig.mode == "csv" and rig.backend == "sim"
    assert [(d.joint.kind, d.joint.axis) for d in rig.drives if d.joint] == [
        ("linear", "x"),
        ("linear", "y"),
        ("linear", "z"),
        ("rotary", "x"),
        ("rotary", "y"),
        ("rotary", "z"),
    ]
    assert rig.sensor.node_id == 7 and rig.sensor.sensor_frame == "tool"
    assert rig.drives[2].joint is not None and rig.drives[2].joint.direction == -1
    assert Path(rig.sensor.eds_path).is_file()
    # default cob ids follow CiA 301: TPDO1 0x180+id, RPDO1 0x200+id, TPDO2 0x280+id
    assert rig.drives[0].tpdos[0].cob_id == 0x181 and rig.drives[0].rpdos[0].cob_id == 0x201
    assert rig.sensor.tpdos[1].cob_id == 0x287
    assert rig.foreign_sync == "warn"  # another producer's SYNCs are reported, not a stop
    data = _data()
    data["rig"]["foreign_sync"] = "quick_stop"
    assert _parse(data).foreign_sync == "quick_stop"


def test_split_rig_puts_the_axes_on_two_buses_at_a_faster_cycle() -> None:
    rig = load_rig(CONFIGS / "rig_split.yaml")
    assert rig.cycle_hz > 500
    assert {n.bus for n in rig.nodes} == {"can0", "can1"}
    assert {n.bus for n in rig.drives[:3]} == {"can0"}


def test_the_drives_come_out_in_kinematic_order_whatever_the_file_order() -> None:
    data = _data()
    data["nodes"] = dict(reversed(list(data["nodes"].items())))
    rig = _parse(data)
    assert [d.name for d in rig.drives] == [
        "axis_x",
        "axis_y",
        "axis_z",
        "axis_rx",
        "axis_ry",
        "axis_rz",
    ]


def _tpdo(node: str, objects: list[str], **table: Any) -> Any:
    return lambda d: d["nodes"][node].update(tpdo=[{"objects": objects, **table}])


STATUS_POSITION = ["statusword", "position_actual_value"]

#: What issue 16 (hostile input) lists as rig-file content: refused when the file is
#: loaded, before any node starts, as one line naming file, path and reason.
LOAD_REFUSALS = [
    (
        _tpdo("axis_x", [*STATUS_POSITION, "velocity_actual_value"]),
        "$.nodes.axis_x.tpdo[0]: drive.eds: the mapped objects need 10 bytes (80 bits) but a "
        "classic CAN frame carries 8; move objects to another PDO",
    ),
    (
        _tpdo("axis_x", [*STATUS_POSITION, "0x2222:00"]),
        "$.nodes.axis_x.tpdo[0]: drive.eds: object 0x2222:00 is not in the EDS; remove it from "
        "the PDO or use another EDS",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(
            rpdo=[["controlword", "target_velocity", "statusword"]]
        ),
        "$.nodes.axis_x.rpdo[0]: drive.eds: object 0x6041:00 (statusword) is read-only (ro); an "
        "RPDO carries what the master writes",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(eds="eds/nope.eds"),
        "$.nodes.axis_x.eds: EDS file {configs}/eds/nope.eds does not exist; fix the node's "
        "'eds' key",
    ),
    (
        _tpdo("axis_y", STATUS_POSITION, cob_id=0x181),
        "$.nodes.axis_y.tpdo[0]: cob_id 0x181 is already used by axis_x TPDO1 on bus can0; every "
        "PDO on a bus needs its own COB-ID",
    ),
    (
        lambda d: d["nodes"]["axis_z"].update(
            rpdo=[{"objects": ["controlword", "target_velocity"], "cob_id": 0x181}]
        ),
        "$.nodes.axis_z.rpdo[0]: cob_id 0x181 is already used by axis_x TPDO1 on bus can0",
    ),
    (
        _tpdo("axis_x", STATUS_POSITION, cob_id=0x080),
        "$.nodes.axis_x.tpdo[0]: cob_id 0x080 is the SYNC COB-ID (0x080); a PDO needs an id of "
        "its own (0x181..0x580 or 0x680..0x6DF)",
    ),
    (
        _tpdo("axis_x", STATUS_POSITION, cob_id=0x085),
        "$.nodes.axis_x.tpdo[0]: cob_id 0x085 is node 5's EMCY COB-ID (0x080 + node id)",
    ),
    (
        _tpdo("axis_x", STATUS_POSITION, cob_id=0x703),
        "$.nodes.axis_x.tpdo[0]: cob_id 0x703 is node 3's heartbeat COB-ID (0x700 + node id)",
    ),
    (
        lambda d: d["rig"].update(cycle_hz=600),
        "$.buses.can0: bus can0 would be loaded 83.1 %",
    ),
    # the sdo list: object, access, type, range, and what the master sets itself
    (
        lambda d: d["nodes"]["axis_x"].update(sdo=[{"index": 0x2222, "value": 1}]),
        "$.nodes.axis_x.sdo[0]: drive.eds: object 0x2222:00 is not in the EDS",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(sdo=[{"index": 0x6041, "value": 1}]),
        "$.nodes.axis_x.sdo[0]: drive.eds: object 0x6041:00 (Statusword) is read-only (ro)",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(sdo=[{"index": 0x6085, "value": 2.5}]),
        "$.nodes.axis_x.sdo[0]: drive.eds: object 0x6085:00 (Quick stop deceleration) is a "
        "UNSIGNED32 (an integer); got 2.5",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(sdo=[{"index": 0x605E, "value": 40000}]),
        "$.nodes.axis_x.sdo[0]: drive.eds: object 0x605E:00 (Fault reaction option code) takes "
        "INTEGER16 values in [-32768, 32767]; got 40000",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(sdo=[{"index": 0x6060, "value": 8}]),
        "$.nodes.axis_x.sdo[0]: 0x6060 is set by the master from rig.mode; set it there",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(sdo=[{"index": 0x1601, "subindex": 1, "value": 0}]),
        "$.nodes.axis_x.sdo[0]: 0x1601 is set by the master from the node's rpdo / tpdo lists",
    ),
    # the other new keys
    (
        lambda d: d["rig"].update(master_node_id=7),
        "$.nodes.ft_sensor.node_id: 7 is the master's own id (rig.master_node_id)",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(dead_master={"consumer_ms": 100}),
        "$.nodes.axis_x.dead_master.consumer_ms: must exceed rig.master_heartbeat_ms (100), got 100",
    ),
    (
        lambda d: d["nodes"]["ft_sensor"].update(
            dead_master={"consumer_ms": 300, "abort_connection": "quick_stop"}
        ),
        "$.nodes.ft_sensor.dead_master.abort_connection: 0x6007 (abort connection option code) "
        "is a CiA 402 drive object",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(mandatory=False),
        "$.nodes.axis_x.mandatory: a drive cannot be optional",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(emcy_reaction={"0x5000-0x4000": "warn"}),
        "$.nodes.axis_x.emcy_reaction: range '0x5000-0x4000' must run upward",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(emcy_reaction={"0x4000": "ignore"}),
        '$.nodes.axis_x.emcy_reaction.0x4000: expected "quick_stop" or "warn", got "ignore"',
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(rpdo=[4]),
        "$.nodes.axis_x.rpdo[0]: give the objects RPDO4 maps, or set use_existing_mapping: true",
    ),
    (
        lambda d: d["nodes"]["axis_x"].update(quick_stop_option=9),
        "$.nodes.axis_x.quick_stop_option: expected an integer in [-32768, 8], got 9",
    ),
]


@pytest.mark.parametrize(("edit", "message"), LOAD_REFUSALS)
def test_rig_file_content_is_refused_at_load_in_one_line(edit: Any, message: str) -> None:
    data = _data()
    edit(data)
    with pytest.raises(ConfigError) as info:
        _parse(data)
    text = str(info.value)
    assert text.startswith("test.yaml: " + message.format(configs=CONFIGS)), text
    assert "\n" not in text


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda d: d["nodes"]["axis_x"].update(node_id=0),
            "$.nodes.axis_x.node_id: expected an integer in [1, 127], got 0",
        ),
        (lambda d: d["nodes"]["axis_y"].update(node_id=1), "already used by axis_x"),
        (lambda d: d["nodes"].pop("axis_rz"), "missing: rotary z"),
        (lambda d: d["nodes"]["axis_x"].update(bus="can9"), "no bus named 'can9'"),
        (
            lambda d: d["rig"].update(cycle_hz="fast"),
            '$.rig.cycle_hz: expected a number in [1, 10000], got "fast"',
        ),
        (
            lambda d: d["rig"].update(mode="torque"),
            '$.rig.mode: expected "csp" or "csv", got "torque"',
        ),
        (
            lambda d: d["rig"].update(cylce_hz=500),
            "$.rig.cylce_hz: unknown key (allowed here: backend, cycle_hz,",
        ),
        (
            lambda d: d["rig"].update(mode="csp"),
            "mode csp needs 0x607A:00 (target_position) mapped",
        ),
        (
            lambda d: d["nodes"]["ft_sensor"].update(rpdo=[["controlword"]]),
            "a sensor has no write path",
        ),
        (
            lambda d: d["nodes"]["axis_x"].update(tpdo=[["statusword", "spin_rate"]]),
            "unknown object 'spin_rate'",
        ),
        (
            lambda d: d["nodes"]["axis_x"].update(role="gripper"),
            '$.nodes.axis_x.role: expected "drive", "ft_sensor" or "aux", got "gripper"',
        ),
        (lambda d: d["nodes"]["axis_ry"]["joint"].update(position_max=1.6), "gimbal singularity"),
        (
            lambda d: d["nodes"]["axis_x"]["joint"].update(position_min=0.5),
            "must be below position_max",
        ),
        (
            lambda d: d["rig"].update(heartbeat_consumer_ms=50),
            "must exceed rig.heartbeat_producer_ms",
        ),
        (lambda d: d.pop("buses"), "$.buses: is required"),
        (
            lambda d: d["nodes"]["axis_x"].update(
                tpdo=[{"objects": ["statusword", "position_actual_value"], "cob_id": 0x100}]
            ),
            "$.nodes.axis_x.tpdo[0]: cob_id 0x100 is the TIME COB-ID (0x100); a PDO needs an id "
            "of its own (0x181..0x580 or 0x680..0x6DF)",
        ),
        (
            lambda d: d["buses"]["can0"].update(interface="sockcan"),
            "$.buses.can0.interface: unknown python-can interface 'sockcan'; use one of",
        ),
        (
            lambda d: d["buses"]["can0"].update(bitrate=5),
            "$.buses.can0.bitrate: expected an integer in [10000, 1000000], got 5",
        ),
        (
            lambda d: d["sim"].update(handle_mass_kg=-1),
            "$.sim.handle_mass_kg: expected a number in [0.001, 1000], got -1",
        ),
        (
            lambda d: d["defaults"]["drive"].update(eds=3),
            "$.nodes.axis_x.eds: expected a string, got 3",
        ),
        (
            lambda d: d["rig"].update(foreign_sync="ignore"),
            '$.rig.foreign_sync: expected "quick_stop" or "warn", got "ignore"',
        ),
    ],
)
def test_bad_rig_files_name_the_key_and_the_fix(edit: Any, message: str) -> None:
    data = _data()
    edit(data)
    with pytest.raises(ConfigError) as info:
        _parse(data)
    assert message in str(info.value)
    assert str(info.value).startswith("test.yaml: $.")  # one line: file, JSON path, reason
    assert "\n" not in str(info.value)


def test_unreadable_and_non_yaml_files_are_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read rig file"):
        load_rig(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("rig: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_rig(bad)


def test_with_bus_moves_one_bus_and_refuses_unknown_names() -> None:
    rig = load_rig(CONFIGS / "rig.yaml")
    moved = rig.with_bus("can0", interface="socketcan", channel="vcan0")
    assert moved.bus("can0").interface == "socketcan" and moved.bus("can0").channel == "vcan0"
    assert rig.bus("can0").interface == "virtual"  # the original is unchanged
    with pytest.raises(ConfigError, match="no bus named 'can7'"):
        rig.with_bus("can7", channel="x")


def test_a_haptics_section_is_left_to_the_haptic_loop() -> None:
    data = _data()
    data["haptics"] = {"admittance_m_per_s_per_n": 0.01}
    rig = _parse(data)  # accepted, not interpreted here (visurf.drivers.haptics reads it)
    assert rig.cycle_hz == 500
