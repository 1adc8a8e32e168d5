"""Push and swell as tools: a spherical tip that pushes a form regionally (RDDM).

The tip is a sphere of radius ``tip_radius_m`` centred at the locus position
(its orientation does not matter). Collision: the closest point of the form
to the centre (:meth:`closest_point`); the tip is in contact when that
distance is below the radius, with penetration ``radius - distance`` and
the contact normal pointing from the form toward the centre. A point tip
cannot be used (radius > 0), since it never penetrates a surface.

Deformation: the contact point is pushed out of the tip, onto the sphere
(target ``point - penetration * normal``), over a region of the form around
it. ``size_m`` is the region's radius in metres: the region is the parameter
box ``[u - size_m / |S_u|, u + size_m / |S_u|] x [v - size_m / |S_v|, ...]``
at the contact (``t +- size_m / |C'|`` on a curve), clipped to the domain,
each bound snapped to an existing knot when one lies within a quarter of the
region's half-width of it, so a stroke of pushes at nearby places reuses
knots instead of inserting new ones each time. Push uses RDDM's least-norm regional push,
swell the swelling variation (figure 4-b). Outside the region the form is
unchanged; the border continuity is C^(p-1) or ``continuity``. A push tool
with ``method="weighted"`` or ``"nearest"`` does plain DDM instead (figures
2-b, 2-a): no knots are inserted and the change covers the supports of the
moved control points, which is the region it reports.

The collision follows the tip's centre; a tip moved through the form in one
step (further than its radius) pushes from the other side. The haptic loop
moves it a few micrometres per cycle.

Curves of dimension 2 use the (x, y) of the locus position; contact normals
are reported in 3-D with z = 0.
"""

from __future__ import annotations

import logging
import math
from typing import Any, ClassVar

import msgspec
import numpy as np

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools._ddm import push_nearest, push_weighted
from visurf.tools._formops import Form, check_form
from visurf.tools._protocol import ContactInfo, DeformResult, Locus, SpecValue
from visurf.tools._rddm import regional_push
from visurf.tools._region import DEFAULT_MIN_MOVABLE
from visurf.tools._specs import PushSpec, SwellSpec
from visurf.tools._variations import swell
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: A bound snaps to an existing knot closer than this fraction of the
#: region's half-width.
KNOT_SNAP_FRACTION = 0.25


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out) or out <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return out


def _vec3(vec: FloatArray) -> tuple[float, float, float]:
    out = [float(x) for x in vec[:3]] + [0.0] * (3 - min(3, vec.size))
    return (out[0], out[1], out[2])


def _snap(bound: float, knots: FloatArray, reach: float) -> float:
    """``bound`` moved to the nearest existing knot within ``reach`` (either way), if any."""
    gap = np.abs(knots - bound)
    i = int(np.argmin(gap))
    return float(knots[i]) if gap[i] <= reach else bound


