"""Non-uniform (rational) B-spline curves of any degree and dimension."""

from __future__ import annotations

from typing import Any

import numpy as np

from visurf.errors import InvalidFormError
from visurf.forms import _kernels
from visurf.forms._basis import (
    basis_funs,
    basis_matrix,
    check_degree,
    ders_basis_funs,
    domain_params,
    domain_scalar,
    find_spans,
    validate_knots,
)
from visurf.forms._common import (
    SplineForm,
    check_points,
    check_weights,
    frozen,
    rational_derivatives_1d,
)
from visurf.forms._knots import insert_knot, refine_knots
from visurf.typing import ArrayLike, FloatArray, IntArray


class BSplineCurve(SplineForm):
    """An immutable non-uniform B-spline (or NURBS) curve.

    ``C(t) = sum_i N_{i,p}(t) w_i P_i / sum_i N_{i,p}(t) w_i`` on the domain
    ``[knots[p], knots[n]]``. Every operation returns a new curve.

    Args:
        degree: p >= 1.
        knots: non-decreasing knot vector of n + p + 1 values, clamped or not.
        control_points: shape (n, dim), dim >= 1, n >= p + 1.
        weights: optional positive weights, shape (n,); None for a polynomial curve.

    Raises:
        InvalidFormError: for any rule broken (message names the value and the rule).
        TypeError: if ``degree`` is not an int.
    """

    __slots__ = ()

    def __init__(
        self,
        degree: int,
        knots: ArrayLike,
        control_points: ArrayLike,
        weights: ArrayLike | None = None,
    ) -> None:
        p = check_degree(degree)
        ctrl = check_points(control_points, 1, what="control_points", layout="(n, dim)")
        n = ctrl.shape[0]
        if n < p + 1:
            raise InvalidFormError(
                f"a degree-{p} curve needs at least {p + 1} control points, got {n}"
            )
        self._init(p, validate_knots(knots, p, n), ctrl, check_weights(weights, (n,)), None)

    def _init(
        self,
        degree: int,
        knots: FloatArray,
        ctrl: FloatArray,
        weights: FloatArray | None,
        cache: dict[Any, Any] | None,
    ) -> None:
        self._degree = degree
        self._knots = frozen(knots)
        self._ctrl = frozen(ctrl)
        self._weights = None if weights is None else frozen(weights)
        self._hom = (
            None
            if weights is None
            else frozen(np.concatenate((ctrl * weights[:, None], weights[:, None]), axis=1))
        )
        # Basis matrices depend only on degree and knots: forms derived with the
        # same knots share this cache (it is not part of the value).
        self._cache: dict[Any, Any] = {} if cache is None else cache
        # Data derived from this very value (projection samples), never shared.
        self._memo: dict[str, Any] = {}

    @classmethod
    def construct_fast(
        cls,
        degree: int,
        knots: FloatArray,
        control_points: FloatArray,
        weights: FloatArray | None = None,
        *,
        _cache: dict[Any, Any] | None = None,
    ) -> BSplineCurve:
        """Build a curve without validation (the hot loop's unchecked path).

        The caller guarantees valid float64 arrays; they are frozen, not copied.
        """
        obj = cls.__new__(cls)
        obj._init(degree, knots, control_points, weights, _cache)
        return obj

    # --- properties -----------------------------------------------------------------
    @property
    def degree(self) -> int:
        """The degree p."""
        return self._degree

    @property
    def knots(self) -> FloatArray:
        """The knot vector (read-only), shape (n + p + 1,)."""
        return self._knots

    @property
    def dim(self) -> int:
        """Dimension of the space the curve lives in."""
        return int(self._ctrl.shape[1])

    @property
    def n_control(self) -> int:
        """Number of control points n."""
        return int(self._ctrl.shape[0])

    @property
    def domain(self) -> tuple[float, float]:
        """Parameter domain ``(knots[p], knots[n])``."""
        found = self._memo.get("domain")
        if found is None:  # kept with the value: single-point queries read it every call
            found = float(self._knots[self._degree]), float(self._knots[self.n_control])
            self._memo["domain"] = found
        return found  # type: ignore[no-any-return]

    def greville(self) -> FloatArray:
        """Greville abscissae: the parameter 'under' each control point, shape (n,)."""
        p, k = self._degree, self._knots
        return np.array([k[i + 1 : i + p + 1].mean() for i in range(self.n_control)])

    # --- evaluation ------------------------------------------------------------------
    def _params(self, t: ArrayLike) -> FloatArray:
        return domain_params(t, self._knots, self._degree, self.n_control, what="t")

    def span(self, t: ArrayLike) -> IntArray | int:
        """Knot span index of each t: ``knots[i] <= t < knots[i+1]`` (int for a scalar)."""
        spans = find_spans(self._params(t), self._knots, self._degree, self.n_control)
        return int(spans[0]) if np.ndim(t) == 0 else spans

    def evaluate(self, t: ArrayLike) -> FloatArray:
        """Points on the curve.

        Args:
            t: a parameter or an array of N parameters in the domain.

        Returns:
            Shape (dim,) for a scalar, else (N, dim).

        Raises:
            ParameterDomainError: if a parameter is outside the domain.
        """
        ts = self._params(t)
        p = self._degree
        spans = find_spans(ts, self._knots, p, self.n_control)
        b = basis_funs(spans, ts, p, self._knots)
        idx = spans[:, None] - p + np.arange(p + 1)
        hom = np.einsum("nj,njd->nd", b, self._cpw[idx])
        pts = hom[:, :-1] / hom[:, -1:] if self.is_rational else hom[:, :-1]
        return pts[0] if np.ndim(t) == 0 else pts

    __call__ = evaluate

    def derivatives(self, t: ArrayLike, order: int = 1) -> FloatArray:
        """The point and its derivatives d^k C / dt^k for k = 0..order.

        Args:
            t: a parameter or N parameters.
            order: highest derivative (>= 0); above the degree, polynomial
                derivatives are zero.

        Returns:
            Shape (order + 1, dim) for a scalar t, else (N, order + 1, dim).
        """
        if isinstance(order, bool) or not isinstance(order, int) or order < 0:
            raise InvalidFormError(f"derivative order must be an int >= 0, got {order!r}")
        if np.ndim(t) == 0:
            lo, hi = self.domain
            tt = domain_scalar(float(t), lo, hi)  # type: ignore[arg-type]
            out = np.empty((order + 1, self.dim))
            _kernels.curve_ders(
                tt, self._degree, self._knots, self._cpw, order, self.is_rational, out
            )
            return out
        ts = self._params(t)
        p = self._degree
        spans = find_spans(ts, self._knots, p, self.n_control)
        nders = ders_basis_funs(spans, ts, p, order, self._knots)
        idx = spans[:, None] - p + np.arange(p + 1)
        hom = np.einsum("nkj,njd->nkd", nders, self._cpw[idx])
        if not self.is_rational:
            return hom[:, :, :-1]
        return rational_derivatives_1d(hom[:, :, :-1], hom[:, :, -1])

    def tangent(self, t: ArrayLike) -> FloatArray:
        """Unit tangent vectors, shape (dim,) or (N, dim)."""
        d = self.derivatives(t, 1)
        vec = d[..., 1, :]
        return vec / np.linalg.norm(vec, axis=-1, keepdims=True)

    def basis_matrices(self, t: ArrayLike, order: int = 0) -> FloatArray:
        """Dense basis matrices at ``t`` (cached per knot vector), shape (order+1, N, n)."""
        ts = self._params(t)
        return self._cached_basis(
            ("basis", order, ts.tobytes()),
            lambda: frozen(basis_matrix(ts, self._knots, self._degree, self.n_control, order)),
        )

    def evaluate_many(self, t: ArrayLike) -> FloatArray:
        """Tessellate through cached basis matrices (fast when t repeats), shape (N, dim)."""
        b = self.basis_matrices(t)[0]
        hom = b @ self._cpw
        return hom[:, :-1] / hom[:, -1:] if self.is_rational else hom[:, :-1].copy()

    # --- derived forms ---------------------------------------------------------------
    def with_control_points(
        self, control_points: ArrayLike, weights: ArrayLike | None = None
    ) -> BSplineCurve:
        """Same degree and knots, new control points (and weights, kept if None).

        Raises:
            InvalidFormError: if the shape differs or a value is invalid.
        """
        ctrl = check_points(control_points, 1, what="control_points", layout="(n, dim)")
        if ctrl.shape != self._ctrl.shape:
            raise InvalidFormError(
                f"control_points must keep shape {self._ctrl.shape}, got {ctrl.shape}"
            )
        w = self._weights if weights is None else check_weights(weights, (self.n_control,))
        return BSplineCurve.construct_fast(self._degree, self._knots, ctrl, w, _cache=self._cache)

    def _insertion_points(self) -> FloatArray:
        """What knot insertion works on: homogeneous points, or a polynomial curve's own."""
        return self._cpw if self.is_rational else self._ctrl

    def _from_homogeneous(self, knots: FloatArray, cpw: FloatArray) -> BSplineCurve:
        if not self.is_rational:  # cpw are the control points themselves
            return BSplineCurve._from_parts(self._degree, np.ascontiguousarray(knots), cpw, None)
        w = cpw[:, -1]
        ctrl = cpw[:, :-1] / w[:, None]
        return BSplineCurve.construct_fast(
            self._degree, np.ascontiguousarray(knots), ctrl, w.copy() if self.is_rational else None
        )

    @classmethod
    def _from_parts(
        cls, degree: int, knots: FloatArray, ctrl: FloatArray, hom: FloatArray | None
    ) -> BSplineCurve:
        """Rebuild a value from its exact arrays (a history's delta): nothing recomputed.

        ``hom`` is the homogeneous points of a rational curve (weights last),
        None for a polynomial one.
        """
        obj = cls.__new__(cls)
        obj._degree = int(degree)
        obj._knots = frozen(knots)
        obj._ctrl = frozen(ctrl)
        obj._hom = None if hom is None else frozen(hom)
        obj._weights = None if hom is None else frozen(hom[:, -1].copy())
        obj._cache = {}
        obj._memo = {}
        return obj

    def insert_knot(self, t: float, times: int = 1) -> BSplineCurve:
        """Insert knot ``t`` ``times`` times; the shape is unchanged.

        Raises:
            ParameterDomainError: if ``t`` is outside the domain.
            InvalidFormError: if its multiplicity would exceed the degree.
        """
        knots, cpw = insert_knot(self._degree, self._knots, self._insertion_points(), t, times)
        return self._from_homogeneous(knots, cpw)

    def refine(self, new_knots: ArrayLike) -> BSplineCurve:
        """Insert many knots in one pass (knot refinement); the shape is unchanged."""
        knots, cpw = refine_knots(self._degree, self._knots, self._insertion_points(), new_knots)
        return self._from_homogeneous(knots, cpw)

    # --- queries ---------------------------------------------------------------------
    def closest_point(self, points: ArrayLike) -> Any:
        """Closest-point projection; see :func:`visurf.forms.project_curve`."""
        from visurf.forms._projection import project_curve

        return project_curve(self, points)

    def intersect_segment(self, start: ArrayLike, end: ArrayLike) -> Any:
        """Crossings with a segment; see :func:`visurf.forms.intersect_curve_segment`."""
        from visurf.forms._intersect import intersect_curve_segment

        return intersect_curve_segment(self, start, end)

    def intersect_ray(self, origin: ArrayLike, direction: ArrayLike) -> Any:
        """Crossings with a ray; see :func:`visurf.forms.intersect_curve_ray`."""
        from visurf.forms._intersect import intersect_curve_ray

        return intersect_curve_ray(self, origin, direction)

    # --- value semantics -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe mapping that :func:`visurf.forms.form_from_dict` restores exactly."""
        from visurf.forms._serialize import curve_to_dict

        return curve_to_dict(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BSplineCurve):
            return NotImplemented
        return (
            self._degree == other._degree
            and np.array_equal(self._knots, other._knots)
            and np.array_equal(self._ctrl, other._ctrl)
            and self._same_weights(other)
        )

    def __hash__(self) -> int:
        return hash((self._degree, self._knots.tobytes(), self._ctrl.tobytes()))

    def __repr__(self) -> str:
        kind = "NURBS" if self.is_rational else "B-spline"
        return (
            f"BSplineCurve({kind}, degree={self._degree}, n_control={self.n_control}, "
            f"dim={self.dim}, domain={self.domain})"
        )
