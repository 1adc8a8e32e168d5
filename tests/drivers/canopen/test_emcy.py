"""EMCY names come from canopen's table (no second one here); the code is always kept."""

from __future__ import annotations

import canopen.emcy

from visurf.drivers.canopen import EmcyRecord, describe_emcy
from visurf.errors import DeviceError, DriveFaultError, EmergencyError


def test_the_names_are_canopens_for_every_class() -> None:
    for code, _mask, name in canopen.emcy.EmcyError.DESCRIPTIONS:
        assert describe_emcy(code) == name
    assert describe_emcy(0x2310) == "Current" and describe_emcy(0x8611) == "Monitoring"
    assert describe_emcy(0x0000) == "Error Reset / No Error"


def test_a_record_names_node_code_class_register_and_data() -> None:
    record = EmcyRecord("axis_z", 0x3210, 0x04, b"\x00\x01\x02\x03\x04")
    assert str(record) == (
        "node axis_z sent EMCY 0x3210 (Voltage), error register 0x04, data 0001020304"
    )


def test_device_errors_keep_the_code() -> None:
    err = EmergencyError("node x sent EMCY 0x2310", code=0x2310, register=0x02, node="x")
    assert isinstance(err, DeviceError) and (err.code, err.register, err.node) == (0x2310, 2, "x")
    assert DriveFaultError("drive in FAULT").code is None
    assert DriveFaultError("drive in FAULT", code=0x7121).code == 0x7121
