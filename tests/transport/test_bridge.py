"""Topics, liveliness, services and parameters between two bridged actor systems."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

import msgspec
import pytest

from visurf import names
from visurf.actors import Actor, ActorSystem, QoS
from visurf.errors import ActorError, AskTimeoutError
from visurf.forms import flat_patch
from visurf.messages import FormState, NodeStatus, Pose, UndoRequest
from visurf.transport import Bridge


async def _until(check: Callable[[], Any], timeout_s: float = 10.0) -> Any:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not (value := check()):
        assert loop.time() < deadline, "timed out"
        await asyncio.sleep(0.01)
    return value


async def test_a_topic_crosses_to_a_subscriber_in_another_process_typed_and_exact(peers) -> None:
    async with peers("device", "modeller") as [(dev, _), (mod, _)]:
        got = mod.bus.subscribe(names.POSE, QoS(100))
        pose = Pose(1 / 3, (0.1 + 0.2, -1e-300, 2.0**60), (0.0, 0.0, 0.0, 1.0))

        def sent() -> bool:
            dev.bus.publish(names.POSE, pose)  # best effort: until the link is up
            return got.pending() > 0

        await _until(sent)
        assert got.pop() == pose  # the same value, bit for bit


async def test_the_latest_form_state_reaches_a_late_subscriber(peers) -> None:
    async with peers("modeller", "viewer") as [(mod, _), (view, _)]:
        topic = names.form_state("plate")
        for version in (1, 2):
            mod.bus.publish(topic, FormState(0.0, "plate", version, flat_patch(4, 4)))
        await asyncio.sleep(0.3)
        late = view.bus.subscribe(topic, QoS.latest())
        state = await _until(late.latest)
        assert state.version == 2 and state.form == flat_patch(4, 4)


async def test_a_wrong_type_or_schema_version_on_a_topic_is_refused(peers) -> None:
    async with peers("a", "b") as [(_, bridge_a), (sys_b, bridge_b)]:
        got = sys_b.bus.subscribe(names.POSE, QoS(100))
        pose = {"stamp_s": 0.0, "position_m": [0.0, 0.0, 0.0]}
        bad = [
            msgspec.msgpack.encode(("Pose", 2, pose)),  # another schema version
            msgspec.msgpack.encode(("Wrench", 1, {"stamp_s": 0.0})),  # another type
            b"\x93\x01",  # not an envelope
        ]
        publisher = bridge_a.session.declare_publisher("visurf/device/pose")

        def refused() -> bool:
            for data in bad:
                publisher.put(data)
            return bridge_b.refused >= 3

        await _until(refused)
        assert got.pending() == 0  # nothing of it reached a subscriber


class _Undo(Actor):
    async def receive(self, message: Any) -> Any:
        if isinstance(message, UndoRequest) and message.form_id:
            return FormState(message.stamp_s, message.form_id, 7, flat_patch(4, 4))
        raise ValueError(f"cannot undo {message!r}")


async def test_a_service_is_called_across_processes_with_a_timeout(peers) -> None:
    service = names.Service("/forms/plate/undo", UndoRequest)
    async with peers("server", "client") as [(server, bridge), (client, _)]:
        actor = server.spawn(_Undo("undo"))
        server.services.advertise(service, actor)
        bridge.sync()
        reply = None
        for _ in range(50):  # until the queryable's declaration has reached the client
            try:
                reply = await client.services.call(service, UndoRequest(1.0, "plate"), 0.2)
                break
            except AskTimeoutError:
                continue
        assert reply == FormState(1.0, "plate", 7, flat_patch(4, 4))
        with pytest.raises(ActorError, match="ValueError: cannot undo"):
            await client.services.call(service, UndoRequest(2.0, ""))
        missing = names.Service("/forms/nothing/undo", UndoRequest)
        with pytest.raises(ActorError, match=r"no process answered within 0\.3 s"):
            await client.services.call(missing, UndoRequest(1.0, "x"), timeout_s=0.3)


async def test_parameters_are_read_and_set_in_the_process_that_declares_them(peers) -> None:
    async with peers("modeller", "cli") as [(mod, _), (_cli, bridge)]:
        hardness = names.hardness("plate")
        mod.params.declare(hardness, 2.0)
        await asyncio.sleep(0.3)  # the queryable's declaration reaches the other side
        assert await bridge.get_param(hardness.name) == 2.0
        assert await bridge.set_param(hardness.name, 3.5) == 3.5
        assert mod.params.get(hardness) == 3.5
        with pytest.raises(ValueError, match=r"must be >= 0\.0"):
            await bridge.set_param(hardness.name, -1.0)
        assert mod.params.get(hardness) == 3.5  # a refused value changes nothing
        with pytest.raises(KeyError, match="no process declares"):
            await bridge.get_param("/nobody/here", timeout_s=0.3)


class _Idle(Actor):
    pass


async def test_a_peer_lost_and_back_is_seen_through_its_nodes_liveliness(peers, tmp_path) -> None:
    from visurf.transport import Endpoints, open_session, socket_endpoint

    async with peers("device") as [(dev, _)]:
        events = dev.bus.subscribe(names.NODES, QoS(100))
        for attempt in ("first", "second"):
            session = open_session(
                Endpoints(
                    listen=(socket_endpoint(tmp_path, "modeller"),),
                    connect=(socket_endpoint(tmp_path, "device"),),
                )
            )
            async with ActorSystem() as mod:
                mod.spawn(_Idle("hand"))
                bridge = Bridge(mod, session, "modeller")
                bridge.start()
                seen = await _until(events.drain)
                assert NodeStatus(seen[0].stamp_s, "modeller", "hand", True) in seen, attempt
                bridge.close()
                session.close()  # the link is lost
                seen = await _until(events.drain)
                assert [(s.node, s.alive) for s in seen] == [("hand", False)], attempt
