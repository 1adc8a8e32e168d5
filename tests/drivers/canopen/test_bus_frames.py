"""Receive paths that take frames of any length: the guarded network, the TPDO
length check, the simulated drives' SDO server."""

from __future__ import annotations

import logging
from typing import Any

import can
import pytest

from visurf.drivers.canopen import CanopenMaster, open_device
from visurf.drivers.canopen._frames import MalformedFrame, Service, frame_rule
from visurf.drivers.canopen._network import GuardedNetwork
from visurf.errors import NodeTimeoutError

#: A drive's TPDO1 (statusword, position): OPERATION ENABLED (CiA 402: 0x0027), at 0.
ENABLED = bytes([0x27, 0x00, 0, 0, 0, 0])
# (COB-ID, a length its protocol allows, a length it does not, the service)
RULES = [
    (0x000, 2, 1, Service.NMT),
    (0x080, 0, 2, Service.SYNC),
    (0x080, 1, 8, Service.SYNC),
    (0x081, 8, 7, Service.EMCY),
    (0x0FF, 8, 0, Service.EMCY),
    (0x100, 6, 8, Service.TIME),
    (0x581, 8, 4, Service.SDO_TX),
    (0x601, 8, 0, Service.SDO_RX),
    (0x67F, 8, 3, Service.SDO_RX),
    (0x701, 1, 0, Service.HEARTBEAT),
    (0x77F, 1, 2, Service.HEARTBEAT),
    (0x7E5, 8, 1, Service.LSS),
]


@pytest.fixture
def network(channel: str) -> Any:
    bus = can.Bus(interface="virtual", channel=channel)
    net = GuardedNetwork(bus, "can0")
    yield net
    bus.shutdown()


@pytest.mark.parametrize(("can_id", "good", "bad", "service"), RULES)
def test_a_frame_breaking_its_rule_is_reported_and_never_dispatched(
    network: GuardedNetwork, can_id: int, good: int, bad: int, service: Service
) -> None:
    got: list[int] = []
    reported: list[MalformedFrame] = []
    network.subscribe(can_id, lambda i, data, t: got.append(len(data)))
    network.malformed_listeners.append(reported.append)
    network.notify(can_id, bytearray(bad), 0.0)
    network.notify(can_id, bytearray(good), 0.0)
    assert got == [good]
    assert [(f.can_id, f.service, len(f.data)) for f in reported] == [(can_id, service, bad)]
    line = reported[0].describe()
    assert f"0x{can_id:03X}" in line and f"with {bad} data bytes" in line
    assert "expected" in line and network.malformed_frames == 1


def test_pdo_ids_and_unused_ids_have_no_rule() -> None:
    assert frame_rule(0x181) is None and frame_rule(0x57F) is None  # PDOs: as mapped
    assert frame_rule(0x680) is None and frame_rule(0x7FF) is None
    assert frame_rule(0x1FFFFFFF) is None  # 29-bit
    rule = frame_rule(0x705)
    assert rule is not None and (rule.node_id, rule.expected()) == (5, "1 byte")


def test_a_raising_handler_is_logged_and_the_others_still_run(
    network: GuardedNetwork, caplog: pytest.LogCaptureFixture
) -> None:
    got: list[bytes] = []

    def broken(can_id: int, data: bytearray, t: float) -> None:
        raise ValueError("a bug in a handler")

    network.subscribe(0x701, broken)
    network.subscribe(0x701, lambda i, data, t: got.append(bytes(data)))
    with caplog.at_level(logging.ERROR):
        network.notify(0x701, bytearray(b"\x05"), 0.0)  # never raises
    assert got == [b"\x05"]
    assert network.handler_errors == 1
    record = next(r for r in caplog.records if "raised; the frame is dropped" in r.getMessage())
    assert record.exc_info is not None  # a bug: with its traceback


def test_a_burst_is_logged_once_a_second_with_the_count(
    network: GuardedNetwork, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING):
        for _ in range(1000):
            network.notify(0x085, bytearray(3), 0.0)
    lines = [r for r in caplog.records if "EMCY frame 0x085" in r.getMessage()]
    assert len(lines) == 1 and network.malformed_frames == 1000


def test_error_remote_and_29_bit_frames_are_not_dispatched(network: GuardedNetwork) -> None:
    got: list[int] = []
    network.subscribe(0x181, lambda i, data, t: got.append(i))
    network.receive(can.Message(arbitration_id=0x181, data=b"\x00" * 6, is_extended_id=True))
    network.receive(can.Message(arbitration_id=0x181, is_remote_frame=True, is_extended_id=False))
    network.receive(can.Message(arbitration_id=0x181, is_error_frame=True, is_extended_id=False))
    network.receive(can.Message(arbitration_id=0x181, data=b"\x00" * 6, is_extended_id=False))
    assert got == [0x181]
    assert (network.extended_frames, network.error_frames) == (1, 1)


async def test_a_tpdo_of_the_wrong_length_is_no_fresh_data(rig: Any, stepping: Any) -> None:
    async with open_device(
        rig.replace(pdo_miss_limit=5), clock=False, notifier_cycle_s=0.02
    ) as master:
        await stepping(master, master.enable())
        sim = master.backend.sim  # type: ignore[attr-defined]
        injector = can.Bus(interface="virtual", channel=rig.buses[0].channel)
        try:
            # the drive's own TPDO is lost; a frame of the right length stands in for it
            sim.drop_frames("axis_y", 1)
            injector.send(can.Message(arbitration_id=0x182, data=ENABLED, is_extended_id=False))
            assert master.step(wait_s=0.05).complete
            # one of the wrong length does not, however many come
            for _ in range(6):
                sim.drop_frames("axis_y", 1)
                for data in (b"", ENABLED[:5], ENABLED + b"\x00", ENABLED + b"\x00\x00"):
                    injector.send(
                        can.Message(arbitration_id=0x182, data=data, is_extended_id=False)
                    )
                sample = master.step(wait_s=0.05)
                assert not sample.complete
        finally:
            injector.shutdown()
        assert isinstance(master.fault, NodeTimeoutError)
        assert "axis_y (id 2 on bus can0) sent no TPDO for 5 cycles" in sample.reason
        assert master.status().malformed_frames == 24


async def test_segmented_sdo_transfers_still_work_on_the_simulated_drive(
    stepped: CanopenMaster,
) -> None:
    remote = stepped.engine.drives[0].remote
    remote.sdo.download(0x1017, 0, b"\x2c\x01", force_segment=True)  # 300 ms, segmented
    assert remote.sdo.upload(0x1017, 0) == b"\x2c\x01"
