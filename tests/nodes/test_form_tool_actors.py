"""Form and tool actors: deform in order, all-or-nothing, undo/redo, persistence, contact."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from visurf import names
from visurf.actors import ActorSystem, QoS, WallClock
from visurf.errors import FormatError
from visurf.forms import flat_patch
from visurf.messages import (
    Contact,
    DeformRejected,
    DeformRequest,
    FormState,
    Pose,
    RedoRequest,
    RestoreFormRequest,
    SaveFormRequest,
    SelectTool,
    UndoRequest,
)
from visurf.nodes import (
    FormActor,
    ToolActor,
    WarmUp,
)
from visurf.tools import (
    DeformResult,
    Locus,
    ProcessStep,
    PushSpec,
    PushTool,
    TrowelSpec,
    apply_step,
    default_registry,
)

PUSH = {"kind": "push"}


def plate() -> Any:
    return flat_patch(12, 12, size_m=(0.2, 0.2))


def request(
    seq: int, z: float = 0.002, x: float = 0.0, tool: dict[str, Any] = PUSH
) -> DeformRequest:
    """A push whose 5 mm tip centre is ``z`` above the plate (penetration 5 mm - z)."""
    return DeformRequest(float(seq), "plate", dict(tool), (x, 0.0, z), seq=seq)


async def test_deform_publishes_new_version_and_keeps_outside(system: ActorSystem) -> None:
    states = system.bus.subscribe(names.form_state("plate"), qos=QoS(100))
    initial = plate()
    actor = FormActor("plate", initial)
    system.spawn(actor)
    out = await actor.ask(request(1))
    assert isinstance(out, FormState) and out.version == 1
    assert out.form != initial
    # the push moved the surface near (0, 0) down, not the far corner
    pts = out.form.evaluate(np.array([0.5, 0.0]), np.array([0.5, 0.0]))
    assert pts[0][2] < -1e-4
    assert pts[1][2] == 0.0
    assert [s.version for s in states.drain()] == [0, 1]


async def test_refused_request_leaves_form_unchanged_and_is_reported(system: ActorSystem) -> None:
    rejected = system.bus.subscribe(names.form_rejected("plate"), qos=QoS(10))
    actor = FormActor("plate", plate())
    system.spawn(actor)
    before = actor.form
    out = await actor.ask(request(7, tool={"kind": "no-such-tool"}))
    assert isinstance(out, DeformRejected) and out.seq == 7 and "no-such-tool" in out.reason
    assert actor.form is before and actor.version == 0
    assert rejected.pending() == 1
    wrong = await actor.ask(DeformRequest(0.0, "lid", PUSH, (0.0, 0.0, -0.01), seq=8))
    assert isinstance(wrong, DeformRejected) and "not 'plate'" in wrong.reason
    assert (await actor.ask(request(9))).version == 1  # still works after refusals


async def test_requests_apply_in_arrival_order(system: ActorSystem) -> None:
    reg = default_registry()
    actor = FormActor("plate", plate(), mailbox_capacity=2)
    system.spawn(actor)
    reqs = [request(i, z=0.004 - 0.0005 * i, x=0.03 * (i % 3 - 1)) for i in range(1, 7)]
    for r in reqs:
        await actor.tell(r)  # block policy: waits for room, never drops
    await system.wait_idle()
    # the same pushes in the same order, compacted as the actor does, replayed as a process
    loci = tuple(Locus(r.position_m, r.orientation_xyzw, r.stamp_s) for r in reqs)
    expected = apply_step(
        plate(), ProcessStep(PUSH, loci), reg, compaction_tol_m=actor.compaction_tol_m
    )
    assert actor.compaction_tol_m == pytest.approx(1e-9 * 0.2 * 2**0.5)
    assert actor.form == expected  # same order, same result, bit for bit


async def test_each_deformation_is_compacted_within_the_tolerance(system: ActorSystem) -> None:
    """A fine plate: a push moves the control points around its contact only, so the
    knots its region's far bounds inserted are not needed and the node removes them."""
    fine = flat_patch(40, 40, size_m=(0.2, 0.2))
    tol = 1e-9
    kept = FormActor("plate", fine, compaction_tol_m=tol, history_limit_mb=5.0)
    plain = FormActor("lid", fine, compaction_tol_m=0.0)
    system.spawn(kept)
    system.spawn(plain)
    push = {"kind": "push", "size_m": 0.03}
    a = await kept.ask(DeformRequest(0.0, "plate", push, (0.0, 0.0, 0.002), seq=1))
    b = await plain.ask(DeformRequest(0.0, "lid", push, (0.0, 0.0, 0.002), seq=1))
    assert a.compaction_tol_m == tol and b.compaction_tol_m == 0.0
    assert kept.removed_knots > 0 and plain.removed_knots == 0
    assert sum(k.size for k in a.form.knots) < sum(k.size for k in b.form.knots)
    assert 0.0 < kept.compaction_deviation_m <= tol
    g = np.linspace(0.0, 1.0, 401)
    moved = np.abs(a.form.evaluate_grid(g, g) - b.form.evaluate_grid(g, g)).max()
    assert moved <= tol
    assert kept.history.limit_mb == 5.0


