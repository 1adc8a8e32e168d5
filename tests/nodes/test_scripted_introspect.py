"""The scripted pose source and introspection."""

from __future__ import annotations

from typing import Any

import pytest

from visurf import names
from visurf.actors import (
    Actor,
    ActorSystem,
    QoS,
    SimClock,
    format_info,
    introspect,
)
from visurf.messages import Pose, SelectTool
from visurf.nodes import ScriptedPoseSource, SelectEvent, Waypoint
from visurf.tools import CurvingSpec, PushSpec


class Hand(Actor):
    def __init__(self) -> None:
        super().__init__("hand")
        self.poses: list[Pose] = []
        self.selected: list[tuple[float, dict[str, Any]]] = []

    async def on_start(self) -> None:
        self.subscribe(names.POSE, self.poses.append, QoS.keep_last(1000))

    async def receive(self, message: Any) -> Any:
        assert isinstance(message, SelectTool)
        self.selected.append((self.clock.now_s(), message.tool))


async def test_trajectory_is_played_on_the_device_topics(clock: SimClock) -> None:
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        hand = system.spawn(Hand())
        wrenches = system.bus.subscribe(names.WRENCH, qos=QoS(1000))
        src = ScriptedPoseSource(
            "script",
            [Waypoint(0.0, (0.0, 0.0, 1.0)), Waypoint(1.0, (1.0, 0.0, 0.0))],
            rate_hz=10.0,
            events=[SelectEvent(0.5, "hand", CurvingSpec())],
        )
        system.spawn(src)
        await system.wait_idle()
        assert not src.working
    # 11 poses at 0.0, 0.1, ... 1.0 s of simulated time, linearly interpolated
    assert [round(p.stamp_s, 9) for p in hand.poses] == [round(0.1 * i, 9) for i in range(11)]
    assert hand.poses[5].position_m == pytest.approx((0.5, 0.0, 0.5))
    assert hand.poses[-1].position_m == (1.0, 0.0, 0.0)
    assert wrenches.pending() == 11  # the driver's other topic, zero for a script
    assert hand.selected == [(pytest.approx(0.5), CurvingSpec())]


def test_trajectory_validation() -> None:
    with pytest.raises(ValueError, match="at least 2 waypoints"):
        ScriptedPoseSource("s", [Waypoint(0.0, (0.0, 0.0, 0.0))])
    with pytest.raises(ValueError, match=r"must increase \(t_s\[0\]=1.0 >= t_s\[1\]=1.0\)"):
        ScriptedPoseSource("s", [Waypoint(1.0, (0, 0, 0)), Waypoint(1.0, (0, 0, 0))])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unit quaternion"):
        ScriptedPoseSource(
            "s",
            [Waypoint(0.0, (0, 0, 0), (0, 0, 0, 0)), Waypoint(1.0, (0, 0, 0))],  # type: ignore[arg-type]
        )


async def test_introspection_lists_nodes_topics_depths(clock: SimClock) -> None:
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        hand = system.spawn(Hand())
        await system.wait_idle()
        for i in range(5):
            system.bus.publish(names.POSE, Pose(i * 0.002, (0.0, 0.0, 0.0)))
            await clock.advance(0.002)
        hand.tell_nowait(SelectTool(0.0, PushSpec()))
        info = introspect(system)
    node = next(n for n in info.nodes if n.name == "hand")
    assert node.kind == "Hand" and node.mailbox_capacity == 256
    topic = next(t for t in info.topics if t.name == names.POSE.name)
    assert topic.published == 5 and topic.rate_hz == pytest.approx(500.0)
    assert topic.subscribers[0].owner == "hand" and topic.subscribers[0].depth == 1000
    text = format_info(info)
    assert "/device/pose" in text and "hand" in text
