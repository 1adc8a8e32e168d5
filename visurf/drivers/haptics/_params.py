"""Parameters of the haptic loop, read from the rig file's ``haptics`` section.

Each section is a frozen ``msgspec.Struct`` whose types are its schema:
unknown keys are refused, a rate or gain must be > 0 (a deadband, a ramp or
the tracking gain may be 0), a count >= 1, every number finite; a bad value
gets one line naming the file, the key's path and the reason (see
:mod:`visurf._schema`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import msgspec
from msgspec import Meta

from visurf import _schema
from visurf.errors import ConfigError

Vec3 = tuple[float, float, float]
#: The largest value any haptics parameter may take (in its own unit): products
#: of parameters stay far from float overflow.
MAX_VALUE = 1e9
#: A value that must be > 0 (and finite, see :class:`FiniteTable`).
Positive = Annotated[float, Meta(gt=0, le=MAX_VALUE)]
#: A value that may be 0 (a deadband, a ramp, a gain that turns a feature off).
NonNegative = Annotated[float, Meta(ge=0, le=MAX_VALUE)]
#: A number of cycles or readings.
Count = Annotated[int, Meta(ge=1, le=1_000_000_000)]


class FiniteTable(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A table of the haptics configuration: unknown keys refused, every number finite."""

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            values = value if isinstance(value, tuple) else (value,)
            if any(isinstance(v, float) and not math.isfinite(v) for v in values):
                raise ValueError(f"{name} must be a finite number, got {value!r}")


class AdmittanceParams(FiniteTable, frozen=True, kw_only=True):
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

    mass_kg: Positive = 1.0
    damping_n_s_per_m: Positive = 40.0
    inertia_kg_m2: Positive = 0.01
    damping_nm_s_per_rad: Positive = 0.5
    deadband_n: NonNegative = 0.1
    deadband_nm: NonNegative = 0.005
    tracking_gain_per_s: NonNegative = 30.0
    tracking_error_max_m: Positive = 0.005


class ContactParams(FiniteTable, frozen=True, kw_only=True):
    """How the surface pushes back (paper, section 3: hardness is controllable).

    Attributes:
        stiffness_n_per_m: spring rate of the surface against penetration.
        hardness_n: the largest force the surface resists with; pushing harder
            makes it deform as pushed while the user feels this force.
        max_age_s: a contact proxy older than this is stale: its force fades out.
        fade_s: a stale proxy's force (or a gone tool node's) falls linearly to
            zero over this time, and fresh proxies bring it back over the same
            time: never a jump. So a modeller that stops answering leaves no
            force after ``max_age_s + fade_s``.
    """

    stiffness_n_per_m: Positive = 2000.0
    hardness_n: Positive = 8.0
    max_age_s: Positive = 0.1
    fade_s: NonNegative = 0.1


class SafetyParams(FiniteTable, frozen=True, kw_only=True):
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

    force_max_n: Positive = 20.0
    ramp_s: NonNegative = 0.2
    velocity_max_m_per_s: Positive = 0.3
    angular_velocity_max_rad_per_s: Positive = 2.0
    workspace_min_m: Vec3 = (-0.14, -0.14, -0.14)
    workspace_max_m: Vec3 = (0.14, 0.14, 0.14)
    overrun_limit: Count = 20
    wrench_max_n: Positive = 300.0
    stuck_cycles: Count = 100

    def __post_init__(self) -> None:
        super().__post_init__()
        if any(lo >= hi for lo, hi in zip(self.workspace_min_m, self.workspace_max_m, strict=True)):
            raise ValueError("workspace_min_m must be below workspace_max_m on every axis")


class HapticsParams(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Everything the haptic loop needs."""

    admittance: AdmittanceParams = AdmittanceParams()
    contact: ContactParams = ContactParams()
    safety: SafetyParams = SafetyParams()


def haptics_params_from_mapping(
    data: Any, *, source: str = "haptics section", path: str = "$.haptics"
) -> HapticsParams:
    """Validate a rig file's ``haptics`` section.

    Layout::

        haptics:
          admittance: {mass_kg: 1.0, damping_n_s_per_m: 40.0, ...}
          contact:    {stiffness_n_per_m: 2000.0, hardness_n: 8.0, max_age_s: 0.1, fade_s: 0.1}
          safety:     {force_max_n: 20.0, ramp_s: 0.2, velocity_max_m_per_s: 0.3, ...}

    Args:
        data: the section (None: every default).
        source: the file it came from, for messages.
        path: its JSON path there.

    Raises:
        ConfigError: one line naming the source, the key's path and the reason.
    """
    if data is None:
        return HapticsParams()
    params: HapticsParams = _schema.convert(
        data, HapticsParams, source=source, path=path, error=ConfigError
    )
    return params
