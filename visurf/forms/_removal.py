"""Knot removal within a stated tolerance, and the compaction of a form (pure numpy).

Removing a knot is the inverse of inserting it (*The NURBS Book*, A5.8): with
one copy of ``u`` gone, the ``p - s`` control points it touched are solved
from both ends of the insertion equations, and one equation is left over; it
holds exactly when the knot was not needed. Here that is checked rigorously:
the removed knot is inserted back (A5.1's equations, exact), and the control
points this gives are compared with the ones before. Both forms then share one
knot vector, so their difference is a B-spline whose control points are those
differences, and by the convex hull property (non-negative basis functions
summing to one) the form moved nowhere by more than the largest of them. For
a rational form the bound is ``(|d(wP)| + R |dw|) / w_min`` with ``R`` the
radius of the control points about their centre (the book's section 5.4).
Bounds of successive removals add up, and a removal is taken only while the
sum stays within the tolerance, so the result never differs from the input by
more than the tolerance anywhere.

A surface removes a u knot from every column of its net at once; each column
gets its own bound. :func:`remove_knots` restricted to a region (``within``)
tries only knots whose removal changes control points supported inside the
region's support, and allows the columns of the other direction supported
outside it round-off only (:data:`ROUNDOFF_REL`): outside the region's support
the form stays exactly as it was, up to the round-off of the arithmetic.

The region's support, per direction, is the union of the supports of the
basis functions that are non-zero on the region: the region widened by up to
``p`` knot spans on each side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from visurf.errors import InvalidFormError
from visurf.forms import _removal_kernels
from visurf.forms._change import support
from visurf.forms._common import frozen
from visurf.forms._curve import BSplineCurve
from visurf.forms._surface import BSplineSurface
from visurf.typing import FloatArray

Form = BSplineCurve | BSplineSurface
Box = tuple[tuple[float, float], ...]
Direction = Literal["u", "v"]

#: Default compaction tolerance, as a fraction of the form's size (the diagonal
#: of its control points' bounding box).
COMPACTION_TOL_REL = 1e-9

#: Outside a region's support a removal may move the form by this fraction of
#: its size at most: round-off only, so only knots that are not needed there go.
ROUNDOFF_REL = 1e-13

#: Passes over the candidate knots: a removal in one direction can make a knot
#: of the other removable.
MAX_PASSES = 3


@dataclass(frozen=True, slots=True)
class Compaction:
    """What :func:`remove_knots` did.

    Attributes:
        form: the compacted form (the input itself when nothing was removed).
        removed: knots removed per direction (one entry for a curve, (u, v)).
        deviation_m: a rigorous bound on how far the form moved anywhere, metres.
        box: parameter box outside which the form moved by round-off at most;
            empty when nothing was removed.
    """

    form: Form
    removed: tuple[int, ...]
    deviation_m: float
    box: Box


def form_size_m(form: Form) -> float:
    """The diagonal of the control points' bounding box, metres (1.0 for a degenerate form)."""
    pts = form.control_points.reshape(-1, form.dim)
    size = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    return size if size > 0.0 else 1.0


def default_tolerance_m(form: Form) -> float:
    """The default compaction tolerance: :data:`COMPACTION_TOL_REL` of the form's size."""
    return COMPACTION_TOL_REL * form_size_m(form)


def check_tolerance(tol_m: object) -> float:
    """Validate a tolerance in metres: a finite number >= 0.

    Raises:
        InvalidFormError: otherwise.
    """
    if isinstance(tol_m, bool) or not isinstance(tol_m, int | float) or not tol_m >= 0.0:
        raise InvalidFormError(f"tolerance must be a number of metres >= 0, got {tol_m!r}")
    if not math.isfinite(tol_m):
        raise InvalidFormError(f"tolerance must be finite, got {tol_m!r}")
    return float(tol_m)


def _interior_run_end(knots: FloatArray, degree: int, n: int, t: float) -> int | None:
    """Index of the last copy of knot ``t`` if it is a knot strictly inside the domain."""
    if not float(knots[degree]) < t < float(knots[n]):
        return None
    hi = int(np.searchsorted(knots, t, side="right"))
    if hi == 0 or knots[hi - 1] != t:
        return None
    return hi - 1


def _points(form: Form) -> FloatArray:
    """The control points removal works on, u-major: homogeneous when rational."""
    pts = form.homogeneous if form.is_rational else form.control_points
    return pts if isinstance(form, BSplineSurface) else pts[:, None, :]


