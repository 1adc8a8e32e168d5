"""A scripted input node: plays a pose trajectory on the device topics.

It stands in for the haptic device until the CANopen driver runs, and
publishes exactly what the driver publishes: :class:`~visurf.messages.Pose`
on ``/device/pose`` and :class:`~visurf.messages.Wrench` on
``/device/wrench`` (a scripted hand feels nothing, so the measured wrench is
zero), at ``rate_hz`` on the system clock. Positions are interpolated
linearly between waypoints, orientations by normalised linear interpolation
(nlerp, along the shorter arc). Timed events send a
:class:`~visurf.messages.SelectTool` to a tool actor, so a script can switch
tools mid-way, as a user would.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any

import msgspec
from msgspec import Meta

from visurf import names
from visurf.actors import Actor, OverflowPolicy
from visurf.messages import IDENTITY_QUAT, Pose, Quat, SelectTool, Vec3, Wrench
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

#: The latest time a script may name, s (about 11.6 days).
MAX_SCRIPT_S = 1e6
#: A waypoint's quaternion may be off unit length by this much (written by hand).
QUAT_NORM_TOLERANCE = 1e-3
#: A scripted coordinate, m.
_Coordinate = Annotated[float, Meta(ge=-1e3, le=1e3)]
_Unit = Annotated[float, Meta(ge=-1.0, le=1.0)]


class Waypoint(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A point of the trajectory (a launch file's ``waypoints`` entry).

    Attributes:
        t_s: time since the script started, seconds.
        position_m: tool position, metres.
        orientation_xyzw: tool orientation quaternion (x, y, z, w).
    """

    t_s: Annotated[float, Meta(ge=0, le=MAX_SCRIPT_S)]
    position_m: tuple[_Coordinate, _Coordinate, _Coordinate]
    orientation_xyzw: tuple[_Unit, _Unit, _Unit, _Unit] = IDENTITY_QUAT

    def __post_init__(self) -> None:
        norm = math.sqrt(sum(c * c for c in self.orientation_xyzw))
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            raise ValueError(
                f"orientation_xyzw must be a unit quaternion (x, y, z, w), its norm is "
                f"{norm:.6g}; (0, 0, 0, 1) is no rotation"
            )


