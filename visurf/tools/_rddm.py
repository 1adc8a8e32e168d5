"""RDDM, the Regional Direct Deformation Method: push a form inside a region only.

Paper, section 2.1.2 and figures 3-4. The user gives a region (``[tb, te]``
on a curve, ``[u0, u1] x [v0, v1]`` on a surface), a pushed parameter inside
it and a cursor target. Knots are inserted at the region bounds (see
:mod:`visurf.tools._region`), and only the control points whose whole support
lies in the region move: the least-norm displacement of those that lands the
pushed point on the cursor. Guarantees:

* outside the region the form is unchanged (knot insertion keeps the
  geometry; no control point whose support reaches outside moves);
* at the region borders the change is C^(p-1) by default, or C^k when
  ``continuity=k`` is asked (knots of multiplicity p - k at the bounds);
* the pushed point lands on the cursor to round-off.

For the haptic loop, :class:`RegionPush` is the fast path: it plans and
refines once, then each further push in the same region is a closed-form
least-norm update of a few control points on a form that keeps the refined
knots, so the form's basis cache (tessellation matrices) is reused.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools import _kernels as _tool_kernels
from visurf.tools._formops import (
    BoolArray,
    Form,
    Region,
    basis_row,
    check_form,
    flat_control,
    least_norm,
    param_tuple,
    point_at,
    region_tuple,
    target_point,
    with_flat_control,
)
from visurf.tools._region import (
    DEFAULT_KNOT_SNAP,
    DEFAULT_MIN_MOVABLE,
    prepare_curve_region,
    prepare_surface_region,
)
from visurf.typing import ArrayLike, FloatArray

logger = logging.getLogger(__name__)


def prepared_region(
    form: Form,
    region: Any,
    *,
    continuity: int | None = None,
    min_movable: int = DEFAULT_MIN_MOVABLE,
    snap: float = DEFAULT_KNOT_SNAP,
    inside: tuple[float, ...] | None = None,
) -> tuple[Form, Region, tuple[range, ...]]:
    """Refine ``form`` for ``region`` and return ``(refined, region, movable ranges)``.

    The region returned has its bounds snapped onto nearby knots (``snap``,
    see :func:`visurf.tools._region.snap_bound`; never across ``inside``).
    The movable ranges are control point index ranges per direction (one
    for a curve, (u, v) for a surface).

    Raises:
        DeformationError: for a malformed or empty region, one outside the
            domain, or a continuity the degree cannot give.
    """
    reg = region_tuple(check_form(form), region)
    if isinstance(form, BSplineSurface):
        sr = prepare_surface_region(
            form,
            reg[0],
            reg[1],
            continuity=continuity,
            min_movable=min_movable,
            snap=snap,
            inside=None if inside is None else (inside[0], inside[1]),
        )
        ranges = (
            range(sr.movable_u[0], sr.movable_u[-1] + 1),
            range(sr.movable_v[0], sr.movable_v[-1] + 1),
        )
        return sr.form, sr.bounds, ranges
    cr = prepare_curve_region(
        form,
        *reg[0],
        continuity=continuity,
        min_movable=min_movable,
        snap=snap,
        inside=None if inside is None else inside[0],
    )
    return cr.form, (cr.bounds,), (range(cr.movable[0], cr.movable[-1] + 1),)


def movable_mask(form: Form, ranges: tuple[range, ...]) -> BoolArray:
    """Boolean flat mask (n,) of the control points in the movable ranges."""
    if isinstance(form, BSplineSurface):
        grid = np.zeros(form.shape, dtype=bool)
        grid[ranges[0].start : ranges[0].stop, ranges[1].start : ranges[1].stop] = True
        return grid.reshape(-1)
    mask = np.zeros(form.n_control, dtype=bool)
    mask[ranges[0].start : ranges[0].stop] = True
    return mask


def form_domain(form: Form) -> Region:
    """The parameter domain as ``((t0, t1),)`` or ``((u0, u1), (v0, v1))``."""
    return form.domain if isinstance(form, BSplineSurface) else (form.domain,)


def check_inside(region: Region, s: tuple[float, ...], domain: Region | None = None) -> None:
    """Raise DeformationError unless the pushed parameter lies inside ``region``.

    Strictly inside, except at a region bound that is also an end of
    ``domain`` (an open edge of the form), which may be pushed.
    """
    names = ("u", "v") if len(s) == 2 else ("t",)
    ends = domain if domain is not None else tuple((math.nan, math.nan) for _ in s)
    for value, (lo, hi), (d0, d1), name in zip(s, region, ends, names, strict=True):
        above = lo < value or (value == lo == d0)
        below = value < hi or (value == hi == d1)
        if not (above and below):
            raise DeformationError(
                f"pushed parameter {name}={value!r} is not inside the region [{lo!r}, {hi!r}]; "
                "push inside the region or enlarge it"
            )


def _strictly_inside(region: Region, params: Any) -> tuple[float, ...] | None:
    """``params`` as floats if strictly inside ``region`` (hence in the domain), else None."""
    try:
        values = (float(params),) if np.ndim(params) == 0 else tuple(float(x) for x in params)
    except (TypeError, ValueError):
        return None
    if len(values) != len(region):
        return None
    for value, (lo, hi) in zip(values, region, strict=True):
        if not lo < value < hi:
            return None
    return values


@dataclass(frozen=True, slots=True, eq=False)
class RegionPush:
    """A region prepared once for many pushes (the haptic loop's fast path).

    Build it with :meth:`prepare`; then :meth:`push` any form that has the
    prepared knots (:attr:`form` and every form a push returned).

    Attributes:
        form: the input form after knot insertion for the region.
        region: ``((t0, t1),)`` or ``((u0, u1), (v0, v1))``.
        movable: movable control point index range per direction.
    """

    form: Form
    region: Region
    movable: tuple[range, ...]

    @classmethod
    def prepare(
        cls,
        form: Form,
        region: Any,
        *,
        continuity: int | None = None,
        min_movable: int = DEFAULT_MIN_MOVABLE,
        snap: float = DEFAULT_KNOT_SNAP,
        inside: float | Sequence[float] | None = None,
    ) -> RegionPush:
        """Insert the region's knots and find the movable control points.

        Args:
            form: a curve or surface.
            region: ``(t0, t1)`` or ``((u0, u1), (v0, v1))``.
            continuity: border continuity k (C^k), or None for C^(p-1).
            min_movable: least number of movable control points per direction.
            snap: bounds closer than this fraction of the local knot span to
                a knot snap onto it; 0 keeps the region exact.
            inside: a parameter the snapped region must keep strictly inside
                (the one to be pushed).

        Raises:
            DeformationError: see :func:`prepared_region`.
        """
        keep = None if inside is None else param_tuple(form, inside)
        refined, reg, ranges = prepared_region(
            form, region, continuity=continuity, min_movable=min_movable, snap=snap, inside=keep
        )
        return cls(refined, reg, ranges)

    def reach(self, params: float | Sequence[float]) -> Region:
        """The parameter box a push at ``params`` can change: what a re-tessellation needs.

        The union of the supports of the movable basis functions that are
        non-zero at ``params`` (the only control points a push moves), per
        direction; pass it as ``changed`` to :meth:`GridTessellator.tessellate`.
        """
        values = tuple(float(x) for x in np.asarray(params, dtype=np.float64).reshape(-1))
        form = self.form
        degrees = form.degree if isinstance(form, BSplineSurface) else (form.degree,)
        knots = form.knots if isinstance(form, BSplineSurface) else (form.knots,)
        out = []
        for t, p, k, movable in zip(values, degrees, knots, self.movable, strict=True):
            span = int(np.searchsorted(k, t, side="right")) - 1
            first = max(span - p, movable.start)
            last = min(span, movable.stop - 1)
            first, last = min(first, last), max(first, last)
            out.append((float(k[first]), float(k[last + p + 1])))
        return tuple(out)

    def accepts(self, form: Form) -> bool:
        """Whether ``form`` has the prepared degree, knots and shape."""
        base = self.form
        if type(form) is not type(base) or form.degree != base.degree:
            return False
        if form.knots is base.knots or (
            isinstance(form, BSplineSurface)
            and form.knots[0] is base.knots[0]
            and form.knots[1] is base.knots[1]
        ):
            return True
        if isinstance(form, BSplineSurface) and isinstance(base, BSplineSurface):
            return (
                form.shape == base.shape
                and np.array_equal(form.knots[0], base.knots[0])
                and np.array_equal(form.knots[1], base.knots[1])
            )
        if isinstance(form, BSplineCurve) and isinstance(base, BSplineCurve):
            return form.n_control == base.n_control and np.array_equal(form.knots, base.knots)
        return False

    def push(self, form: Form, params: float | Sequence[float], target: ArrayLike) -> Form:
        """Move the movable control points, least-norm, so ``F(params)`` lands on ``target``.

        Args:
            form: :attr:`form` or a form derived from it with the same knots.
            params: the pushed parameter, inside the region.
            target: the cursor, ``dim`` coordinates.

        Returns:
            The deformed form (same knots; shares the basis cache).

        Raises:
            DeformationError: if ``form`` lacks the prepared knots, or for a
                parameter outside the region or a bad target.
        """
        if not self.accepts(form):
            raise DeformationError(
                "form does not have the knots this region was prepared for; "
                "call RegionPush.prepare on it first"
            )
        s = _strictly_inside(self.region, params)
        if s is None:  # the checked path: edge pushes and clear error messages
            s = param_tuple(form, params)
            check_inside(self.region, s, form_domain(form))
        x = np.asarray(target, dtype=np.float64)
        if x.shape != (form.dim,) or not np.all(np.isfinite(x)):
            x = target_point(form, target)
        if isinstance(form, BSplineSurface) and not form.is_rational:
            return self._push_surface(form, s, x)
        return self._push_general(form, s, x)

    def _push_general(self, form: Form, s: tuple[float, ...], x: FloatArray) -> Form:
        """Any form: dense rational basis row, least norm over the movable ones."""
        row = basis_row(form, s)
        mask = movable_mask(form, self.movable)
        idx = np.flatnonzero(mask & (row > 0.0))
        disp = least_norm(row[None, idx], (x - point_at(form, s))[None, :])
        flat = np.array(flat_control(form))
        flat[idx] += disp
        return with_flat_control(form, flat)

    def _push_surface(self, form: BSplineSurface, s: tuple[float, ...], x: FloatArray) -> Form:
        """Non-rational surface push from the few local basis values (compiled)."""
        if form.dim != 3:
            return self._push_general(form, s, x)
        net = np.array(form.control_points)
        (iu, iv) = self.movable
        ok = _tool_kernels.push_surface_net(
            net,
            form.knots[0],
            form.knots[1],
            form.degree,
            (s[0], s[1]),
            (iu.start, iu.stop, iv.start, iv.stop),
            x,
        )
        if not ok:
            raise DeformationError(
                "the pushed point is not influenced by any movable control point; "
                "push inside the region"
            )
        if not np.all(np.isfinite(net[iu.start : iu.stop, iv.start : iv.stop])):
            raise DeformationError("the deformation produced a non-finite control point")
        return BSplineSurface.construct_fast(
            form.degree,
            form.knots,
            net,
            None,
            _cache=form._cache,  # same knots: share the tessellation basis cache
        )


def regional_push(
    form: Form,
    region: Any,
    params: float | Sequence[float],
    target: ArrayLike,
    *,
    continuity: int | None = None,
    min_movable: int = DEFAULT_MIN_MOVABLE,
    snap: float = DEFAULT_KNOT_SNAP,
) -> Form:
    """RDDM push: deform only ``region`` so that ``F(params)`` lands on ``target``.

    Args:
        form: a curve or surface.
        region: ``(tb, te)`` on a curve, ``((u0, u1), (v0, v1))`` on a surface.
        params: the pushed parameter, strictly inside the region.
        target: the cursor position, ``dim`` coordinates.
        continuity: border continuity k (C^k, 0 <= k <= p - 1), or None for C^(p-1).
        min_movable: least number of movable control points per direction;
            more knots are inserted inside the region until that many move.
        snap: a bound closer to an existing knot than this fraction of the
            knot span it falls in is moved onto that knot (never across the
            pushed parameter), so the form outside the region as given may
            change up to there; 0 keeps the bounds exact.

    Returns:
        The deformed form, with the region's knots inserted (so it has more
        control points than ``form``).

    Raises:
        DeformationError: for a bad region, parameter, target or continuity.
    """
    plan = RegionPush.prepare(
        form, region, continuity=continuity, min_movable=min_movable, snap=snap, inside=params
    )
    return plan.push(plan.form, params, target)
