"""The twisting tool (paper, figure 5-d): rotates the region's cross-sections about the tool axis.

Tool frame (see :mod:`visurf.tools._collide`): the locus position is the
centre of the tool's flat grip face, local ``x`` is the **twist axis** (the
grip's length ``length_m`` runs along it), local ``y`` spans the grip's
``width_m``, local ``z`` is the grip normal pointing back toward the handle.

The tool grips the surface under its face (the surface point on the axis
under the centre must lie within ``reach_m`` of the face along ``z``). The
axis is the line through that point along local ``x``; the cross-sections are
the surface's sections by planes perpendicular to it, the *start* section at
``x = -length_m / 2`` and the *end* section at ``x = +length_m / 2``.

**The angle comes from the tool's rotation about its axis, relative to the
surface:** it is the signed angle, about ``+x``, from the surface normal on
the axis at the end section (projected perpendicular to the axis) to the
tool's ``z`` axis. Deforming rotates each section at ``x`` about the axis by
``angle * (x + length_m / 2) / length_m`` (the start section stays, the end
section turns by the full angle, proportionally in between), so the end
section ends up square to the tool. Applying the same locus again therefore
changes (almost) nothing, and a stroke that rolls the tool step by step
twists the region by the stroke's total roll, as a hand twisting a grip would.

Outside the grip the rotation tapers smoothly to zero over ``blend`` times the
grip's length beyond the end section and ``blend`` times its width beyond its
sides, and the region (the parameter box of the gripped and transition part)
is fitted with RDDM (:func:`visurf.tools._conform.conform_region`): outside
that box the surface is unchanged exactly. The tests hold the measured section
angles within 0.01 rad of the profile.
"""

from __future__ import annotations

import logging
import math
from typing import Any, ClassVar

import numpy as np

from visurf.tools._collide import (
    REGION_PROBES,
    Face,
    FaceShape,
    probe_points,
    surface_contact,
    tool_frame,
)
from visurf.tools._conform import conform_region, snap_box
from visurf.tools._curving import (
    check_continuity,
    check_fit_params,
    check_resolution,
    check_surface,
)
from visurf.tools._protocol import ContactInfo, DeformResult, Locus, SpecValue
from visurf.tools._specs import TwistSpec
from visurf.tools._trowel import check_length
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: Twist angles below this (radians) leave the form unchanged.
MIN_TWIST_RAD = 1e-9


