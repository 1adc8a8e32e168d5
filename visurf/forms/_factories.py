"""Factories: flat patches, curves through polylines, surfaces from point grids."""

from __future__ import annotations

import numpy as np

from visurf.errors import InvalidFormError
from visurf.forms._curve import BSplineCurve
from visurf.forms._surface import BSplineSurface
from visurf.typing import ArrayLike, FloatArray


def uniform_clamped_knots(
    n_control: int, degree: int, domain: tuple[float, float] = (0.0, 1.0)
) -> FloatArray:
    """Clamped knot vector with uniformly spaced interior knots.

    Raises:
        InvalidFormError: if ``n_control < degree + 1``.
    """
    if n_control < degree + 1:
        raise InvalidFormError(
            f"degree {degree} needs at least {degree + 1} control points, got {n_control}"
        )
    inner = np.linspace(domain[0], domain[1], n_control - degree + 1)
    return np.concatenate((np.full(degree, domain[0]), inner, np.full(degree, domain[1])))


def averaged_knots(params: FloatArray, degree: int) -> FloatArray:
    """Clamped knots by averaging parameters (NURBS Book eq. 9.8), for interpolation."""
    n = params.size
    inner = [params[j : j + degree].mean() for j in range(1, n - degree)]
    return np.concatenate((np.full(degree + 1, params[0]), inner, np.full(degree + 1, params[-1])))


def flat_patch(
    n_u: int,
    n_v: int,
    degree: tuple[int, int] = (3, 3),
    size_m: tuple[float, float] = (1.0, 1.0),
    center_m: ArrayLike = (0.0, 0.0, 0.0),
) -> BSplineSurface:
    """A flat rectangular patch in the plane z = center_m[2].

    Control points are placed at the Greville abscissae, so the patch is an
    exactly linear (uniformly parametrised) map of [0, 1]^2 onto the rectangle.

    Args:
        n_u: control points along u (x).
        n_v: control points along v (y).
        degree: ``(p, q)``.
        size_m: side lengths in x and y, metres.
        center_m: centre of the rectangle.
    """
    p, q = degree
    ku = uniform_clamped_knots(n_u, p)
    kv = uniform_clamped_knots(n_v, q)
    gu = np.array([ku[i + 1 : i + p + 1].mean() for i in range(n_u)])
    gv = np.array([kv[j + 1 : j + q + 1].mean() for j in range(n_v)])
    cx, cy, cz = (float(c) for c in np.asarray(center_m, dtype=float).reshape(3))
    xs = cx + (gu - 0.5) * size_m[0]
    ys = cy + (gv - 0.5) * size_m[1]
    net = np.empty((n_u, n_v, 3))
    net[..., 0] = xs[:, None]
    net[..., 1] = ys[None, :]
    net[..., 2] = cz
    return BSplineSurface((p, q), (ku, kv), net)


def chord_length_params(points: FloatArray) -> FloatArray:
    """Chord-length parameters in [0, 1] for a polyline (shape (n, dim))."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    total = steps.sum()
    if total <= 0:
        raise InvalidFormError("polyline has zero length; give at least two distinct points")
    if np.any(steps == 0):
        i = int(np.flatnonzero(steps == 0)[0])
        raise InvalidFormError(f"polyline points {i} and {i + 1} coincide; remove the duplicate")
    return np.concatenate(([0.0], np.cumsum(steps) / total))


def curve_through_points(points: ArrayLike, degree: int = 3) -> BSplineCurve:
    """The B-spline curve of ``degree`` that interpolates every point (global interpolation).

    Chord-length parameters and averaged knots (NURBS Book A9.1). With
    ``degree=1`` the curve is the polyline itself.

    Args:
        points: shape (n, dim), n >= degree + 1, consecutive points distinct.

    Raises:
        InvalidFormError: for too few points or coincident neighbours.
    """
    pts = np.array(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < 2:
        raise InvalidFormError(f"points must have shape (n, dim) with n >= 2, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InvalidFormError("points must be finite numbers")
    if pts.shape[0] < degree + 1:
        raise InvalidFormError(
            f"degree {degree} needs at least {degree + 1} points, got {pts.shape[0]}"
        )
    params = chord_length_params(pts)
    knots = averaged_knots(params, degree)
    n = pts.shape[0]
    from visurf.forms._basis import basis_matrix

    a = basis_matrix(params, knots, degree, n)[0]
    ctrl = np.linalg.solve(a, pts)
    return BSplineCurve(degree, knots, ctrl)


def curve_through_polyline(points: ArrayLike, degree: int = 1) -> BSplineCurve:
    """A curve through a polyline's vertices; degree 1 (the default) is the polyline.

    See :func:`curve_through_points` for higher degrees.
    """
    return curve_through_points(points, degree)


def surface_from_grid(points: ArrayLike, degree: tuple[int, int] = (3, 3)) -> BSplineSurface:
    """The surface that interpolates a grid of points (shape (m_u, m_v, 3)).

    Parameters are chord-length averages over rows/columns (NURBS Book A9.4),
    knots by averaging; the fit is two passes of curve interpolation.

    Raises:
        InvalidFormError: for a bad grid shape, too few points, or coincident neighbours.
    """
    from visurf.forms._basis import basis_matrix

    grid = np.array(points, dtype=np.float64)
    if grid.ndim != 3:
        raise InvalidFormError(f"points must have shape (m_u, m_v, dim), got {grid.shape}")
    if not np.all(np.isfinite(grid)):
        raise InvalidFormError("grid points must be finite numbers")
    p, q = degree
    m_u, m_v = grid.shape[:2]
    if m_u < p + 1 or m_v < q + 1:
        raise InvalidFormError(
            f"degree ({p}, {q}) needs at least ({p + 1}, {q + 1}) points, got ({m_u}, {m_v})"
        )
    us = np.mean([chord_length_params(grid[:, j]) for j in range(m_v)], axis=0)
    vs = np.mean([chord_length_params(grid[i, :]) for i in range(m_u)], axis=0)
    ku, kv = averaged_knots(us, p), averaged_knots(vs, q)
    au = basis_matrix(us, ku, p, m_u)[0]
    av = basis_matrix(vs, kv, q, m_v)[0]
    tmp = np.linalg.solve(au, grid.reshape(m_u, -1)).reshape(grid.shape)
    ctrl = (
        np.linalg.solve(av, tmp.transpose(1, 0, 2).reshape(m_v, -1))
        .reshape(m_v, m_u, -1)
        .transpose(1, 0, 2)
    )
    return BSplineSurface((p, q), (ku, kv), ctrl)