async def test_offloaded_deformations_give_the_same_forms() -> None:
    """In a worker process (as beside a device) the node's forms are the same bit for bit."""
    async with ActorSystem(clock=WallClock()) as system:
        await _offloaded_same_forms(system)


async def _offloaded_same_forms(system: ActorSystem) -> None:
    inline = FormActor("plate", plate())
    worker = FormActor("lid", plate(), offload=True)
    system.spawn(inline)
    system.spawn(worker)
    reqs = [request(i, z=0.004 - 0.0005 * i, x=0.02 * (i % 3 - 1)) for i in range(1, 5)]
    for r in reqs:
        a = await inline.ask(r)
        b = await worker.ask(
            DeformRequest(r.stamp_s, "lid", r.tool, r.position_m, seq=r.seq), timeout_s=60.0
        )
        assert isinstance(b, FormState) and b.form == a.form
    assert worker._worker is not None  # really in a worker process
    # a request the tool refuses is refused from the worker too, and the form stays
    before = worker.form
    bad = {"kind": "curving", "radius_m": 0.05, "continuity": 3}  # C3 on a cubic
    out = await worker.ask(
        DeformRequest(9.0, "lid", bad, (0.0, 0.0, -0.004), seq=9), timeout_s=60.0
    )
    assert isinstance(out, DeformRejected) and "C3" in out.reason and worker.form is before
    assert worker.removed_knots == inline.removed_knots


async def test_a_warm_up_runs_every_tool_where_the_node_deforms_and_changes_nothing() -> None:
    """Before a device moves, the launch runner warms every form node where it deforms:
    in its worker process beside a device, so no kernel compiles there mid-run."""
    tools = ({"kind": "trowel", "length_m": 0.03, "width_m": 0.03}, {"kind": "curving"})
    async with ActorSystem(clock=WallClock()) as system:
        inline = FormActor("plate", plate())
        worker = FormActor("lid", plate(), offload=True)
        system.spawn(inline)
        system.spawn(worker)
        for node in (inline, worker):
            before = node.form
            assert await node.ask(WarmUp(tools), timeout_s=120.0) == 2
            assert node.version == 0 and node.form is before  # nothing changed
        assert worker._worker is not None  # it ran in the worker process


async def test_undo_redo_bump_versions(system: ActorSystem) -> None:
    initial = plate()
    actor = FormActor("plate", initial)
    system.spawn(actor)
    pushed = (await actor.ask(request(1))).form
    undone = await actor.ask(UndoRequest(0.0, "plate"))
    assert undone.version == 2 and undone.form == initial
    nothing = await actor.ask(UndoRequest(0.0, "plate"))
    assert nothing.version == 2  # nothing to undo: no change, no new version
    redone = await actor.ask(RedoRequest(0.0, "plate"))
    assert redone.version == 3 and redone.form == pushed


