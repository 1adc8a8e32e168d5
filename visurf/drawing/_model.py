"""The view model: what to draw, built only from messages (no vispy here).

viz never reaches into actors or form actors: it is fed the messages of
:mod:`visurf.messages` (live from topics, or from a recording) and keeps the
latest of each stream. A scene reads the model and asks what changed since it
last looked (:meth:`ViewModel.take_changes`), so it re-tessellates only forms
that did change.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import msgspec

from visurf.messages import (
    Contact,
    DeformRequest,
    DeviceStatus,
    ForceCommand,
    FormState,
    Pose,
    SelectTool,
    Vec3,
    Wrench,
)
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

#: Pose stamps kept to estimate the loop rate when no DeviceStatus gives it.
RATE_WINDOW = 64


def _norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _is_form(form: Any) -> bool:
    """Whether ``form`` looks like a curve or surface the scene can draw."""
    return hasattr(form, "control_points") and (
        hasattr(form, "tessellate") or hasattr(form, "evaluate_many")
    )


@dataclass(frozen=True, slots=True)
class Changes:
    """What changed in a :class:`ViewModel` since the previous look.

    Attributes:
        forms: ids of forms with a new state.
        tool: the tool's spec or pose changed.
        force: the force (or the contact it is drawn at) changed.
        hud: something the HUD shows changed.
    """

    forms: frozenset[str]
    tool: bool
    force: bool
    hud: bool

    @property
    def any(self) -> bool:
        """Whether anything changed at all."""
        return bool(self.forms) or self.tool or self.force or self.hud


@dataclass(frozen=True, slots=True)
class HudInfo:
    """The numbers in the heads-up display.

    Attributes:
        loop_rate_hz: haptic loop rate (from DeviceStatus, else estimated from
            pose stamps), or None when unknown.
        force_n: magnitude of the force rendered on the hand, newtons, or None.
        tool: the active tool's kind (and instance name when known), "" if none.
        hardness_n: the hardness in force (the force at which a form starts to
            deform), newtons, or None when not configured.
        device_state: the device's state name, "" before any DeviceStatus.
    """

    loop_rate_hz: float | None
    force_n: float | None
    tool: str
    hardness_n: float | None
    device_state: str

    def text(self) -> str:
        """The HUD as lines of text."""
        rate = "--" if self.loop_rate_hz is None else f"{self.loop_rate_hz:.0f} Hz"
        force = "--" if self.force_n is None else f"{self.force_n:.2f} N"
        hard = "--" if self.hardness_n is None else f"{self.hardness_n:.2f} N"
        lines = [
            f"loop {rate}",
            f"force {force}",
            f"tool {self.tool or '--'}",
            f"hardness {hard}",
        ]
        if self.device_state:
            lines.append(f"device {self.device_state}")
        return "\n".join(lines)


def tool_data(tool: object) -> dict[str, Any] | None:
    """A tool spec as the data the glyphs read (``{"kind": ..., **params}``), or None.

    Takes a typed spec (a msgspec Struct, as messages carry it) or a mapping.
    """
    data = msgspec.to_builtins(tool) if isinstance(tool, msgspec.Struct) else tool
    if not isinstance(data, Mapping) or not isinstance(data.get("kind"), str):
        return None
    return dict(data)


class ViewModel:
    """The latest state of every stream the viz shows.

    Feed it messages with :meth:`consume`; it keeps, per form id, the state with
    the highest version (a late, older state is ignored), and the latest pose,
    contact, force, tool selection and device status.

    Args:
        hardness_n: the hardness to show in the HUD (a launch parameter; no
            message carries it), newtons, or None.
        tool_spec: the initially active tool's spec (a tool spec, or its data
            ``{"kind": ..., **params}``), or None.
    """

    def __init__(
        self,
        *,
        hardness_n: float | None = None,
        tool_spec: ToolSpecLike | Mapping[str, Any] | None = None,
    ) -> None:
        self._forms: dict[str, FormState] = {}
        self._pose: Pose | None = None
        self._contact: Contact | None = None
        self._force: ForceCommand | Wrench | None = None
        self._device: DeviceStatus | None = None
        self._tool_spec: dict[str, Any] | None = None
        self._hardness_n: float | None = None
        self._stamps: deque[float] = deque(maxlen=RATE_WINDOW)
        self._dirty_forms: set[str] = set()
        self._dirty_tool = self._dirty_force = self._dirty_hud = True
        self.hardness_n = hardness_n
        if tool_spec is not None:
            self._select(tool_spec)

    # --- feeding ---------------------------------------------------------------------
    def consume(self, msg: object) -> bool:
        """Take one message into the model.

        Messages of other types (commands, requests, ...) pass unnoticed, so a
        whole recording can be fed in.

        Returns:
            Whether the model changed.

        Raises:
            TypeError: for a FormState whose ``form`` is neither a curve nor a
                surface, or a SelectTool whose ``tool`` is not a mapping with a
                ``kind``; the model is left unchanged.
        """
        if isinstance(msg, FormState):
            return self._take_form(msg)
        if isinstance(msg, Pose):
            self._pose = msg
            self._stamps.append(float(msg.stamp_s))
            self._dirty_tool = self._dirty_hud = True
            if self._contact is None or not self._contact.in_contact:
                self._dirty_force = True
            return True
        if isinstance(msg, Contact):
            self._contact = msg
            self._dirty_force = self._dirty_hud = True
            return True
        if isinstance(msg, ForceCommand | Wrench):
            self._force = msg
            self._dirty_force = self._dirty_hud = True
            return True
        if isinstance(msg, SelectTool):
            self._select(msg.tool)
            return True
        if isinstance(msg, DeviceStatus):
            self._device = msg
            self._dirty_hud = True
            return True
        return False

    def _select(self, tool: object) -> None:
        spec = tool_data(tool)
        if spec is None:
            raise TypeError(f"SelectTool.tool must be a tool spec with a 'kind', got {tool!r}")
        self._tool_spec = spec
        self._dirty_tool = self._dirty_hud = True

    def consume_all(self, messages: Iterable[object]) -> int:
        """Consume messages in order; returns how many changed the model."""
        return sum(1 for m in messages if self.consume(m))

    def _take_form(self, msg: FormState) -> bool:
        if not _is_form(msg.form):
            raise TypeError(
                f"FormState {msg.form_id!r}: form must be a BSplineCurve or BSplineSurface, "
                f"got {type(msg.form).__name__}"
            )
        old = self._forms.get(msg.form_id)
        if old is not None and msg.version <= old.version:
            if msg.version < old.version:
                logger.debug("stale FormState %s v%d ignored", msg.form_id, msg.version)
            return False
        self._forms[msg.form_id] = msg
        self._dirty_forms.add(msg.form_id)
        return True

    def reset(self) -> None:
        """Forget every stream (e.g. before replaying a recording again).

        The hardness setting stays; forms dropped are reported as changed by
        the next :meth:`take_changes`, and are then absent from :attr:`forms`.
        """
        self._dirty_forms |= set(self._forms)
        self._forms.clear()
        self._pose = self._contact = self._force = self._device = None
        self._tool_spec = None
        self._stamps.clear()
        self._dirty_tool = self._dirty_force = self._dirty_hud = True

    # --- reading ---------------------------------------------------------------------
    @property
    def forms(self) -> Mapping[str, FormState]:
        """Latest state per form id (read-only view)."""
        return dict(self._forms)

    @property
    def pose(self) -> Pose | None:
        """The latest device pose."""
        return self._pose

    @property
    def contact(self) -> Contact | None:
        """The latest contact."""
        return self._contact

    @property
    def tool_spec(self) -> dict[str, Any] | None:
        """The active tool's spec (a copy), or None."""
        return None if self._tool_spec is None else dict(self._tool_spec)

    @property
    def device(self) -> DeviceStatus | None:
        """The latest device status."""
        return self._device

    @property
    def hardness_n(self) -> float | None:
        """The hardness shown in the HUD, newtons."""
        return self._hardness_n

    @hardness_n.setter
    def hardness_n(self, value: float | None) -> None:
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0.0
        ):
            raise ValueError(f"hardness_n must be a number >= 0 (newtons) or None, got {value!r}")
        self._hardness_n = None if value is None else float(value)
        self._dirty_hud = True

    def force(self) -> tuple[Vec3, Vec3] | None:
        """The force arrow: ``(origin_m, force_n)``, or None when there is nothing to draw.

        The force is the one rendered on the hand (ForceCommand) or measured
        (Wrench), whichever came last, else the contact's resisting force; it is
        drawn at the contact point while in contact, else at the tool.
        """
        contact = self._contact
        in_contact = contact is not None and contact.in_contact
        if self._force is not None:
            vec = self._force.force_n
        elif contact is not None and in_contact:
            vec = contact.resisting_force_n
        else:
            return None
        if _norm(vec) == 0.0 or not all(math.isfinite(c) for c in vec):
            return None
        if contact is not None and in_contact:
            return contact.point_m, vec
        if self._pose is None:
            return None
        return self._pose.position_m, vec

    def loop_rate_hz(self) -> float | None:
        """The loop rate: DeviceStatus.cycle_hz if given, else from pose stamps."""
        if self._device is not None and self._device.cycle_hz > 0.0:
            return float(self._device.cycle_hz)
        if len(self._stamps) >= 2:
            span = self._stamps[-1] - self._stamps[0]
            if span > 0.0:
                return (len(self._stamps) - 1) / span
        return None

    def hud(self) -> HudInfo:
        """The HUD's current numbers."""
        force: float | None = None
        if self._force is not None:
            force = _norm(self._force.force_n)
        elif self._contact is not None:
            force = _norm(self._contact.resisting_force_n)
        tool = ""
        if self._tool_spec is not None:
            tool = str(self._tool_spec["kind"])
        if self._contact is not None and self._contact.tool and self._contact.tool != tool:
            tool = f"{tool} ({self._contact.tool})" if tool else self._contact.tool
        return HudInfo(
            loop_rate_hz=self.loop_rate_hz(),
            force_n=force,
            tool=tool,
            hardness_n=self._hardness_n,
            device_state="" if self._device is None else self._device.state,
        )

    def take_changes(self) -> Changes:
        """What changed since the previous call (the first call reports everything)."""
        changes = Changes(
            forms=frozenset(self._dirty_forms),
            tool=self._dirty_tool,
            force=self._dirty_force,
            hud=self._dirty_hud,
        )
        self._dirty_forms.clear()
        self._dirty_tool = self._dirty_force = self._dirty_hud = False
        return changes


class ToolSelections:
    """Restores tool switches for a viewer from the deform requests that follow them.

    A tool switch is told to the tool actor, not published, so a recording
    (or a bus tap) carries it only in the spec of the deform requests that
    follow; :meth:`before` gives the SelectTool to show ahead of a request
    that uses a new tool.
    """

    def __init__(self) -> None:
        self._current: ToolSpecLike | None = None

    def before(self, msg: object) -> SelectTool | None:
        """The SelectTool to show before ``msg``, or None."""
        if isinstance(msg, DeformRequest) and msg.tool != self._current:
            self._current = msg.tool
            return SelectTool(msg.stamp_s, msg.tool)
        return None
