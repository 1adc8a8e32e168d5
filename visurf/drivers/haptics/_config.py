"""The haptic loop's configuration: the rig file's ``haptics`` section and scripted hands.

The rig file (``configs/rig.yaml``) carries the loop's defaults in its
``haptics`` section (the CANopen rig parser leaves that section to this
module); a launch file's ``[device]`` section may override single keys and
gives the simulated rig its scripted hand as data::

    hand = {kind = "force", keyframes = [{t_s = 0.0, force_n = [0, 0, 0]},
                                         {t_s = 1.0, force_n = [0, 0, -2]}]}
    hand = {kind = "trajectory", stiffness_n_per_m = 200.0, max_force_n = 5.0,
            waypoints = [{t_s = 0.0, position_m = [0, 0, 0]},
                         {t_s = 2.0, position_m = [0, 0, -0.02]}]}

Both are msgspec Structs (:data:`HandSpec`); a launch file's schema embeds
them, so a bad hand is named by its path in the launch file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Annotated, Any

import msgspec
from msgspec import Meta

from visurf import _schema
from visurf._load import RIG, load_data
from visurf.drivers.haptics._params import (
    FiniteTable,
    HapticsParams,
    haptics_params_from_mapping,
)
from visurf.errors import ConfigError

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
#: A scripted hand's times, s (at most about 11.6 days of rig time).
Time = Annotated[float, Meta(ge=0, le=1e6)]
#: A hand's force and torque components: a hand, not a press.
_Force = Annotated[float, Meta(ge=-1e3, le=1e3)]
_Torque = Annotated[float, Meta(ge=-1e2, le=1e2)]
_Coordinate = Annotated[float, Meta(ge=-10.0, le=10.0)]
Force3 = tuple[_Force, _Force, _Force]
Torque3 = tuple[_Torque, _Torque, _Torque]


class ForceKeyframe(FiniteTable, frozen=True, kw_only=True):
    """One keyframe of a force script: the hand's wrench at ``t_s`` (rig time, s)."""

    t_s: Time
    force_n: Force3
    torque_nm: Torque3 = ZERO3


class ForceHandSpec(
    msgspec.Struct, frozen=True, forbid_unknown_fields=True, tag_field="kind", tag="force"
):
    """``kind = "force"``: a scripted wrench, piecewise linear between keyframes."""

    keyframes: Annotated[tuple[ForceKeyframe, ...], Meta(min_length=1)]


class HandWaypoint(FiniteTable, frozen=True, kw_only=True):
    """One waypoint of a hand that pulls the handle along a trajectory."""

    t_s: Time
    position_m: tuple[_Coordinate, _Coordinate, _Coordinate]


class TrajectoryHandSpec(
    msgspec.Struct, frozen=True, forbid_unknown_fields=True, tag_field="kind", tag="trajectory"
):
    """``kind = "trajectory"``: a spring-damper hand pulling the handle along waypoints.

    Options left out take the simulator's defaults (:class:`~visurf.drivers.canopen.TrajectoryHand`).
    """

    waypoints: Annotated[tuple[HandWaypoint, ...], Meta(min_length=1)]
    stiffness_n_per_m: Annotated[float, Meta(ge=0, le=1e6)] | msgspec.UnsetType = msgspec.UNSET
    damping_n_s_per_m: Annotated[float, Meta(ge=0, le=1e5)] | msgspec.UnsetType = msgspec.UNSET
    max_force_n: Annotated[float, Meta(ge=0, le=1e3)] | msgspec.UnsetType = msgspec.UNSET


#: A simulated rig's scripted hand as data (a launch file's ``[device] hand``).
HandSpec = ForceHandSpec | TrajectoryHandSpec


def load_haptics(rig_path: str | os.PathLike[str]) -> HapticsParams:
    """The ``haptics`` section of a rig file (defaults for any key it leaves out).

    Raises:
        ConfigError: the file cannot be read or the section breaks a rule.
    """
    path = os.fspath(rig_path)
    data = load_data(path, RIG, ConfigError, syntax="yaml")
    section = data.get("haptics") if isinstance(data, Mapping) else None
    return haptics_params_from_mapping(section, source=path)


def merge_haptics(
    base: HapticsParams,
    overrides: Any,
    *,
    source: str = "haptics overrides",
    path: str = "$.haptics",
) -> HapticsParams:
    """``base`` with the keys of ``overrides`` (same layout as the rig file's section) replaced.

    Raises:
        ConfigError: one line naming the source, the key's path and the reason.
    """
    if overrides is None:
        return base
    merged: dict[str, Any] = msgspec.to_builtins(base)
    if isinstance(overrides, Mapping):
        for section, values in overrides.items():
            if section in merged and isinstance(values, Mapping):
                merged[section] = {**merged[section], **values}
            else:
                merged[section] = values  # refused below with the key's path
    else:
        merged = overrides  # refused below: not a table
    return haptics_params_from_mapping(merged, source=source, path=path)


def hand_from_spec(spec: HandSpec) -> tuple[Any, float]:
    """Build a simulated rig's scripted hand.

    Returns:
        The hand (:class:`~visurf.drivers.canopen.ForceScript` or
        :class:`~visurf.drivers.canopen.TrajectoryHand`) and the time its script
        ends, s.

    Raises:
        ValueError: a rule the simulator checks (times that do not increase).
    """
    from visurf.drivers import canopen  # the simulator only when a hand is asked for

    if isinstance(spec, ForceHandSpec):
        frames = tuple((k.t_s, k.force_n, k.torque_nm) for k in spec.keyframes)
        return canopen.ForceScript(frames), frames[-1][0]
    options = {
        name: getattr(spec, name)
        for name in ("stiffness_n_per_m", "damping_n_s_per_m", "max_force_n")
        if getattr(spec, name) is not msgspec.UNSET
    }
    waypoints = tuple((w.t_s, w.position_m) for w in spec.waypoints)
    return canopen.TrajectoryHand(waypoints, **options), waypoints[-1][0]


def hand_from_mapping(
    data: Any, *, source: str = "hand", path: str = "$.hand"
) -> tuple[Any, float]:
    """Build a simulated rig's scripted hand from data (see :func:`hand_from_spec`).

    Raises:
        ConfigError: one line naming the source, the key's path and the reason.
    """
    spec: HandSpec = _schema.convert(data, HandSpec, source=source, path=path, error=ConfigError)
    try:
        return hand_from_spec(spec)
    except ValueError as err:
        raise ConfigError(f"{source}: {path}: {err}") from err
