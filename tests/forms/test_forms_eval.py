"""Evaluation and derivatives against scipy.interpolate and closed forms (to 1e-12)."""

from __future__ import annotations

import numpy as np
import pytest
from forms_helpers import domain_samples, random_curve, random_surface
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline, NdBSpline

from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms._basis import basis_matrix

TOL = 1e-12
EXAMPLES = settings(max_examples=25, deadline=None)

seeds = st.integers(0, 2**31 - 1)
degrees = st.integers(1, 5)


def left_of_end(ts: np.ndarray, hi: float) -> np.ndarray:
    """ts with the domain's upper end nudged one ulp inward.

    scipy evaluates x == knots[n] in the (empty) interval starting there when
    that knot repeats, giving 0; ViSurf, like the NURBS Book, takes the limit
    from the left (the value of the last non-empty span).
    """
    return np.where(ts >= hi, np.nextafter(hi, -np.inf), ts)


def scipy_curve(curve: BSplineCurve) -> tuple[BSpline, BSpline | None]:
    """scipy splines of the weighted coordinates and of the weight (None if polynomial)."""
    if curve.weights is None:
        return BSpline(curve.knots, curve.control_points, curve.degree), None
    hom = curve.homogeneous
    return (
        BSpline(curve.knots, hom[:, :-1], curve.degree),
        BSpline(curve.knots, hom[:, -1], curve.degree),
    )


@EXAMPLES
@given(seed=seeds, degree=degrees, extra=st.integers(0, 7), clamped=st.booleans())
def test_curve_points_match_scipy(seed: int, degree: int, extra: int, clamped: bool) -> None:
    curve = random_curve(seed, degree, degree + 1 + extra, dim=3, clamped=clamped)
    lo, hi = curve.domain
    ts = domain_samples(np.random.default_rng(seed), lo, hi, 40)
    ref, _ = scipy_curve(curve)
    expected = ref(left_of_end(ts, hi))
    np.testing.assert_allclose(curve.evaluate(ts), expected, rtol=0, atol=TOL)
    # the scalar path (compiled kernel) agrees too
    for t, e in zip(ts[:5], expected[:5], strict=True):
        np.testing.assert_allclose(curve.derivatives(float(t), 0)[0], e, rtol=0, atol=TOL)


@EXAMPLES
@given(seed=seeds, degree=degrees, extra=st.integers(0, 6), clamped=st.booleans())
def test_rational_curve_is_ratio_of_splines(
    seed: int, degree: int, extra: int, clamped: bool
) -> None:
    # C(t) = sum N_i w_i P_i / sum N_i w_i, with both sums evaluated by scipy
    curve = random_curve(seed, degree, degree + 1 + extra, dim=2, clamped=clamped, rational=True)
    lo, hi = curve.domain
    ts = domain_samples(np.random.default_rng(seed), lo, hi, 40)
    num, den = scipy_curve(curve)
    assert den is not None
    tr = left_of_end(ts, hi)
    np.testing.assert_allclose(curve.evaluate(ts), num(tr) / den(tr)[:, None], rtol=0, atol=TOL)


@EXAMPLES
@given(seed=seeds, degree=degrees, extra=st.integers(0, 6), clamped=st.booleans())
def test_curve_derivatives_match_scipy(seed: int, degree: int, extra: int, clamped: bool) -> None:
    curve = random_curve(seed, degree, degree + 1 + extra, dim=2, clamped=clamped)
    lo, hi = curve.domain
    ts = np.random.default_rng(seed).uniform(lo, hi, 30)
    ref, _ = scipy_curve(curve)
    ders = curve.derivatives(ts, degree)
    for k in range(degree + 1):
        expected = ref(ts, nu=k)
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(ders[:, k], expected, rtol=0, atol=TOL * scale)
        single = curve.derivatives(float(ts[0]), degree)[k]
        np.testing.assert_allclose(single, expected[0], rtol=0, atol=TOL * scale)


@EXAMPLES
@given(seed=seeds, degree=degrees, extra=st.integers(0, 7), clamped=st.booleans())
def test_basis_matches_design_matrix_and_sums_to_one(
    seed: int, degree: int, extra: int, clamped: bool
) -> None:
    rng = np.random.default_rng(seed)
    curve = random_curve(seed, degree, degree + 1 + extra, clamped=clamped)
    lo, hi = curve.domain
    ts = domain_samples(rng, lo, hi, 50)
    ours = basis_matrix(ts, curve.knots, degree, curve.n_control)[0]
    ref = BSpline.design_matrix(left_of_end(ts, hi), curve.knots, degree).toarray()
    np.testing.assert_allclose(ours, ref, rtol=0, atol=TOL)
    # partition of unity on the whole domain, clamped or not
    np.testing.assert_allclose(ours.sum(axis=1), 1.0, rtol=0, atol=TOL)
    assert np.all(ours >= -TOL)


