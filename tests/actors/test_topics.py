"""Topics with QoS, services, parameters and the simulated clock."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytest

from visurf.actors import Actor, ActorSystem, QoS, SimClock
from visurf.errors import ActorError
from visurf.messages import Pose, Wrench
from visurf.names import Service, Topic

P = Topic("/p", Pose)


class Listener(Actor):
    def __init__(self, name: str, topic: Topic[Pose], qos: QoS) -> None:
        super().__init__(name)
        self.topic, self.qos = topic, qos
        self.got: list[Pose] = []

    async def on_start(self) -> None:
        self.subscribe(self.topic, self.got.append, self.qos)


def pose(i: int) -> Pose:
    return Pose(stamp_s=float(i), position_m=(float(i), 0.0, 0.0))


async def test_latest_value_wins_and_keep_last_n(system: ActorSystem) -> None:
    latest = system.spawn(Listener("latest", P, QoS.latest()))
    keep3 = system.spawn(Listener("keep3", P, QoS.keep_last(3)))
    keepall = system.spawn(Listener("all", P, QoS.keep_last(100)))
    await system.wait_idle()
    for i in range(10):  # published in one go: the subscribers cannot keep up
        system.bus.publish(P, pose(i))
    await system.wait_idle()
    assert [p.stamp_s for p in latest.got] == [9.0]
    assert [p.stamp_s for p in keep3.got] == [7.0, 8.0, 9.0]
    assert len(keepall.got) == 10
    subs = {s.owner: s for s in system.bus.get(P).subscriptions}  # type: ignore[union-attr]
    assert subs["latest"].dropped == 9 and subs["keep3"].dropped == 7 and subs["all"].dropped == 0


async def test_topic_type_is_enforced(system: ActorSystem) -> None:
    system.bus.publish(P, pose(0))
    with pytest.raises(TypeError, match="carries Pose, got Wrench"):
        system.bus.publish(P, Wrench(stamp_s=0.0))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="carries Pose, not Wrench"):
        system.bus.subscribe(Topic("/p", Wrench))
    with pytest.raises(TypeError, match="carries Pose, not Wrench"):
        system.bus.publish(Topic("/p", Wrench), Wrench(stamp_s=0.0))
    with pytest.raises(ValueError, match="start with '/'"):
        Topic("p", Pose)
    with pytest.raises(TypeError, match=r"visurf\.names\.Topic objects"):
        system.bus.publish("/p", pose(0))  # type: ignore[arg-type]


async def test_rate_uses_system_clock(clock: SimClock) -> None:
    async with ActorSystem(clock=clock) as system:
        for i in range(11):
            system.bus.publish(P, pose(i))
            await clock.advance(0.001)
        assert system.bus.get(P).rate_hz() == pytest.approx(1000.0)  # type: ignore[union-attr]


@dataclass(frozen=True, slots=True)
class AddRequest:
    a: int
    b: int


class Adder(Actor):
    async def receive(self, message: Any) -> Any:
        return message.a + message.b


async def test_service_call(system: ActorSystem) -> None:
    adder = system.spawn(Adder("adder"))
    add = Service("/add", AddRequest)
    system.services.advertise(add, adder)
    assert await system.services.call(add, AddRequest(2, 3)) == 5
    with pytest.raises(TypeError, match="takes AddRequest"):
        await system.services.call(add, (2, 3))  # type: ignore[arg-type]
    with pytest.raises(ActorError, match="no service '/sub'; served: /add"):
        await system.services.call(Service("/sub", AddRequest), AddRequest(1, 1))
    with pytest.raises(ValueError, match="already served"):
        system.services.advertise(add, adder)


async def test_parameters_validate_and_notify(system: ActorSystem) -> None:
    params = system.params
    params.preset("/tool/stiffness_n_per_m", 500)  # a launch file sets it first
    assert params.declare("/tool/stiffness_n_per_m", 1000.0, "spring", minimum=0.0) == 500.0
    seen: list[Any] = []
    params.on_change("/tool/stiffness_n_per_m", lambda n, v: seen.append(v))
    params.set("/tool/stiffness_n_per_m", 750)
    with pytest.raises(TypeError, match="takes a number"):
        params.set("/tool/stiffness_n_per_m", "stiff")
    with pytest.raises(ValueError, match=r">= 0\.0"):
        params.set("/tool/stiffness_n_per_m", -1.0)
    assert params.get("/tool/stiffness_n_per_m") == 750.0
    assert seen == [750.0]
    with pytest.raises(KeyError, match="declared: /tool/stiffness_n_per_m"):
        params.get("/nope")


async def test_simclock_fires_in_deadline_order(clock: SimClock) -> None:
    order: list[str] = []

    async def sleeper(tag: str, d: float) -> None:
        await clock.sleep(d)
        order.append(f"{tag}@{clock.now_s():g}")

    async with ActorSystem(clock=clock) as system:
        system.add_task(sleeper("b", 2.0), name="b")
        system.add_task(sleeper("a", 1.0), name="a")
        await clock.advance(1.5)
        assert order == ["a@1"]
        await clock.advance(1.0)
        assert order == ["a@1", "b@2"]
        assert clock.now_s() == pytest.approx(2.5)
    with pytest.raises(ValueError, match="backwards"):
        await clock.advance(-1.0)
