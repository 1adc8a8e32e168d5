"""The trowel (paper, section 2.2 and figure 5-a): a flat blade that makes the pushed region flat.

Tool frame (see :mod:`visurf.tools._collide`): the locus position is the
blade's centre, local ``x`` runs along the blade's length, local ``y`` along
its width, local ``z`` is the blade normal pointing back toward the handle;
the blade pushes along ``-z``.

**2D trowel on a planar curve (dim 2).** The blade is the segment of
``length_m`` along local x (projected into the xy plane). When it crosses the
curve at Pt1 = C(t1) and Pt2 = C(t2), t1 < t2 the first and last crossings,
the paper's algorithm runs as printed:

1. insert the knots t1 and t2 unless they already are knots;
2. ``n1`` = segment number of t1, ``n2`` = segment number of t2 + degree;
   with spans indexed as ``knots[s] <= t < knots[s+1]`` that is
   ``n1 = s1 - d`` (s1 the span starting at t1) and ``n2 = s2`` (the first
   index of t2 in the knot vector), so V[n1] .. V[n2-1] are exactly the control
   points that influence [t1, t2];
3. V[i] for n1 <= i < n2 are placed evenly on the segment Pt1-Pt2
   (``V[i] = Pt1 + (i - n1) / (n2 - 1 - n1) (Pt2 - Pt1)``; the paper's printed
   weights ``(n2 - i + 1)`` and ``(i - n1)`` over ``(n2 - n1 + 1)`` would stop
   short of Pt2, so the even spacing the text describes is used).

All control points of every span in [t1, t2] then lie on the blade line, so
that part of the curve is straight. **Reach** (``confine="paper"``): V[i] moves
the curve on its support ``[knots[i], knots[i+d+1]]``, so the change reaches
``[knots[n1], knots[n2+d]] = [knots[s1-d], knots[s2+d]]`` of the refined knot
vector: d knots (counted with multiplicity) beyond each crossing, which is
what :attr:`DeformResult.region` reports. Outside it the curve is unchanged.

**Strict variant** (``confine="strict"``): RDDM-style, the change stays inside
[t1, t2]. Besides t1 and t2, knots are inserted at ``t1 + m k / d`` (k = d,
d-1, ..., m = ``margin`` times ``t2 - t1``) until (t1, t1 + m] holds d knots,
existing ones counting, and likewise at ``t2 - m k / d`` in [t2 - m, t2). Only
control points whose support lies in [t1, t2] move, placed on the blade line
at their Greville abscissae's share of Pt1-Pt2. The curve is unchanged outside [t1, t2] and straight on
[t1 + m, t2 - m]; the borders keep C^(d-1).

The haptic contact (:meth:`TrowelTool.collide`) reports the largest distance of
the curve on [t1, t2] from the blade line as the penetration, the line normal
toward that part as the contact normal, and no contact for fewer than two
crossings.

**3D trowel on a surface.** The blade is the rectangle ``length_m`` x
``width_m``; the pushed region is the parameter box around the surface part
that penetrates the blade (found by probing, see :func:`surface_contact`).
Its bounds are known only to a probe spacing, so each is widened onto an
existing knot when one lies within a quarter of the box's extent (a
stroke of pushes then reuses its knots instead of adding four per push).
The same two steps run in u and in v, and the moved control points are
projected orthogonally onto the blade plane (the 2D "evenly on Pt1-Pt2" has no
unique analogue on a plane; projecting keeps the net's layout). The region is
then flat; the change reaches d knots beyond the box in each direction
(``paper``) or stays in the box with the flat part shrunk by the margin
(``strict``).
"""

from __future__ import annotations

import logging
import math
from typing import Any, ClassVar, Literal

import numpy as np

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms.lowlevel import multiplicity
from visurf.tools._collide import (
    REGION_PROBES,
    Face,
    FaceShape,
    penetrated_box,
    probe_surface,
    surface_contact,
    tool_frame,
)
from visurf.tools._conform import snap_box
from visurf.tools._curve_contact import blade_curve_hit, blade_segment_2d, curve_contact
from visurf.tools._protocol import ContactInfo, DeformResult, Locus, SpecValue
from visurf.tools._specs import TrowelSpec
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: A crossing this close (relative to the domain) to a knot is taken to be at it,
#: so rounding does not insert a second knot next to an existing one.
KNOT_SNAP_REL = 1e-12

