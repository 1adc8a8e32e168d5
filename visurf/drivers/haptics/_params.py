"""Parameters of the haptic loop, read from the rig file's ``haptics`` section."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from visurf.errors import ConfigError

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class AdmittanceParams:
    """The virtual mass-damper that turns force into commanded velocity.

    ``M dv/dt + D v = F_hand + F_contact`` per axis, integrated semi-implicitly
    (unconditionally stable in the damping).

    Attributes:
        mass_kg: virtual mass of the handle for the linear axes.
        damping_n_s_per_m: linear damping; free-air speed = force / damping.
        inertia_kg_m2: virtual inertia for the rotary axes.
        damping_nm_s_per_rad: rotary damping.
        deadband_n: hand forces below this magnitude are ignored (sensor offset and noise).
        deadband_nm: hand torques below this magnitude are ignored.
        tracking_gain_per_s: the handle follows the mass-damper's integrated
            position with this proportional gain on top of its velocity, so a
            drive whose velocity loop gives way under the hand (a finite
            velocity-loop stiffness) still moves at force / damping; 0 turns it off.
        tracking_error_max_m: the followed position never leads or lags the
            handle by more than this (anti wind-up against a limit or a stop).
    """

    mass_kg: float = 1.0
    damping_n_s_per_m: float = 40.0
    inertia_kg_m2: float = 0.01
    damping_nm_s_per_rad: float = 0.5
    deadband_n: float = 0.1
    deadband_nm: float = 0.005
    tracking_gain_per_s: float = 30.0
    tracking_error_max_m: float = 0.005


@dataclass(frozen=True, slots=True)
class ContactParams:
    """How the surface pushes back (paper, section 3: hardness is controllable).

    Attributes:
        stiffness_n_per_m: spring rate of the surface against penetration.
        hardness_n: the largest force the surface resists with; pushing harder
            makes it deform as pushed while the user feels this force.
        max_age_s: a contact older than this counts as no contact (never a stale push).
    """

    stiffness_n_per_m: float = 2000.0
    hardness_n: float = 8.0
    max_age_s: float = 0.05


@dataclass(frozen=True, slots=True)
class SafetyParams:
    """Limits modelled on OpenHaptics / CHAI3D device safety.

    Attributes:
        force_max_n: clamp of the rendered contact force magnitude.
        ramp_s: rendered forces ramp from 0 to full over this time after start.
        velocity_max_m_per_s: linear speed limit of the command.
        angular_velocity_max_rad_per_s: angular speed limit of the command.
        workspace_min_m: lower corner of the allowed workspace box.
        workspace_max_m: upper corner of the allowed workspace box.
        overrun_limit: this many consecutive overrun cycles (each one late enough
            that the clock skipped cycles before it) is a fault; a shared machine
            skips single cycles now and then, so the limit is about sustained overload.
        wrench_max_n: a measured hand force above this is a sensor fault.
        stuck_cycles: this many bit-identical wrench readings in a row is a
            stuck sensor (a live sensor always shows some noise).
    """

    force_max_n: float = 20.0
    ramp_s: float = 0.2
    velocity_max_m_per_s: float = 0.3
    angular_velocity_max_rad_per_s: float = 2.0
    workspace_min_m: Vec3 = (-0.14, -0.14, -0.14)
    workspace_max_m: Vec3 = (0.14, 0.14, 0.14)
    overrun_limit: int = 20
    wrench_max_n: float = 300.0
    stuck_cycles: int = 100


@dataclass(frozen=True, slots=True)
class HapticsParams:
    """Everything the haptic loop needs."""

    admittance: AdmittanceParams = AdmittanceParams()
    contact: ContactParams = ContactParams()
    safety: SafetyParams = SafetyParams()


_MAY_BE_ZERO = ("deadband_n", "deadband_nm", "ramp_s", "tracking_gain_per_s")


def _section(cls: type, data: Any, where: str) -> Any:
    if data is None:
        return cls()
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; known keys are {sorted(known)}")
    values: dict[str, Any] = {}
    for key, raw in data.items():
        default = getattr(cls(), key)
        if isinstance(default, tuple):
            if not (isinstance(raw, list | tuple) and len(raw) == 3):
                raise ConfigError(f"{where}.{key} must be a list of 3 numbers, got {raw!r}")
            values[key] = tuple(_number(v, f"{where}.{key}") for v in raw)
        elif isinstance(default, int):
            if isinstance(raw, bool) or not isinstance(raw, int) or raw < 1:
                raise ConfigError(f"{where}.{key} must be an integer >= 1, got {raw!r}")
            values[key] = raw
        else:
            value = _number(raw, f"{where}.{key}")
            if value < 0 or (value == 0 and key not in _MAY_BE_ZERO):
                raise ConfigError(f"{where}.{key} must be > 0, got {raw!r}")
            values[key] = value
    obj = cls(**values)
    if cls is SafetyParams and any(
        lo >= hi for lo, hi in zip(obj.workspace_min_m, obj.workspace_max_m, strict=True)
    ):
        raise ConfigError(f"{where}: workspace_min_m must be below workspace_max_m on every axis")
    return obj


def _number(raw: Any, where: str) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
        raise ConfigError(f"{where} must be a finite number, got {raw!r}")
    return float(raw)


def haptics_params_from_mapping(data: Any, *, where: str = "haptics") -> HapticsParams:
    """Validate a rig file's ``haptics`` section.

    Layout::

        haptics:
          admittance: {mass_kg: 1.0, damping_n_s_per_m: 40.0, ...}
          contact:    {stiffness_n_per_m: 2000.0, hardness_n: 8.0, max_age_s: 0.05}
          safety:     {force_max_n: 20.0, ramp_s: 0.2, velocity_max_m_per_s: 0.3, ...}

    Raises:
        ConfigError: naming the key and the reason for any unknown key or bad value.
    """
    if data is None:
        return HapticsParams()
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - {"admittance", "contact", "safety"})
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {unknown}; known keys are admittance, contact, safety"
        )
    return HapticsParams(
        admittance=_section(AdmittanceParams, data.get("admittance"), f"{where}.admittance"),
        contact=_section(ContactParams, data.get("contact"), f"{where}.contact"),
        safety=_section(SafetyParams, data.get("safety"), f"{where}.safety"),
    )