@EXAMPLES
@given(
    seed=seeds,
    p=st.integers(1, 4),
    q=st.integers(1, 4),
    eu=st.integers(0, 4),
    ev=st.integers(0, 4),
    clamped=st.booleans(),
)
def test_surface_points_and_partials_match_ndbspline(
    seed: int, p: int, q: int, eu: int, ev: int, clamped: bool
) -> None:
    surface = random_surface(seed, (p, q), (p + 1 + eu, q + 1 + ev), clamped=clamped)
    rng = np.random.default_rng(seed)
    (u0, u1), (v0, v1) = surface.domain
    uv = np.column_stack((rng.uniform(u0, u1, 30), rng.uniform(v0, v1, 30)))
    ref = NdBSpline(surface.knots, surface.control_points, (p, q))
    np.testing.assert_allclose(surface.evaluate(uv[:, 0], uv[:, 1]), ref(uv), rtol=0, atol=TOL)
    ders = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    for k, ell in ((1, 0), (0, 1), (1, 1)):
        expected = ref(uv, nu=(k, ell))
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(ders[:, k, ell], expected, rtol=0, atol=TOL * scale)
    # the compiled single-point paths
    single = surface.derivatives(float(uv[0, 0]), float(uv[0, 1]), 1)
    np.testing.assert_allclose(single, ders[0], rtol=0, atol=TOL * 100)
    first = surface.point_derivatives(float(uv[0, 0]), float(uv[0, 1]))
    np.testing.assert_allclose(first[0], ref(uv[:1])[0], rtol=0, atol=TOL)
    np.testing.assert_allclose(first[1], ref(uv[:1], nu=(1, 0))[0], rtol=0, atol=TOL * 100)
    np.testing.assert_allclose(first[2], ref(uv[:1], nu=(0, 1))[0], rtol=0, atol=TOL * 100)
    # the grid path (cached basis matrices)
    us, vs = np.linspace(u0, u1, 7), np.linspace(v0, v1, 5)
    grid = surface.evaluate_grid(us, vs)
    uu, vv = np.meshgrid(left_of_end(us, u1), left_of_end(vs, v1), indexing="ij")
    ref_grid = ref(np.column_stack((uu.ravel(), vv.ravel()))).reshape(grid.shape)
    np.testing.assert_allclose(grid, ref_grid, rtol=0, atol=TOL)


@EXAMPLES
@given(seed=seeds, p=st.integers(1, 3), q=st.integers(1, 3), clamped=st.booleans())
def test_rational_surface_is_ratio_of_ndbsplines(seed: int, p: int, q: int, clamped: bool) -> None:
    surface = random_surface(seed, (p, q), (p + 3, q + 2), clamped=clamped, rational=True)
    rng = np.random.default_rng(seed)
    (u0, u1), (v0, v1) = surface.domain
    uv = np.column_stack((rng.uniform(u0, u1, 20), rng.uniform(v0, v1, 20)))
    hom = surface.homogeneous
    num = NdBSpline(surface.knots, hom[..., :-1], (p, q))(uv)
    den = NdBSpline(surface.knots, hom[..., -1], (p, q))(uv)
    np.testing.assert_allclose(
        surface.evaluate(uv[:, 0], uv[:, 1]), num / den[:, None], rtol=0, atol=TOL
    )
    # rational partials: the general (A4.4) and the compiled scalar path agree
    ders = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    single = surface.derivatives(float(uv[0, 0]), float(uv[0, 1]), 1)
    np.testing.assert_allclose(single, ders[0], rtol=0, atol=1e-10)
    # and S_u matches the quotient rule on scipy's splines: (A_u - w_u S) / w
    num_u = NdBSpline(surface.knots, hom[..., :-1], (p, q))(uv, nu=(1, 0))
    den_u = NdBSpline(surface.knots, hom[..., -1], (p, q))(uv, nu=(1, 0))
    s_u = (num_u - den_u[:, None] * (num / den[:, None])) / den[:, None]
    np.testing.assert_allclose(ders[:, 1, 0], s_u, rtol=0, atol=1e-10)


