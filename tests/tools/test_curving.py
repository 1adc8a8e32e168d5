"""Curving tools: the pressed region takes the face's radius; bigger tool, bigger region."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import NdBSpline
from tools_helpers import assert_spec_round_trips, changed_outside

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface, uniform_clamped_knots
from visurf.tools._curving import CurvingTool, crease_m
from visurf.tools._protocol import Locus

#: Relative tolerance on the fitted radius of the pressed region's centre part.
RADIUS_REL_TOL = 0.02


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic least-squares sphere |p|^2 = 2 c.p + (r^2 - |c|^2)."""
    a = np.c_[2 * points, np.ones(len(points))]
    sol = np.linalg.lstsq(a, (points**2).sum(axis=1), rcond=None)[0]
    centre = sol[:3]
    return centre, float(np.sqrt(sol[3] + centre @ centre))


def fit_circle(points: np.ndarray) -> float:
    """Radius of the least-squares circle through 2D points."""
    a = np.c_[2 * points, np.ones(len(points))]
    sol = np.linalg.lstsq(a, (points**2).sum(axis=1), rcond=None)[0]
    return float(np.sqrt(sol[2] + sol[:2] @ sol[:2]))


def footprint_radius(r: float, depth: float) -> float:
    """Radius of the circle where a sphere of radius r pressed to ``depth`` meets the plane."""
    return math.sqrt(2 * r * depth - depth * depth)


def changed_area(old: BSplineSurface, new: BSplineSurface) -> float:
    """Area (m^2, the plate maps params 1:1 to metres) where the surface moved > 1e-6 m."""
    g = np.linspace(0.0, 1.0, 201)
    moved = np.linalg.norm(new.evaluate_grid(g, g) - old.evaluate_grid(g, g), axis=-1) > 1e-6
    return float(moved.mean())


