"""Scripted hands: the user's hand on the handle, for tests and the demo.

A hand returns the wrench it applies to the handle, in the world frame, given
the simulated time and the joint state. Hands are pure functions of their
arguments, so a run replays exactly.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from visurf.messages import ZERO3, Vec3


class Hand(Protocol):
    """Something that pushes on the handle."""

    def wrench(self, t_s: float, q: Sequence[float], qdot: Sequence[float]) -> tuple[Vec3, Vec3]:
        """The (force_n, torque_nm) applied at time ``t_s``, world frame.

        Args:
            t_s: simulated time since the rig started, s.
            q: joint positions (x, y, z in m, a, b, c in rad).
            qdot: joint velocities, m/s and rad/s.
        """
        ...


def _interpolate(times: Sequence[float], values: Sequence[Sequence[float]], t: float) -> Vec3:
    """Piecewise-linear interpolation, holding the end values outside the range."""
    if not times:
        return ZERO3
    if t <= times[0]:
        v = values[0]
        return (v[0], v[1], v[2])
    if t >= times[-1]:
        v = values[-1]
        return (v[0], v[1], v[2])
    i = bisect.bisect_right(times, t)
    t0, t1 = times[i - 1], times[i]
    s = (t - t0) / (t1 - t0)
    a, b = values[i - 1], values[i]
    return (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2]))


def _check_times(times: Sequence[float], what: str) -> None:
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise ValueError(
                f"{what} times must increase (times[{i - 1}]={times[i - 1]} >= times[{i}]={times[i]})"
            )


@dataclass(frozen=True, slots=True)
class ForceScript:
    """A hand that applies a scripted wrench, piecewise linear between keyframes.

    Attributes:
        keyframes: ``(t_s, force_n, torque_nm)`` with increasing ``t_s``; the wrench
            holds its first value before the first keyframe and its last after.
    """

    keyframes: tuple[tuple[float, Vec3, Vec3], ...] = ()
    # the keyframes split once: wrench() runs every cycle on the cycle thread
    _times: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _forces: tuple[Vec3, ...] = field(init=False, repr=False, compare=False)
    _torques: tuple[Vec3, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_times([k[0] for k in self.keyframes], "ForceScript keyframe")
        object.__setattr__(self, "_times", tuple(k[0] for k in self.keyframes))
        object.__setattr__(self, "_forces", tuple(k[1] for k in self.keyframes))
        object.__setattr__(self, "_torques", tuple(k[2] for k in self.keyframes))

    def wrench(self, t_s: float, q: Sequence[float], qdot: Sequence[float]) -> tuple[Vec3, Vec3]:
        return (
            _interpolate(self._times, self._forces, t_s),
            _interpolate(self._times, self._torques, t_s),
        )


@dataclass(frozen=True, slots=True)
class TrajectoryHand:
    """A hand that drags the handle along a trajectory through a spring-damper grip.

    ``F = clip(k (p_target(t) - p) - d p', max_force_n)``, with ``p_target``
    piecewise linear through the waypoints. No torque: the grip is a point.

    Attributes:
        waypoints: ``(t_s, position_m)`` with increasing ``t_s``.
        stiffness_n_per_m: grip stiffness, N/m.
        damping_n_s_per_m: grip damping, N·s/m.
        max_force_n: the hand pushes no harder than this, N.
    """

    waypoints: tuple[tuple[float, Vec3], ...]
    stiffness_n_per_m: float = 200.0
    damping_n_s_per_m: float = 5.0
    max_force_n: float = 20.0
    _times: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _points: tuple[Vec3, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.waypoints:
            raise ValueError("TrajectoryHand needs at least one waypoint")
        _check_times([w[0] for w in self.waypoints], "TrajectoryHand waypoint")
        object.__setattr__(self, "_times", tuple(w[0] for w in self.waypoints))
        object.__setattr__(self, "_points", tuple(w[1] for w in self.waypoints))
        if self.stiffness_n_per_m <= 0 or self.max_force_n <= 0 or self.damping_n_s_per_m < 0:
            raise ValueError("TrajectoryHand stiffness and max force must be > 0, damping >= 0")

    def target(self, t_s: float) -> Vec3:
        """Where the hand is at ``t_s``, m."""
        return _interpolate(self._times, self._points, t_s)

    def wrench(self, t_s: float, q: Sequence[float], qdot: Sequence[float]) -> tuple[Vec3, Vec3]:
        target = self.target(t_s)
        f = [
            self.stiffness_n_per_m * (target[i] - q[i]) - self.damping_n_s_per_m * qdot[i]
            for i in range(3)
        ]
        norm = math.sqrt(f[0] ** 2 + f[1] ** 2 + f[2] ** 2)
        if norm > self.max_force_n:
            f = [c * self.max_force_n / norm for c in f]
        return (f[0], f[1], f[2]), ZERO3
