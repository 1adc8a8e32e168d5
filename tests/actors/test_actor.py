"""Actor mechanics: tell/ask, timeouts, stopped actors, overflow policies."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from visurf.actors import Actor, ActorState, ActorSystem, OverflowPolicy, SimClock
from visurf.errors import ActorStoppedError, AskTimeoutError, MailboxFullError


class Recorder(Actor):
    """Keeps every message; replies with its double for ints."""

    def __init__(self, name: str = "rec", **kw: Any) -> None:
        super().__init__(name, **kw)
        self.seen: list[Any] = []
        self.gate: asyncio.Event | None = None
        self.entered = asyncio.Event()

    async def receive(self, message: Any) -> Any:
        self.entered.set()
        if self.gate is not None:
            await self.gate.wait()
        self.seen.append(message)
        return message * 2 if isinstance(message, int) else None


class Sleeper(Actor):
    """Takes ``delay_s`` of simulated time per message."""

    def __init__(self, delay_s: float) -> None:
        super().__init__("sleeper")
        self.delay_s = delay_s

    async def receive(self, message: Any) -> Any:
        await self.clock.sleep(self.delay_s)
        return message


async def test_tell_then_ask_keep_order(system: ActorSystem) -> None:
    rec = system.spawn(Recorder())
    for i in range(5):
        await rec.tell(i)
    assert await rec.ask(10) == 20
    assert rec.seen == [0, 1, 2, 3, 4, 10]


async def test_ask_timeout_uses_clock_and_names_actor(clock: SimClock) -> None:
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        slow = system.spawn(Sleeper(delay_s=5.0))
        t0 = clock.now_s()
        with pytest.raises(AskTimeoutError, match="sleeper"):
            await slow.ask("x", timeout_s=0.5)
        # simulated time moved by the timeout, not by the 5 s handler
        assert clock.now_s() - t0 == pytest.approx(0.5)
        assert await slow.ask("y", timeout_s=10.0) == "y"


async def test_ask_to_stopped_actor_fails_at_once(system: ActorSystem) -> None:
    rec = system.spawn(Recorder())
    assert await rec.ask(1) == 2
    rec.stop()
    await system.wait_idle()
    assert rec.state is ActorState.STOPPED
    with pytest.raises(ActorStoppedError, match="rec"):
        await rec.ask(1)
    with pytest.raises(ActorStoppedError):
        rec.tell_nowait(1)


async def test_pending_asks_fail_when_actor_stops(system: ActorSystem) -> None:
    rec = system.spawn(Recorder())
    rec.gate = asyncio.Event()
    first = asyncio.ensure_future(rec.ask(1, timeout_s=100))
    await rec.entered.wait()
    second = asyncio.ensure_future(rec.ask(2, timeout_s=100))
    for _ in range(3):
        await asyncio.sleep(0)
    rec.stop()
    rec.gate.set()
    assert await first == 2  # the message in hand completes
    with pytest.raises(ActorStoppedError, match="before handling"):
        await second


async def test_reject_policy_raises_and_keeps_queue(system: ActorSystem) -> None:
    rec = system.spawn(Recorder(mailbox_capacity=2, overflow=OverflowPolicy.REJECT))
    rec.gate = asyncio.Event()
    rec.tell_nowait(0)
    await rec.entered.wait()  # the actor takes message 0 and waits at the gate
    rec.tell_nowait(1)
    rec.tell_nowait(2)
    with pytest.raises(MailboxFullError, match="mailbox full"):
        rec.tell_nowait(3)
    assert rec.rejected == 1
    rec.gate.set()
    await system.wait_idle()
    assert rec.seen == [0, 1, 2]


async def test_drop_oldest_policy_counts_and_fails_dropped_ask(system: ActorSystem) -> None:
    rec = system.spawn(Recorder(mailbox_capacity=2, overflow=OverflowPolicy.DROP_OLDEST))
    rec.gate = asyncio.Event()
    rec.tell_nowait(0)
    await rec.entered.wait()
    dropped_ask = asyncio.ensure_future(rec.ask(1, timeout_s=100))
    for _ in range(3):
        await asyncio.sleep(0)
    rec.tell_nowait(2)
    rec.tell_nowait(3)  # drops the ask for 1
    with pytest.raises(MailboxFullError, match="dropped"):
        await dropped_ask
    rec.gate.set()
    await system.wait_idle()
    assert rec.seen == [0, 2, 3]
    assert rec.dropped == 1


async def test_block_policy_applies_backpressure_without_loss(system: ActorSystem) -> None:
    rec = system.spawn(Recorder(mailbox_capacity=1, overflow=OverflowPolicy.BLOCK))
    rec.gate = asyncio.Event()
    rec.tell_nowait(0)
    await rec.entered.wait()
    rec.tell_nowait(1)
    with pytest.raises(MailboxFullError):
        rec.tell_nowait(2)
    sender = asyncio.ensure_future(rec.tell(2))
    await asyncio.sleep(0)
    assert not sender.done()  # blocked: the mailbox is full
    rec.gate.set()
    await sender
    await system.wait_idle()
    assert rec.seen == [0, 1, 2]


async def test_blocked_ask_times_out(system: ActorSystem) -> None:
    rec = system.spawn(Recorder(mailbox_capacity=1, overflow=OverflowPolicy.BLOCK))
    rec.gate = asyncio.Event()
    rec.tell_nowait(0)
    await rec.entered.wait()
    rec.tell_nowait(1)
    with pytest.raises(AskTimeoutError, match="stayed full"):
        await rec.ask(2, timeout_s=0.2)
    rec.gate.set()
    await system.wait_idle()
    assert rec.seen == [0, 1]


def test_bad_construction_is_rejected() -> None:
    with pytest.raises(ValueError, match="mailbox_capacity"):
        Recorder(mailbox_capacity=0)
    with pytest.raises(ValueError, match="name"):
        Actor("")