def principal_curvatures(form: BSplineSurface, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Principal curvatures (normal toward +z), shape (2, N), from scipy's NdBSpline derivatives.

    Independent of ViSurf's evaluator: the fundamental forms from scipy's
    partial derivatives, k = H -+ sqrt(H^2 - K).
    """
    spline = NdBSpline(form.knots, form.control_points, form.degree)
    xi = np.c_[u, v]
    su, sv = spline(xi, nu=(1, 0)), spline(xi, nu=(0, 1))
    suu, suv, svv = spline(xi, nu=(2, 0)), spline(xi, nu=(1, 1)), spline(xi, nu=(0, 2))
    n = np.cross(su, sv)
    n *= np.sign(n[:, 2])[:, None] / np.linalg.norm(n, axis=1)[:, None]
    e, f, g = (su * su).sum(1), (su * sv).sum(1), (sv * sv).sum(1)
    big_l, big_m, big_n = (suu * n).sum(1), (suv * n).sum(1), (svv * n).sum(1)
    det = e * g - f * f
    mean = (e * big_n - 2 * f * big_m + g * big_l) / (2 * det)
    gauss = (big_l * big_n - big_m * big_m) / det
    root = np.sqrt(np.maximum(mean * mean - gauss, 0.0))
    return np.array([mean - root, mean + root])


#: Imprint placements (x, y) on the plate, off its knots in different ways.
PLACEMENTS = ((0.0, 0.0), (0.031, -0.017), (-0.052, 0.043))


@pytest.mark.parametrize("radius", [0.05, 0.1])
@pytest.mark.parametrize("depth_rel", [0.1, 0.3, 0.5])
def test_sphere_imprint_takes_the_radius_without_ringing(
    plate: BSplineSurface, radius: float, depth_rel: float
) -> None:
    """Over the pressed part (the face at least the crease height below the plate):

    the principal curvatures at the bottom are 1/r within 5 % (median over the
    placements), neither changes sign anywhere in the part, and a sphere fitted
    to it has the tool's radius within 1 %.
    """
    depth = depth_rel * radius
    tool = CurvingTool(radius_m=radius, face="sphere")
    k = crease_m(radius, depth)
    pressed = math.sqrt(2 * radius * (depth - k) - (depth - k) ** 2)  # the part's radius
    rho, theta = np.meshgrid(np.linspace(0.0, pressed, 12), np.linspace(0.0, 2 * np.pi, 24))
    bottom_errors = []
    for x, y in PLACEMENTS:
        result = tool.deform(plate, Locus((x, y, -depth)))
        assert result.changed
        uu = 0.5 + x + (rho * np.cos(theta)).ravel()
        vv = 0.5 + y + (rho * np.sin(theta)).ravel()
        bottom = principal_curvatures(result.form, np.array([0.5 + x]), np.array([0.5 + y]))
        bottom_errors.append(float(np.abs(bottom * radius - 1.0).max()))
        assert principal_curvatures(result.form, uu, vv).min() > 0.0  # no ringing
        _, fitted = fit_sphere(result.form.evaluate(uu, vv))
        assert fitted == pytest.approx(radius, rel=0.01)
        assert changed_outside(plate, result.form, result.region) <= 1e-12
    assert float(np.median(bottom_errors)) <= 0.05


@pytest.mark.parametrize("radius", [0.05, 0.1])
def test_sphere_region_takes_the_radius(plate: BSplineSurface, radius: float) -> None:
    depth = 0.3 * radius
    tool = CurvingTool(radius_m=radius, face="sphere")
    result = tool.deform(plate, Locus((0.0, 0.0, -depth)))
    assert result.changed
    a = footprint_radius(radius, depth)
    g = np.linspace(-0.6 * a, 0.6 * a, 15)
    uu, vv = np.meshgrid(g + 0.5, g + 0.5, indexing="ij")
    uu, vv = uu.ravel(), vv.ravel()
    inside = (uu - 0.5) ** 2 + (vv - 0.5) ** 2 <= (0.6 * a) ** 2
    centre, fitted = fit_sphere(result.form.evaluate(uu[inside], vv[inside]))
    assert fitted == pytest.approx(radius, rel=RADIUS_REL_TOL)
    # the ball's centre sits at (0, 0, r - depth): the dent is where the tool is
    assert centre == pytest.approx([0.0, 0.0, radius - depth], abs=0.03 * radius)
    # the bottom of the dent lands on the tool tip
    assert result.form.evaluate(0.5, 0.5)[2] == pytest.approx(-depth, rel=0.03)
    assert changed_outside(plate, result.form, result.region) <= 1e-12


@pytest.mark.parametrize("radius", [0.05, 0.1])
def test_cylinder_region_takes_the_radius_across_and_stays_straight_along(
    plate: BSplineSurface, radius: float
) -> None:
    depth = 0.3 * radius
    tool = CurvingTool(radius_m=radius, face="cylinder", length_m=0.3)
    result = tool.deform(plate, Locus((0.0, 0.0, -depth)))
    a = footprint_radius(radius, depth)
    ys = 0.5 + np.linspace(-0.6 * a, 0.6 * a, 15)
    for x in (-0.05, 0.0, 0.05):
        pts = result.form.evaluate(np.full(ys.size, 0.5 + x), ys)
        assert fit_circle(pts[:, 1:]) == pytest.approx(radius, rel=RADIUS_REL_TOL)
    # along the axis the groove bottom is straight (curvature ~ 0)
    xs = 0.5 + np.linspace(-0.06, 0.06, 13)
    bottom = result.form.evaluate(xs, np.full(xs.size, 0.5))[:, 2]
    assert np.ptp(bottom) <= 0.01 * depth
    assert changed_outside(plate, result.form, result.region) <= 1e-12


@pytest.mark.parametrize("face", ["sphere", "cylinder"])
def test_bigger_tool_makes_bigger_region(plate: BSplineSurface, face: str) -> None:
    depth = 0.01
    small = CurvingTool(radius_m=0.04, face=face, length_m=0.2).deform(
        plate, Locus((0.0, 0.0, -depth))
    )
    big = CurvingTool(radius_m=0.1, face=face, length_m=0.2).deform(
        plate, Locus((0.0, 0.0, -depth))
    )

    def area(region: tuple[tuple[float, float], ...]) -> float:
        return (region[0][1] - region[0][0]) * (region[1][1] - region[1][0])

    assert area(big.region) > 1.5 * area(small.region)
    assert changed_area(plate, big.form) > 1.5 * changed_area(plate, small.form)


@pytest.mark.parametrize("continuity", [0, 1])
def test_requested_border_continuity(plate: BSplineSurface, continuity: int) -> None:
    # C^k at the border of a cubic region needs knots of multiplicity 3 - k there
    tool = CurvingTool(radius_m=0.05, continuity=continuity)
    result = tool.deform(plate, Locus((0.0, 0.0, -0.01)))
    for knots, (lo, hi) in zip(result.form.knots, result.region, strict=True):
        assert np.count_nonzero(knots == lo) == 3 - continuity
        assert np.count_nonzero(knots == hi) == 3 - continuity
    assert changed_outside(plate, result.form, result.region) <= 1e-12


def test_impossible_continuity_is_a_deformation_error(plate: BSplineSurface) -> None:
    with pytest.raises(DeformationError, match="C3"):
        CurvingTool(radius_m=0.05, continuity=3).deform(plate, Locus((0.0, 0.0, -0.01)))


def test_tilted_tool_presses_along_its_axis(plate: BSplineSurface) -> None:
    # tool tilted by 0.3 rad about x: the dent's deepest point moves along the tool axis
    a = 0.3
    tool = CurvingTool(radius_m=0.08, face="sphere")
    locus = Locus((0.0, 0.0, -0.01), (math.sin(a / 2), 0.0, 0.0, math.cos(a / 2)))
    contact = tool.collide(plate, locus)
    result = tool.deform(plate, locus)
    assert contact.in_contact and result.changed
    after = tool.collide(result.form, locus)
    assert after.penetration_m < 0.1 * contact.penetration_m


def test_no_contact_leaves_form(plate: BSplineSurface) -> None:
    tool = CurvingTool(radius_m=0.05)
    result = tool.deform(plate, Locus((0.0, 0.0, 0.02)))
    assert not result.changed and result.form is plate
    assert not tool.collide(plate, Locus((0.0, 0.0, 0.02))).in_contact


def test_collide_reports_depth_and_normal(plate: BSplineSurface) -> None:
    c = CurvingTool(radius_m=0.05).collide(plate, Locus((0.1, 0.1, -0.004)))
    assert c.in_contact
    assert c.penetration_m == pytest.approx(0.004, abs=1e-12)
    assert c.normal == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)
    assert c.params == pytest.approx((0.6, 0.6), abs=1e-9)


def test_spec_round_trips_through_json() -> None:
    tool = CurvingTool(
        radius_m=0.07, face="cylinder", length_m=0.25, blend=0.4, resolution=0.3, min_movable=6
    )
    assert_spec_round_trips(tool, "curving")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"radius_m": 0.0},
        {"radius_m": -1.0},
        {"radius_m": math.inf},
        {"face": "cube"},
        {"blend": -0.1},
        {"min_movable": 1},
        {"length_m": 0.0},
        {"continuity": -1},
        {"continuity": 1.5},
    ],
)
def test_bad_parameters_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        CurvingTool(**kwargs)  # type: ignore[arg-type]


def straight_curve() -> BSplineCurve:
    """The cubic 2D segment y = 0, x in [-1, 1], parametrised linearly (x = 2t - 1)."""
    n = 20
    knots = uniform_clamped_knots(n, 3)
    greville = np.array([knots[i + 1 : i + 4].mean() for i in range(n)])
    return BSplineCurve(3, knots, np.c_[2 * greville - 1, np.zeros(n)])


@pytest.mark.parametrize("radius", [0.05, 0.1])
def test_curve_region_takes_the_circle_radius(radius: float) -> None:
    curve = straight_curve()
    depth = 0.3 * radius
    tool = CurvingTool(radius_m=radius)
    contact = tool.collide(curve, Locus((0.0, -depth, 0.0)))
    assert contact.penetration_m == pytest.approx(depth, abs=1e-12)
    assert contact.normal == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    result = tool.deform(curve, Locus((0.0, -depth, 0.0)))
    a = footprint_radius(radius, depth)
    centre_part = 0.5 + np.linspace(-0.6 * a, 0.6 * a, 21) / 2
    assert fit_circle(result.form.evaluate(centre_part)) == pytest.approx(
        radius, rel=RADIUS_REL_TOL
    )
    ((lo, hi),) = result.region
    ts = np.linspace(0.0, 1.0, 2001)
    out = (ts < lo) | (ts > hi)
    assert np.abs(result.form.evaluate(ts[out]) - curve.evaluate(ts[out])).max() <= 1e-12
    # a tool of half the size pushed as deep makes a smaller region
    small = CurvingTool(radius_m=radius / 2).deform(curve, Locus((0.0, -depth, 0.0)))
    assert (small.region[0][1] - small.region[0][0]) < 0.9 * (hi - lo)


def test_other_forms_are_rejected_with_type_error() -> None:
    curve3d = BSplineCurve(1, [0, 0, 1, 1], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    with pytest.raises(TypeError, match="BSplineSurface"):
        CurvingTool().deform(curve3d, Locus((0.0, 0.0, 0.0)))
