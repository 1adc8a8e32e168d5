"""Forms for the export tests: clamped and unclamped knots, rational or not.

Every exporter is checked on every case, so a knot convention or a weight
handled wrongly in one of them shows up as a wrong point, not a crash.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline

from visurf.forms import (
    BSplineCurve,
    BSplineSurface,
    curve_through_points,
    flat_patch,
    surface_from_grid,
)

#: Tolerance of every read-back comparison (metres).
TOL = 1e-9


def _wavy_grid(m_u: int, m_v: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 1, m_u), np.linspace(0, 1, m_v), indexing="ij")
    return np.stack((2.0 * u, 1.5 * v, 0.2 * np.sin(3 * u) * np.cos(2 * v)), axis=-1)


def _surfaces() -> dict[str, BSplineSurface]:
    rng = np.random.default_rng(7)
    wavy = surface_from_grid(_wavy_grid(7, 6), degree=(3, 2))
    weights = rng.uniform(0.5, 2.0, wavy.shape)
    # Unclamped, uniform knots; a non-uniform vector with a double interior knot.
    n_u, n_v, p, q = 6, 5, 3, 2
    ctrl = rng.normal(size=(n_u, n_v, 3))
    ku = np.arange(n_u + p + 1, dtype=float) * 0.25 - 1.0
    kv = np.array([0.0, 0.1, 0.2, 0.5, 0.5, 0.8, 1.3, 2.0])
    unclamped = BSplineSurface((p, q), (ku, kv), ctrl)
    return {
        "flat-clamped": flat_patch(5, 6, degree=(3, 3), size_m=(0.4, 0.3), center_m=(1, 2, 3)),
        "wavy-clamped": wavy,
        "wavy-clamped-rational": wavy.with_control_points(wavy.control_points, weights),
        "unclamped": unclamped,
        "unclamped-rational": unclamped.with_control_points(
            ctrl, rng.uniform(0.3, 3.0, (n_u, n_v))
        ),
        "degree-1x4": BSplineSurface(
            (1, 4),
            (np.array([0, 0, 0.5, 1, 1.0]), np.array([0.0] * 5 + [1.0] * 5)),
            rng.normal(size=(3, 5, 3)),
        ),
    }


def _curves() -> dict[str, BSplineCurve]:
    rng = np.random.default_rng(11)
    w = np.sqrt(0.5)
    quarter = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[1, 0, 0], [1, 1, 0], [0, 1, 0]], [1, w, 1])
    pts = rng.normal(size=(7, 3))
    return {
        "interpolating-clamped": curve_through_points(pts, degree=3),
        "quarter-circle-rational": quarter,
        "unclamped-rational": BSplineCurve(
            3, np.linspace(-2.0, 3.0, 6 + 4), rng.normal(size=(6, 3)), rng.uniform(0.5, 2.0, 6)
        ),
        "planar-2d": BSplineCurve(2, [0, 0, 0, 0.4, 1, 1, 1], rng.normal(size=(4, 2))),
    }


SURFACES = _surfaces()
CURVES = _curves()


def surface_params(surface: BSplineSurface, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Random (u, v) over the domain plus its corners and every interior knot line."""
    rng = np.random.default_rng(3)
    (u0, u1), (v0, v1) = surface.domain
    ku, kv = surface.knots
    kus, kvs = ku[(ku > u0) & (ku < u1)], kv[(kv > v0) & (kv < v1)]
    u = np.concatenate(
        (rng.uniform(u0, u1, n), [u0, u0, u1, u1], kus, rng.uniform(u0, u1, kvs.size))
    )
    v = np.concatenate(
        (rng.uniform(v0, v1, n), [v0, v1, v0, v1], rng.uniform(v0, v1, kus.size), kvs)
    )
    return u, v


def curve_params(curve: BSplineCurve, n: int = 300) -> np.ndarray:
    """Random parameters over the domain plus its ends and every interior knot."""
    rng = np.random.default_rng(5)
    t0, t1 = curve.domain
    k = curve.knots
    return np.concatenate((rng.uniform(t0, t1, n), [t0, t1], k[(k > t0) & (k < t1)]))


def _design_matrix(x: np.ndarray, knots: np.ndarray, degree: int) -> np.ndarray:
    # When the domain ends on an empty span (t_(n-1) == t_n), scipy looks the end
    # point up in the span that starts there and finds no basis function; one ulp
    # inside the domain it finds the right span (the change is ~1e-16).
    end = knots[len(knots) - degree - 1]
    x = np.minimum(np.asarray(x, dtype=float), np.nextafter(end, -np.inf))
    return BSpline.design_matrix(x, knots, degree).toarray()


def scipy_nurbs_surface(
    degree: tuple[int, int],
    knots: tuple[np.ndarray, np.ndarray],
    points: np.ndarray,
    weights: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
) -> np.ndarray:
    """S(u, v) = sum N_i(u) N_j(v) w_ij P_ij / sum N_i(u) N_j(v) w_ij, with scipy's basis.

    Independent of ViSurf's own basis code: the read-back data are evaluated
    here and compared with ``form.evaluate``.
    """
    bu = _design_matrix(u, knots[0], degree[0])  # (N, n_u)
    bv = _design_matrix(v, knots[1], degree[1])  # (N, n_v)
    num = np.einsum("ni,nj,ijd->nd", bu, bv, weights[..., None] * points)
    den = np.einsum("ni,nj,ij->n", bu, bv, weights)
    return num / den[:, None]


def scipy_nurbs_curve(
    degree: int, knots: np.ndarray, points: np.ndarray, weights: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """C(t) = sum N_i(t) w_i P_i / sum N_i(t) w_i, with scipy's basis."""
    b = _design_matrix(t, knots, degree)
    return (b @ (weights[:, None] * points)) / (b @ weights)[:, None]


def empty_end_span_forms() -> tuple[BSplineCurve, BSplineSurface]:
    """Unclamped forms whose domain starts and ends on an empty knot span.

    Knots (degree 2) ``0, .1, .3, .3, .5, .8, .8, 1.3, 2``: the domain
    ``[t_2, t_6] = [.3, .8]`` begins with ``t_2 == t_3`` and ends with
    ``t_5 == t_6``, so the first and last control points do not shape it.
    """
    rng = np.random.default_rng(13)
    knots = np.array([0.0, 0.1, 0.3, 0.3, 0.5, 0.8, 0.8, 1.3, 2.0])
    curve = BSplineCurve(2, knots, rng.normal(size=(6, 3)), rng.uniform(0.5, 2, 6))
    ku = np.linspace(0.0, 1.0, 4 + 3 + 1)
    surface = BSplineSurface(
        (3, 2), (ku, knots), rng.normal(size=(4, 6, 3)), rng.uniform(0.5, 2, (4, 6))
    )
    return curve, surface


def in_3d(points: np.ndarray) -> np.ndarray:
    """Points padded with zero coordinates to 3D (a plane curve lands in z = 0)."""
    pad = np.zeros((*points.shape[:-1], 3 - points.shape[-1]))
    return np.concatenate((points, pad), axis=-1)
