"""The tool actor: collides the active tool with forms and tells them how to deform.

On every device pose (latest value wins: a slow step never builds a backlog)
it runs the active tool's ``collide`` against the latest
:class:`~visurf.messages.FormState` snapshot of every form it may touch,
and publishes a :class:`~visurf.messages.Contact` on ``/tool/contact`` for
force feedback: the deepest contact, with

    resisting_force_n = min(stiffness_n_per_m * penetration_m, hardness_n) * normal

(``/<tool>/stiffness_n_per_m`` and ``/forms/<id>/hardness_n`` are parameters),
and a :class:`~visurf.messages.ContactProxy` on ``/tool/proxy`` for the device:
the contact as a local plane (the point where the tool would just touch, the
normal, the stiffness and hardness in force, a validity radius), which the
device renders against its own pose every cycle, at whatever rate this node
keeps up (Mark et al. 1996).
When the push exceeds the form's hardness (``stiffness * penetration >
hardness``) the form yields: the tool sends the form actor a
:class:`~visurf.messages.DeformRequest` carrying its spec and the locus, and
does not send another to that form until the form has answered (a new state
or a rejection), so it never deforms twice against one stale snapshot.
A :class:`~visurf.messages.SelectTool` in the mailbox switches the active tool.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Mapping, Sequence
from typing import Any

from visurf import names
from visurf.actors import Actor, OverflowPolicy, QoS
from visurf.errors import ActorError, DeformationError, MailboxFullError
from visurf.messages import (
    Contact,
    ContactProxy,
    DeformRejected,
    DeformRequest,
    DeformUnchanged,
    FormState,
    Pose,
    SelectTool,
)
from visurf.nodes._form_actor import DEFAULT_HARDNESS_N
from visurf.nodes._warmup import WarmUp, warm_up_locus
from visurf.tools import Locus, ToolRegistry, ToolSpec, default_registry
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

DEFAULT_STIFFNESS_N_PER_M = 1000.0
#: How far from where a proxy was computed the device may render it, m.
PROXY_RADIUS_M = 0.01


class ToolActor(Actor):
    """One tool in the user's hand.

    Args:
        name: node name (also the ``tool`` field of its contacts).
        tool: the initial tool spec (a :class:`visurf.tools.ToolSpec`, or its data
            ``{"kind": "trowel", ...}``).
        form_ids: the forms this tool may touch.
        registry: the :class:`visurf.tools.ToolRegistry` that builds tools from
            specs (default ``default_registry()``); give the form actors the
            same one, and each tool is built once.

    Attributes:
        spec: the active tool's spec, as every deform request carries it.
        tool: the active tool, built from ``spec``.
        stiffness_n_per_m: default of the stiffness parameter.
        pose_topic: where device poses come from.
        contact_topic: where contacts go.
        proxy_topic: where contact proxies go.
        proxy_radius_m: the validity radius of the proxies, m.

    Raises:
        ValueError: if the spec is not accepted by the registry or no form is given.
    """

    def __init__(
        self,
        name: str,
        tool: ToolSpecLike | Mapping[str, Any],
        form_ids: Sequence[str],
        registry: ToolRegistry | None = None,
        stiffness_n_per_m: float = DEFAULT_STIFFNESS_N_PER_M,
        pose_topic: names.Topic[Pose] = names.POSE,
        contact_topic: names.Topic[Contact] = names.CONTACT,
        mailbox_capacity: int = 64,
        proxy_topic: names.Topic[ContactProxy] = names.PROXY,
        proxy_radius_m: float = PROXY_RADIUS_M,
    ) -> None:
        super().__init__(name, mailbox_capacity=mailbox_capacity, overflow=OverflowPolicy.BLOCK)
        if not form_ids:
            raise ValueError(f"tool actor {name!r} needs at least one form to touch")
        self.registry = registry if registry is not None else default_registry()
        self.spec: ToolSpec = self.registry.spec(tool)
        self.tool = self.registry.make(self.spec)
        self.form_ids = tuple(form_ids)
        self.stiffness_n_per_m = stiffness_n_per_m
        self.pose_topic = pose_topic
        self.contact_topic = contact_topic
        self.proxy_topic = proxy_topic
        self.proxy_radius_m = proxy_radius_m
        self._stiffness = names.stiffness(name)
        self._hardness_params = {fid: names.hardness(fid) for fid in self.form_ids}
        self.snapshots: dict[str, FormState] = {}
        self.awaiting: dict[str, int] = {}
        self.deform_requests = 0
        self.seq = 0
        self.last_contact: Contact | None = None

    async def on_start(self) -> None:
        """Subscribe to the pose and the forms' states. Raises if a form is unknown."""
        self.system.params.declare(self._stiffness, self.stiffness_n_per_m)
        self.awaiting.clear()  # after a restart, do not wait for answers that may be lost
        self.subscribe(self.pose_topic, self._on_pose, QoS.latest())
        self.subscribe(names.tool_select(self.name), self._on_select, QoS(16))
        for fid in self.form_ids:
            self.subscribe(
                names.form_state(fid), self._on_state, QoS.latest(last_on_subscribe=True)
            )
            self.subscribe(names.form_rejected(fid), self._on_rejected, QoS(64))
            self.subscribe(names.form_unchanged(fid), self._on_unchanged, QoS(64))

    def _on_select(self, message: SelectTool) -> None:
        """A timed switch from another node (the device's events), maybe of another process."""
        try:
            self._select(message)
        except ValueError as err:
            logger.error("%s: tool switch refused: %s", self.name, err)

    def _select(self, message: SelectTool) -> ToolSpec:
        spec = self.registry.spec(message.tool)
        self.tool = self.registry.make(spec)
        self.spec = spec
        logger.info("%s: tool is now %s", self.name, spec.kind)
        return spec

    def _on_state(self, state: FormState) -> None:
        self.snapshots[state.form_id] = state
        sent = self.awaiting.get(state.form_id)
        if sent is not None and state.version > sent:
            del self.awaiting[state.form_id]

    def _on_rejected(self, msg: DeformRejected) -> None:
        self.awaiting.pop(msg.form_id, None)

    def _on_unchanged(self, msg: DeformUnchanged) -> None:
        self.awaiting.pop(msg.form_id, None)

    def _hardness(self, form_id: str) -> float:
        try:
            return float(self.system.params.get(self._hardness_params[form_id]))
        except KeyError:
            return DEFAULT_HARDNESS_N

    async def _on_pose(self, pose: Pose) -> None:
        locus = Locus(pose.position_m, pose.orientation_xyzw, pose.stamp_s)
        best: tuple[str, Any] | None = None
        for fid in self.form_ids:
            snap = self.snapshots.get(fid)
            if snap is None:
                continue
            info = self.tool.collide(snap.form, locus)
            if info.in_contact and (best is None or info.penetration_m > best[1].penetration_m):
                best = (fid, info)
        if best is None:
            contact = Contact(pose.stamp_s, self.name)
            proxy = ContactProxy(pose.stamp_s, self.name)
        else:
            fid, info = best
            k = float(self.system.params.get(self._stiffness))
            hardness = self._hardness(fid)
            push_n = k * float(info.penetration_m)
            mag = min(push_n, hardness)
            normal = tuple(float(c) for c in info.normal)
            deformed = push_n > hardness and fid not in self.awaiting
            if deformed:
                deformed = await self._send_deform(fid, pose)
            contact = Contact(
                stamp_s=pose.stamp_s,
                tool=self.name,
                form_id=fid,
                in_contact=True,
                penetration_m=float(info.penetration_m),
                normal=normal,  # type: ignore[arg-type]
                point_m=tuple(float(c) for c in info.point_m),  # type: ignore[arg-type]
                resisting_force_n=tuple(mag * c for c in normal),  # type: ignore[arg-type]
                deformed=deformed,
            )
            depth = float(info.penetration_m)
            x = pose.position_m
            proxy = ContactProxy(
                stamp_s=pose.stamp_s,
                tool=self.name,
                form_id=fid,
                valid=True,
                point_m=(
                    x[0] + depth * normal[0],
                    x[1] + depth * normal[1],
                    x[2] + depth * normal[2],
                ),
                normal=normal,  # type: ignore[arg-type]
                anchor_m=x,
                radius_m=self.proxy_radius_m,
                stiffness_n_per_m=k,
                hardness_n=hardness,
            )
        self.last_contact = contact
        self.publish(self.proxy_topic, proxy)
        self.publish(self.contact_topic, contact)

    async def _send_deform(self, fid: str, pose: Pose) -> bool:
        self.seq += 1
        req = DeformRequest(
            stamp_s=pose.stamp_s,
            form_id=fid,
            tool=self.spec,
            position_m=pose.position_m,
            orientation_xyzw=pose.orientation_xyzw,
            seq=self.seq,
        )
        # mark before sending: the form may answer before ``tell`` returns
        self.awaiting[fid] = self.snapshots[fid].version
        try:
            target = self.system.actor(names.form_node(fid))
            await target.tell(req)
        except (KeyError, ActorError, MailboxFullError) as err:
            self.awaiting.pop(fid, None)
            logger.warning("%s: could not send deform request to %s: %s", self.name, fid, err)
            return False
        self.deform_requests += 1
        return True

    def _warm_up(self, specs: Sequence[ToolSpecLike]) -> int:
        pairs = 0
        tools = [self.tool, *(self.registry.make(s) for s in specs)]
        for tool in tools:
            for snap in self.snapshots.values():
                locus = warm_up_locus(snap.form)
                if locus is None:  # a curve: no surface to touch
                    continue
                tool.collide(snap.form, locus)
                with contextlib.suppress(DeformationError):
                    tool.deform(snap.form, locus)  # result discarded: the form is not touched
                pairs += 1
        return pairs

    async def receive(self, message: Any) -> Any:
        """Handle :class:`SelectTool`: switch the active tool (reply: the new spec);
        :class:`WarmUp`: prime the tools (reply: pairs exercised).

        Raises:
            ValueError: if the registry refuses the spec (the old tool stays).
        """
        if isinstance(message, SelectTool):
            return self._select(message)
        if isinstance(message, WarmUp):
            return self._warm_up(message.tools)
        raise TypeError(f"tool actor {self.name!r} does not handle {type(message).__name__}")

    expected_errors = (ValueError,)