async def test_save_and_restore_state(system: ActorSystem, tmp_path: Path) -> None:
    actor = FormActor("plate", plate())
    system.spawn(actor)
    pushed = (await actor.ask(request(1))).form
    path = tmp_path / "plate.state.json"
    assert await actor.ask(SaveFormRequest(0.0, "plate", str(path))) == str(path)
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically, no temp left
    other = FormActor("other", plate())
    system.spawn(other)
    restored = await other.ask(RestoreFormRequest(0.0, "other", str(path)))
    assert restored.form == pushed and restored.version == 1
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(FormatError, match=r"not a visurf\.form_actor_state"):
        await other.ask(RestoreFormRequest(0.0, "other", str(bad)))
    assert other.form == pushed and other.restarts == 0  # a bad file is not a crash


async def hand_setup(
    system: ActorSystem, k: float = 1000.0, hardness: float = 2.0
) -> tuple[FormActor, ToolActor, Any]:
    system.params.preset(names.hardness("plate"), hardness)
    form = FormActor("plate", plate())
    hand = ToolActor("hand", PUSH, ["plate"], stiffness_n_per_m=k)
    system.spawn(form)
    system.spawn(hand)
    contacts = system.bus.subscribe(names.CONTACT, qos=QoS(100))
    await system.wait_idle()
    return form, hand, contacts


async def test_contact_force_is_stiffness_times_penetration_capped_at_hardness(
    system: ActorSystem,
) -> None:
    form, hand, contacts = await hand_setup(system, k=1000.0, hardness=2.0)
    system.bus.publish(names.POSE, Pose(0.0, (0.0, 0.0, 0.05)))  # well above
    await system.wait_idle()
    free = contacts.pop()
    assert not free.in_contact and free.resisting_force_n == (0.0, 0.0, 0.0)
    probe = hand.tool.collide(form.form, Locus((0.0, 0.0, 0.004)))
    assert probe.penetration_m == pytest.approx(0.001)
    system.bus.publish(names.POSE, Pose(0.1, (0.0, 0.0, 0.004)))  # 1 N < 2 N: no yield
    await system.wait_idle()
    soft = contacts.pop()
    assert soft.in_contact and not soft.deformed
    assert soft.penetration_m == pytest.approx(probe.penetration_m)
    force = np.linalg.norm(soft.resisting_force_n)
    assert force == pytest.approx(1000.0 * probe.penetration_m)
    assert np.dot(soft.resisting_force_n, soft.normal) == pytest.approx(force)
    assert form.version == 0
    system.bus.publish(names.POSE, Pose(0.2, (0.0, 0.0, 0.001)))  # 4 N > 2 N: yields
    await system.wait_idle()
    hard = contacts.pop()
    assert hard.deformed and np.linalg.norm(hard.resisting_force_n) == pytest.approx(2.0)
    assert form.version == 1
    system.params.set(names.stiffness("hand"), 100.0)  # softer hand: 0.3 N at 3 mm
    system.bus.publish(names.POSE, Pose(0.3, (0.05, 0.05, 0.002)))
    await system.wait_idle()
    assert not contacts.pop().deformed


async def test_select_tool_switches_and_bad_spec_keeps_old(system: ActorSystem) -> None:
    _form, hand, _contacts = await hand_setup(system)
    spec = await hand.ask(SelectTool(0.0, {"kind": "trowel"}))
    assert spec.kind == "trowel" and hand.spec == spec and hand.tool.spec().kind == "trowel"
    with pytest.raises(ValueError, match="nope"):
        await hand.ask(SelectTool(0.0, {"kind": "nope"}))
    assert hand.tool.spec().kind == "trowel" and hand.spec.kind == "trowel" and hand.restarts == 0


async def test_several_forms_and_tools_at_once(system: ActorSystem) -> None:
    left = FormActor("left", flat_patch(10, 10, size_m=(0.2, 0.2), center_m=(-0.15, 0.0, 0.0)))
    right = FormActor("right", flat_patch(10, 10, size_m=(0.2, 0.2), center_m=(0.15, 0.0, 0.0)))
    system.params.preset(names.hardness("left"), 1.0)
    system.params.preset(names.hardness("right"), 1.0)
    a_pose, b_pose = names.Topic("/a/pose", Pose), names.Topic("/b/pose", Pose)
    a = ToolActor("a", PUSH, ["left", "right"], pose_topic=a_pose)
    b = ToolActor(
        "b", PUSH, ["right"], pose_topic=b_pose, contact_topic=names.Topic("/b/contact", Contact)
    )
    for actor in (left, right, a, b):
        system.spawn(actor)
    await system.wait_idle()
    system.bus.publish(a_pose, Pose(0.0, (0.15, 0.0, 0.001)))  # a over the right form
    system.bus.publish(b_pose, Pose(0.0, (0.2, 0.05, 0.001)))  # b over the right form too
    await system.wait_idle()
    assert (left.version, right.version) == (0, 2)
    system.bus.publish(a_pose, Pose(0.1, (-0.15, 0.0, 0.001)))  # a over the left form
    system.bus.publish(b_pose, Pose(0.1, (-0.15, 0.0, 0.001)))  # b may not touch it
    await system.wait_idle()
    assert (left.version, right.version) == (1, 2)
    assert a.last_contact is not None and a.last_contact.form_id == "left"
    assert b.last_contact is not None and not b.last_contact.in_contact


