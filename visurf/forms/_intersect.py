"""Crossings of segments and rays with 2-D curves and 3-D surfaces.

Every crossing is reported (see ``_isect_kernels`` and ``_isect_surface_kernels``
for the method): culling by
the control polygon's convex hull per knot span, Bezier subdivision, Newton
refinement, then duplicates (a crossing at a shared knot or patch edge) are
dropped. A line touching a curve tangentially gives one crossing at the
touching point; a curve piece lying along the line gives the ends of that
piece. A segment lying inside a surface has no isolated crossings and gives
none; a ray grazing a surface tangentially is found only where Newton still
converges (the line and the tangent plane not quite parallel).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from visurf.errors import InvalidFormError, InvalidQueryError
from visurf.forms import _isect_kernels, _isect_surface_kernels, _kernels
from visurf.typing import ArrayLike, FloatArray

if TYPE_CHECKING:
    from visurf.forms._curve import BSplineCurve
    from visurf.forms._surface import BSplineSurface

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Crossing:
    """One crossing of a line with a form.

    Attributes:
        params: the form's parameters there: ``(t,)`` for a curve, ``(u, v)``
            for a surface.
        point: the crossing point, same dimension as the form.
        line_s: where along the line: the fraction 0..1 from start to end for
            a segment, the distance from the origin (in the form's length
            unit) for a ray.
    """

    params: tuple[float, ...]
    point: tuple[float, ...]
    line_s: float


def _vector(value: ArrayLike, dim: int, what: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (dim,):
        raise InvalidQueryError(f"{what} must have shape ({dim},), got {np.shape(value)}")
    if not all(map(math.isfinite, arr.tolist())):
        raise InvalidQueryError(f"{what}={arr.tolist()} must be finite")
    return arr


def _line(
    start: ArrayLike, other: ArrayLike, dim: int, *, ray: bool
) -> tuple[FloatArray, FloatArray, float]:
    """Origin, direction and s range of a segment (start, end) or ray (origin, direction)."""
    origin = _vector(start, dim, "origin" if ray else "start")
    second = _vector(other, dim, "direction" if ray else "end")
    direction = second if ray else second - origin
    length = math.sqrt(float(direction.dot(direction)))
    if length == 0.0:
        what = "ray direction is the zero vector" if ray else "segment has zero length"
        raise InvalidQueryError(f"{what} ({second.tolist()}); give a non-degenerate line")
    if ray:
        return origin, direction / length, math.inf
    return origin, direction, 1.0


def _curve_crossings(
    curve: BSplineCurve, origin: FloatArray, direction: FloatArray, s_max: float
) -> tuple[Crossing, ...]:
    if curve.dim != 2:
        raise InvalidFormError(
            f"line crossings need a 2-D curve, got dim={curve.dim}; project it to a plane first"
        )
    cap = 2 * (curve.n_control + 1) * (curve.degree + 1)
    out = np.empty((cap, 4))
    count = _isect_kernels.curve_line_crossings(
        curve.degree,
        curve.knots,
        curve.homogeneous,
        curve.is_rational,
        origin,
        direction,
        s_max,
        _bezier_ops(curve, 0),
        out,
    )
    return tuple(Crossing((t,), (x, y), s) for t, s, x, y in out[:count].tolist())


def _bezier_ops(form: BSplineCurve | BSplineSurface, axis: int) -> FloatArray:
    """Bezier extraction operators of one direction, cached with the knot vectors."""
    key = ("bezier_ops", axis)
    ops = form._cache.get(key)
    if ops is None:
        if isinstance(form.degree, tuple):
            degree, knots, n = form.degree[axis], form.knots[axis], form.shape[axis]  # type: ignore[union-attr, index]
        else:
            degree, knots, n = form.degree, form.knots, form.n_control  # type: ignore[union-attr]
        ops = _kernels.bezier_operators(degree, knots, n)
        form._cache[key] = ops
    return ops  # type: ignore[no-any-return]


def _patch_boxes(surface: BSplineSurface) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Boxes of the span patches' control points, of groups of them, and of the whole net.

    Shapes (n_u - p, n_v - q, 6), (G_u, G_v, 6) and (6,), as (min xyz, max xyz).
    Kept with the value: a form is immutable, so they never go stale.
    """
    found = surface._memo.get("patch_boxes")
    if found is None:
        (p, q), cpw = surface.degree, surface.homogeneous
        pts = cpw[..., :-1] / cpw[..., -1:]
        win = np.lib.stride_tricks.sliding_window_view(pts, (p + 1, q + 1), axis=(0, 1))
        lows, highs = win.min(axis=(3, 4)), win.max(axis=(3, 4))
        boxes = np.ascontiguousarray(np.concatenate((lows, highs), axis=2))
        g = _isect_surface_kernels.GROUP
        nsu, nsv = boxes.shape[:2]
        pad = [(0, -nsu % g), (0, -nsv % g), (0, 0)]
        gl = np.pad(lows, pad, mode="edge").reshape(-(-nsu // g), g, -(-nsv // g), g, -1)
        gh = np.pad(highs, pad, mode="edge").reshape(gl.shape)
        groups = np.ascontiguousarray(
            np.concatenate((gl.min(axis=(1, 3)), gh.max(axis=(1, 3))), axis=2)
        )
        bounds = np.concatenate((pts.min(axis=(0, 1)), pts.max(axis=(0, 1))))
        found = (boxes, groups, bounds)
        surface._memo["patch_boxes"] = found
    return found  # type: ignore[no-any-return]


def _surface_crossings(
    surface: BSplineSurface, origin: FloatArray, direction: FloatArray, s_max: float
) -> tuple[Crossing, ...]:
    if surface.dim != 3:
        raise InvalidFormError(f"line crossings need a 3-D surface, got dim={surface.dim}")
    n_u, n_v = surface.shape
    cap = 4 * (n_u + n_v) * max(surface.degree) + 64
    out = np.empty((cap, 6))
    (p, q), (ku, kv) = surface.degree, surface.knots
    boxes, groups, bounds = _patch_boxes(surface)
    count = _isect_surface_kernels.surface_line_crossings(
        p,
        q,
        ku,
        kv,
        surface.homogeneous,
        surface.is_rational,
        origin,
        direction,
        s_max,
        boxes,
        groups,
        bounds,
        _bezier_ops(surface, 0),
        _bezier_ops(surface, 1),
        out,
    )
    if count == cap:
        logger.warning("surface crossing buffer full (%s); some crossings may be missing", cap)
    return tuple(
        Crossing((row[0], row[1]), (row[3], row[4], row[5]), row[2]) for row in out[:count].tolist()
    )


def intersect_curve_segment(
    curve: BSplineCurve, start: ArrayLike, end: ArrayLike
) -> tuple[Crossing, ...]:
    """All crossings of a 2-D curve with the segment start..end, sorted by t.

    Args:
        curve: a curve with dim == 2.
        start, end: the segment's ends, shape (2,).

    Returns:
        Crossings in curve-parameter order; ``line_s`` is the fraction 0..1
        along the segment.

    Raises:
        InvalidQueryError: for a malformed or degenerate segment.
        InvalidFormError: if the curve is not 2-D.
    """
    origin, direction, s_max = _line(start, end, curve.dim, ray=False)
    return _curve_crossings(curve, origin, direction, s_max)


def intersect_curve_ray(
    curve: BSplineCurve, origin: ArrayLike, direction: ArrayLike
) -> tuple[Crossing, ...]:
    """All crossings of a 2-D curve with a ray, sorted by t.

    Args:
        curve: a curve with dim == 2.
        origin: the ray's start, shape (2,).
        direction: its direction (any non-zero length), shape (2,).

    Returns:
        Crossings in curve-parameter order; ``line_s`` is the distance from
        ``origin``.

    Raises:
        InvalidQueryError: for a malformed ray or a zero direction.
        InvalidFormError: if the curve is not 2-D.
    """
    o, d, s_max = _line(origin, direction, curve.dim, ray=True)
    return _curve_crossings(curve, o, d, s_max)


def intersect_surface_segment(
    surface: BSplineSurface, start: ArrayLike, end: ArrayLike
) -> tuple[Crossing, ...]:
    """All crossings of a 3-D surface with the segment start..end, sorted along it.

    Returns:
        Crossings ordered by ``line_s``, the fraction 0..1 along the segment.

    Raises:
        InvalidQueryError: for a malformed or degenerate segment.
        InvalidFormError: if the surface is not 3-D.
    """
    origin, direction, s_max = _line(start, end, surface.dim, ray=False)
    return _surface_crossings(surface, origin, direction, s_max)


def intersect_surface_ray(
    surface: BSplineSurface, origin: ArrayLike, direction: ArrayLike
) -> tuple[Crossing, ...]:
    """All crossings of a 3-D surface with a ray, sorted by distance from its origin.

    Returns:
        Crossings ordered by ``line_s``, the distance from ``origin``.

    Raises:
        InvalidQueryError: for a malformed ray or a zero direction.
        InvalidFormError: if the surface is not 3-D.
    """
    o, d, s_max = _line(origin, direction, surface.dim, ray=True)
    return _surface_crossings(surface, o, d, s_max)