def _rebuild(form: Form, knots: list[FloatArray], points: FloatArray) -> Form:
    """The form with new knots and control points (``points`` u-major, homogeneous if rational)."""
    rational = form.is_rational
    if isinstance(form, BSplineSurface):
        pts = np.ascontiguousarray(points)
        ku, kv = (frozen(np.ascontiguousarray(k)) for k in knots)
        if rational:
            return BSplineSurface._from_homogeneous(form.degree, (ku, kv), pts, True)
        return BSplineSurface.construct_fast(form.degree, (ku, kv), pts)
    k0 = frozen(np.ascontiguousarray(knots[0]))
    flat = points[:, 0, :]
    if rational:
        w = flat[:, -1].copy()
        return BSplineCurve.construct_fast(form.degree, k0, flat[:, :-1] / w[:, None], w)
    return BSplineCurve.construct_fast(form.degree, k0, np.ascontiguousarray(flat))


class _Compactor:
    """Removes knots of one form within a tolerance budget (see the module docstring).

    Works on the u-major net (a curve's points get a column axis of one), one
    direction at a time, through :func:`_removal_kernels.remove_pass` on a
    window of rows around the support, spliced back once per direction.
    """

    def __init__(self, form: Form, tol_m: float, within: Box | None) -> None:
        self.form = form
        degrees = form.degree if isinstance(form, BSplineSurface) else (form.degree,)
        knots = form.knots if isinstance(form, BSplineSurface) else (form.knots,)
        self.degrees: tuple[int, ...] = tuple(degrees)
        self.knots: list[FloatArray] = list(knots)
        self.points = _points(form)  # (n_u, n_v, D); a curve (n, 1, D)
        domain = tuple(
            (float(k[d]), float(k[k.size - d - 1])) for k, d in zip(knots, degrees, strict=True)
        )
        if within is None:
            self.support: Box = domain
        else:
            self.support = tuple(
                support(k, d, lo, hi, closed=False)
                for k, d, (lo, hi) in zip(knots, degrees, within, strict=True)
            )
        self.whole = within is None
        self.budgets = np.array([tol_m, 0.0])
        self.start = self.budgets.copy()
        self.removed = [0] * len(self.degrees)
        self.rational = form.is_rational
        self.centre = np.zeros(max(form.dim, 1))
        self.radius = 0.0
        self.w_floor = np.inf
        if self.rational:
            xyz = form.control_points.reshape(-1, form.dim)
            self.centre = 0.5 * (xyz.max(axis=0) + xyz.min(axis=0))
            self.radius = float(np.linalg.norm(xyz - self.centre, axis=1).max())
            self.w_floor = float(np.min(form.homogeneous[..., -1]))

    def _inside_columns(self, axis: int, count: int) -> npt.NDArray[np.bool_]:
        """Which columns of the other direction lie in the support (all, for a curve)."""
        if len(self.degrees) == 1 or self.whole:
            return np.ones(count, dtype=bool)
        other = 1 - axis
        k, d = self.knots[other], self.degrees[other]
        lo, hi = self.support[other]
        return (k[:count] >= lo) & (k[d + 1 : d + 1 + count] <= hi)

    def pass_axis(self, axis: int, only: float = math.nan, max_times: int = 1 << 30) -> int:
        """Try every candidate knot of ``axis`` (as many copies as fit); returns removals."""
        p, knots, (lo, hi) = self.degrees[axis], self.knots[axis], self.support[axis]
        rows = self.points if axis == 0 else self.points.transpose(1, 0, 2)
        n = rows.shape[0]
        changeable = np.flatnonzero((knots[:n] >= lo) & (knots[p + 1 : p + 1 + n] <= hi))
        if changeable.size == 0:
            return 0
        w0, w1 = max(0, int(changeable[0]) - 1), min(n, int(changeable[-1]) + 2)
        kwin = np.array(knots[w0 : w1 + p + 1])
        pwin = np.array(rows[w0:w1])
        if self.budgets[1] == 0.0 and not self.whole:
            xyz = pwin[..., :-1] / pwin[..., -1:] if self.rational else pwin
            self.budgets[1] = self.start[1] = ROUNDOFF_REL * max(float(np.abs(xyz).max()), 1e-300)
        inside = self._inside_columns(axis, rows.shape[1])
        n_knots, n_rows, removed = _removal_kernels.remove_pass(
            kwin,
            pwin,
            p,
            lo,
            hi,
            only,
            max_times,
            inside,
            self.budgets,
            self.rational,
            self.centre,
            self.radius,
            self.w_floor,
        )
        if removed:
            self.knots[axis] = np.concatenate((knots[:w0], kwin[:n_knots], knots[w1 + p + 1 :]))
            if axis == 0:
                self.points = np.concatenate((rows[:w0], pwin[:n_rows], rows[w1:]))
            else:
                self.points = np.concatenate(
                    (self.points[:, :w0], pwin[:n_rows].transpose(1, 0, 2), self.points[:, w1:]),
                    axis=1,
                )
            self.removed[axis] += removed
        return removed

    def run(self) -> Compaction:
        axes = list(range(len(self.degrees)))
        todo = list(axes)
        tries = 0
        while todo and tries < MAX_PASSES * len(axes):
            axis = todo.pop(0)
            tries += 1
            if self.pass_axis(axis):  # the other direction may have become removable
                todo.extend(a for a in axes if a != axis and a not in todo)
        return self.result()

    def result(self) -> Compaction:
        if sum(self.removed) == 0:
            return Compaction(self.form, tuple(self.removed), 0.0, ())
        form = _rebuild(self.form, self.knots, self.points)
        return Compaction(form, tuple(self.removed), self.deviation_m, self.support)

    @property
    def deviation_m(self) -> float:
        """The bound on the move so far (inside and outside budgets used)."""
        return float(self.start[0] - self.budgets[0] + self.start[1] - self.budgets[1])


