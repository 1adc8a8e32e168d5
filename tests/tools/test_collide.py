"""Collision geometry: tool faces against surfaces, blades against curves.

Penetrations are checked against closed forms (planes, a parabola) and
against an independent brute-force scan of a dense tessellation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from visurf.forms import BSplineCurve, BSplineSurface, flat_patch
from visurf.tools._collide import Face, FaceShape, surface_contact, tool_frame
from visurf.tools._curve_contact import blade_curve_hit, curve_contact
from visurf.tools._protocol import Locus


def roll_x(angle: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``angle`` about x."""
    return (math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2))


def bump_surface(n: int = 16, height: float = 0.05, width2: float = 0.02) -> BSplineSurface:
    """A 1 m patch with a Gaussian bump z = h exp(-(x^2 + y^2) / w2) in its control net."""
    s = flat_patch(n, n)
    net = np.array(s.control_points)
    net[..., 2] = height * np.exp(-(net[..., 0] ** 2 + net[..., 1] ** 2) / width2)
    return s.with_control_points(net)


def brute_penetration(surface: BSplineSurface, locus: Locus, shape: FaceShape) -> float:
    """max(z - f(x, y)) over a dense tessellation, in the tool frame (independent check)."""
    g = np.linspace(0.0, 1.0, 801)
    pts = surface.evaluate_grid(g, g).reshape(-1, 3)
    origin, axes = tool_frame(locus)
    local = (pts - origin) @ axes.T
    f = shape.heights(local[:, 0], local[:, 1])
    return float(np.max(local[:, 2] - f))


class TestFlatFaceOnPlane:
    def test_parallel_blade_penetration_is_its_depth(self) -> None:
        s = flat_patch(8, 8)
        shape = FaceShape(Face.FLAT, 0.1, 0.05)
        c = surface_contact(s, Locus((0.1, -0.2, -0.013)), shape)
        assert c.in_contact
        assert c.penetration_m == pytest.approx(0.013, abs=1e-12)
        assert c.normal == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)
        assert c.point_m[2] == pytest.approx(0.0, abs=1e-12)

    def test_tilted_blade_deepest_at_corner(self) -> None:
        # blade rolled by a about x: local z of the plane z=0 under probe (x, y) is
        # z = -(o_z + y ey_z) / ez_z with ey = (0, cos a, sin a), ez = (0, -sin a, cos a);
        # the maximum over |y| <= b is at y = -b: (b sin a - o_z) / cos a.
        a, b, oz = 0.2, 0.05, 0.004
        s = flat_patch(10, 10)
        shape = FaceShape(Face.FLAT, 0.08, b)
        c = surface_contact(s, Locus((0.0, 0.0, oz), roll_x(a)), shape)
        want = (b * math.sin(a) - oz) / math.cos(a)
        assert c.in_contact
        assert c.penetration_m == pytest.approx(want, abs=1e-12)
        assert c.normal == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)

    def test_above_the_plane_is_no_contact(self) -> None:
        s = flat_patch(8, 8)
        c = surface_contact(s, Locus((0.0, 0.0, 0.01)), FaceShape(Face.FLAT, 0.1, 0.1))
        assert not c.in_contact
        assert c.penetration_m == 0.0

    def test_off_the_surface_is_no_contact(self) -> None:
        s = flat_patch(8, 8)
        c = surface_contact(s, Locus((3.0, 0.0, -0.01)), FaceShape(Face.FLAT, 0.1, 0.1))
        assert not c.in_contact


class TestCurvedFaces:
    def test_sphere_tip_depth_on_plane(self) -> None:
        s = flat_patch(8, 8)
        shape = FaceShape(Face.SPHERE, 0.03, 0.03, 0.03)
        c = surface_contact(s, Locus((0.05, 0.05, -0.007)), shape)
        assert c.penetration_m == pytest.approx(0.007, abs=1e-12)
        assert c.point_m[:2] == pytest.approx((0.05, 0.05), abs=1e-9)

    @pytest.mark.parametrize(
        ("face", "locus"),
        [
            (FaceShape(Face.FLAT, 0.06, 0.04), Locus((0.013, -0.021, 0.03), roll_x(0.15))),
            (FaceShape(Face.SPHERE, 0.05, 0.05, 0.05), Locus((0.04, 0.0, 0.02))),
            (FaceShape(Face.CYLINDER, 0.08, 0.04, 0.04), Locus((-0.03, 0.02, 0.025))),
        ],
        ids=["blade", "sphere", "cylinder"],
    )
    def test_matches_brute_force_on_a_bump(self, face: FaceShape, locus: Locus) -> None:
        s = bump_surface()
        c = surface_contact(s, locus, face)
        want = brute_penetration(s, locus, face)
        assert want > 0
        assert c.in_contact
        # probe grid + parabola refinement against an 801^2 scan
        assert c.penetration_m == pytest.approx(want, rel=2e-3, abs=2e-5)
        assert np.linalg.norm(c.normal) == pytest.approx(1.0, abs=1e-12)
        _, axes = tool_frame(locus)
        assert np.dot(c.normal, axes[2]) > 0  # toward the tool
        # the reported point is on the surface at the reported params
        assert s.evaluate(*c.params) == pytest.approx(np.array(c.point_m), abs=1e-9)

    def test_rational_surface_same_geometry_same_contact(self) -> None:
        s = bump_surface(10)
        weighted = BSplineSurface(
            s.degree, s.knots, s.control_points, weights=np.full(s.shape, 2.5)
        )
        face = FaceShape(Face.SPHERE, 0.05, 0.05, 0.05)
        locus = Locus((0.01, 0.02, 0.03))
        a = surface_contact(s, locus, face)
        b = surface_contact(weighted, locus, face)
        assert b.penetration_m == pytest.approx(a.penetration_m, abs=1e-12)
        assert b.normal == pytest.approx(a.normal, abs=1e-9)