def _smooth_drop(s: FloatArray, width: float) -> FloatArray:
    """1 for s <= 0, 0 for s >= width, C1 smoothstep between (1 everywhere if width == 0)."""
    if width <= 0.0:
        return np.where(s <= 0.0, 1.0, 0.0)
    t = np.clip(s / width, 0.0, 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


class TwistTool(SpecValue):
    """A grip that twists the region's cross-sections about its axis (see the module docstring).

    Args:
        length_m: grip length along the twist axis (local x), metres.
        width_m: grip width along local y, metres.
        reach_m: how far (along z) the surface may be from the grip face and
            still be gripped; None for ``width_m / 2``.
        blend: transition beyond the grip, as a fraction of its length (past
            the end section) and of its width (past the sides).
        resolution: widest knot spacing in the region, as a fraction of the
            tool's size (radius; for the twist the smaller grip side).
        min_movable: movable control points per direction in the region, at least.
        continuity: C^k at the region's border (0 <= k < degree), or None for
            C^(degree-1); a k the form's degree cannot give raises DeformationError
            when deforming.

    Raises:
        ValueError: for a non-positive size or a bad fit parameter.
    """

    kind: ClassVar[str] = "twist"
    spec_type: ClassVar[type[TwistSpec]] = TwistSpec
    __slots__ = (
        "_blend",
        "_continuity",
        "_length_m",
        "_min_movable",
        "_reach_m",
        "_resolution",
        "_width_m",
    )

    def __init__(
        self,
        length_m: float = 0.2,
        width_m: float = 0.1,
        reach_m: float | None = None,
        blend: float = 0.5,
        resolution: float = 0.2,
        min_movable: int = 4,
        continuity: int | None = None,
    ) -> None:
        self._length_m = check_length("length_m", length_m)
        self._width_m = check_length("width_m", width_m)
        self._reach_m = 0.5 * self._width_m if reach_m is None else check_length("reach_m", reach_m)
        self._blend, self._min_movable = check_fit_params(blend, min_movable)
        self._resolution = check_resolution(resolution)
        self._continuity = check_continuity(continuity)

    def spec(self) -> TwistSpec:
        """The parameters as a :class:`~visurf.tools.TwistSpec` (it rebuilds this tool)."""
        return TwistSpec(
            length_m=self._length_m,
            width_m=self._width_m,
            reach_m=self._reach_m,
            blend=self._blend,
            resolution=self._resolution,
            min_movable=self._min_movable,
            continuity=self._continuity,
        )

    def __repr__(self) -> str:
        return f"TwistTool(length_m={self._length_m}, width_m={self._width_m})"

    def face(self) -> FaceShape:
        """The grip as a flat face: ``length_m`` along x, ``width_m`` along y."""
        return FaceShape(Face.FLAT, 0.5 * self._length_m, 0.5 * self._width_m)

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        """Penetration of the grip face into a surface (as a flat blade).

        Raises:
            TypeError: if ``form`` is not a surface in 3D.
        """
        return surface_contact(check_surface(form, self.kind), locus, self.face())

    def twist_angle(self, form: Any, locus: Locus) -> float | None:
        """The angle (radians, about +x) this locus would twist ``form`` by; None if not gripped.

        Raises:
            TypeError: if ``form`` is not a surface in 3D.
        """
        surface = check_surface(form, self.kind)
        origin, axes = tool_frame(locus)
        grip = self._grip(surface, origin, axes)
        return None if grip is None else grip[1]

    def _grip(
        self, surface: Any, origin: FloatArray, axes: FloatArray
    ) -> tuple[FloatArray, float] | None:
        """Axis point (world) and twist angle, or None when the surface is not gripped."""
        half = 0.5 * self._length_m
        out, found = probe_points(surface, origin, axes, np.array([0.0, half]), np.array([0.0]))
        if not (found[0, 0] and found[1, 0]) or abs(out[0, 0, 4]) > self._reach_m:
            return None
        centre = origin + out[0, 0, 4] * axes[2]
        normal = out[1, 0, 5:]
        ex, ez = axes[0], axes[2]
        across = normal - (normal @ ex) * ex
        angle = math.atan2(float(ex @ np.cross(across, ez)), float(across @ ez))
        return centre, angle

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        """Twist the gripped region so its end section is square to the tool.

        Returns the form unchanged when the surface is not gripped or the
        angle is below ``MIN_TWIST_RAD``.

        Raises:
            TypeError: if ``form`` is not a surface in 3D.
            DeformationError: if the region cannot be fitted (nothing changes).
        """
        surface = check_surface(form, self.kind)
        origin, axes = tool_frame(locus)
        grip = self._grip(surface, origin, axes)
        if grip is None or abs(grip[1]) < MIN_TWIST_RAD:
            return DeformResult(surface, surface.domain, False)
        centre, angle = grip
        length, width = self._length_m, self._width_m
        pad_x, pad_y = self._blend * length, self._blend * width
        xs = np.linspace(-0.5 * length, 0.5 * length + pad_x, REGION_PROBES)
        ys = np.linspace(-0.5 * width - pad_y, 0.5 * width + pad_y, REGION_PROBES)
        out, found = probe_points(surface, centre, axes, xs, ys)
        if not np.any(found):
            return DeformResult(surface, surface.domain, False)
        uv = out[..., :2][found]
        box = snap_box(
            surface,
            (
                (float(uv[:, 0].min()), float(uv[:, 0].max())),
                (float(uv[:, 1].min()), float(uv[:, 1].max())),
            ),
        )

        def twisted(points: FloatArray) -> FloatArray:
            local = (points - centre) @ axes.T
            x, y, z = local[:, 0], local[:, 1], local[:, 2]
            theta = angle * np.clip((x + 0.5 * length) / length, 0.0, 1.0)
            weight = _smooth_drop(x - 0.5 * length, pad_x) * _smooth_drop(
                np.abs(y) - 0.5 * width, pad_y
            )
            c, s = np.cos(theta), np.sin(theta)
            dy = weight * (y * c - z * s - y)
            dz = weight * (y * s + z * c - z)
            return points + dy[:, None] * axes[1] + dz[:, None] * axes[2]

        new, box = conform_region(
            surface,
            box,
            twisted,
            spacing_m=self._resolution * min(self._length_m, self._width_m),
            min_movable=self._min_movable,
            continuity=self._continuity,
        )
        logger.debug("twist: %.4f rad about %s through %s, region %s", angle, axes[0], centre, box)
        return DeformResult(new, box, True)