Confine = Literal["paper", "strict"]
CONFINES = ("paper", "strict")


def check_length(name: str, value: object) -> float:
    """Validate a tool size: a positive finite number of metres.

    Raises:
        TypeError: for a non-number; ValueError: for a non-positive or non-finite one.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    out = float(value)
    if not math.isfinite(out) or out <= 0.0:
        raise ValueError(f"{name} must be a positive finite length in metres, got {value!r}")
    return out


class TrowelTool(SpecValue):
    """A flat blade; the region it pushes becomes flat (see the module docstring).

    Args:
        length_m: blade length along local x, metres.
        width_m: blade width along local y, metres (surfaces; ignored by curves).
        confine: ``"paper"`` (the paper's algorithm; the change reaches d knots
            beyond the pushed region) or ``"strict"`` (change only inside it).
        margin: strict variant's transition width per side, as a fraction of
            the pushed parameter interval (0 < margin < 0.5).

    Raises:
        ValueError: for a non-positive size, an unknown ``confine`` or a margin
            outside (0, 0.5).
    """

    kind: ClassVar[str] = "trowel"
    spec_type: ClassVar[type[TrowelSpec]] = TrowelSpec
    __slots__ = ("_confine", "_length_m", "_margin", "_width_m")

    def __init__(
        self,
        length_m: float = 0.1,
        width_m: float = 0.05,
        confine: Confine = "paper",
        margin: float = 0.1,
    ) -> None:
        self._length_m = check_length("length_m", length_m)
        self._width_m = check_length("width_m", width_m)
        if confine not in CONFINES:
            raise ValueError(f"confine must be one of {CONFINES}, got {confine!r}")
        self._confine: Confine = confine
        m = float(margin)
        if not 0.0 < m < 0.5:
            raise ValueError(f"margin must be a fraction in (0, 0.5), got {margin!r}")
        self._margin = m

    @property
    def length_m(self) -> float:
        """Blade length, metres."""
        return self._length_m

    @property
    def width_m(self) -> float:
        """Blade width, metres."""
        return self._width_m

    @property
    def confine(self) -> Confine:
        """Which variant runs: ``"paper"`` or ``"strict"``."""
        return self._confine

    def spec(self) -> TrowelSpec:
        """The parameters as a :class:`~visurf.tools.TrowelSpec` (it rebuilds this tool)."""
        return TrowelSpec(
            length_m=self._length_m,
            width_m=self._width_m,
            confine=self._confine,
            margin=self._margin,
        )

    def __repr__(self) -> str:
        return (
            f"TrowelTool(length_m={self._length_m}, width_m={self._width_m}, "
            f"confine={self._confine!r}, margin={self._margin})"
        )

    def face(self) -> FaceShape:
        """The blade as a flat face: ``length_m`` along x, ``width_m`` along y."""
        return FaceShape(Face.FLAT, 0.5 * self._length_m, 0.5 * self._width_m)

    # --- collision -----------------------------------------------------------------------
    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        """Blade against a 2D curve (two crossings) or a surface (probed penetration).

        Raises:
            TypeError: for a form that is neither a 2D curve nor a 3D surface.
        """
        if isinstance(form, BSplineSurface):
            _check_surface(form)
            return surface_contact(form, locus, self.face())
        _check_curve(form)
        return curve_contact(form, locus, self._length_m)

    # --- deformation ---------------------------------------------------------------------
    def pushed_region(self, form: Any, locus: Locus) -> tuple[tuple[float, float], ...] | None:
        """The parameter region the blade pushes: ``((t1, t2),)`` or the surface box; None if untouched.

        ``confine="paper"`` makes all of it flat; ``"strict"`` makes it flat
        but for ``margin`` of its extent at each side.

        Raises:
            TypeError: for a form that is neither a 2D curve nor a 3D surface.
        """
        if isinstance(form, BSplineSurface):
            _check_surface(form)
            origin, axes = tool_frame(locus)
            box = penetrated_box(
                form, probe_surface(form, origin, axes, self.face(), REGION_PROBES)
            )
            return None if box is None else snap_box(form, box)
        _check_curve(form)
        hit = blade_curve_hit(form, *blade_segment_2d(locus, self._length_m))
        return None if hit is None else ((hit.t1, hit.t2),)

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        """Flatten the region the blade pushes; unchanged form when it does not touch.

        Raises:
            TypeError: for a form that is neither a 2D curve nor a 3D surface.
            DeformationError: if the flattening cannot be applied (nothing is changed).
        """
        if isinstance(form, BSplineSurface):
            _check_surface(form)
            return self._deform_surface(form, locus)
        _check_curve(form)
        return self._deform_curve(form, locus)

    def _deform_curve(self, curve: BSplineCurve, locus: Locus) -> DeformResult:
        start, end = blade_segment_2d(locus, self._length_m)
        hit = blade_curve_hit(curve, start, end)
        if hit is None:
            return DeformResult(curve, (curve.domain,), False)
        t1, t2 = hit.t1, hit.t2
        plan = _plan(
            curve.degree, curve.knots, curve.n_control, t1, t2, self._confine, self._margin
        )
        refined = curve.refine(plan.knots) if plan.knots else curve
        knots = refined.knots
        first, stop = plan.moved(knots, refined.n_control)
        ctrl = np.array(refined.control_points)
        if self._confine == "paper":
            share = np.arange(stop - first) / (stop - 1 - first)
        else:
            share = (refined.greville()[first:stop] - t1) / (t2 - t1)
        ctrl[first:stop] = hit.point1 + share[:, None] * (hit.point2 - hit.point1)
        new = _rebuilt(refined, ctrl)
        reach = plan.reach(knots, first, stop)
        logger.debug("trowel: curve flattened on [%s, %s], change on %s", t1, t2, reach)
        return DeformResult(new, (reach,), True)

    def _deform_surface(self, surface: BSplineSurface, locus: Locus) -> DeformResult:
        box = self.pushed_region(surface, locus)
        if box is None:
            return DeformResult(surface, surface.domain, False)
        origin, axes = tool_frame(locus)
        (p, q), (n_u, n_v) = surface.degree, surface.shape
        plan_u = _plan(p, surface.knots[0], n_u, *box[0], self._confine, self._margin)
        plan_v = _plan(q, surface.knots[1], n_v, *box[1], self._confine, self._margin)
        refined = surface
        if plan_u.knots:
            refined = refined.refine(plan_u.knots, "u")
        if plan_v.knots:
            refined = refined.refine(plan_v.knots, "v")
        (ku, kv), (m_u, m_v) = refined.knots, refined.shape
        iu = plan_u.moved(ku, m_u)
        iv = plan_v.moved(kv, m_v)
        ctrl = np.array(refined.control_points)
        block = ctrl[iu[0] : iu[1], iv[0] : iv[1]]
        height = (block - origin) @ axes[2]
        ctrl[iu[0] : iu[1], iv[0] : iv[1]] = block - height[..., None] * axes[2]
        new = _rebuilt(refined, ctrl)
        region = (plan_u.reach(ku, *iu), plan_v.reach(kv, *iv))
        logger.debug("trowel: surface flattened on %s, change on %s", box, region)
        return DeformResult(new, region, True)


class _Plan:
    """Knots to insert and how to find the moved control points for one direction."""

    __slots__ = ("confine", "degree", "hi", "knots", "lo")

    def __init__(
        self, degree: int, lo: float, hi: float, knots: tuple[float, ...], confine: Confine
    ) -> None:
        self.degree = degree
        self.lo = lo
        self.hi = hi
        self.knots = knots
        self.confine = confine

    def moved(self, knots: FloatArray, n_control: int) -> tuple[int, int]:
        """``(first, stop)`` of the control points to move in the refined knot vector."""
        d = self.degree
        if self.confine == "paper":
            s1 = int(np.searchsorted(knots, self.lo, side="right")) - 1
            s1 = min(s1, n_control - 1)
            first = max(s1 - d, 0)
            stop = min(int(np.searchsorted(knots, self.hi, side="left")), n_control)
        else:
            # support [knots[i], knots[i+d+1]] inside [lo, hi]
            first = int(np.searchsorted(knots, self.lo, side="left"))
            stop = int(np.searchsorted(knots, self.hi, side="right")) - d - 1
        if stop - first < 2:
            raise DeformationError(
                f"the pushed interval [{self.lo!r}, {self.hi!r}] leaves fewer than two "
                "control points to place on the blade; push deeper or use a longer blade"
            )
        return first, stop

    def reach(self, knots: FloatArray, first: int, stop: int) -> tuple[float, float]:
        """Parameter interval the moved control points influence."""
        return float(knots[first]), float(knots[stop - 1 + self.degree + 1])


def _plan(
    degree: int,
    knots: FloatArray,
    n_control: int,
    lo: float,
    hi: float,
    confine: Confine,
    margin: float,
) -> _Plan:
    """Plan the knots for the pushed interval [lo, hi] of one direction."""
    d0, d1 = float(knots[degree]), float(knots[n_control])
    lo, hi = _on_knot(knots, max(lo, d0), d1 - d0), _on_knot(knots, min(hi, d1), d1 - d0)
    if not hi > lo:
        raise DeformationError(f"the pushed interval [{lo!r}, {hi!r}] is empty")
    wanted = [lo, hi]
    if confine == "strict":
        m = margin * (hi - lo)
        wanted += _margin_knots(knots, degree, lo, m) + _margin_knots(knots, degree, hi, -m)
    new = tuple(
        sorted(float(t) for t in wanted if d0 < t < d1 and multiplicity(knots, float(t)) == 0)
    )
    return _Plan(degree, lo, hi, new, confine)


def _on_knot(knots: FloatArray, t: float, scale: float) -> float:
    """``t``, or the knot it equals up to rounding (a crossing found at a knot)."""
    i = int(np.argmin(np.abs(knots - t)))
    return float(knots[i]) if abs(float(knots[i]) - t) <= KNOT_SNAP_REL * scale else t


def _margin_knots(knots: FloatArray, degree: int, bound: float, width: float) -> list[float]:
    """Knots to add so that ``degree`` knot entries lie between ``bound`` and ``bound + width``.

    ``width`` is signed (negative for the upper bound); the interval includes
    its far end and excludes ``bound``. That many knots between the region
    bound and the flat part is what confines the moved control points'
    supports to the region. Existing knots count, so a stroke pushing near the
    same bounds adds none.
    """
    far = bound + width
    lo, hi = min(bound, far), max(bound, far)
    inside = (knots > lo) & (knots <= hi) if width > 0 else (knots >= lo) & (knots < hi)
    need = degree - int(np.count_nonzero(inside))
    out: list[float] = []
    for k in range(degree, 0, -1):
        if len(out) >= need:
            break
        t = bound + width * k / degree
        if multiplicity(knots, t) == 0:
            out.append(t)
    return out


def _rebuilt(form: Any, ctrl: FloatArray) -> Any:
    if not np.all(np.isfinite(ctrl)):
        raise DeformationError("the trowel produced a non-finite control point; nothing changed")
    return form.with_control_points(ctrl)


def _check_curve(form: Any) -> None:
    if not isinstance(form, BSplineCurve):
        raise TypeError(
            f"the trowel works on a BSplineCurve (dim 2) or a BSplineSurface, "
            f"got {type(form).__name__}"
        )
    if form.dim != 2:
        raise TypeError(
            f"the 2D trowel needs a planar curve of dim 2, got dim {form.dim}; "
            "drop the third coordinate or use a surface"
        )


def _check_surface(form: BSplineSurface) -> None:
    if form.dim != 3:
        raise TypeError(f"surface tools need a surface in 3D (dim 3), got dim {form.dim}")
