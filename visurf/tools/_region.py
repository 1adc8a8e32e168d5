"""The RDDM core: confine a deformation to a parameter region (paper, section 2.1.2).

RDDM inserts knots at the region bounds ``[lo, hi]`` and moves only control
points whose whole support lies inside the region, so the form outside is
unchanged exactly. With a knot of multiplicity ``m`` at each bound the
displacement field is C^(p-m) there; the default ``m = 1`` gives C^(p-1),
the paper's case, and a tool may ask for C0, C1 or C2 explicitly. A bound
that already is a knot of higher multiplicity keeps the control points of its
extra copies fixed, so the requested continuity holds there too. When too few
control points are movable, more knots are inserted evenly inside the region
until ``min_movable`` are.

Bounds near existing knots snap onto them (``snap``, a fraction of the knot
span the bound falls in, :data:`DEFAULT_KNOT_SNAP`), so a region drawn a hair
away from a knot does not cut a sliver span; ``snap=0`` keeps a bound exact.

Everything works on forms from :mod:`visurf.forms` and returns new forms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms.lowlevel import basis_matrix, domain_params, multiplicity
from visurf.typing import FloatArray

#: Default number of movable control points (per direction) RDDM guarantees.
DEFAULT_MIN_MOVABLE = 2

#: A region bound snaps onto an existing knot closer than this fraction of the
#: knot span it falls in (:func:`snap_bound`): a bound a hair's breadth from a
#: knot would cut a sliver span that adds a knot and nothing else.
DEFAULT_KNOT_SNAP = 0.1


def border_multiplicity(degree: int, continuity: int | None) -> int:
    """Knot multiplicity at a region bound for the requested border continuity.

    Args:
        degree: the degree p.
        continuity: k for C^k at the borders (0 <= k <= p - 1), or None for
            the default C^(p-1).

    Raises:
        DeformationError: if k is out of range for the degree.
    """
    if continuity is None:
        return 1
    if (
        isinstance(continuity, bool)
        or not isinstance(continuity, int)
        or not 0 <= continuity <= degree - 1
    ):
        raise DeformationError(
            f"border continuity C{continuity} is not possible for degree {degree}; "
            f"choose 0..{degree - 1} (or None for C{degree - 1})"
        )
    return degree - continuity


@dataclass(frozen=True, slots=True)
class DirectionSetup:
    """Knots and movable control point range for one parametric direction.

    Attributes:
        lo: region lower bound (after snapping).
        hi: region upper bound (after snapping).
        extra_knots: knots to insert (sorted) so the region is set up.
        first: index of the first movable control point after insertion.
        stop: one past the last movable control point.
    """

    lo: float
    hi: float
    extra_knots: tuple[float, ...]
    first: int
    stop: int


def check_snap(snap: object) -> float:
    """Validate a knot-snap fraction in [0, 0.5).

    Raises:
        DeformationError: otherwise.
    """
    if isinstance(snap, bool) or not isinstance(snap, int | float) or not 0.0 <= snap < 0.5:
        raise DeformationError(
            f"snap must be a fraction of the local knot span in [0, 0.5) (0 keeps the bounds "
            f"exact), got {snap!r}"
        )
    return float(snap)


def snap_bound(
    knots: FloatArray,
    degree: int,
    n_control: int,
    bound: float,
    fraction: float,
    *,
    floor: float = -np.inf,
    ceiling: float = np.inf,
) -> float:
    """``bound`` moved onto an existing knot closer than ``fraction`` of the span it falls in.

    The span is the interval between the distinct knots of the domain on
    either side of ``bound``; the bound moves to the nearer end when that
    end is within ``fraction`` of the span's width, so no span thinner than
    that fraction of its neighbours is ever cut. A snapped bound stays within
    ``[floor, ceiling]`` (a pushed parameter must stay inside its region).
    """
    if fraction <= 0.0:
        return bound
    lo_i = int(np.searchsorted(knots, bound, side="right")) - 1
    lo_i = min(max(lo_i, degree), n_control - 1)
    hi_i = int(np.searchsorted(knots, bound, side="left"))
    hi_i = min(max(hi_i, degree + 1), n_control)
    below, above = float(knots[lo_i]), float(knots[hi_i])
    if below == bound or above == bound or not below < above:
        return bound
    reach = fraction * (above - below)
    near = below if bound - below <= above - bound else above
    if abs(near - bound) <= reach and floor <= near <= ceiling:
        return near
    return bound


def plan_direction(
    degree: int,
    knots: FloatArray,
    n_control: int,
    lo: float,
    hi: float,
    *,
    continuity: int | None = None,
    min_movable: int = DEFAULT_MIN_MOVABLE,
    snap: float = DEFAULT_KNOT_SNAP,
    inside: float | None = None,
    what: str = "region",
) -> DirectionSetup:
    """Plan the knots to insert in one direction and the movable range.

    A bound near an existing knot first snaps onto it (:func:`snap_bound`,
    ``snap`` of the local knot span; 0 keeps it exact), never across
    ``inside`` (the pushed parameter). Each bound then gets the multiplicity
    ``m`` the continuity asks for, and the movable control points are those
    whose basis functions hold each bound knot at most ``m`` times: when a
    bound already is a knot of higher multiplicity, the control points of
    its extra copies stay fixed, so the change keeps C^(p-m) there. At an end
    of the domain there is nothing to be continuous with and the end moves.

    Raises:
        DeformationError: if the region is empty or leaves the domain, or if
            ``min_movable`` < 1 or ``snap`` is not in [0, 0.5).
    """
    p = degree
    d0, d1 = float(knots[p]), float(knots[n_control])
    if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
        raise DeformationError(f"{what} [{lo!r}, {hi!r}] is empty; give lo < hi")
    if lo < d0 or hi > d1:
        raise DeformationError(
            f"{what} [{lo!r}, {hi!r}] leaves the parameter domain [{d0!r}, {d1!r}]"
        )
    if isinstance(min_movable, bool) or not isinstance(min_movable, int) or min_movable < 1:
        raise DeformationError(f"min_movable must be an int >= 1, got {min_movable!r}")
    fraction = check_snap(snap)
    m = border_multiplicity(p, continuity)
    if fraction > 0.0:
        below = inside if inside is not None and lo < inside else np.inf
        above = inside if inside is not None and inside < hi else -np.inf
        new_lo = snap_bound(knots, p, n_control, lo, fraction, ceiling=below)
        new_hi = snap_bound(knots, p, n_control, hi, fraction, floor=above)
        if new_lo < new_hi:
            lo, hi = new_lo, new_hi
    extra: list[float] = []
    for bound in (lo, hi):
        have = multiplicity(knots, bound)
        # A bound at a clamped domain end already has multiplicity p + 1.
        extra += [bound] * max(0, m - have)
    merged = np.sort(np.concatenate((knots, extra)))
    lo_first = int(np.searchsorted(merged, lo, side="left"))
    hi_last = int(np.searchsorted(merged, hi, side="right")) - 1
    # Inside the domain the movable basis functions start at the last m copies
    # of lo (they hold lo at most m times) and end at the first m copies of hi;
    # at a domain end everything up to the end moves.
    lo_last_m = int(np.searchsorted(merged, lo, side="right")) - m
    hi_first_m = int(np.searchsorted(merged, hi, side="left")) + m - p - 1
    first = lo_first if lo == d0 else lo_last_m
    stop = hi_last - p if hi == d1 else hi_first_m
    deficit = min_movable - (stop - first)
    if deficit > 0:
        new = _spread_knots(np.unique(merged[lo_first : hi_last + 1]), deficit)
        extra += new
        stop += len(new)
    return DirectionSetup(lo=lo, hi=hi, extra_knots=tuple(sorted(extra)), first=first, stop=stop)


def _spread_knots(existing: FloatArray, count: int) -> list[float]:
    """``count`` new knots that repeatedly halve the widest gap of ``existing``."""
    points = list(existing)
    new: list[float] = []
    for _ in range(count):
        gaps = np.diff(points)
        i = int(np.argmax(gaps))
        mid = 0.5 * (points[i] + points[i + 1])
        points.insert(i + 1, mid)
        new.append(mid)
    return new


@dataclass(frozen=True, slots=True)
class CurveRegion:
    """A curve prepared for a regional deformation.

    Attributes:
        form: the curve after knot insertion (same shape as the input).
        movable: indices of the control points that may move.
        bounds: the region ``(lo, hi)``.
    """

    form: BSplineCurve
    movable: tuple[int, ...]
    bounds: tuple[float, float]


@dataclass(frozen=True, slots=True)
class SurfaceRegion:
    """A surface prepared for a regional deformation.

    Attributes:
        form: the surface after knot insertion (same shape as the input).
        movable_u: movable control point rows (along u).
        movable_v: movable control point columns (along v).
        bounds: ``((u0, u1), (v0, v1))``.
    """

    form: BSplineSurface
    movable_u: tuple[int, ...]
    movable_v: tuple[int, ...]
    bounds: tuple[tuple[float, float], tuple[float, float]]

    def mask(self) -> FloatArray:
        """Boolean (n_u, n_v) mask of the movable control points."""
        out = np.zeros(self.form.shape, dtype=bool)
        out[np.ix_(self.movable_u, self.movable_v)] = True
        return out


def prepare_curve_region(
    curve: BSplineCurve,
    lo: float,
    hi: float,
    *,
    continuity: int | None = None,
    min_movable: int = DEFAULT_MIN_MOVABLE,
    snap: float = DEFAULT_KNOT_SNAP,
    inside: float | None = None,
) -> CurveRegion:
    """Insert knots for the region [lo, hi] and find the movable control points.

    Args:
        curve: the curve.
        lo: lower bound.
        hi: upper bound.
        continuity: border continuity C^k, None for C^(p-1).
        min_movable: least number of movable control points.
        snap: bounds within this fraction of the local knot span of a knot
            snap onto it (:func:`snap_bound`); 0 keeps them exact.
        inside: a parameter that must stay inside the region (the pushed one).

    Raises:
        DeformationError: for an empty region, one outside the domain, or a
            continuity the degree cannot give.
    """
    plan = plan_direction(
        curve.degree,
        curve.knots,
        curve.n_control,
        lo,
        hi,
        continuity=continuity,
        min_movable=min_movable,
        snap=snap,
        inside=inside,
    )
    refined = curve.refine(plan.extra_knots) if plan.extra_knots else curve
    return CurveRegion(refined, tuple(range(plan.first, plan.stop)), (plan.lo, plan.hi))


def prepare_surface_region(
    surface: BSplineSurface,
    u_range: tuple[float, float],
    v_range: tuple[float, float],
    *,
    continuity: int | None = None,
    min_movable: int = DEFAULT_MIN_MOVABLE,
    snap: float = DEFAULT_KNOT_SNAP,
    inside: tuple[float, float] | None = None,
) -> SurfaceRegion:
    """Insert knots for the region u_range x v_range in both directions.

    Args are those of :func:`prepare_curve_region`, per direction.

    Raises:
        DeformationError: as :func:`prepare_curve_region`, per direction.
    """
    (p, q), (ku, kv), (n_u, n_v) = surface.degree, surface.knots, surface.shape
    s_u, s_v = (None, None) if inside is None else inside
    plan_u = plan_direction(
        p,
        ku,
        n_u,
        *u_range,
        continuity=continuity,
        min_movable=min_movable,
        snap=snap,
        inside=s_u,
        what="u region",
    )
    plan_v = plan_direction(
        q,
        kv,
        n_v,
        *v_range,
        continuity=continuity,
        min_movable=min_movable,
        snap=snap,
        inside=s_v,
        what="v region",
    )
    form = surface
    if plan_u.extra_knots:
        form = form.refine(plan_u.extra_knots, "u")
    if plan_v.extra_knots:
        form = form.refine(plan_v.extra_knots, "v")
    return SurfaceRegion(
        form,
        tuple(range(plan_u.first, plan_u.stop)),
        tuple(range(plan_v.first, plan_v.stop)),
        ((plan_u.lo, plan_u.hi), (plan_v.lo, plan_v.hi)),
    )


def _rational_rows(basis: FloatArray, weights: FloatArray | None) -> FloatArray:
    """Turn B-spline basis rows (N, n) into rational basis rows R (N, n)."""
    if weights is None:
        return basis
    wb = basis * weights[None, :]
    return wb / wb.sum(axis=1, keepdims=True)


def curve_basis_rows(curve: BSplineCurve, ts: FloatArray) -> FloatArray:
    """Rational basis rows R_k(t) at ``ts``, shape (N, n): C(t) = R @ P."""
    tt = domain_params(ts, curve.knots, curve.degree, curve.n_control)
    b = basis_matrix(tt, curve.knots, curve.degree, curve.n_control)[0]
    return _rational_rows(b, curve.weights)


def surface_basis_rows(surface: BSplineSurface, us: FloatArray, vs: FloatArray) -> FloatArray:
    """Rational basis rows at points (u_s, v_s), shape (N, n_u * n_v): S = R @ P.reshape(-1, 3)."""
    (p, q), (ku, kv), (n_u, n_v) = surface.degree, surface.knots, surface.shape
    uu = domain_params(us, ku, p, n_u, what="u")
    vv = domain_params(vs, kv, q, n_v, what="v")
    bu = basis_matrix(uu, ku, p, n_u)[0]
    bv = basis_matrix(vv, kv, q, n_v)[0]
    rows = (bu[:, :, None] * bv[:, None, :]).reshape(len(uu), -1)
    w = None if surface.weights is None else surface.weights.reshape(-1)
    return _rational_rows(rows, w)


def solve_displacements(
    rows: FloatArray,
    residuals: FloatArray,
    movable: FloatArray,
    *,
    exact_rows: FloatArray | None = None,
    exact_residuals: FloatArray | None = None,
    regularization: float = 1e-9,
) -> FloatArray:
    """Least-squares displacements of the movable control points.

    Minimises ``|rows[:, M] d - residuals|^2 + regularization |d|^2`` over the
    movable columns M, subject to ``exact_rows[:, M] d = exact_residuals``
    exactly when given (e.g. the pushed point lands on the cursor). With only
    exact rows this is the least-norm solution (Bartels-Beatty).

    Args:
        rows: basis rows at fit samples, shape (N, n) (N may be 0).
        residuals: target minus current position at the samples, shape (N, dim)
            (shape (0, dim) when only exact constraints are given).
        movable: boolean mask over the n control points.
        exact_rows: basis rows of exact constraints, shape (K, n).
        exact_residuals: shape (K, dim).
        regularization: Tikhonov weight keeping the solve well posed.

    Returns:
        Displacements of all n control points (zero where not movable), shape (n, dim).

    Raises:
        DeformationError: if no control point is movable or an exact
            constraint cannot be met by the movable ones.
    """
    idx = np.flatnonzero(movable)
    if idx.size == 0:
        raise DeformationError("no control point is movable in the region; enlarge the region")
    dim = residuals.shape[1]
    a = rows[:, idx]
    h = a.T @ a + regularization * np.eye(idx.size)
    g = a.T @ residuals
    if exact_rows is not None and exact_residuals is not None and exact_rows.shape[0] > 0:
        c = exact_rows[:, idx]
        if np.linalg.matrix_rank(c) < c.shape[0] or np.any(np.abs(c).sum(axis=1) < 1e-14):
            raise DeformationError(
                "the pushed point is not influenced by any movable control point; "
                "push inside the region"
            )
        k = c.shape[0]
        kkt = np.block([[h, c.T], [c, np.zeros((k, k))]])
        rhs = np.vstack((g, exact_residuals))
        sol = np.linalg.solve(kkt, rhs)[: idx.size]
    else:
        sol = np.linalg.solve(h, g)
    out = np.zeros((movable.size, dim))
    out[idx] = sol
    return out
