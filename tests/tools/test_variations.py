"""Swell (figure 4-b) and angle (figure 2-c): measured shape, locality, landing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, flat_patch, uniform_clamped_knots
from visurf.tools import make_angle, regional_push, swell

REGION = ((0.2, 0.8), (0.3, 0.7))


def _bump(r):
    return (1 - r * r) ** 3


def test_swell_lands_stays_local_and_swells_along_normals(flat_surface):
    uv, target = (0.5, 0.5), np.array([0.0, 0.0, 0.1])
    new = swell(flat_surface, REGION, uv, target)
    np.testing.assert_allclose(new.evaluate(*uv), target, atol=1e-12)
    us = np.linspace(0, 1, 121)
    old_g, new_g = flat_surface.evaluate_grid(us, us), new.evaluate_grid(us, us)
    uu, vv = np.meshgrid(us, us, indexing="ij")
    out = (uu < 0.2) | (uu > 0.8) | (vv < 0.3) | (vv > 0.7)
    disp = new_g - old_g
    assert np.abs(disp[out]).max() <= 1e-12
    # The flat patch's normal is z: the region swells out along +z, never sinks,
    # and barely slides sideways.
    assert disp[..., 2].min() >= -2e-3
    assert np.abs(disp[..., :2]).max() <= 0.1 * 0.1
    # The profile follows the bump (1 - r^2)^3 across the region (the fit is a
    # least-squares one in a finite spline space: within 0.01 of a 0.1 push).
    for u, v in [(0.35, 0.5), (0.5, 0.4), (0.65, 0.6), (0.3, 0.35)]:
        ru, rv = (u - 0.5) / 0.3, (v - 0.5) / 0.2
        want = 0.1 * _bump(ru) * _bump(rv)
        assert abs(float(new.evaluate(u, v)[2]) - want) < 0.01, (u, v)


def test_swell_is_wider_than_the_plain_push():
    """On a fine net the least-norm push is a narrow dent; the swell fills the region."""
    fine = flat_patch(32, 32)
    uv, target = (0.5, 0.5), np.array([0.0, 0.0, 0.1])
    swollen = swell(fine, REGION, uv, target)
    pushed = regional_push(fine, REGION, uv, target)
    us = np.linspace(0.2, 0.8, 61)
    vs = np.linspace(0.3, 0.7, 41)
    vol_swell = swollen.evaluate_grid(us, vs)[..., 2].mean()
    vol_push = pushed.evaluate_grid(us, vs)[..., 2].mean()
    assert vol_swell > 1.5 * vol_push


def test_swell_on_wavy_surface_follows_its_normals(wavy_surface):
    uv = (0.5, 0.5)
    n0 = wavy_surface.normal(*uv)
    target = wavy_surface.evaluate(*uv) + 0.05 * n0
    new = swell(wavy_surface, REGION, uv, target)
    np.testing.assert_allclose(new.evaluate(*uv), target, atol=1e-12)
    # near the pushed point, points move (mostly) along their own normal, outward
    for u, v in [(0.45, 0.5), (0.55, 0.45)]:
        d = new.evaluate(u, v) - wavy_surface.evaluate(u, v)
        n = wavy_surface.normal(u, v)
        assert float(d @ n) > 0.8 * np.linalg.norm(d)


def test_swell_on_a_plane_curve(plane_curve):
    t = 0.45
    n = plane_curve.tangent(t) @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # (-ty, tx)
    target = plane_curve.evaluate(t) + 0.08 * n
    new = swell(plane_curve, (0.25, 0.65), t, target)
    np.testing.assert_allclose(new.evaluate(t), target, atol=1e-12)
    ts = np.linspace(0, 1, 1001)
    out = (ts < 0.25) | (ts > 0.65)
    assert np.abs(new.evaluate(ts[out]) - plane_curve.evaluate(ts[out])).max() <= 1e-12
    mid = 0.35  # halfway to the border: bump(0.5) = 0.42 of the push
    d = np.linalg.norm(new.evaluate(mid) - plane_curve.evaluate(mid))
    assert abs(d - 0.08 * _bump(0.5)) < 0.015


def _angle(a, b):
    return math.acos(float(a @ b) / float(np.linalg.norm(a) * np.linalg.norm(b)))


def _dist_to_line(pts, a, b):
    d = (b - a) / np.linalg.norm(b - a)
    r = pts - a
    return np.linalg.norm(r - np.outer(r @ d, d), axis=1)


@pytest.mark.parametrize("degrees", [30.0, 60.0, 90.0, 135.0, 170.0])
@pytest.mark.parametrize("lengths", [(0.3, 0.4), (0.15, 0.5)])
def test_angle_legs_are_straight_with_requested_angle_and_lengths(plane_curve, degrees, lengths):
    ts, tc, te = 0.2, 0.5, 0.8
    new = make_angle(plane_curve, ts, tc, te, angle_rad=math.radians(degrees), lengths_m=lengths)
    ps, pc, pe = new.evaluate(ts), new.evaluate(tc), new.evaluate(te)
    np.testing.assert_allclose(pc, plane_curve.evaluate(tc), atol=1e-12)  # corner stays
    assert math.isclose(np.linalg.norm(ps - pc), lengths[0], abs_tol=1e-12)
    assert math.isclose(np.linalg.norm(pe - pc), lengths[1], abs_tol=1e-12)
    assert math.isclose(math.degrees(_angle(ps - pc, pe - pc)), degrees, abs_tol=1e-9)
    leg1, leg2 = new.evaluate(np.linspace(ts, tc, 101)), new.evaluate(np.linspace(tc, te, 101))
    assert _dist_to_line(leg1, pc, ps).max() <= 1e-12
    assert _dist_to_line(leg2, pc, pe).max() <= 1e-12
    # A real corner: the one-sided tangents at t_corner make the angle.
    left = new.derivatives(tc - 1e-9, 1)[1]
    right = new.derivatives(tc, 1)[1]
    assert math.isclose(math.degrees(_angle(-left, right)), degrees, abs_tol=1e-5)


def test_angle_changes_reach_one_span_beyond_the_ends(plane_curve):
    ts, tc, te = 0.3, 0.5, 0.7
    new = make_angle(plane_curve, ts, tc, te, angle_rad=math.radians(100), lengths_m=(0.2, 0.3))
    knots = np.unique(new.knots)
    before = knots[knots < ts].max()
    after = knots[knots > te].min()
    grid = np.linspace(0, 1, 2001)
    far = (grid <= before) | (grid >= after)
    assert np.abs(new.evaluate(grid[far]) - plane_curve.evaluate(grid[far])).max() <= 1e-12
    near = (grid > before) & (grid < ts)
    assert np.abs(new.evaluate(grid[near]) - plane_curve.evaluate(grid[near])).max() > 1e-4


def test_angle_defaults_straighten_chords(plane_curve):
    ts, tc, te = 0.2, 0.5, 0.8
    new = make_angle(plane_curve, ts, tc, te)
    for t in (ts, tc, te):
        np.testing.assert_allclose(new.evaluate(t), plane_curve.evaluate(t), atol=1e-12)


def test_angle_from_a_straight_line_in_space_needs_a_plane():
    pts = np.c_[np.linspace(0, 1, 8), np.zeros(8), np.zeros(8)]
    straight = BSplineCurve(3, uniform_clamped_knots(8, 3), pts)
    with pytest.raises(DeformationError, match="plane_normal"):
        make_angle(straight, 0.2, 0.5, 0.8, angle_rad=math.radians(90))
    new = make_angle(straight, 0.2, 0.5, 0.8, angle_rad=math.radians(90), plane_normal=(0, 0, 1))
    ps, pc, pe = new.evaluate(0.2), new.evaluate(0.5), new.evaluate(0.8)
    assert math.isclose(math.degrees(_angle(ps - pc, pe - pc)), 90.0, abs_tol=1e-9)
    assert abs(pe[2]) <= 1e-12  # turned within the plane z = 0


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"angle_rad": 0.0}, "angle_rad"),
        ({"angle_rad": 4.0}, "angle_rad"),
        ({"lengths_m": (-1.0, None)}, "lengths_m"),
    ],
)
def test_angle_bad_values_are_named(plane_curve, kwargs, words):
    with pytest.raises(DeformationError, match=words):
        make_angle(plane_curve, 0.2, 0.5, 0.8, **kwargs)


def test_angle_parameters_out_of_order(plane_curve):
    with pytest.raises(DeformationError, match="t_start < t_corner < t_end"):
        make_angle(plane_curve, 0.5, 0.2, 0.8)


def test_swell_at_an_open_edge(flat_surface):
    """A region on the domain edge, pushed at the edge: the edge row swells too."""
    new = swell(flat_surface, ((0.0, 0.3), (0.3, 0.7)), (0.0, 0.5), (-0.5, 0.0, 0.1))
    np.testing.assert_allclose(new.evaluate(0.0, 0.5), (-0.5, 0.0, 0.1), atol=1e-12)
    # halfway into the region: bump(0.5) = 0.42 of the push
    assert abs(float(new.evaluate(0.15, 0.5)[2]) - 0.1 * _bump(0.5)) < 0.01
    assert np.abs(new.evaluate(0.4, 0.5) - flat_surface.evaluate(0.4, 0.5)).max() <= 1e-12


def test_angle_on_a_space_curve(space_curve):
    ts, tc, te = 0.15, 0.5, 0.85
    new = make_angle(space_curve, ts, tc, te, angle_rad=math.radians(75), lengths_m=(0.5, 0.7))
    ps, pc, pe = new.evaluate(ts), new.evaluate(tc), new.evaluate(te)
    assert math.isclose(np.linalg.norm(ps - pc), 0.5, abs_tol=1e-12)
    assert math.isclose(np.linalg.norm(pe - pc), 0.7, abs_tol=1e-12)
    assert math.isclose(math.degrees(_angle(ps - pc, pe - pc)), 75.0, abs_tol=1e-9)
    assert _dist_to_line(new.evaluate(np.linspace(ts, tc, 51)), pc, ps).max() <= 1e-12
    assert _dist_to_line(new.evaluate(np.linspace(tc, te, 51)), pc, pe).max() <= 1e-12
    # the legs stay in the plane of the original chords
    k = np.cross(space_curve.evaluate(ts) - pc, space_curve.evaluate(te) - pc)
    assert abs(float((pe - pc) @ k)) <= 1e-12 * np.linalg.norm(k)
