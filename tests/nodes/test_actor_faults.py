"""Fault tests: a tool actor that raises, a full mailbox, an ask timeout; nothing lost."""

from __future__ import annotations

import asyncio
from typing import Any, ClassVar

import pytest

from visurf import names
from visurf.actors import (
    ActorSystem,
    QoS,
    SimClock,
    Strategy,
    SupervisionPolicy,
)
from visurf.errors import ActorError, AskTimeoutError, MailboxFullError
from visurf.forms import flat_patch
from visurf.messages import DeformRequest, Pose, SelectTool
from visurf.nodes import FormActor, ToolActor
from visurf.tools import ContactInfo, DeformResult, Locus, PushSpec, default_registry


class GlitchTool:
    """A user tool whose collision test raises on its first ``fail_times`` calls."""

    kind: ClassVar[str] = "glitch"

    def __init__(self, fail_times: int = 1) -> None:
        self.fail_times = fail_times
        self.calls = 0

    def spec(self) -> dict[str, Any]:
        return {"kind": "glitch", "fail_times": self.fail_times}

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        self.calls += 1
        if self.calls <= self.fail_times:
            raise RuntimeError("sensor glitch")
        return ContactInfo(False)

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        return DeformResult(form, (), False)


def registry() -> Any:
    reg = default_registry(entry_points=False)
    reg.register("glitch", GlitchTool)
    return reg


def push(seq: int, x: float = 0.0) -> DeformRequest:
    return DeformRequest(float(seq), "plate", PushSpec(), (x, 0.0, 0.002), seq=seq)


async def test_tool_actor_that_raises_is_restarted_and_form_is_untouched(clock: SimClock) -> None:
    reg = registry()
    async with ActorSystem(clock=clock, auto_advance=True) as system:
        form = FormActor("plate", flat_patch(12, 12, size_m=(0.2, 0.2)), registry=reg)
        hand = ToolActor("hand", {"kind": "push"}, ["plate"], registry=reg)
        system.spawn(form)
        system.spawn(hand)
        contacts = system.bus.subscribe(names.CONTACT, qos=QoS(100))
        await system.wait_idle()
        system.bus.publish(names.POSE, Pose(0.0, (0.0, 0.0, 0.001)))  # a real push: v1
        await system.wait_idle()
        pushed = form.form
        await hand.ask(SelectTool(0.1, {"kind": "glitch", "fail_times": 1}))
        system.bus.publish(names.POSE, Pose(0.2, (0.0, 0.0, 0.001)))  # raises in collide
        await system.wait_idle()
        assert hand.restarts == 1
        system.bus.publish(names.POSE, Pose(0.3, (0.0, 0.0, 0.001)))  # works again
        await system.wait_idle()
        assert [c.stamp_s for c in contacts.drain()] == [0.0, 0.3]
        assert form.version == 1 and form.form is pushed  # the crash did not touch it
        assert [(f.actor, f.action) for f in system.failures] == [("hand", "restarted")]


async def test_tool_actor_failing_for_good_stops_system_safely(clock: SimClock) -> None:
    reg = registry()
    policy = SupervisionPolicy(strategy=Strategy.RESTART, max_restarts=2)
    with pytest.raises(ActorError, match="'hand' failed in receive: RuntimeError: sensor glitch"):
        async with ActorSystem(clock=clock, supervision=policy, auto_advance=True) as system:
            form = FormActor("plate", flat_patch(12, 12, size_m=(0.2, 0.2)), registry=reg)
            hand = ToolActor("hand", {"kind": "glitch", "fail_times": 99}, ["plate"], registry=reg)
            system.spawn(form)
            system.spawn(hand)
            await form.ask(push(1))
            for i in range(5):
                system.bus.publish(names.POSE, Pose(float(i), (0.0, 0.0, 0.001)))
                await asyncio.sleep(0)
            await system.wait_stopped()
    assert form.version == 1  # the form actor stopped cleanly with its state intact
    assert hand.restarts == 2


class GatedForm(FormActor):
    """A form actor whose deformations wait for a gate (a slow deformation)."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.gate = asyncio.Event()

    async def receive(self, message: Any) -> Any:
        await self.gate.wait()
        return await super().receive(message)


async def test_full_mailbox_blocks_or_rejects_and_loses_nothing(system: ActorSystem) -> None:
    form = GatedForm("plate", flat_patch(12, 12, size_m=(0.2, 0.2)), mailbox_capacity=2)
    system.spawn(form)
    await system.wait_idle()
    form.tell_nowait(push(1))
    await asyncio.sleep(0)  # request 1 is in hand, waiting at the gate
    form.tell_nowait(push(2, x=0.05))
    form.tell_nowait(push(3, x=-0.05))
    with pytest.raises(MailboxFullError, match="mailbox full"):
        form.tell_nowait(push(4, x=0.025))
    sender = asyncio.ensure_future(form.tell(push(4, x=0.025)))  # waits for room
    await asyncio.sleep(0)
    assert not sender.done()
    form.gate.set()
    await sender
    await system.wait_idle()
    assert form.version == 4  # every request applied, none dropped


async def test_ask_timeout_withdraws_only_that_request(system: ActorSystem) -> None:
    form = GatedForm("plate", flat_patch(12, 12, size_m=(0.2, 0.2)), mailbox_capacity=8)
    system.spawn(form)
    states = system.bus.subscribe(names.form_state("plate"), qos=QoS(100))
    await system.wait_idle()
    form.tell_nowait(push(1))
    with pytest.raises(AskTimeoutError, match=r"no reply within 0\.5 s"):
        await form.ask(push(2, x=0.05), timeout_s=0.5)
    form.tell_nowait(push(3, x=-0.05))
    form.gate.set()
    await system.wait_idle()
    # 1 and 3 applied in order; 2, whose asker gave up, was withdrawn
    assert [s.version for s in states.drain()] == [0, 1, 2]
    assert (await form.ask(push(2, x=0.05))).version == 3
