"""Push and swell tools: sphere-tip collision (depth, normal) and the regional push."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visurf.forms import flat_patch
from visurf.tools import Locus, PushTool, SwellTool, Tool


@pytest.mark.parametrize(("z", "normal_z"), [(0.03, 1.0), (-0.02, -1.0)])
def test_sphere_tip_contact_on_a_plane(flat_surface, z, normal_z):
    """Closed form: a sphere of radius r at height z over z = 0 penetrates r - |z|."""
    tool = PushTool(size_m=0.1, tip_radius_m=0.05)
    info = tool.collide(flat_surface, Locus((0.1, -0.2, z)))
    assert info.in_contact
    assert math.isclose(info.penetration_m, 0.05 - abs(z), abs_tol=1e-12)
    np.testing.assert_allclose(info.normal, (0.0, 0.0, normal_z), atol=1e-9)
    np.testing.assert_allclose(info.point_m, (0.1, -0.2, 0.0), atol=1e-9)
    np.testing.assert_allclose(info.params, (0.6, 0.3), atol=1e-9)


def test_no_contact_reports_the_nearest_point(flat_surface):
    info = PushTool(tip_radius_m=0.01).collide(flat_surface, Locus((0.0, 0.0, 0.2)))
    assert not info.in_contact and info.penetration_m == 0.0
    result = PushTool(tip_radius_m=0.01).deform(flat_surface, Locus((0.0, 0.0, 0.2)))
    assert not result.changed and result.form is flat_surface


def test_contact_normal_points_toward_the_tool_on_a_curved_surface(wavy_surface):
    tool = PushTool(size_m=0.1, tip_radius_m=0.03)
    p = wavy_surface.evaluate(0.4, 0.6)
    n = wavy_surface.normal(0.4, 0.6)
    info = tool.collide(wavy_surface, Locus(tuple(p + 0.01 * n)))
    np.testing.assert_allclose(info.normal, n, atol=1e-6)
    assert math.isclose(info.penetration_m, 0.02, abs_tol=1e-9)


@pytest.mark.parametrize("cls", [PushTool, SwellTool])
def test_push_moves_the_contact_onto_the_tip_and_stays_in_the_region(cls):
    surf = flat_patch(24, 24)
    tool = cls(size_m=0.1, tip_radius_m=0.05)
    assert isinstance(tool, Tool)
    locus = Locus((0.05, 0.02, 0.03))  # penetrates 0.02
    result = tool.deform(surf, locus)
    assert result.changed
    (u0, u1), (v0, v1) = result.region
    # size_m is metres: this patch is 1 m wide over [0, 1], so +-0.1 in parameter
    assert math.isclose(u1 - u0, 0.2, abs_tol=0.05) and math.isclose(v1 - v0, 0.2, abs_tol=0.05)
    # the pushed point sits on the sphere, pushed away from the tool (down)
    pushed = result.form.evaluate(0.55, 0.52)
    np.testing.assert_allclose(pushed, (0.05, 0.02, -0.02), atol=1e-9)
    us = np.linspace(0, 1, 151)
    uu, vv = np.meshgrid(us, us, indexing="ij")
    out = (uu < u0) | (uu > u1) | (vv < v0) | (vv > v1)
    diff = np.abs(result.form.evaluate_grid(us, us) - surf.evaluate_grid(us, us)).max(axis=2)
    assert diff[out].max() <= 1e-12
    # the penetration is (nearly) resolved: what is left is second order
    left = tool.collide(result.form, locus).penetration_m
    assert left < 0.1 * 0.02


def test_a_stroke_does_not_grow_the_form_without_bound(flat_surface):
    tool = PushTool(size_m=0.1, tip_radius_m=0.05)
    form = flat_surface
    sizes = []
    for k in range(12):
        form = tool.deform(form, Locus((0.002 * k, 0.0, 0.045 - 0.001 * k))).form
        sizes.append(form.shape)
    # nearby pushes snap to existing knots instead of inserting new ones each time
    assert sizes[-1][0] - sizes[0][0] <= 8 and sizes[-1][1] - sizes[0][1] <= 4


def test_push_on_a_plane_curve(plane_curve):
    tool = PushTool(size_m=0.15, tip_radius_m=0.04)
    p = plane_curve.evaluate(0.5)
    tan = plane_curve.tangent(0.5)
    n = np.array([-tan[1], tan[0]])
    locus = Locus((*(p + 0.01 * n), 0.0))
    info = tool.collide(plane_curve, locus)
    assert info.in_contact and math.isclose(info.penetration_m, 0.03, abs_tol=1e-9)
    np.testing.assert_allclose(info.normal[:2], n, atol=1e-6)
    assert info.normal[2] == 0.0
    result = tool.deform(plane_curve, locus)
    np.testing.assert_allclose(result.form.evaluate(0.5), p - 0.03 * n, atol=1e-9)
    ((t0, t1),) = result.region
    ts = np.linspace(0, 1, 1001)
    out = (ts < t0) | (ts > t1)
    assert np.abs(result.form.evaluate(ts[out]) - plane_curve.evaluate(ts[out])).max() <= 1e-12


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"size_m": 0.0}, "size_m"),
        ({"tip_radius_m": float("nan")}, "tip_radius_m"),
        ({"continuity": -1}, "continuity"),
        ({"min_movable": 1.5}, "min_movable"),
    ],
)
def test_bad_parameters_are_named(kwargs, words):
    with pytest.raises(ValueError, match=words):
        PushTool(**kwargs)


@pytest.mark.parametrize("method", ["weighted", "nearest"])
def test_ddm_push_tool_lands_and_reports_the_moved_support(flat_surface, method):
    tool = PushTool(tip_radius_m=0.05, method=method)
    locus = Locus((0.05, 0.02, 0.03))
    result = tool.deform(flat_surface, locus)
    assert result.changed and result.form.shape == flat_surface.shape  # no knots inserted
    np.testing.assert_allclose(result.form.evaluate(0.55, 0.52), (0.05, 0.02, -0.02), atol=1e-9)
    (u0, u1), (v0, v1) = result.region
    us = np.linspace(0, 1, 201)
    uu, vv = np.meshgrid(us, us, indexing="ij")
    out = (uu < u0) | (uu > u1) | (vv < v0) | (vv > v1)
    diff = np.abs(result.form.evaluate_grid(us, us) - flat_surface.evaluate_grid(us, us)).max(
        axis=2
    )
    assert diff[out].max() <= 1e-12 and diff[~out].max() > 0.01
    # knots every 1/9: one cubic basis function spans 4 knot spans; the p + 1
    # functions the weighted push moves span 2p + 1 = 7 in each direction
    spans = 7 if method == "weighted" else 4
    assert (u1 - u0, v1 - v0) == pytest.approx((spans / 9, spans / 9), rel=1e-9)


def test_swell_tool_is_regional_only():
    with pytest.raises(ValueError, match="method"):
        SwellTool(method="nearest")