def test_degree_one_curve_is_its_polygon() -> None:
    # C(t) is the piecewise-linear interpolant of the control points at the knots
    rng = np.random.default_rng(4)
    ctrl = rng.uniform(-2, 2, (6, 2))
    knots = np.concatenate(([0.0], np.sort(rng.uniform(0, 1, 4)), [1.0]))
    knots = np.concatenate(([0.0], knots, [1.0]))
    curve = BSplineCurve(1, knots, ctrl)
    breaks = knots[1:-1]
    ts = np.linspace(0, 1, 301)
    expected = np.column_stack([np.interp(ts, breaks, ctrl[:, c]) for c in range(2)])
    np.testing.assert_allclose(curve.evaluate(ts), expected, rtol=0, atol=TOL)


def de_casteljau(points: np.ndarray, t: float) -> np.ndarray:
    pts = points.astype(float).copy()
    for r in range(1, len(pts)):
        pts[: len(pts) - r] = (1 - t) * pts[: len(pts) - r] + t * pts[1 : len(pts) - r + 1]
    return pts[0]


@pytest.mark.parametrize("degree", [1, 2, 3, 5, 7])
def test_bezier_segment_equals_de_casteljau(degree: int) -> None:
    rng = np.random.default_rng(degree)
    ctrl = rng.uniform(-1, 1, (degree + 1, 3))
    curve = BSplineCurve(degree, [0.0] * (degree + 1) + [1.0] * (degree + 1), ctrl)
    ts = np.linspace(0, 1, 41)
    expected = np.array([de_casteljau(ctrl, t) for t in ts])
    np.testing.assert_allclose(curve.evaluate(ts), expected, rtol=0, atol=TOL)


def test_nurbs_quarter_circle_stays_on_the_circle() -> None:
    # the classic quadratic arc: weights 1, cos(45 deg), 1
    ctrl = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    curve = BSplineCurve(2, [0, 0, 0, 1, 1, 1], ctrl, [1.0, np.sqrt(0.5), 1.0])
    pts = curve.evaluate(np.linspace(0, 1, 201))
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 1.0, rtol=0, atol=TOL)
    # the tangent is perpendicular to the radius
    ders = curve.derivatives(np.linspace(0, 1, 21), 1)
    dots = np.einsum("nd,nd->n", ders[:, 0], ders[:, 1])
    np.testing.assert_allclose(dots, 0.0, rtol=0, atol=1e-11)


def test_surface_normal_of_flat_patch_is_z() -> None:
    from visurf.forms import flat_patch

    patch = flat_patch(5, 4, (3, 2))
    normals = patch.normal(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    np.testing.assert_allclose(normals, np.tile([0.0, 0.0, 1.0], (9, 1)), atol=TOL)
    # a flat patch from the factory is a linear map of [0, 1]^2
    pts = patch.evaluate([0.25, 1.0], [0.5, 0.0])
    np.testing.assert_allclose(pts, [[-0.25, 0.0, 0.0], [0.5, -0.5, 0.0]], atol=TOL)


def test_surface_from_grid_interpolates_the_grid() -> None:
    from visurf.forms import surface_from_grid

    x, y = np.meshgrid(np.linspace(0, 1, 6), np.linspace(0, 2, 5), indexing="ij")
    grid = np.stack((x, y, np.sin(x) * np.cos(y)), axis=-1)
    surface = surface_from_grid(grid, (3, 3))
    assert isinstance(surface, BSplineSurface)
    # the interpolation parameters are recovered by projecting the grid points back
    proj = surface.closest_point(grid.reshape(-1, 3))
    np.testing.assert_allclose(proj.distances, 0.0, atol=1e-10)


def test_curve_through_points_passes_through_them() -> None:
    from visurf.forms import curve_through_points

    pts = np.array([[0, 0], [1, 2], [3, 1], [4, 4], [6, 0]], dtype=float)
    curve = curve_through_points(pts, 3)
    proj = curve.closest_point(pts)
    np.testing.assert_allclose(proj.distances, 0.0, atol=1e-10)


def test_point_derivatives_of_a_planar_surface_and_integer_parameters() -> None:
    # a 2-D "surface" (a map of the plane) goes through the general kernel
    ku = kv = [0, 0, 0.5, 1, 1]
    net = np.random.default_rng(3).uniform(-1, 1, (3, 3, 2))
    planar = BSplineSurface((1, 1), (ku, kv), net)
    first = planar.point_derivatives(0.25, 0.75)
    ders = planar.derivatives(np.array([0.25]), np.array([0.75]), 1)[0]
    np.testing.assert_allclose(first, [ders[0, 0], ders[1, 0], ders[0, 1]], atol=TOL)
    patch = random_surface(5, (2, 2), (4, 4))
    np.testing.assert_allclose(patch.point_derivatives(1, 0), patch.point_derivatives(1.0, 0.0))