class SelectEvent(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """At ``t_s``, make tool actor ``tool_actor`` switch to ``tool`` (a spec).

    Attributes:
        t_s: time since the script started (scripted) or rig time (device), s.
        tool_actor: the tool actor's node name.
        tool: the tool to switch to.
    """

    t_s: Annotated[float, Meta(ge=0, le=MAX_SCRIPT_S)]
    tool_actor: str
    tool: ToolSpecLike


@dataclass(frozen=True, slots=True)
class _Tick:
    index: int


def _nlerp(a: Quat, b: Quat, s: float) -> Quat:
    dot = sum(x * y for x, y in zip(a, b, strict=True))
    sign = -1.0 if dot < 0 else 1.0
    q = [x * (1 - s) + sign * y * s for x, y in zip(a, b, strict=True)]
    n = math.sqrt(sum(x * x for x in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def sample(waypoints: Sequence[Waypoint], t_s: float) -> tuple[Vec3, Quat]:
    """Position and orientation of the trajectory at time ``t_s`` (clamped to its ends)."""
    if t_s <= waypoints[0].t_s:
        return waypoints[0].position_m, waypoints[0].orientation_xyzw
    for a, b in itertools.pairwise(waypoints):
        if t_s <= b.t_s:
            s = (t_s - a.t_s) / (b.t_s - a.t_s)
            pos = tuple(
                pa + (pb - pa) * s for pa, pb in zip(a.position_m, b.position_m, strict=True)
            )
            return pos, _nlerp(a.orientation_xyzw, b.orientation_xyzw, s)  # type: ignore[return-value]
    return waypoints[-1].position_m, waypoints[-1].orientation_xyzw


class ScriptedPoseSource(Actor):
    """Publishes a pose trajectory, then falls silent (it is then no longer ``working``).

    Args:
        name: node name.
        waypoints: at least two, strictly increasing in ``t_s``, starting at 0 or later.
        rate_hz: publish rate, hertz.
        events: timed tool switches.
        pose_topic: where poses go (the driver's topic by default).
        wrench_topic: where the (zero) measured wrench goes.

    Raises:
        ValueError: on fewer than two waypoints, non-increasing times, a
            non-positive rate, or a zero quaternion.
    """

    def __init__(
        self,
        name: str,
        waypoints: Sequence[Waypoint],
        rate_hz: float = 500.0,
        events: Sequence[SelectEvent] = (),
        pose_topic: names.Topic[Pose] = names.POSE,
        wrench_topic: names.Topic[Wrench] = names.WRENCH,
    ) -> None:
        super().__init__(name, mailbox_capacity=16, overflow=OverflowPolicy.REJECT)
        if len(waypoints) < 2:
            raise ValueError(
                f"{name}: a trajectory needs at least 2 waypoints, got {len(waypoints)}"
            )
        for i, (a, b) in enumerate(itertools.pairwise(waypoints)):
            if not b.t_s > a.t_s:
                raise ValueError(
                    f"{name}: waypoint times must increase (t_s[{i}]={a.t_s} >= t_s[{i + 1}]={b.t_s})"
                )
        if waypoints[0].t_s < 0:
            raise ValueError(f"{name}: waypoint times start at 0 or later, got {waypoints[0].t_s}")
        for i, w in enumerate(waypoints):
            if not any(w.orientation_xyzw):
                raise ValueError(f"{name}: waypoint {i} has a zero quaternion")
        if not rate_hz > 0:
            raise ValueError(f"{name}: rate_hz must be > 0, got {rate_hz}")
        self.waypoints = tuple(waypoints)
        self.rate_hz = float(rate_hz)
        self.events = tuple(sorted(events, key=lambda e: e.t_s))
        self.pose_topic = pose_topic
        self.wrench_topic = wrench_topic
        self.n_ticks = math.floor(self.waypoints[-1].t_s * self.rate_hz + 1e-9) + 1
        self.published = 0
        self._next_event = 0
        self._t0_s = 0.0
        self._done = False

    @property
    def working(self) -> bool:
        """True until the last pose of the trajectory is out."""
        return not self._done

    async def on_start(self) -> None:
        """Start (or, after a restart, resume) the trajectory from the next tick."""
        if self.published == 0:
            self._t0_s = self.clock.now_s()
        if not self._done:
            self.tell_nowait(_Tick(self.published))

    async def _fire_events(self, t_s: float) -> None:
        while self._next_event < len(self.events) and self.events[self._next_event].t_s <= t_s:
            ev = self.events[self._next_event]
            self._next_event += 1
            target = self.system.actor(ev.tool_actor)
            await target.tell(SelectTool(self._t0_s + ev.t_s, ev.tool))

    async def receive(self, message: Any) -> Any:
        """Publish tick ``message.index`` and wait for the next one."""
        if not isinstance(message, _Tick):
            raise TypeError(f"{self.name} takes no {type(message).__name__} messages")
        i = message.index
        t_s = i / self.rate_hz
        await self._fire_events(t_s)
        pos, quat = sample(self.waypoints, t_s)
        stamp = self._t0_s + t_s
        self.publish(self.pose_topic, Pose(stamp, pos, quat))
        self.publish(self.wrench_topic, Wrench(stamp))
        self.published = i + 1
        if self.published >= self.n_ticks:
            self._done = True
            logger.info("%s: trajectory done (%d poses)", self.name, self.published)
            return None
        delay = self._t0_s + self.published / self.rate_hz - self.clock.now_s()
        if delay > 0:
            await self.clock.sleep(delay)
        if self.alive:
            self.tell_nowait(_Tick(self.published))
        return None