async def test_warm_up_primes_tools_without_touching_forms(system: ActorSystem) -> None:
    from visurf.nodes import WarmUp

    form, hand, contacts = await hand_setup(system)
    pairs = await hand.ask(WarmUp((TrowelSpec(length_m=0.04),)))
    assert pairs == 2  # push and trowel, against the one form
    await system.wait_idle()
    assert form.version == 0 and contacts.pending() == 0


class _IdleFirstPush:
    """A push tool whose first ``idle`` deforms change nothing (like a twist at 0 rad)."""

    kind = "idle_first_push"

    def __init__(self, idle: int = 1) -> None:
        self._push = default_registry().make(PUSH)
        self._left = idle
        self._idle = idle

    def spec(self) -> dict[str, Any]:
        return {"kind": self.kind, "idle": self._idle}

    def collide(self, form: Any, locus: Locus) -> Any:
        return self._push.collide(form, locus)

    def deform(self, form: Any, locus: Locus) -> Any:
        if self._left > 0:
            self._left -= 1
            return DeformResult(form, (), False)
        return self._push.deform(form, locus)


async def test_a_request_that_changes_nothing_is_settled_and_later_pushes_deform(
    system: ActorSystem,
) -> None:
    registry = default_registry()
    registry.register(_IdleFirstPush.kind, _IdleFirstPush)
    system.params.preset(names.hardness("plate"), 2.0)
    form = FormActor("plate", plate(), registry=registry)
    hand = ToolActor("hand", {"kind": _IdleFirstPush.kind}, ["plate"], registry=registry)
    unchanged = system.bus.subscribe(names.form_unchanged("plate"), qos=QoS(8))
    system.spawn(form)
    system.spawn(hand)
    await system.wait_idle()
    system.bus.publish(names.POSE, Pose(0.0, (0.0, 0.0, 0.001)))  # yields, but the tool idles
    await system.wait_idle()
    assert form.version == 0 and "plate" not in hand.awaiting
    answer = unchanged.pop()
    assert (answer.form_id, answer.seq, answer.version) == ("plate", 1, 0)
    system.bus.publish(names.POSE, Pose(0.1, (0.0, 0.0, 0.001)))  # the next push deforms
    await system.wait_idle()
    assert form.version == 1


async def test_a_tool_is_built_once_for_the_tool_actor_and_the_form_actor(
    system: ActorSystem,
) -> None:
    built: list[PushTool] = []

    class CountedPush(PushTool):
        def __init__(self, **params: Any) -> None:
            super().__init__(**params)
            built.append(self)

    registry = default_registry(entry_points=False)
    registry.register("push", CountedPush, replace=True)
    system.params.preset(names.hardness("plate"), 0.5)  # every contact yields
    form = FormActor("plate", plate(), registry=registry)
    hand = ToolActor("hand", {"kind": "push", "size_m": 0.04}, ["plate"], registry=registry)
    system.spawn(form)
    system.spawn(hand)
    await system.wait_idle()
    for i in range(3):
        system.bus.publish(names.POSE, Pose(0.1 * i, (0.02 * i, 0.0, 0.002)))
        await system.wait_idle()
    assert form.version >= 2  # the form deformed with the requests' tool
    assert len(built) == 1 and hand.tool is built[0]  # one tool for both actors
    assert isinstance(hand.spec, PushSpec) and hand.spec.size_m == 0.04