def parabola_curve() -> BSplineCurve:
    """y = 1 - x^2 on x in [-2, 2] as a quadratic Bezier curve, split by knots (2D)."""
    # Bezier control points of y = 1 - x^2 over [-2, 2]: (-2,-3), (0,5), (2,-3)
    c = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[-2.0, -3.0], [0.0, 5.0], [2.0, -3.0]])
    return c.refine([0.25, 0.5, 0.75])


class TestBladeOnCurve:
    def test_horizontal_blade_crosses_parabola(self) -> None:
        curve = parabola_curve()
        # blade at y = 0.5 from x = -1.5 to 1.5: crossings at x = +-sqrt(0.5),
        # deepest point the apex (0, 1), 0.5 above the blade.
        hit = blade_curve_hit(curve, np.array([-1.5, 0.5]), np.array([1.5, 0.5]))
        assert hit is not None
        assert hit.t1 < hit.t2
        assert hit.point1 == pytest.approx([-math.sqrt(0.5), 0.5], abs=1e-9)
        assert hit.point2 == pytest.approx([math.sqrt(0.5), 0.5], abs=1e-9)
        assert hit.depth_m == pytest.approx(0.5, abs=1e-12)
        assert hit.normal == pytest.approx([0.0, 1.0], abs=1e-12)

    def test_contact_info_from_locus(self) -> None:
        curve = parabola_curve()
        c = curve_contact(curve, Locus((0.2, 0.75, 0.0)), 2.0)
        assert c.in_contact
        assert c.penetration_m == pytest.approx(0.25, abs=1e-12)
        assert c.normal == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
        assert c.point_m == pytest.approx((0.0, 1.0, 0.0), abs=1e-9)

    def test_single_crossing_or_none_is_no_contact(self) -> None:
        curve = parabola_curve()
        assert blade_curve_hit(curve, np.array([0.0, 0.5]), np.array([1.5, 0.5])) is None
        assert not curve_contact(curve, Locus((0.0, 1.5, 0.0)), 2.0).in_contact

    def test_rotated_blade(self) -> None:
        curve = parabola_curve()
        a = 0.3  # blade along (cos a, sin a) through (0, 0.5)
        q = (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))
        c = curve_contact(curve, Locus((0.0, 0.5, 0.0), q), 3.0)
        d = np.array([math.cos(a), math.sin(a)])
        n = np.array([-d[1], d[0]])
        # deepest: the point where the tangent is parallel to the blade: y' = -2x = tan a
        x = -math.tan(a) / 2
        want = float((np.array([x, 1 - x * x]) - [0.0, 0.5]) @ n)
        assert c.penetration_m == pytest.approx(want, abs=1e-12)
        assert c.normal[:2] == pytest.approx(n, abs=1e-12)


def test_face_tools_at_random_loci_change_only_their_region() -> None:
    # every surface tool, anywhere over (and beyond the edge of) a bumpy patch,
    # tilted: collide never raises, and a deformation never leaks out of the
    # region it reports
    from visurf.tools._curving import CurvingTool
    from visurf.tools._trowel import TrowelTool
    from visurf.tools._twist import TwistTool

    s = bump_surface(12)
    tools = [
        TrowelTool(0.2, 0.1),
        TrowelTool(0.2, 0.1, confine="strict"),
        CurvingTool(0.05),
        CurvingTool(0.08, face="cylinder"),
        TwistTool(),
    ]
    rng = np.random.default_rng(7)
    g = np.linspace(0.0, 1.0, 41)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    changed = 0
    for _ in range(25):
        q = rng.normal(size=4) * np.array([0.15, 0.15, 1.0, 0.0])
        q[3] = 1.0
        q /= np.linalg.norm(q)
        position = (rng.uniform(-0.55, 0.55), rng.uniform(-0.55, 0.55), rng.uniform(-0.02, 0.06))
        locus = Locus(position, (q[0], q[1], q[2], q[3]))
        for tool in tools:
            tool.collide(s, locus)
            result = tool.deform(s, locus)
            if not result.changed:
                assert result.form is s
                continue
            changed += 1
            (u0, u1), (v0, v1) = result.region
            out = (uu < u0) | (uu > u1) | (vv < v0) | (vv > v1)
            if np.any(out):
                moved = np.abs(
                    result.form.evaluate(uu[out], vv[out]) - s.evaluate(uu[out], vv[out])
                )
                assert moved.max() <= 1e-12
    assert changed > 20