class PushTool(SpecValue):
    """RDDM push with a spherical tip (kind ``"push"``).

    Args:
        size_m: radius of the deformed region around the contact, metres.
        tip_radius_m: radius of the spherical tip, metres.
        continuity: border continuity C^k of the region, or None for C^(p-1).
        min_movable: least number of movable control points per direction.
        method: ``"regional"`` (RDDM, the default), or DDM ``"weighted"``
            (figure 2-b) or ``"nearest"`` (figure 2-a), see :attr:`METHODS`.

    Raises:
        ValueError: for a non-positive size or radius, or a bad continuity
            or ``min_movable`` (the message names the parameter).
    """

    kind: ClassVar[str] = "push"
    spec_type: ClassVar[type[PushSpec]] = PushSpec
    #: ``"regional"``: RDDM over ``size_m``; ``"weighted"`` / ``"nearest"``:
    #: DDM (figures 2-b / 2-a), whose region is the support of the moved
    #: control points (``size_m``, ``continuity``, ``min_movable`` unused).
    METHODS: ClassVar[tuple[str, ...]] = ("regional", "weighted", "nearest")
    _method = staticmethod(regional_push)

    def __init__(
        self,
        size_m: float = 0.05,
        tip_radius_m: float = 0.005,
        continuity: int | None = None,
        min_movable: int = DEFAULT_MIN_MOVABLE,
        method: str = "regional",
    ) -> None:
        if method not in self.METHODS:
            raise ValueError(f"method must be one of {self.METHODS}, got {method!r}")
        self.method = method
        self.size_m = _positive(size_m, "size_m")
        self.tip_radius_m = _positive(tip_radius_m, "tip_radius_m")
        if continuity is not None and (
            isinstance(continuity, bool) or not isinstance(continuity, int) or continuity < 0
        ):
            raise ValueError(f"continuity must be None or an int k >= 0 (C^k), got {continuity!r}")
        self.continuity = continuity
        if isinstance(min_movable, bool) or not isinstance(min_movable, int) or min_movable < 1:
            raise ValueError(f"min_movable must be an int >= 1, got {min_movable!r}")
        self.min_movable = min_movable

    def spec(self) -> PushSpec:
        """The parameters as a :class:`~visurf.tools.PushSpec` (a SwellSpec for a swell)."""
        return self.spec_type(
            size_m=self.size_m,
            tip_radius_m=self.tip_radius_m,
            continuity=self.continuity,
            min_movable=self.min_movable,
            method=self.method,  # type: ignore[arg-type]
        )

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in msgspec.structs.asdict(self.spec()).items())
        return f"{type(self).__name__}({params})"

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        """Sphere tip against ``form``: depth ``radius - distance``, normal toward the tip."""
        form = check_form(form)
        centre = np.asarray(locus.position_m, dtype=np.float64)[: form.dim]
        proj = form.closest_point(centre)
        point = np.asarray(proj.points, dtype=np.float64)
        params = tuple(float(x) for x in np.asarray(proj.params).reshape(-1))
        dist = float(proj.distances)
        away = centre - point
        if dist > 1e-12 * max(1.0, self.tip_radius_m):
            normal = away / float(np.linalg.norm(away))
        else:
            normal = _form_normal(form, params)
        inside = dist < self.tip_radius_m
        return ContactInfo(
            in_contact=inside,
            penetration_m=self.tip_radius_m - dist if inside else 0.0,
            normal=_vec3(normal),
            point_m=_vec3(point),
            params=params,
        )

    def region(self, form: Form, params: tuple[float, ...]) -> tuple[tuple[float, float], ...]:
        """The parameter region of a push at ``params`` (see the module docstring)."""
        speeds: tuple[float, ...]
        domains: tuple[tuple[float, float], ...]
        knots: tuple[FloatArray, ...]
        if isinstance(form, BSplineSurface):
            first = form.point_derivatives(*params) if form.dim == 3 else None
            if first is not None:
                speeds = (float(np.linalg.norm(first[1])), float(np.linalg.norm(first[2])))
            else:
                d = form.derivatives(params[0], params[1], 1)
                speeds = (float(np.linalg.norm(d[1, 0])), float(np.linalg.norm(d[0, 1])))
            domains = form.domain
            knots = form.knots
        else:
            speeds = (float(np.linalg.norm(form.derivatives(params[0], 1)[1])),)
            domains = (form.domain,)
            knots = (form.knots,)
        out = []
        for s, speed, (d0, d1), k in zip(params, speeds, domains, knots, strict=True):
            if not speed > 0.0:
                raise DeformationError(
                    f"the form is degenerate at the contact {params} (zero tangent); push elsewhere"
                )
            half = min(self.size_m / speed, d1 - d0)
            reach = KNOT_SNAP_FRACTION * half
            lo = _snap(max(d0, s - half), k, reach)
            hi = _snap(min(d1, s + half), k, reach)
            out.append((lo, hi))
        return tuple(out)

    def _apply(
        self, form: Form, region: Any, params: tuple[float, ...], target: FloatArray
    ) -> Form:
        # the tool's own snapping (above) sets the region; the deforming
        # function must not move it again, so the region reported is exact
        return self._method(
            form,
            region,
            params,
            target,
            continuity=self.continuity,
            min_movable=self.min_movable,
            snap=0.0,
        )

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        """Push the form out of the tip over the tool's region (unchanged if no contact).

        Raises:
            DeformationError: if the region cannot be set up at the contact.
        """
        form = check_form(form)
        contact = self.collide(form, locus)
        if not contact.in_contact:
            return DeformResult(form=form, region=(), changed=False)
        params = contact.params
        normal = np.asarray(contact.normal)[: form.dim]
        target = np.asarray(contact.point_m)[: form.dim] - contact.penetration_m * normal
        if self.method == "regional":
            region = self.region(form, params)
            new = self._apply(form, region, params, target)
        else:
            ddm = push_weighted if self.method == "weighted" else push_nearest
            new = ddm(form, params, target)
            region = _moved_support(form, new)
        logger.debug("%s at %s over %s", self.kind, params, region)
        return DeformResult(form=new, region=region, changed=True)


class SwellTool(PushTool):
    """The swelling variation (figure 4-b) as a tool (kind ``"swell"``); same parameters."""

    kind: ClassVar[str] = "swell"
    spec_type: ClassVar[type[PushSpec]] = SwellSpec
    METHODS: ClassVar[tuple[str, ...]] = ("regional",)
    _method = staticmethod(swell)


def _moved_support(old: Form, new: Form) -> tuple[tuple[float, float], ...]:
    """Parameter box covering the supports of the control points that moved."""
    moved = np.any(new.control_points != old.control_points, axis=-1)
    if isinstance(old, BSplineSurface):
        axes = (np.flatnonzero(moved.any(axis=1)), np.flatnonzero(moved.any(axis=0)))
        parts = zip(axes, old.degree, old.knots, old.domain, strict=True)
    else:
        parts = zip(
            (np.flatnonzero(moved),), (old.degree,), (old.knots,), (old.domain,), strict=True
        )
    out = []
    for idx, p, k, (d0, d1) in parts:
        lo, hi = (float(k[idx[0]]), float(k[idx[-1] + p + 1])) if idx.size else (d0, d0)
        out.append((max(lo, d0), min(hi, d1)))
    return tuple(out)


def _form_normal(form: Form, params: tuple[float, ...]) -> FloatArray:
    """Unit normal at ``params``: surface normal, in-plane normal of a 2-D curve, else z."""
    if isinstance(form, BSplineSurface):
        return np.asarray(form.normal(params[0], params[1]))
    if isinstance(form, BSplineCurve) and form.dim == 2:
        tan = np.asarray(form.tangent(params[0]))
        return np.array([-tan[1], tan[0]])
    out = np.zeros(form.dim)
    out[-1] = 1.0
    return out