def remove_knots(
    form: Form, tol_m: float | None = None, *, within: Box | None = None
) -> Compaction:
    """Remove every knot that can go without moving the form by more than ``tol_m``.

    Args:
        form: a curve or surface.
        tol_m: the largest move allowed anywhere, metres; None for
            :func:`default_tolerance_m`.
        within: a parameter region (``((t0, t1),)`` or ``((u0, u1), (v0, v1))``):
            only knots inside its support are tried, and outside the support
            the form moves by round-off at most. None: the whole form.

    Returns:
        The :class:`Compaction` (the form, counts, the bound and the box).

    Raises:
        InvalidFormError: for a negative or non-finite tolerance or a malformed region.
    """
    tol = default_tolerance_m(form) if tol_m is None else check_tolerance(tol_m)
    axes = 2 if isinstance(form, BSplineSurface) else 1
    if within is not None and (
        len(within) != axes or any(len(pair) != 2 or not pair[0] < pair[1] for pair in within)
    ):
        raise InvalidFormError(
            f"within must be {axes} (lo, hi) pair(s) with lo < hi, one per direction, got {within!r}"
        )
    return _Compactor(form, tol, within).run()


def remove_knot(
    form: Form,
    t: float,
    direction: Direction | None = None,
    times: int = 1,
    tol_m: float | None = None,
) -> tuple[Form, int]:
    """Remove the interior knot ``t`` up to ``times`` times, each while the form moves <= ``tol_m``.

    Args:
        form: a curve or surface.
        t: the knot value (it must be a knot strictly inside the domain).
        direction: ``"u"`` or ``"v"`` on a surface; None (or ``"u"``) on a curve.
        times: how many copies to remove at most (>= 1).
        tol_m: the largest move allowed anywhere in total, metres; None for
            :func:`default_tolerance_m`.

    Returns:
        ``(new_form, removed)``: the form and how many copies went (0 when the
        knot is needed: then ``new_form is form``).

    Raises:
        InvalidFormError: if ``t`` is not an interior knot, for a bad
            direction, ``times`` or tolerance.
    """
    tol = default_tolerance_m(form) if tol_m is None else check_tolerance(tol_m)
    if isinstance(times, bool) or not isinstance(times, int) or times < 1:
        raise InvalidFormError(f"times must be an int >= 1, got {times!r}")
    if isinstance(form, BSplineSurface):
        if direction not in ("u", "v"):
            raise InvalidFormError(f"direction must be 'u' or 'v' on a surface, got {direction!r}")
        axis = 0 if direction == "u" else 1
    else:
        if direction not in (None, "u"):
            raise InvalidFormError(f"a curve has one direction; give None, got {direction!r}")
        axis = 0
    degree = form.degree[axis] if isinstance(form, BSplineSurface) else form.degree
    knots = form.knots[axis] if isinstance(form, BSplineSurface) else form.knots
    if _interior_run_end(knots, degree, knots.size - degree - 1, float(t)) is None:
        raise InvalidFormError(
            f"{float(t)!r} is not a knot strictly inside the parameter domain; "
            "only interior knots can be removed"
        )
    compactor = _Compactor(form, tol, None)
    removed = compactor.pass_axis(axis, only=float(t), max_times=times)
    if removed == 0:
        return form, 0
    return compactor.result().form, removed
