"""Rig files for the driver tests: configs/rig.yaml as data, edited, with EDS files of tests/data."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import can
import pytest
import yaml

from visurf.drivers.canopen import CanopenMaster, RigConfig, parse_rig
from visurf.drivers.canopen._sim import SimRig
from visurf.errors import ConfigError

REPO = Path(__file__).resolve().parents[3]
CONFIGS = REPO / "configs"
EDS = REPO / "tests" / "data" / "eds"
FAKE_402 = EDS / "ros2_canopen_fake_cia402_slave.eds"
IPOS = EDS / "ros2_canopen_cia402_slave_technosoft_ipos.eds"
E35 = EDS / "canopen_lib_e35.eds"
DS301 = EDS / "canopennode_DS301_profile.eds"
CIA404_SENSOR = EDS / "cia404_ft_sensor.eds"
DRIVE_EDS = CONFIGS / "eds" / "drive.eds"

_BASE = yaml.safe_load((CONFIGS / "rig.yaml").read_text())


def rig_data() -> dict[str, Any]:
    """configs/rig.yaml as plain data (a fresh copy)."""
    return copy.deepcopy(_BASE)


def drives(data: dict[str, Any], **changes: Any) -> dict[str, Any]:
    """``data`` with ``changes`` in the drives' defaults (a value None removes the key's default)."""
    defaults = data["defaults"]["drive"]
    for key, value in changes.items():
        if key == "eds":
            value = str(value)
        defaults[key] = value
    return data


def parse(data: dict[str, Any], source: str = "test.yaml") -> RigConfig:
    """The rig of ``data`` (EDS paths relative to configs/)."""
    return parse_rig(data, source=source, base_dir=str(CONFIGS))


def refusal(data: dict[str, Any]) -> str:
    """The one line loading ``data`` is refused with."""
    with pytest.raises(ConfigError) as info:
        parse(data)
    text = str(info.value)
    assert "\n" not in text and text.startswith("test.yaml: $.")
    return text


def with_io_node(data: dict[str, Any], **changes: Any) -> dict[str, Any]:
    """``data`` with an optional aux node ``io`` (id 8): the CANopenNode CiA 301 device."""
    data["nodes"]["io"] = {
        "role": "aux",
        "bus": "can0",
        "node_id": 8,
        "eds": str(DS301),
        "mandatory": False,
        **changes,
    }
    return data


def sim_of(master: CanopenMaster) -> SimRig:
    """The simulated rig behind a master opened with backend ``sim``."""
    return master.backend.sim  # type: ignore[attr-defined, no-any-return]


def drain(bus: can.BusABC) -> list[can.Message]:
    """Every frame a sniffer bus has queued, now."""
    out = []
    while (msg := bus.recv(0.0)) is not None:
        out.append(msg)
    return out
