"""Supervision: restart keeps the mailbox, limits stop the system safely, no silent death."""

from __future__ import annotations

from typing import Any

import pytest

from visurf.actors import Actor, ActorState, ActorSystem, SimClock, Strategy, SupervisionPolicy
from visurf.errors import ActorError, ActorStoppedError


class Flaky(Actor):
    """Raises on the string "boom"; keeps every other message."""

    def __init__(self, name: str = "flaky") -> None:
        super().__init__(name)
        self.seen: list[Any] = []
        self.starts = 0
        self.failures: list[str] = []
        self.stopped = False

    async def on_start(self) -> None:
        self.starts += 1

    async def on_failure(self, error: BaseException, message: Any) -> None:
        self.failures.append(f"{message}:{error}")

    async def on_stop(self) -> None:
        self.stopped = True

    async def receive(self, message: Any) -> Any:
        if message == "boom":
            raise RuntimeError("tool exploded")
        self.seen.append(message)
        return message


async def test_restart_goes_on_with_queued_messages(clock: SimClock) -> None:
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        a = system.spawn(Flaky())
        for m in (1, "boom", 2, 3):
            a.tell_nowait(m)
        await system.wait_idle()
        assert a.seen == [1, 2, 3]  # nothing queued behind the failure is lost
        assert a.restarts == 1
        assert a.starts == 2
        assert a.failures == ["boom:tool exploded"]
        assert [f.action for f in system.failures] == ["restarted"]


async def test_failed_ask_gets_the_error(system: ActorSystem) -> None:
    a = system.spawn(Flaky())
    with pytest.raises(RuntimeError, match="tool exploded"):
        await a.ask("boom")
    assert await a.ask(5) == 5


async def test_restart_limit_stops_system_and_raises(clock: SimClock) -> None:
    policy = SupervisionPolicy(strategy=Strategy.RESTART, max_restarts=2, window_s=10.0)
    bystander: Flaky | None = None
    with pytest.raises(ActorError, match=r"'flaky' failed in receive") as info:
        async with ActorSystem(clock=clock, supervision=policy, auto_advance=True) as system:
            bystander = Flaky("bystander")
            system.spawn(bystander)
            a = system.spawn(Flaky())
            for _ in range(3):
                a.tell_nowait("boom")
            await system.wait_stopped()
    assert isinstance(info.value.__cause__, RuntimeError)
    assert bystander is not None and bystander.stopped  # on_stop ran for everyone
    assert bystander.state is ActorState.STOPPED
    with pytest.raises(ActorStoppedError):
        bystander.tell_nowait(1)


async def test_stop_strategy_stops_at_first_failure(clock: SimClock) -> None:
    with pytest.raises(ActorError, match="tool exploded"):
        async with ActorSystem(
            clock=clock, supervision=SupervisionPolicy(strategy="stop"), auto_advance=True
        ) as system:
            a = system.spawn(Flaky())
            a.tell_nowait("boom")
            a.tell_nowait(1)
            await system.wait_stopped()
    assert a.seen == []
    assert a.restarts == 0


async def test_wait_idle_reports_failure_instead_of_hanging(clock: SimClock) -> None:
    with pytest.raises(ActorError):
        async with ActorSystem(
            clock=clock, supervision=SupervisionPolicy(strategy="stop"), auto_advance=True
        ) as system:
            a = system.spawn(Flaky())
            a.tell_nowait("boom")
            await system.wait_idle()


class BadStart(Actor):
    async def on_start(self) -> None:
        raise OSError("device missing")


class BadStop(Actor):
    async def on_stop(self) -> None:
        raise OSError("cannot close")


class BadFailureHook(Flaky):
    async def on_failure(self, error: BaseException, message: Any) -> None:
        raise ValueError("hook broke")


async def test_on_start_failure_is_retried_then_stops(clock: SimClock) -> None:
    policy = SupervisionPolicy(max_restarts=2)
    with pytest.raises(ActorError, match="on_start"):
        async with ActorSystem(clock=clock, supervision=policy, auto_advance=True) as system:
            system.spawn(BadStart("cam"))
            await system.wait_stopped()
    assert [f.action for f in system.failures] == ["restarted", "restarted", "stopped system"]


async def test_on_stop_failure_is_recorded_not_fatal(clock: SimClock) -> None:
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        b = system.spawn(BadStop("closer"))
        other = system.spawn(Flaky("other"))
    assert b.state is ActorState.STOPPED and other.state is ActorState.STOPPED
    assert [(f.actor, f.where) for f in system.failures] == [("closer", "on_stop")]


async def test_on_failure_hook_raising_stops_system(clock: SimClock) -> None:
    with pytest.raises(ActorError, match="on_failure"):
        async with ActorSystem(clock=clock, auto_advance=True) as system:
            system.spawn(BadFailureHook()).tell_nowait("boom")
            await system.wait_stopped()


async def test_per_actor_policy_overrides_default(clock: SimClock) -> None:
    async with ActorSystem(
        clock=clock, supervision=SupervisionPolicy(strategy="stop"), auto_advance=True
    ) as system:
        a = system.spawn(Flaky(), supervision=SupervisionPolicy(strategy="restart"))
        a.tell_nowait("boom")
        a.tell_nowait(7)
        await system.wait_idle()
        assert a.seen == [7]


async def test_spawn_rejects_duplicate_names(system: ActorSystem) -> None:
    system.spawn(Flaky())
    with pytest.raises(ValueError, match="already exists"):
        system.spawn(Flaky())


def test_policy_validation() -> None:
    with pytest.raises(ValueError):
        SupervisionPolicy(strategy="ignore")
    with pytest.raises(ValueError, match="max_restarts"):
        SupervisionPolicy(max_restarts=-1)
