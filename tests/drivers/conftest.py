"""Fixtures for the driver tests: a fresh virtual channel per test, and the
same integration tests on SocketCAN vcan where the kernel has it."""

from __future__ import annotations

import asyncio
import os
import socket
import uuid
from collections.abc import AsyncIterator, Awaitable
from pathlib import Path
from typing import Any, TypeVar

import canopen
import pytest

from visurf.drivers.canopen import CanopenMaster, RigConfig, load_rig, open_device

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
T = TypeVar("T")


def _vcan_skip_reason() -> str | None:
    """Why the vcan variant cannot run here, or None when it can."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN (SocketCAN unsupported)"
    channel = os.environ.get("VISURF_VCAN", "vcan0")
    try:
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as err:
        return f"the kernel has no SocketCAN (AF_CAN: {err.strerror})"
    try:
        sock.bind((channel,))
    except OSError as err:
        return (
            f"no SocketCAN interface {channel} ({err.strerror}); `ip link add {channel} type vcan`"
        )
    finally:
        sock.close()
    return None


@pytest.fixture(autouse=True)
def _quick_notifier(monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep canopen's Notifier receive timeout low so every disconnect is quick."""
    monkeypatch.setattr(canopen.Network, "NOTIFIER_CYCLE", 0.02)


@pytest.fixture
def channel() -> str:
    """A virtual channel name no other test uses."""
    return f"visurf-test-{uuid.uuid4().hex[:12]}"


@pytest.fixture(params=["virtual", "vcan"])
def bus_kind(request: pytest.FixtureRequest) -> str:
    """Run a test on python-can's virtual bus and on SocketCAN vcan."""
    if request.param == "vcan":
        reason = _vcan_skip_reason()
        if reason is not None:
            pytest.skip(f"vcan variant skipped: {reason}")
    return str(request.param)


def on_bus(rig: RigConfig, bus_kind: str, channel: str) -> RigConfig:
    """``rig`` moved onto fresh virtual channels, or onto vcan."""
    for i, bus in enumerate(rig.buses):
        if bus_kind == "vcan":
            rig = rig.with_bus(
                bus.name, interface="socketcan", channel=os.environ.get("VISURF_VCAN", "vcan0")
            )
        else:
            rig = rig.with_bus(bus.name, interface="virtual", channel=f"{channel}-{i}")
    return rig


def _lenient(rig: RigConfig) -> RigConfig:
    """Timeouts that a loaded 2-core test machine cannot trip by accident.

    Quick boot / state timeouts keep failing tests fast; the heartbeat consumer
    times (the master's of the nodes, the drives' of the master) and the
    PDO-miss limit are generous so a scheduler stall of a few hundred ms never
    reads as a lost node or a dead master (tests that want a fault inject one).
    """
    return rig.replace(
        boot_timeout_s=1.0,
        state_timeout_s=1.0,
        heartbeat_consumer_ms=1000,
        pdo_miss_limit=250,
    ).with_dead_master_ms(3000)


@pytest.fixture
def rig(bus_kind: str, channel: str) -> RigConfig:
    """The default rig (configs/rig.yaml) on this test's bus, with quick timeouts."""
    return on_bus(_lenient(load_rig(CONFIGS / "rig.yaml")), bus_kind, channel)


@pytest.fixture
async def stepped(rig: RigConfig) -> AsyncIterator[CanopenMaster]:
    """A booted master on the simulated rig, cycles driven by the test (``step``)."""
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        yield master


@pytest.fixture
async def clocked(rig: RigConfig) -> AsyncIterator[CanopenMaster]:
    """A booted master on the simulated rig with the cycle clock thread running."""
    async with open_device(rig, notifier_cycle_s=0.02) as master:
        yield master


async def _stepping(master: CanopenMaster, awaitable: Awaitable[T], max_cycles: int = 500) -> T:
    """Await ``awaitable`` while stepping ``master`` one cycle at a time."""
    result: list[Any] = []
    errors: list[Exception] = []

    async def wait() -> None:
        try:
            result.append(await awaitable)
        except Exception as err:  # re-raised below, unwrapped from the task group
            errors.append(err)

    async with asyncio.TaskGroup() as group:
        task = group.create_task(wait())
        for _ in range(max_cycles):
            if task.done():
                break
            master.step()
            for _ in range(4):
                await asyncio.sleep(0)
        else:
            task.cancel()
            raise AssertionError(f"not done after {max_cycles} cycles")
    if errors:
        raise errors[0]
    return result[0]


@pytest.fixture
def stepping() -> Any:
    """``await stepping(master, awaitable)``: await while stepping the master's cycles."""
    return _stepping


@pytest.fixture
def rig_on_bus(bus_kind: str, channel: str) -> Any:
    """``rig_on_bus(rig)``: a rig moved onto this test's bus(es)."""

    def move(rig: RigConfig) -> RigConfig:
        return on_bus(_lenient(rig), bus_kind, channel)

    return move
