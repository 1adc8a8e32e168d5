"""``visurf can``: scan, sdo get/set, pdo and dump on the simulated rig's virtual bus
(no master: the nodes as they boot), and ``eds check`` on the real EDS files."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from canopen_rigs import CONFIGS, DS301, FAKE_402, IPOS

from visurf.cli import main
from visurf.drivers.canopen import SimRig, load_rig

RIG = str(CONFIGS / "rig.yaml")


@pytest.fixture
def sim(channel: str) -> Iterator[SimRig]:
    """configs/rig.yaml's simulated nodes on a fresh virtual channel, no master."""
    rig = load_rig(RIG).with_bus("can0", interface="virtual", channel=channel)
    with SimRig(rig) as running:
        yield running


def _can(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["can", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_scan_lists_the_nodes_with_identity_and_nmt_state(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = _can(
        capsys, "scan", "-i", "virtual", "-c", channel, "--ids", "1-9", "--wait", "1"
    )
    assert code == 0
    rows = out.splitlines()
    assert " ".join(rows[0].split()) == "id device type vendor product revision serial NMT state"
    # configs/eds: the drives are product 1, the sensor product 2, of vendor 0xF5F
    assert " ".join(rows[1].split()) == (
        "1 0x00020192 0x00000F5F 0x00000001 0x00010000 0x00000000 PRE-OPERATIONAL"
    )
    assert [row.split()[0] for row in rows[1:]] == ["1", "2", "3", "4", "5", "6", "7"]
    assert rows[7].split()[3] == "0x00000002"


def test_scan_of_an_empty_range_fails(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _can(capsys, "scan", "-i", "virtual", "-c", channel, "--ids", "20-22")
    assert code == 1 and err.startswith(f"visurf can scan: error: no node answered on {channel}")


def test_sdo_get_and_set_typed_by_the_rig_files_eds(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bus = ("--rig", RIG, "-c", channel)
    assert _can(capsys, "sdo", "get", *bus, "axis_x", "0x6502")[1] == (
        "node 1 0x6502:00 = 896 (0x00000380, 80 03 00 00)\n"
    )
    assert _can(capsys, "sdo", "set", *bus, "axis_x", "0x6060", "8")[0] == 0  # CSP, was CSV
    assert _can(capsys, "sdo", "get", *bus, "2", "0x6061")[1].startswith("node 2 0x6061:00 = 9 ")
    assert _can(capsys, "sdo", "get", *bus, "axis_x", "0x6061")[1].startswith(
        "node 1 0x6061:00 = 8 "
    )
    # the drive refuses a mode its 0x6502 does not list, as a real one does
    code, _, err = _can(capsys, "sdo", "set", *bus, "axis_x", "0x6060", "3")
    assert code == 1
    assert "node 1, 0x6060:00: the device aborted the transfer: Code 0x06090030" in err


def test_sdo_without_a_type_shows_bytes_and_needs_one_to_write(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bus = ("-i", "virtual", "-c", channel)
    assert _can(capsys, "sdo", "get", *bus, "7", "0x1018:01")[1] == (
        "node 7 0x1018:01 = 0x00000F5F (3935 as unsigned; bytes 5f 0f 00 00)\n"
    )
    code, _, err = _can(capsys, "sdo", "set", *bus, "7", "0x1017", "10")
    assert code == 2 and "sdo set needs the value's type" in err
    assert _can(capsys, "sdo", "set", *bus, "7", "0x1017", "10", "--type", "u16")[0] == 0
    assert _can(capsys, "sdo", "get", *bus, "7", "0x1017", "--type", "u16")[1].startswith(
        "node 7 0x1017:00 = 10 "
    )


def test_sdo_to_an_absent_node_says_so(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _can(capsys, "sdo", "get", "-i", "virtual", "-c", channel, "42", "0x1000")
    assert code == 1 and "node 42, 0x1000:00: no answer" in err


def test_pdo_shows_the_mapping_on_the_device(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = _can(capsys, "pdo", "--rig", RIG, "-c", channel, "axis_x")
    assert code == 0
    assert out.splitlines()[:3] == [
        "RPDO1: COB-ID 0x201 valid, transmission type 1, 2 entries",
        "  1: 0x6040:00 (controlword), 16 bits",
        "  2: 0x60FF:00 (target_velocity), 32 bits",
    ]
    # without an EDS every PDO number is asked; the same PDOs come back
    assert _can(capsys, "pdo", "-i", "virtual", "-c", channel, "1")[1] == out


def test_dump_writes_candump_log_lines(
    sim: SimRig, channel: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    bus = ("--rig", RIG, "-c", channel)
    assert _can(capsys, "sdo", "set", *bus, "ft_sensor", "0x1017", "5")[0] == 0  # heartbeats
    out = tmp_path / "bus.log"
    code, _, err = _can(capsys, "dump", *bus, "--count", "3", "-o", str(out))
    assert code == 0 and err == f"3 frames of can0 written to {out}\n"
    lines = out.read_text().splitlines()
    assert len(lines) == 3
    for line in lines:  # candump -l, with python-can's direction mark (R: received)
        assert re.fullmatch(rf"\(\d+\.\d{{6}}\) {channel} 707#7F R", line), line


def test_eds_check_says_what_a_drive_lacks(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _can(capsys, "eds", "check", str(IPOS), "--mode", "csp")
    assert code == 1 and err.startswith("visurf can eds check: error:") and "CSP" in err
    assert "  REFUSED 0x6502 (supported drive modes) = 0x001F0065 lists PP" in out
    assert "  absent  0x1016:01: leave dead_master.consumer_ms (watch the master) out" in out
    assert out.splitlines()[-1] == (
        "ros2_canopen_cia402_slave_technosoft_ipos.eds: NOT usable as the rig's drive in mode csp"
    )
    code, out, _ = _can(capsys, "eds", "check", str(FAKE_402), "--mode", "csp")
    assert code == 0 and "  ok      0x6502 lists CSP" in out
    assert "  RPDOs (entries): RPDO1 (3), RPDO2 (3), RPDO3 (3), RPDO4 (3)" in out
    code, out, _ = _can(capsys, "eds", "check", str(DS301))
    assert code == 1
    assert "  MISSING 0x6040:00 (controlword): a CiA 402 drive takes its controlword" in out


def test_a_bus_must_be_named(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _can(capsys, "scan")
    assert code == 2 and "which bus? give --rig FILE, or --interface and --channel" in err


def test_a_rig_file_with_two_buses_needs_bus_or_a_node(capsys: pytest.CaptureFixture[str]) -> None:
    split = str(CONFIGS / "rig_split.yaml")
    code, _, err = _can(capsys, "scan", "--rig", split)
    assert code == 2 and "has buses can0, can1: choose one with --bus" in err
    code, _, err = _can(capsys, "scan", "--rig", split, "--bus", "can2")
    assert code == 2 and "has no bus 'can2' (buses: can0, can1)" in err
