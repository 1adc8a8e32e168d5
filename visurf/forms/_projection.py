"""Closest-point projection (point inversion) onto curves and surfaces.

Global seeding, then bounded Newton (kernels in ``_proj_kernels`` and
``_proj_curve_kernels``). Each form samples itself once on a grid sized from
its knot spans and degree (a few samples per non-empty span, more for forms
with few spans) and keeps that grid with the value, so repeated queries on
one form pay only the scan and Newton; a new form (after a deformation)
samples itself again on its first query (~0.4 ms for a 32 x 32 bicubic).

A form made from another by a local edit can be told so
(:func:`inherit_samples`): its first query then takes the samples of the
other form outside the edit's reach (the same parameters, where the geometry
did not change) and evaluates only the rest, so after a regional push the
cost does not grow with the net.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from visurf.errors import InvalidQueryError
from visurf.forms import _net_kernels, _proj_curve_kernels, _proj_kernels
from visurf.forms._change import Box, changed_box
from visurf.typing import ArrayLike, FloatArray

if TYPE_CHECKING:
    from visurf.forms._curve import BSplineCurve
    from visurf.forms._surface import BSplineSurface

logger = logging.getLogger(__name__)

#: Samples per non-empty knot span per degree (surfaces), and the least total
#: per direction, so a single Bezier patch is still sampled finely enough.
SURFACE_SAMPLES_PER_SPAN_PER_DEGREE = 1
SURFACE_MIN_SAMPLES = 17
#: Side of the sample tiles whose bounding spheres let a query skip far tiles.
SURFACE_SAMPLE_BLOCK = 8
#: Same for curves (sampling a curve is cheap, so it is denser).
CURVE_SAMPLES_PER_SPAN_PER_DEGREE = 3
CURVE_MIN_SAMPLES = 65


@dataclass(frozen=True, slots=True)
class Projection:
    """Result of a closest-point query.

    For N query points (input shape (N, dim)) every field has a leading N
    axis; for one query point (input shape (dim,)) that axis is dropped.

    Attributes:
        params: foot-point parameters, shape (N, 1) for a curve (t) or (N, 2)
            for a surface (u, v); (1,) or (2,) for one query.
        points: foot points on the form, shape (N, dim) or (dim,).
        distances: Euclidean distances query to foot point, shape (N,) or a float.
        on_boundary: whether the foot point lies on the boundary of the
            parameter domain, shape (N,) or a bool. An interior foot point is
            orthogonal (the query lies along the normal); a boundary one
            usually is not.
    """

    params: FloatArray
    points: FloatArray
    distances: FloatArray | float
    on_boundary: np.ndarray | bool


def span_samples(
    knots: FloatArray, degree: int, n_control: int, per_span: int, least: int
) -> FloatArray:
    """Increasing sample parameters covering the domain, evenly within each span.

    Args:
        knots: the knot vector.
        degree: the degree p.
        n_control: number of control points.
        per_span: samples per non-empty span (before raising to reach ``least``).
        least: minimum number of samples in total.

    Returns:
        Shape (M,), from ``knots[p]`` to ``knots[n]`` inclusive.
    """
    lo, hi = knots[degree], knots[n_control]
    breaks = np.unique(knots[(knots >= lo) & (knots <= hi)])
    spans = breaks.size - 1
    per = max(per_span, math.ceil((least - 1) / spans))
    frac = np.arange(per) / per
    inner = (breaks[:-1, None] + frac[None, :] * np.diff(breaks)[:, None]).reshape(-1)
    return np.ascontiguousarray(np.append(inner, hi))


def check_queries(points: ArrayLike, dim: int) -> tuple[FloatArray, bool]:
    """Return query points as a C-contiguous (N, dim) array and whether input was one point.

    Raises:
        InvalidQueryError: on a wrong shape or a non-finite coordinate.
    """
    arr = np.asarray(points, dtype=np.float64)
    single = arr.ndim == 1
    if single:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidQueryError(
            f"query points must have shape ({dim},) or (N, {dim}) for a {dim}-D form, "
            f"got {np.shape(points)}"
        )
    # for one or a few points plain floats are cheaper to check than an isfinite() array
    finite = (
        all(map(math.isfinite, arr.reshape(-1).tolist()))
        if arr.size <= 12
        else bool(np.isfinite(arr).all())
    )
    if not finite:
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InvalidQueryError(f"query point coordinate {list(idx)}={arr[idx]} is not finite")
    return np.ascontiguousarray(arr), single


def _curve_samples(curve: BSplineCurve) -> tuple[FloatArray, FloatArray, float]:
    memo = curve._memo
    found = memo.get("projection_samples")
    if found is None:
        p = curve.degree
        ts = span_samples(
            curve.knots,
            p,
            curve.n_control,
            CURVE_SAMPLES_PER_SPAN_PER_DEGREE * p,
            CURVE_MIN_SAMPLES,
        )
        pts = np.ascontiguousarray(curve.evaluate(ts))
        # a curve point is within about one sample step of a sample
        found = (ts, pts, float(np.linalg.norm(np.diff(pts, axis=0), axis=1).max()))
        memo["projection_samples"] = found
    return found  # type: ignore[no-any-return]


def inherit_samples(child: BSplineSurface, parent: BSplineSurface, region: Box) -> None:
    """Let ``child`` (``parent`` edited within ``region``'s support) reuse ``parent``'s samples.

    Nothing happens unless ``parent`` has sampled itself and both are
    polynomial surfaces of one degree. ``child`` keeps the parent's samples
    (arrays, not the form) until its first query.
    """
    found = parent._memo.get("projection_samples")
    if (
        found is None
        or child is parent
        or child.is_rational
        or parent.is_rational
        or child.degree != parent.degree
        or len(region) != 2
    ):
        return
    box = changed_box(parent.knots, child.knots, child.degree, region)
    child._memo["projection_parent"] = (found[0], found[1], found[2], box)


def _inherited_grid(
    surface: BSplineSurface, us: FloatArray, vs: FloatArray, parent: tuple
) -> FloatArray:  # type: ignore[type-arg]
    """The sample grid, taken from the parent's where the geometry and the parameters agree.

    Evaluated afresh: rows (columns) whose parameter the parent did not sample,
    and the samples inside the box the edit could change.
    """
    p_us, p_vs, p_grid, ((u0, u1), (v0, v1)) = parent
    kept, where, inside = [], [], []
    for ts, old, lo, hi in ((us, p_us, u0, u1), (vs, p_vs, v0, v1)):
        at = np.minimum(np.searchsorted(old, ts), old.size - 1)
        kept.append(old[at] == ts)
        where.append(at)
        inside.append((ts >= lo) & (ts <= hi))
    grid = np.empty((us.size, vs.size, surface.dim))
    rows, cols = np.flatnonzero(kept[0]), np.flatnonzero(kept[1])
    _net_kernels.gather_grid(p_grid, where[0][rows], where[1][cols], rows, cols, grid)
    (p, q), (ku, kv), (n_u, n_v) = surface.degree, surface.knots, surface.shape
    su, sv = np.empty(us.size, dtype=np.intp), np.empty(vs.size, dtype=np.intp)
    bu, bv = np.empty((us.size, 2, p + 1)), np.empty((vs.size, 2, q + 1))
    _net_kernels.sample_basis(us, ku, p, n_u, su, bu)
    _net_kernels.sample_basis(vs, kv, q, n_v, sv, bv)
    net = surface.control_points
    new_rows, new_cols = np.flatnonzero(~kept[0]), np.flatnonzero(~kept[1])
    _net_kernels.grid_points(net, su, bu, sv, bv, new_rows, np.arange(vs.size), grid)
    _net_kernels.grid_points(net, su, bu, sv, bv, rows, new_cols, grid)
    box_rows = np.flatnonzero(kept[0] & inside[0])
    box_cols = np.flatnonzero(kept[1] & inside[1])
    _net_kernels.grid_points(net, su, bu, sv, bv, box_rows, box_cols, grid)
    return grid


def _surface_samples(
    surface: BSplineSurface,
) -> tuple[FloatArray, FloatArray, FloatArray, float, FloatArray, FloatArray]:
    memo = surface._memo
    found = memo.get("projection_samples")
    if found is None:
        (p, q), (ku, kv), (n_u, n_v) = surface.degree, surface.knots, surface.shape
        per = SURFACE_SAMPLES_PER_SPAN_PER_DEGREE
        us = span_samples(ku, p, n_u, per * max(p, 2), SURFACE_MIN_SAMPLES)
        vs = span_samples(kv, q, n_v, per * max(q, 2), SURFACE_MIN_SAMPLES)
        parent = memo.pop("projection_parent", None)
        if parent is not None:
            grid = _inherited_grid(surface, us, vs, parent)
        else:
            grid = np.ascontiguousarray(surface.evaluate_grid(us, vs))
        block = SURFACE_SAMPLE_BLOCK
        shape = (-(-us.size // block), -(-vs.size // block))
        centres = np.empty((*shape, surface.dim))
        radii = np.empty(shape)
        reach = _proj_kernels.block_spheres(grid, block, centres, radii)
        found = (us, vs, grid, float(reach), centres, radii)
        memo["projection_samples"] = found
    return found  # type: ignore[no-any-return]


def project_curve(curve: BSplineCurve, points: ArrayLike) -> Projection:
    """Closest points on ``curve`` to one or many query points (global minimum).

    Args:
        curve: the curve (any dimension).
        points: shape (dim,) for one query or (N, dim).

    Returns:
        A :class:`Projection`; ``params`` holds t with shape (N, 1) or (1,).

    Raises:
        InvalidQueryError: for a wrong shape or a non-finite query.
    """
    queries, single = check_queries(points, curve.dim)
    ts, pts, reach = _curve_samples(curve)
    count = queries.shape[0]
    out_t = np.empty(count)
    out_pts = np.empty((count, curve.dim))
    out_d = np.empty(count)
    out_edge = np.empty(count, dtype=np.bool_)
    _proj_curve_kernels.project_curve_points(
        queries,
        curve.degree,
        curve.knots,
        curve.homogeneous,
        curve.is_rational,
        ts,
        pts,
        reach,
        out_t,
        out_pts,
        out_d,
        out_edge,
    )
    if single:
        return Projection(out_t, out_pts[0], float(out_d[0]), bool(out_edge[0]))
    return Projection(out_t.reshape(count, 1), out_pts, out_d, out_edge)


def project_surface(surface: BSplineSurface, points: ArrayLike) -> Projection:
    """Closest points on ``surface`` to one or many query points (global minimum).

    Args:
        surface: the surface.
        points: shape (dim,) for one query or (N, dim).

    Returns:
        A :class:`Projection`; ``params`` holds (u, v) with shape (N, 2) or (2,).

    Raises:
        InvalidQueryError: for a wrong shape or a non-finite query.
    """
    queries, single = check_queries(points, surface.dim)
    us, vs, grid, reach, centres, radii = _surface_samples(surface)
    count = queries.shape[0]
    out_uv = np.empty((count, 2))
    out_pts = np.empty((count, surface.dim))
    out_d = np.empty(count)
    out_edge = np.empty(count, dtype=np.bool_)
    (p, q), (ku, kv) = surface.degree, surface.knots
    _proj_kernels.project_surface_points(
        queries,
        p,
        q,
        ku,
        kv,
        surface.homogeneous,
        surface.is_rational,
        us,
        vs,
        grid,
        SURFACE_SAMPLE_BLOCK,
        centres,
        radii,
        reach,
        out_uv,
        out_pts,
        out_d,
        out_edge,
    )
    if single:
        return Projection(out_uv[0], out_pts[0], float(out_d[0]), bool(out_edge[0]))
    return Projection(out_uv, out_pts, out_d, out_edge)
