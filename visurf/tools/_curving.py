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
the others where they are (the crease where the two meet is rounded over
``CREASE_BLEND`` of the depth); the region (the parameter box of the penetrated
part, widened by ``blend`` of its size on each side for the transition) is
fitted to that map with RDDM (:func:`visurf.tools._conform.conform_region`),
so outside the widened box the surface is unchanged exactly and the pressed
part takes the face's radius up to the fit's resolution (``min_movable``
control points per direction; the tests hold the fitted radius within 2 %).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, ClassVar, Literal

import numpy as np

from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms._types import FloatArray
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
from visurf.tools._trowel import check_length

logger = logging.getLogger(__name__)

#: Width of the rounded crease where the pressed part meets the rest, as a
#: fraction of the penetration depth: a sharp crease would make the least-squares
#: fit ring into the pressed part.
CREASE_BLEND = 0.3

FaceName = Literal["sphere", "cylinder"]
FACES: dict[str, Face] = {"sphere": Face.SPHERE, "cylinder": Face.CYLINDER}


def smooth_min(a: FloatArray, b: FloatArray, blend: float) -> FloatArray:
    """C1 minimum of a and b that rounds the crease where |a - b| < blend (b may be +inf)."""
    with np.errstate(invalid="ignore"):
        h = np.clip(0.5 + 0.5 * (b - a) / blend, 0.0, 1.0)
        out = b + (a - b) * h - blend * h * (1.0 - h)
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
            tool's size (radius; for the twist the smaller grip side).
        min_movable: movable control points per direction in the region, at least.
        continuity: C^k at the region's border (0 <= k < degree), or None for
            C^(degree-1); a k the form's degree cannot give raises DeformationError
            when deforming.

    Raises:
        ValueError: for a non-positive size or an unknown face.
    """

    kind: ClassVar[str] = "curving"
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

    def spec(self) -> dict[str, Any]:
        """JSON-safe parameters; ``CurvingTool(**spec minus kind)`` rebuilds this tool."""
        return {
            "kind": self.kind,
            "radius_m": self._radius_m,
            "face": self._face,
            "length_m": self._length_m,
            "blend": self._blend,
            "resolution": self._resolution,
            "min_movable": self._min_movable,
            "continuity": self._continuity,
        }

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

        pressed = pressing_map(origin, axes, shape, CREASE_BLEND * float(np.max(probes.excess)))
        new, region = conform_region(
            surface,
            region,
            pressed,
            spacing_m=self._resolution * self._radius_m,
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
        pressed = pressing_map(
            samples.origin, samples.axes, shape, CREASE_BLEND * float(np.max(samples.excess))
        )
        new, interval = conform_curve_region(
            curve,
            interval,
            pressed,
            spacing_m=self._resolution * self._radius_m,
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
