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
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from typing import Any

import yaml

from visurf.drivers.haptics._params import HapticsParams, haptics_params_from_mapping
from visurf.errors import ConfigError

HAND_KINDS = ("force", "trajectory")


def load_haptics(rig_path: str | os.PathLike[str]) -> HapticsParams:
    """The ``haptics`` section of a rig file (defaults for any key it leaves out).

    Raises:
        ConfigError: the file cannot be read or the section breaks a rule.
    """
    path = os.fspath(rig_path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except OSError as err:
        raise ConfigError(f"cannot read rig file {path}: {err.strerror}") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    section = data.get("haptics") if isinstance(data, Mapping) else None
    return haptics_params_from_mapping(section, where=f"{path}: haptics")


def merge_haptics(base: HapticsParams, overrides: Any, *, where: str = "haptics") -> HapticsParams:
    """``base`` with the keys of ``overrides`` (same layout as the rig file's section) replaced.

    Raises:
        ConfigError: naming the key for an unknown key or a bad value.
    """
    if overrides is None:
        return base
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(overrides).__name__}")
    merged: dict[str, Any] = dataclasses.asdict(base)
    for section, values in overrides.items():
        if section in merged and isinstance(values, Mapping):
            merged[section] = {**merged[section], **values}
        else:
            merged[section] = values  # rejected below with the key's name
    return haptics_params_from_mapping(merged, where=where)


def _vec3(raw: Any, where: str) -> tuple[float, float, float]:
    if not (
        isinstance(raw, list | tuple)
        and len(raw) == 3
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in raw
        )
    ):
        raise ConfigError(f"{where} must be a list of 3 finite numbers, got {raw!r}")
    return (float(raw[0]), float(raw[1]), float(raw[2]))


def _items(data: Mapping[str, Any], key: str, where: str) -> list[Mapping[str, Any]]:
    raw = data.get(key)
    if not isinstance(raw, list) or not raw or not all(isinstance(r, Mapping) for r in raw):
        raise ConfigError(f"{where}.{key} must be a non-empty list of tables")
    return raw


def _time(item: Mapping[str, Any], where: str) -> float:
    t = item.get("t_s")
    if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t) or t < 0:
        raise ConfigError(f"{where}.t_s must be a number >= 0, got {t!r}")
    return float(t)


def _only(item: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    unknown = sorted(set(item) - set(allowed))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(allowed)}")


def hand_from_mapping(data: Any, *, where: str = "hand") -> tuple[Any, float]:
    """Build a simulated rig's scripted hand from data.

    Returns:
        The hand (:class:`~visurf.drivers.canopen.ForceScript` or
        :class:`~visurf.drivers.canopen.TrajectoryHand`) and the time its script
        ends, s.

    Raises:
        ConfigError: naming the key for a missing or bad value.
    """
    from visurf.drivers import canopen

    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a table with a 'kind', got {type(data).__name__}")
    kind = data.get("kind")
    if kind not in HAND_KINDS:
        raise ConfigError(f"{where}.kind must be one of {', '.join(HAND_KINDS)}, got {kind!r}")
    try:
        if kind == "force":
            _only(data, ("kind", "keyframes"), where)
            frames = []
            for i, item in enumerate(_items(data, "keyframes", where)):
                at = f"{where}.keyframes[{i}]"
                _only(item, ("t_s", "force_n", "torque_nm"), at)
                frames.append(
                    (
                        _time(item, at),
                        _vec3(item.get("force_n"), f"{at}.force_n"),
                        _vec3(item.get("torque_nm", [0.0, 0.0, 0.0]), f"{at}.torque_nm"),
                    )
                )
            return canopen.ForceScript(tuple(frames)), frames[-1][0]
        keys = ("stiffness_n_per_m", "damping_n_s_per_m", "max_force_n")
        _only(data, ("kind", "waypoints", *keys), where)
        waypoints = []
        for i, item in enumerate(_items(data, "waypoints", where)):
            at = f"{where}.waypoints[{i}]"
            _only(item, ("t_s", "position_m"), at)
            waypoints.append((_time(item, at), _vec3(item.get("position_m"), f"{at}.position_m")))
        options = {}
        for key in keys:
            if key in data:
                value = data[key]
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ConfigError(f"{where}.{key} must be a number, got {value!r}")
                options[key] = float(value)
        return canopen.TrajectoryHand(tuple(waypoints), **options), waypoints[-1][0]
    except ValueError as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(f"{where}: {err}") from err
