"""The tool protocol: the contract between tools, the form actor and the haptic loop.

A tool (paper, section 2.2) has a shape and a size, which set the region and
shape of its deformation, a collision test against a form, and a deforming
function ``new_form = f_TOOL(old_form, locus)``. Everything here is pure: no
asyncio, CAN or vispy.

A user-defined tool implements :class:`Tool` and is registered by name in a
:class:`visurf.tools.ToolRegistry` (directly, or through the ``visurf.tools``
entry-point group), so designers add tools without editing ViSurf. Its
parameters are a :class:`visurf.tools.ToolSpec`, a frozen typed value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

from visurf.typing import ToolSpecLike

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Locus:
    """One sample of a tool's locus: location and direction (6 DOF) at a time.

    Attributes:
        position_m: tool reference point in the world frame, metres.
        orientation_xyzw: unit quaternion (x, y, z, w), world from tool frame.
        time_s: time of the sample, seconds.
    """

    position_m: Vec3
    orientation_xyzw: Quat = (0.0, 0.0, 0.0, 1.0)
    time_s: float = 0.0

    def rotation(self) -> tuple[Vec3, Vec3, Vec3]:
        """Return the rotation matrix (rows) of ``orientation_xyzw``.

        The quaternion is normalised first, so a slightly denormalised input
        from a sensor still gives a proper rotation.

        Raises:
            ValueError: if the quaternion has zero or non-finite norm.
        """
        x, y, z, w = self.orientation_xyzw
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if not math.isfinite(n) or n == 0.0:
            raise ValueError(
                f"orientation_xyzw must be a non-zero finite quaternion, got {self.orientation_xyzw}"
            )
        x, y, z, w = x / n, y / n, z / n, w / n
        return (
            (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
        )


@dataclass(frozen=True, slots=True)
class ContactInfo:
    """What a tool's collision test reports, for deformation and force feedback.

    Attributes:
        in_contact: whether the tool penetrates the form.
        penetration_m: penetration depth along ``normal``, metres (0 when not in contact).
        normal: unit contact normal, pointing out of the form toward the tool.
        point_m: contact point on the form, metres.
        params: form parameters of the contact point (``(t,)`` or ``(u, v)``).
    """

    in_contact: bool
    penetration_m: float = 0.0
    normal: Vec3 = (0.0, 0.0, 1.0)
    point_m: Vec3 = (0.0, 0.0, 0.0)
    params: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class DeformResult:
    """The outcome of a deforming function.

    Attributes:
        form: the new form (the old one when nothing changed).
        region: parameter region the deformation was confined to:
            ``((t0, t1),)`` for a curve, ``((u0, u1), (v0, v1))`` for a surface.
        changed: whether the form changed.
    """

    form: Any
    region: tuple[tuple[float, float], ...]
    changed: bool


@runtime_checkable
class Tool(Protocol):
    """What every tool provides. Subclasses / implementations must define all of it.

    Attributes:
        kind: registry name of the tool class (``"trowel"``, ``"curving"``, ...).
    """

    kind: ClassVar[str]

    def spec(self) -> ToolSpecLike:
        """Return the tool's parameters as a frozen, typed spec (``kind`` and
        every parameter), such that ``registry.make(tool.spec())`` rebuilds an
        equal tool."""
        ...

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        """Test the tool at ``locus`` against ``form``; never raises for no contact."""
        ...

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        """Return the deformed form for the tool at ``locus``.

        Must be all-or-nothing: either a complete new form or a
        :class:`visurf.errors.DeformationError`, never a half-applied change.
        """
        ...


class SpecValue:
    """Value semantics for a tool from its :meth:`spec`: equal specs, equal tools.

    Specs of different kinds are of different classes, so tools of different
    kinds never compare equal; the hash agrees with equality. Mix in before
    ``object`` (no slots).
    """

    __slots__ = ()

    def spec(self) -> ToolSpecLike:  # pragma: no cover - every tool overrides it
        """The tool's parameters as a frozen, typed spec."""
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SpecValue) and self.spec() == other.spec()

    def __hash__(self) -> int:
        return hash(self.spec())
