"""Tensor-product non-uniform (rational) B-spline surfaces."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from visurf.errors import InvalidFormError
from visurf.forms import _kernels, _net_kernels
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
    rational_derivatives_2d,
)
from visurf.forms._knots import insert_knot, refine_knots
from visurf.typing import ArrayLike, FloatArray, IntArray

Direction = Literal["u", "v"]

#: Relative size of the parameter step used to find a normal at a degenerate
#: point (collapsed edge), where S_u x S_v vanishes.
DEGENERATE_NORMAL_STEP_REL = 1e-6


def _check_direction(direction: str) -> int:
    if direction not in ("u", "v"):
        raise InvalidFormError(f"direction must be 'u' or 'v', got {direction!r}")
    return 0 if direction == "u" else 1


class BSplineSurface(SplineForm):
    """An immutable tensor-product B-spline (or NURBS) surface.

    ``S(u, v) = sum_ij N_i,p(u) N_j,q(v) w_ij P_ij / sum_ij N_i,p(u) N_j,q(v) w_ij``
    on ``[knots_u[p], knots_u[n_u]] x [knots_v[q], knots_v[n_v]]``. Index ``i``
    of ``control_points[i, j]`` runs along u, ``j`` along v.

    Args:
        degree: ``(p, q)``.
        knots: ``(knots_u, knots_v)``, each non-decreasing of length n + degree + 1.
        control_points: shape (n_u, n_v, 3) (any dim >= 1 is accepted).
        weights: optional positive weights, shape (n_u, n_v).

    Raises:
        InvalidFormError: for any rule broken (message names the value and the rule).
        TypeError: if a degree is not an int.
    """

    __slots__ = ()

    def __init__(
        self,
        degree: tuple[int, int],
        knots: tuple[ArrayLike, ArrayLike],
        control_points: ArrayLike,
        weights: ArrayLike | None = None,
    ) -> None:
        if not isinstance(degree, tuple | list) or len(degree) != 2:
            raise InvalidFormError(f"degree must be a pair (p, q), got {degree!r}")
        if not isinstance(knots, tuple | list) or len(knots) != 2:
            raise InvalidFormError("knots must be a pair (knots_u, knots_v)")
        p = check_degree(degree[0], what="degree[0] (u)")
        q = check_degree(degree[1], what="degree[1] (v)")
        ctrl = check_points(control_points, 2, what="control_points", layout="(n_u, n_v, 3)")
        n_u, n_v = ctrl.shape[:2]
        if n_u < p + 1 or n_v < q + 1:
            raise InvalidFormError(
                f"degree ({p}, {q}) needs at least ({p + 1}, {q + 1}) control points, got ({n_u}, {n_v})"
            )
        ku = validate_knots(knots[0], p, n_u, what="knots_u")
        kv = validate_knots(knots[1], q, n_v, what="knots_v")
        self._init((p, q), (ku, kv), ctrl, check_weights(weights, (n_u, n_v)), None)

    def _init(
        self,
        degree: tuple[int, int],
        knots: tuple[FloatArray, FloatArray],
        ctrl: FloatArray,
        weights: FloatArray | None,
        cache: dict[Any, Any] | None,
    ) -> None:
        self._degree = (int(degree[0]), int(degree[1]))
        self._knots = (frozen(knots[0]), frozen(knots[1]))
        self._ctrl = frozen(ctrl)
        self._weights = None if weights is None else frozen(weights)
        self._hom = (
            None
            if weights is None
            else frozen(np.concatenate((ctrl * weights[..., None], weights[..., None]), axis=2))
        )
        # Basis matrices depend only on degrees and knots: forms derived with the
        # same knots share this cache (it is not part of the value).
        self._cache: dict[Any, Any] = {} if cache is None else cache
        # Data derived from this very value (projection samples), never shared.
        self._memo: dict[str, Any] = {}

    @classmethod
    def construct_fast(
        cls,
        degree: tuple[int, int],
        knots: tuple[FloatArray, FloatArray],
        control_points: FloatArray,
        weights: FloatArray | None = None,
        *,
        _cache: dict[Any, Any] | None = None,
    ) -> BSplineSurface:
        """Build a surface without validation (the hot loop's unchecked path)."""
        obj = cls.__new__(cls)
        obj._init(degree, knots, control_points, weights, _cache)
        return obj

    # --- properties -----------------------------------------------------------------
    @property
    def degree(self) -> tuple[int, int]:
        """``(p, q)``."""
        return self._degree

    @property
    def knots(self) -> tuple[FloatArray, FloatArray]:
        """``(knots_u, knots_v)``, read-only."""
        return self._knots

    @property
    def dim(self) -> int:
        """Dimension of the control points (3 for a surface in space)."""
        return int(self._ctrl.shape[2])

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_u, n_v)``."""
        return int(self._ctrl.shape[0]), int(self._ctrl.shape[1])

    @property
    def domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((u0, u1), (v0, v1))``."""
        found = self._memo.get("domain")
        if found is None:  # kept with the value: single-point queries read it every call
            (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
            found = (float(ku[p]), float(ku[n_u])), (float(kv[q]), float(kv[n_v]))
            self._memo["domain"] = found
        return found  # type: ignore[no-any-return]

    def greville(self) -> tuple[FloatArray, FloatArray]:
        """Greville abscissae in u and v, shapes (n_u,) and (n_v,)."""
        out = []
        for d, k, n in zip(self._degree, self._knots, self.shape, strict=True):
            out.append(np.array([k[i + 1 : i + d + 1].mean() for i in range(n)]))
        return out[0], out[1]

    # --- evaluation ------------------------------------------------------------------
    def _params(self, u: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
        (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
        uu, vv = np.broadcast_arrays(
            np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        )
        return (
            domain_params(uu, ku, p, n_u, what="u"),
            domain_params(vv, kv, q, n_v, what="v"),
        )

    def span(self, u: ArrayLike, v: ArrayLike) -> tuple[IntArray, IntArray] | tuple[int, int]:
        """Knot span indices ``(i_u, i_v)`` of each (u, v)."""
        uu, vv = self._params(u, v)
        (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
        su, sv = find_spans(uu, ku, p, n_u), find_spans(vv, kv, q, n_v)
        if np.ndim(u) == 0 and np.ndim(v) == 0:
            return int(su[0]), int(sv[0])
        return su, sv

    def _hom_ders(self, uu: FloatArray, vv: FloatArray, order: int) -> FloatArray:
        """Homogeneous partials, shape (N, order+1, order+1, dim+1)."""
        (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
        su, sv = find_spans(uu, ku, p, n_u), find_spans(vv, kv, q, n_v)
        bu = ders_basis_funs(su, uu, p, order, ku)  # (N, K+1, p+1)
        bv = ders_basis_funs(sv, vv, q, order, kv)  # (N, K+1, q+1)
        iu = su[:, None] - p + np.arange(p + 1)
        iv = sv[:, None] - q + np.arange(q + 1)
        local = self._cpw[iu[:, :, None], iv[:, None, :]]  # (N, p+1, q+1, D)
        return np.einsum("nki,nlj,nijd->nkld", bu, bv, local)

    def evaluate(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """Points S(u, v); u and v broadcast together.

        Returns:
            Shape (dim,) for scalars, else (N, dim) with N the broadcast size.

        Raises:
            ParameterDomainError: if a parameter is outside the domain.
        """
        uu, vv = self._params(u, v)
        (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
        su, sv = find_spans(uu, ku, p, n_u), find_spans(vv, kv, q, n_v)
        bu = basis_funs(su, uu, p, ku)
        bv = basis_funs(sv, vv, q, kv)
        iu = su[:, None] - p + np.arange(p + 1)
        iv = sv[:, None] - q + np.arange(q + 1)
        local = self._cpw[iu[:, :, None], iv[:, None, :]]
        hom = np.einsum("ni,nj,nijd->nd", bu, bv, local)
        pts = hom[:, :-1] / hom[:, -1:] if self.is_rational else hom[:, :-1]
        return pts[0] if np.ndim(u) == 0 and np.ndim(v) == 0 else pts

    __call__ = evaluate

    def derivatives(self, u: ArrayLike, v: ArrayLike, order: int = 1) -> FloatArray:
        """Partial derivatives ``d^(k+l) S / du^k dv^l`` for k, l = 0..order.

        Scalar (u, v) with order 1 takes the compiled single-point path.

        Returns:
            Shape (order+1, order+1, dim) for scalars, else (N, order+1, order+1, dim);
            ``[..., 0, 0, :]`` is the point, ``[..., 1, 0, :]`` is S_u.
        """
        if isinstance(order, bool) or not isinstance(order, int) or order < 0:
            raise InvalidFormError(f"derivative order must be an int >= 0, got {order!r}")
        scalar = np.ndim(u) == 0 and np.ndim(v) == 0
        if scalar and order == 1:
            # one compiled call gives S, S_u, S_v and the mixed S_uv
            (u0, u1), (v0, v1) = self.domain
            su = domain_scalar(float(u), u0, u1, what="u")  # type: ignore[arg-type]
            sv = domain_scalar(float(v), v0, v1, what="v")  # type: ignore[arg-type]
            rows = np.empty((6, self.dim))
            (p, q), (ku, kv) = self._degree, self._knots
            _kernels.surface_ders2(su, sv, p, q, ku, kv, self._cpw, self.is_rational, rows)
            out = np.empty((2, 2, self.dim))
            out[0, 0], out[1, 0], out[0, 1], out[1, 1] = rows[0], rows[1], rows[2], rows[4]
            return out
        uu, vv = self._params(u, v)
        ders = self._derivatives_array(uu, vv, order)
        return ders[0] if scalar else ders

    def _derivatives_array(self, uu: FloatArray, vv: FloatArray, order: int) -> FloatArray:
        hom = self._hom_ders(uu, vv, order)
        if not self.is_rational:
            return hom[..., :-1]
        return rational_derivatives_2d(hom[..., :-1], hom[..., -1])

    def point_derivatives(self, u: float, v: float) -> FloatArray:
        """S, S_u and S_v at one (u, v) through the compiled kernel.

        Returns:
            Shape (3, dim): rows S, S_u, S_v.

        Raises:
            ParameterDomainError: if (u, v) is outside the domain.
        """
        (u0, u1), (v0, v1) = self.domain
        uu, vv = float(u), float(v)  # floats only: an int would compile a new kernel
        if not u0 <= uu <= u1:  # the full check (round-off clamp, NaN) only off the fast path
            uu = domain_scalar(uu, u0, u1, what="u")
        if not v0 <= vv <= v1:
            vv = domain_scalar(vv, v0, v1, what="v")
        (p, q), (ku, kv) = self._degree, self._knots
        if self._cpw.shape[2] != 4:  # the 3-D kernel is unrolled for (x, y, z, w)
            rows = np.empty((6, self.dim))
            _kernels.surface_ders2(uu, vv, p, q, ku, kv, self._cpw, self.is_rational, rows)
            return rows[:3].copy()
        out = np.empty((3, 3))
        _kernels.surface_ders1(uu, vv, p, q, ku, kv, self._cpw, self.is_rational, out)
        return out

    def normal(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """Unit normals S_u x S_v / |S_u x S_v| (dim must be 3).

        At a degenerate point (a collapsed edge) the normal is taken a small
        parameter step toward the domain's centre.

        Returns:
            Shape (3,) for scalars, else (N, 3).
        """
        uu, vv = self._params(u, v)
        ders = self._derivatives_array(uu, vv, 1)
        nrm = self._unit_normals(ders[:, 1, 0], ders[:, 0, 1], uu, vv)
        return nrm[0] if np.ndim(u) == 0 and np.ndim(v) == 0 else nrm

    def _unit_normals(
        self, su: FloatArray, sv: FloatArray, uu: FloatArray, vv: FloatArray
    ) -> FloatArray:
        cross = np.cross(su, sv)
        length = np.linalg.norm(cross, axis=-1)
        scale = np.linalg.norm(su, axis=-1) * np.linalg.norm(sv, axis=-1)
        bad = length <= 1e-14 * np.maximum(scale, 1e-300)
        if np.any(bad):
            (u0, u1), (v0, v1) = self.domain
            cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
            step_u = DEGENERATE_NORMAL_STEP_REL * (u1 - u0)
            step_v = DEGENERATE_NORMAL_STEP_REL * (v1 - v0)
            bu = uu[bad] + np.sign(cu - uu[bad]) * step_u
            bv = vv[bad] + np.sign(cv - vv[bad]) * step_v
            d2 = self._derivatives_array(bu, bv, 1)
            cross[bad] = np.cross(d2[:, 1, 0], d2[:, 0, 1])
            length[bad] = np.linalg.norm(cross[bad], axis=-1)
        return cross / length[:, None]

    # --- tessellation ------------------------------------------------------------------
    def grid_basis(
        self, us: ArrayLike, vs: ArrayLike, order: int = 0
    ) -> tuple[FloatArray, FloatArray]:
        """Dense basis matrices for a grid, cached per knot vectors.

        Returns:
            ``(Bu, Bv)`` of shapes (order+1, N_u, n_u) and (order+1, N_v, n_v).
        """
        (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
        uu = domain_params(us, ku, p, n_u, what="us")
        vv = domain_params(vs, kv, q, n_v, what="vs")
        return self._cached_basis(
            ("grid", order, uu.tobytes(), vv.tobytes()),
            lambda: (
                frozen(basis_matrix(uu, ku, p, n_u, order)),
                frozen(basis_matrix(vv, kv, q, n_v, order)),
            ),
        )

    def evaluate_grid(self, us: ArrayLike, vs: ArrayLike) -> FloatArray:
        """Points on the grid us x vs.

        A polynomial surface evaluates each grid point from the (p+1)(q+1)
        control points over it (compiled, the cost independent of the net's
        size); a rational one takes two matrix products through cached basis
        matrices.

        Returns:
            Shape (N_u, N_v, dim).
        """
        if not self.is_rational:
            (p, q), (ku, kv), (n_u, n_v) = self._degree, self._knots, self.shape
            uu = domain_params(us, ku, p, n_u, what="us")
            vv = domain_params(vs, kv, q, n_v, what="vs")
            su, sv = np.empty(uu.size, dtype=np.intp), np.empty(vv.size, dtype=np.intp)
            bu, bv = np.empty((uu.size, 2, p + 1)), np.empty((vv.size, 2, q + 1))
            _net_kernels.sample_basis(np.ascontiguousarray(uu), ku, p, n_u, su, bu)
            _net_kernels.sample_basis(np.ascontiguousarray(vv), kv, q, n_v, sv, bv)
            out = np.empty((uu.size, vv.size, self.dim))
            rows, cols = np.arange(uu.size), np.arange(vv.size)
            _net_kernels.grid_points(self._ctrl, su, bu, sv, bv, rows, cols, out)
            return out
        return self._evaluate_grid_dense(us, vs)

    def _evaluate_grid_dense(self, us: ArrayLike, vs: ArrayLike) -> FloatArray:
        """Points on the grid through cached dense basis matrices (rational surfaces)."""
        bu, bv = self.grid_basis(us, vs, 0)
        net = self._memo.get("v_major")
        if net is None:
            # (n_v, n_u * D): the net with v first, so the v product is one GEMM
            src = self._cpw if self.is_rational else self._ctrl
            net = np.ascontiguousarray(src.transpose(1, 0, 2)).reshape(src.shape[1], -1)
            self._memo["v_major"] = net
        n_u = self.shape[0]
        depth = net.shape[1] // n_u
        along_v = bv[0] @ net  # (N_v, n_u * D)
        # swap the two grid axes moving whole D-vectors (a void item each): several
        # times faster than numpy's element-wise transposed copy
        item = np.dtype((np.void, 8 * depth))
        swapped = np.ascontiguousarray(along_v.view(item).T)  # (n_u, N_v) of D-vectors
        flat = swapped.view(np.float64).reshape(n_u, -1)
        pts = (bu[0] @ flat).reshape(bu.shape[1], bv.shape[1], depth)  # (N_u, N_v, D)
        if self.is_rational:
            return pts[..., :-1] / pts[..., -1:]
        return pts

    def tessellate(self, us: ArrayLike, vs: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Points and B-spline normals on the grid us x vs (for shading).

        Returns:
            ``(points, normals)``, both of shape (N_u, N_v, 3).
        """
        bu, bv = self.grid_basis(us, vs, 1)
        cpw = self._cpw.transpose(2, 0, 1)  # (D, n_u, n_v)
        t0 = np.matmul(bu[0], cpw)  # (D, Nu, n_v)
        t1 = np.matmul(bu[1], cpw)
        a = np.moveaxis(np.matmul(t0, bv[0].T), 0, -1)
        au = np.moveaxis(np.matmul(t1, bv[0].T), 0, -1)
        av = np.moveaxis(np.matmul(t0, bv[1].T), 0, -1)
        if self.is_rational:
            w = a[..., -1:]
            pts = a[..., :-1] / w
            su = (au[..., :-1] - au[..., -1:] * pts) / w
            sv = (av[..., :-1] - av[..., -1:] * pts) / w
        else:
            pts, su, sv = a[..., :-1], au[..., :-1], av[..., :-1]
        shape = pts.shape
        uu, vv = np.meshgrid(np.asarray(us, float), np.asarray(vs, float), indexing="ij")
        nrm = self._unit_normals(
            su.reshape(-1, 3), sv.reshape(-1, 3), uu.reshape(-1), vv.reshape(-1)
        )
        return np.ascontiguousarray(pts), nrm.reshape(shape)

    # --- derived forms ---------------------------------------------------------------
    def with_control_points(
        self, control_points: ArrayLike, weights: ArrayLike | None = None
    ) -> BSplineSurface:
        """Same degrees and knots, new control net (weights kept if None).

        Raises:
            InvalidFormError: if the shape differs or a value is invalid.
        """
        ctrl = check_points(control_points, 2, what="control_points", layout="(n_u, n_v, 3)")
        if ctrl.shape != self._ctrl.shape:
            raise InvalidFormError(
                f"control_points must keep shape {self._ctrl.shape}, got {ctrl.shape}"
            )
        w = self._weights if weights is None else check_weights(weights, self.shape)
        return BSplineSurface.construct_fast(self._degree, self._knots, ctrl, w, _cache=self._cache)

    def _insertion_net(self) -> FloatArray:
        """What knot insertion works on: the homogeneous net, or the control points of a
        polynomial surface (w = 1 stays 1: nothing to carry, nothing to divide)."""
        return self._cpw if self.is_rational else self._ctrl

    def _rebuilt(self, axis: int, knots: FloatArray, net: FloatArray) -> BSplineSurface:
        new_knots = (knots, self._knots[1]) if axis == 0 else (self._knots[0], knots)
        both = (np.ascontiguousarray(new_knots[0]), np.ascontiguousarray(new_knots[1]))
        if self.is_rational:
            return BSplineSurface._from_homogeneous(self._degree, both, net, True)
        return BSplineSurface._from_parts(self._degree, both, net, None)

    @classmethod
    def _from_homogeneous(
        cls,
        degree: tuple[int, int],
        knots: tuple[FloatArray, FloatArray],
        cpw: FloatArray,
        rational: bool,
    ) -> BSplineSurface:
        """Build from a homogeneous net without recomputing it (knot insertion's lean path)."""
        cpw = np.ascontiguousarray(cpw)
        if rational:
            return cls._from_parts(degree, knots, cpw[..., :-1] / cpw[..., -1:], cpw)
        obj = cls._from_parts(degree, knots, np.ascontiguousarray(cpw[..., :-1]), None)
        obj._hom = frozen(cpw)  # computed anyway: keep it
        return obj

    @classmethod
    def _from_parts(
        cls,
        degree: tuple[int, int],
        knots: tuple[FloatArray, FloatArray],
        ctrl: FloatArray,
        hom: FloatArray | None,
    ) -> BSplineSurface:
        """Rebuild a value from its exact arrays (a history's delta): nothing recomputed.

        ``hom`` is the homogeneous net of a rational surface (its weights are
        the last coordinate), None for a polynomial one.
        """
        obj = cls.__new__(cls)
        obj._degree = (int(degree[0]), int(degree[1]))
        obj._knots = (frozen(knots[0]), frozen(knots[1]))
        obj._ctrl = frozen(ctrl)
        obj._hom = None if hom is None else frozen(hom)
        obj._weights = None if hom is None else frozen(hom[..., -1].copy())
        obj._cache = {}
        obj._memo = {}
        return obj

    def insert_knot(self, t: float, times: int = 1, direction: Direction = "u") -> BSplineSurface:
        """Insert knot ``t`` ``times`` times in ``direction``; the shape is unchanged.

        Raises:
            ParameterDomainError: if ``t`` is outside that direction's domain.
            InvalidFormError: for a bad direction or a multiplicity above the degree.
        """
        axis = _check_direction(direction)
        net = self._insertion_net()
        knots, out = insert_knot(self._degree[axis], self._knots[axis], net, t, times, axis)
        return self._rebuilt(axis, knots, out)

    def refine(self, new_knots: ArrayLike, direction: Direction = "u") -> BSplineSurface:
        """Insert many knots in ``direction`` in one pass; the shape is unchanged."""
        axis = _check_direction(direction)
        net = self._insertion_net()
        knots, out = refine_knots(self._degree[axis], self._knots[axis], net, new_knots, axis)
        return self._rebuilt(axis, knots, out)

    # --- queries ---------------------------------------------------------------------
    def closest_point(self, points: ArrayLike) -> Any:
        """Closest-point projection; see :func:`visurf.forms.project_surface`."""
        from visurf.forms._projection import project_surface

        return project_surface(self, points)

    def intersect_segment(self, start: ArrayLike, end: ArrayLike) -> Any:
        """Crossings with a segment; see :func:`visurf.forms.intersect_surface_segment`."""
        from visurf.forms._intersect import intersect_surface_segment

        return intersect_surface_segment(self, start, end)

    def intersect_ray(self, origin: ArrayLike, direction: ArrayLike) -> Any:
        """Crossings with a ray; see :func:`visurf.forms.intersect_surface_ray`."""
        from visurf.forms._intersect import intersect_surface_ray

        return intersect_surface_ray(self, origin, direction)

    # --- value semantics -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe mapping that :func:`visurf.forms.form_from_dict` restores exactly."""
        from visurf.forms._serialize import surface_to_dict

        return surface_to_dict(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BSplineSurface):
            return NotImplemented
        return (
            self._degree == other._degree
            and np.array_equal(self._knots[0], other._knots[0])
            and np.array_equal(self._knots[1], other._knots[1])
            and np.array_equal(self._ctrl, other._ctrl)
            and self._same_weights(other)
        )

    def __hash__(self) -> int:
        return hash(
            (self._degree, self._knots[0].tobytes(), self._knots[1].tobytes(), self._ctrl.tobytes())
        )

    def __repr__(self) -> str:
        kind = "NURBS" if self.is_rational else "B-spline"
        return (
            f"BSplineSurface({kind}, degree={self._degree}, shape={self.shape}, "
            f"domain={self.domain})"
        )
