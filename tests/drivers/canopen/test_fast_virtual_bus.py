"""The cycle thread's fast paths: the cheaper virtual bus, and late reads of
TPDOs that were queued in time."""

from __future__ import annotations

import queue
import time
import uuid
from collections.abc import Iterator

import can
import pytest
from can.interfaces.virtual import VirtualBus

from visurf.drivers.canopen import (
    CanopenMaster,
    FastVirtualBus,
)


@pytest.fixture
def buses() -> Iterator[tuple[FastVirtualBus, VirtualBus, VirtualBus]]:
    channel = f"vbus-{uuid.uuid4().hex[:12]}"
    fast, plain, other = FastVirtualBus(channel), VirtualBus(channel), VirtualBus(channel)
    yield fast, plain, other
    for bus in (fast, plain, other):
        bus.shutdown()


def _frame(can_id: int = 0x181, data: bytes = b"\x01\x02\x03") -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False)


def test_a_fast_bus_and_plain_virtual_buses_hear_each_other(
    buses: tuple[FastVirtualBus, VirtualBus, VirtualBus],
) -> None:
    fast, plain, other = buses
    fast.send(_frame(0x181, b"\xaa\xbb"))
    for bus in (plain, other):
        got = bus.recv(1.0)
        assert got is not None
        assert (got.arbitration_id, bytes(got.data), got.dlc) == (0x181, b"\xaa\xbb", 2)
        assert got.is_rx and not got.is_extended_id and got.channel == fast.channel_id
    assert fast.recv(0.0) is None  # not its own frame
    plain.send(_frame(0x201, b"\x05"))
    got = fast.recv(1.0)
    assert got is not None and got.arbitration_id == 0x201 and bytes(got.data) == b"\x05"


def test_every_receiver_gets_its_own_copy_of_the_frame(
    buses: tuple[FastVirtualBus, VirtualBus, VirtualBus],
) -> None:
    fast, plain, other = buses
    sent = _frame(0x181, b"\x01\x02")
    fast.send(sent)
    first, second = plain.recv(1.0), other.recv(1.0)
    assert first is not None and second is not None
    first.data[0] = 0xFF
    assert bytes(second.data) == b"\x01\x02"
    assert bytes(sent.data) == b"\x01\x02"
    assert first.timestamp == second.timestamp > 0


def test_own_frames_only_when_asked_and_a_closed_bus_says_so() -> None:
    channel = f"vbus-{uuid.uuid4().hex[:12]}"
    bus = FastVirtualBus(channel, receive_own_messages=True)
    bus.send(_frame())
    got = bus.recv(1.0)
    assert got is not None and not got.is_rx
    bus.shutdown()
    with pytest.raises(can.CanOperationError, match="closed"):
        bus.send(_frame())


def test_a_bounded_receive_queue_is_kept_and_overflow_is_reported() -> None:
    channel = f"vbus-{uuid.uuid4().hex[:12]}"
    bounded, sender = FastVirtualBus(channel, rx_queue_size=1), FastVirtualBus(channel)
    try:
        assert isinstance(bounded.queue, queue.Queue)
        assert isinstance(sender.queue, queue.SimpleQueue)
        sender.send(_frame(), timeout=0.01)
        with pytest.raises(can.CanOperationError, match="one or more recipients"):
            sender.send(_frame(), timeout=0.01)
    finally:
        bounded.shutdown()
        sender.shutdown()


async def test_virtual_rigs_run_on_the_fast_bus(clocked: CanopenMaster, bus_kind: str) -> None:
    kinds = {type(network.bus) for network in clocked.engine.networks}
    assert kinds == (
        {FastVirtualBus} if bus_kind == "virtual" else {can.interfaces.socketcan.SocketcanBus}
    )


async def test_tpdos_already_queued_count_when_the_cycle_thread_reads_them_late(
    stepped: CanopenMaster,
) -> None:
    """A cycle thread that reached its wait after the deadline (preempted, say)
    still takes the TPDOs that were on the bus in time."""
    engine = stepped.engine
    network = engine.networks[0]
    assert network.notifier is not None
    network.notifier.stop(network.NOTIFIER_SHUTDOWN_TIMEOUT)
    engine.direct_receive = True
    engine.service = stepped.backend.start_lockstep()  # type: ignore[attr-defined]
    try:
        period = stepped.rig.cycle_s
        for k in range(3):
            # the cycle "started" two periods ago: its TPDO wait is long over
            sample = engine.run_cycle(1000 + k, time.monotonic() - 2 * period)
            assert sample.complete
    finally:
        stepped.stop_clock()
