"""Curving tools (paper, figure 5-b and 5-c): a spherical or cylindrical face whose radius the pushed region takes.

Tool frame (see :mod:`visurf.tools._collide`): the locus position is the
face's lowest point, local ``z`` points from the face back toward the handle
and the tool pushes along ``-z``.

* ``face="sphere"``: a ball of ``radius_m`` centred at ``(0, 0, radius_m)``;
  its lower half is the face.
* ``face="cylinder"``: a cylinder of ``radius_m`` whose axis is local ``x``
  through ``(0, 0, radius_m)``, straight over ``length_m`` and closed by
  hemispherical ends (a capsule), so the groove it presses ends in rounded
  walls rather than in steps.

On a planar curve (dim 2) the face acts through its section by the tool's
local xz plane (a circle for the sphere, a flat-bottomed capsule outline for
the cylinder), lying in the drawing plane with ``x`` along the tool's x axis
and the push along the in-plane perpendicular (the tool's ``-y`` for a tool
turned about z); see :func:`visurf.tools._curve_contact.sample_curve_face`.

The size sets the region: the pushed region is the part of the surface that
the face has entered (found by probing the footprint), so a bigger tool
pushed to the same depth makes a bigger region. Deforming presses every
surface point that is inside the tool onto the face along ``-z`` and leaves
the others where they are; the crease where the two meet is rounded, C2
(:func:`smooth_min`), so that the rounding spans ``ROUNDING`` of the imprint's
radius ``a`` (for a face of radius ``r`` pressed ``d`` into a flat surface,
``a = sqrt(2 r d - d^2)``): the crease height is ``ROUNDING * a * s / 2``
with ``s = a / (r - d)`` the face's slope at the rim. The region (the
parameter box of the penetrated part, widened by ``blend`` of its size on
each side for the transition) is fitted to that map with RDDM
(:func:`visurf.tools._conform.conform_region`), with knots no farther apart
than ``KNOT_SPACING * ROUNDING * a`` (and ``resolution * r``), so the
spline resolves the rounding and does not ring into the pressed part.
Outside the widened box the surface is unchanged exactly; the pressed part
(where the face lies at least the crease height below the surface) takes the
face's radius: the tests hold the principal curvatures at the bottom within
5 % of 1/r (median over placements), no curvature sign change in the pressed
part and a sphere fit within 1 %, for depths 0.1 to 0.5 r.

Why this and not a fairing term: measured on a 1 m bicubic plate, r = 5 and
10 cm, depths 0.1-0.5 r, five placements each, the former fit (crease over
0.3 of the depth, knots 0.2 r apart) had its bottom curvature off by 14-45 %
(median) with curvature sign changes inside the pressed part; adding a
thin-plate fairing term to that least-squares fit (weights 1e-11 to 1e-4)
never removed the sign changes and, where it smoothed, flattened the dimple
(bottom 4-99 % off, sphere fit up to 16 % off): the ringing comes from a
crease narrower than the knot spacing, which fairing cannot resolve. Tying
the rounding width and the knot spacing to the imprint, with a C2 rounding,
gives 0.1-0.9 % (median; 1.2 % at worst) at the bottom, curvature at least
0.3/r everywhere in the pressed part and sphere fits within 0.02 %, with about
20 knot spans per direction in the region (a C1 rounding: 0.4-0.6 % at the
bottom, but its curvature jump at the rounding's start left a sign change).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any, ClassVar, Literal

import numpy as np

from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools._collide import (
    REGION_PROBES,
    Face,
    FaceShape,
    penetrated_box,
    probe_surface,
    surface_contact,
    tool_frame,
)
from visurf.tools._conform import conform_curve_region, conform_region, snap_box, widened_box
from visurf.tools._curve_contact import curve_face_contact, penetrated_interval, sample_curve_face
from visurf.tools._protocol import ContactInfo, DeformResult, Locus, SpecValue
from visurf.tools._specs import CurvingSpec
from visurf.tools._trowel import check_length
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: Width of the rounded crease where the pressed part meets the rest, as a
#: fraction of the imprint's radius (a sharp crease would make the
#: least-squares fit ring into the pressed part).
ROUNDING = 0.4

#: Widest knot spacing in the fitted region, as a fraction of the rounding's
#: width: the spline must resolve the rounding to follow it without ringing.
KNOT_SPACING = 0.3

#: The depth used for the rim's slope is capped at this fraction of the face's
#: radius (pressed to its equator, the rim would be vertical).
SLOPE_DEPTH_CAP = 0.9


def imprint_radius_m(radius_m: float, depth_m: float) -> float:
    """Radius of the circle where a ball of ``radius_m`` pressed ``depth_m`` meets a plane."""
    d = min(max(depth_m, 0.0), radius_m)
    return math.sqrt(max(2.0 * radius_m * d - d * d, 0.0))


def crease_m(radius_m: float, depth_m: float) -> float:
    """Height over which the crease is rounded (:func:`smooth_min`), metres.

    ``ROUNDING * a * s / 2``: a rounding about ``ROUNDING * a`` wide across the
    rim of an imprint of radius ``a``, whose face slope there is ``s``.
    """
    a = imprint_radius_m(radius_m, depth_m)
    d = min(depth_m, SLOPE_DEPTH_CAP * radius_m)
    slope = imprint_radius_m(radius_m, d) / (radius_m - d)
    return max(0.5 * ROUNDING * a * slope, 1e-12)


def knot_spacing_m(radius_m: float, depth_m: float, resolution: float) -> float:
    """Widest knot spacing of the fit: resolves the rounding, at most ``resolution * r``."""
    a = imprint_radius_m(radius_m, depth_m)
    return max(min(resolution * radius_m, KNOT_SPACING * ROUNDING * a), 1e-6 * radius_m)


FaceName = Literal["sphere", "cylinder"]
FACES: dict[str, Face] = {"sphere": Face.SPHERE, "cylinder": Face.CYLINDER}


def smooth_min(a: FloatArray, b: FloatArray, blend: float) -> FloatArray:
    """C2 minimum of a and b that rounds the crease where |a - b| < blend (b may be +inf).

    ``min(a, b) - blend * h^3 / 6`` with ``h = max(blend - |a - b|, 0) / blend``:
    its curvature starts from zero where the rounding begins, so a cubic
    spline can follow it (a C1 rounding's curvature jump rings into the
    pressed part).
    """
    with np.errstate(invalid="ignore"):
        h = np.maximum(blend - np.abs(a - b), 0.0) / blend
        out = np.minimum(a, b) - blend * h**3 / 6.0
    return np.where(np.isfinite(b), out, a)


def pressing_map(
    origin: FloatArray, axes: FloatArray, shape: FaceShape, blend_m: float
) -> Callable[[FloatArray], FloatArray]:
    """Map points inside the face onto it along the push axis, others (nearly) unchanged.

    Args:
        origin: tool origin, shape (dim,).
        axes: tool axes as rows, (x, y, z) in 3D or (x, h) in the plane; the
            last one is the height axis the face pushes against.
        shape: the face.
        blend_m: width of the rounded crease (:func:`smooth_min`).
    """

    def pressed(points: FloatArray) -> FloatArray:
        local = (points - origin) @ axes.T
        height = local[:, -1]
        across = local[:, 1] if axes.shape[0] == 3 else np.zeros(height.size)
        face = shape.heights(local[:, 0], across)
        return points - (height - smooth_min(height, face, blend_m))[:, None] * axes[-1]

    return pressed


def check_resolution(resolution: object) -> float:
    """Validate a knot-spacing fraction in (0, 1].

    Raises:
        ValueError: otherwise.
    """
    r = float(resolution)  # type: ignore[arg-type]
    if not 0.0 < r <= 1.0:
        raise ValueError(
            f"resolution must be a fraction of the tool size in (0, 1], got {resolution!r}"
        )
    return r


def check_continuity(continuity: object) -> int | None:
    """Validate a border continuity: None or an int k >= 0 (checked against the degree later).

    Raises:
        ValueError: for anything else.
    """
    if continuity is None:
        return None
    if isinstance(continuity, bool) or not isinstance(continuity, int) or continuity < 0:
        raise ValueError(f"continuity must be None or an int >= 0 (C^k), got {continuity!r}")
    return continuity


def check_fit_params(blend: object, min_movable: object) -> tuple[float, int]:
    """Validate the region-fit parameters shared by the fitting tools.

    Raises:
        ValueError: if ``blend`` is not in [0, 2] or ``min_movable`` not an int >= 2.
    """
    b = float(blend)  # type: ignore[arg-type]
    if not 0.0 <= b <= 2.0:
        raise ValueError(f"blend must be a fraction of the region in [0, 2], got {blend!r}")
    if isinstance(min_movable, bool) or not isinstance(min_movable, int) or min_movable < 2:
        raise ValueError(f"min_movable must be an int >= 2, got {min_movable!r}")
    return b, min_movable


class CurvingTool(SpecValue):
    """A spherical or cylindrical face; the pushed region takes its radius.

    Args:
        radius_m: face radius, metres.
        face: ``"sphere"`` or ``"cylinder"``.
        length_m: cylinder's straight length along local x (ignored by a sphere);
            None for ``4 * radius_m``.
        blend: transition zone around the pressed part, per side, as a
            fraction of its parameter extent.
        resolution: widest knot spacing in the region, as a fraction of the
            tool's size (radius; for the twist the smaller grip side); the
            rounding of the crease may ask for finer (``KNOT_SPACING``).
        min_movable: movable control points per direction in the region, at least.
        continuity: C^k at the region's border (0 <= k < degree), or None for
            C^(degree-1); a k the form's degree cannot give raises DeformationError
            when deforming.

    Raises:
        ValueError: for a non-positive size or an unknown face.
    """

    kind: ClassVar[str] = "curving"
    spec_type: ClassVar[type[CurvingSpec]] = CurvingSpec
    __slots__ = (
        "_blend",
        "_continuity",
        "_face",
        "_length_m",
        "_min_movable",
        "_radius_m",
        "_resolution",
    )

    def __init__(
        self,
        radius_m: float = 0.05,
        face: FaceName = "sphere",
        length_m: float | None = None,
        blend: float = 0.25,
        resolution: float = 0.2,
        min_movable: int = 4,
        continuity: int | None = None,
    ) -> None:
        self._radius_m = check_length("radius_m", radius_m)
        if face not in FACES:
            raise ValueError(f"face must be one of {tuple(FACES)}, got {face!r}")
        self._face: FaceName = face
        self._length_m = (
            4.0 * self._radius_m if length_m is None else check_length("length_m", length_m)
        )
        self._blend, self._min_movable = check_fit_params(blend, min_movable)
        self._resolution = check_resolution(resolution)
        self._continuity = check_continuity(continuity)

    @property
    def radius_m(self) -> float:
        """Face radius, metres."""
        return self._radius_m

    def spec(self) -> CurvingSpec:
        """The parameters as a :class:`~visurf.tools.CurvingSpec` (it rebuilds this tool)."""
        return CurvingSpec(
            radius_m=self._radius_m,
            face=self._face,
            length_m=self._length_m,
            blend=self._blend,
            resolution=self._resolution,
            min_movable=self._min_movable,
            continuity=self._continuity,
        )

    def __repr__(self) -> str:
        return f"CurvingTool(radius_m={self._radius_m}, face={self._face!r})"

    def face(self) -> FaceShape:
        """The face as a height field in the tool frame."""
        r = self._radius_m
        half_x = r if self._face == "sphere" else 0.5 * self._length_m + r
        return FaceShape(FACES[self._face], half_x, r, r)

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        """Penetration of the face into a surface (or a 2D curve), along the tool axis.

        Raises:
            TypeError: if ``form`` is neither a surface in 3D nor a 2D curve.
        """
        if isinstance(form, BSplineCurve) and form.dim == 2:
            return curve_face_contact(form, locus, self.face())
        return surface_contact(check_surface(form, self.kind), locus, self.face())

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        """Press the form onto the face where the face has entered it.

        Raises:
            TypeError: if ``form`` is neither a surface in 3D nor a 2D curve.
            DeformationError: if the region cannot be fitted (nothing changes).
        """
        if isinstance(form, BSplineCurve) and form.dim == 2:
            return self._deform_curve(form, locus)
        surface = check_surface(form, self.kind)
        origin, axes = tool_frame(locus)
        shape = self.face()
        probes = probe_surface(surface, origin, axes, shape, REGION_PROBES)
        box = penetrated_box(surface, probes)
        if box is None:
            return DeformResult(surface, surface.domain, False)
        region = snap_box(surface, widened_box(surface, box, self._blend))

        depth = float(np.max(probes.excess))
        pressed = pressing_map(origin, axes, shape, crease_m(self._radius_m, depth))
        new, region = conform_region(
            surface,
            region,
            pressed,
            spacing_m=knot_spacing_m(self._radius_m, depth, self._resolution),
            min_movable=self._min_movable,
            continuity=self._continuity,
        )
        logger.debug("curving: pressed box %s, region %s", box, region)
        return DeformResult(new, region, True)

    def _deform_curve(self, curve: BSplineCurve, locus: Locus) -> DeformResult:
        shape = self.face()
        samples = sample_curve_face(curve, locus, shape)
        pushed = penetrated_interval(samples)
        if pushed is None:
            return DeformResult(curve, (curve.domain,), False)
        (lo, hi), (d0, d1) = pushed, curve.domain
        pad = self._blend * (hi - lo)
        interval = (max(d0, lo - pad), min(d1, hi + pad))
        depth = float(np.max(samples.excess))
        pressed = pressing_map(samples.origin, samples.axes, shape, crease_m(self._radius_m, depth))
        new, interval = conform_curve_region(
            curve,
            interval,
            pressed,
            spacing_m=knot_spacing_m(self._radius_m, depth, self._resolution),
            min_movable=self._min_movable,
            continuity=self._continuity,
        )
        logger.debug("curving: pressed curve on [%s, %s], region %s", lo, hi, interval)
        return DeformResult(new, (interval,), True)


def check_surface(form: Any, kind: str) -> BSplineSurface:
    """Return ``form`` if it is a surface in 3D.

    Raises:
        TypeError: otherwise, naming the tool.
    """
    if not isinstance(form, BSplineSurface):
        raise TypeError(f"the {kind} tool works on a BSplineSurface, got {type(form).__name__}")
    if form.dim != 3:
        raise TypeError(f"the {kind} tool needs a surface in 3D (dim 3), got dim {form.dim}")
    return form
