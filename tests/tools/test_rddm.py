"""RDDM regional push: locality, border continuity, exact landing, the fast path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tools_helpers import curve_change_jumps, surface_change_jumps

from visurf.errors import DeformationError
from visurf.forms import (
    BSplineCurve,
    BSplineSurface,
    curve_through_points,
    flat_patch,
    remove_knots,
)
from visurf.tools import CurvingTool, GridTessellator, Locus, PushTool, RegionPush, regional_push
from visurf.tools._region import DEFAULT_KNOT_SNAP

TB, TE = 0.27, 0.61  # not knots of the fixtures
U0, U1, V0, V1 = 0.23, 0.58, 0.31, 0.77


def _outside_curve(ts):
    return (ts < TB) | (ts > TE)


@pytest.mark.parametrize("name", ["plane_curve", "space_curve", "rational_curve"])
@pytest.mark.parametrize("continuity", [None, 0, 1, 2])
def test_curve_locality_and_landing(name, continuity, request):
    curve: BSplineCurve = request.getfixturevalue(name)
    t = 0.44
    target = curve.evaluate(t) + np.r_[0.02, 0.09, -0.03][: curve.dim]
    new = regional_push(curve, (TB, TE), t, target, continuity=continuity)
    np.testing.assert_allclose(new.evaluate(t), target, atol=1e-12)
    ts = np.linspace(0.0, 1.0, 4001)
    out = _outside_curve(ts)
    diff = np.linalg.norm(new.evaluate(ts) - curve.evaluate(ts), axis=1)
    assert diff[out].max() <= 1e-12  # unchanged outside, against the ORIGINAL
    assert diff[~out].max() > 0.05  # and it did deform inside


def _curve_jumps(new: BSplineCurve, old: BSplineCurve, t: float, order: int, side: str):
    """|d^k new - d^k old| at a region bound, from inside the region.

    Outside the region new == old, so this is the jump of the k-th derivative
    across the bound. At the lower bound, evaluation at t takes the span to
    the right (inside); at the upper bound we step 1e-10 inside.
    """
    at = t if side == "lo" else t - 1e-10
    dn, do = new.derivatives(at, order), old.derivatives(t, order)
    return np.linalg.norm(dn - do, axis=1)


@pytest.mark.parametrize(("continuity", "k"), [(None, 2), (0, 0), (1, 1), (2, 2)])
def test_curve_border_continuity(plane_curve, continuity, k):
    """C^k across both bounds: jumps ~0 up to order k, clearly not at k + 1.

    A narrow region, so the least-norm push reaches the movable control
    points next to both bounds.
    """
    lo, hi, t = 0.40, 0.50, 0.45
    target = plane_curve.evaluate(t) + np.array([0.0, 0.1])
    new = regional_push(plane_curve, (lo, hi), t, target, continuity=continuity)
    for bound, side in ((lo, "lo"), (hi, "hi")):
        jumps = _curve_jumps(new, plane_curve, bound, k + 1, side)
        tol = 1e-12 if side == "lo" else 1e-6
        scale = 10.0 ** np.arange(k + 2)  # derivative magnitudes grow with the order
        assert np.all(jumps[: k + 1] <= tol * scale[: k + 1]), (bound, jumps)
        assert jumps[k + 1] > 1e-2, (bound, jumps)


@pytest.mark.parametrize("name", ["wavy_surface", "rational_surface"])
@pytest.mark.parametrize("continuity", [None, 1])
def test_surface_locality_and_landing(name, continuity, request):
    surf: BSplineSurface = request.getfixturevalue(name)
    uv = (0.4, 0.5)
    target = surf.evaluate(*uv) + np.array([0.01, -0.02, 0.12])
    new = regional_push(surf, ((U0, U1), (V0, V1)), uv, target, continuity=continuity, snap=0.0)
    np.testing.assert_allclose(new.evaluate(*uv), target, atol=1e-12)
    us = np.linspace(0, 1, 161)
    diff = np.linalg.norm(new.evaluate_grid(us, us) - surf.evaluate_grid(us, us), axis=2)
    uu, vv = np.meshgrid(us, us, indexing="ij")
    out = (uu < U0) | (uu > U1) | (vv < V0) | (vv > V1)
    assert diff[out].max() <= 1e-12
    assert diff[~out].max() > 0.1


@pytest.mark.parametrize(("continuity", "k"), [(None, 2), (0, 0), (1, 1)])
def test_surface_border_continuity_across_u0_and_v0(wavy_surface, continuity, k):
    u0, v0 = 0.35, 0.45
    uv = (0.4, 0.5)
    target = wavy_surface.evaluate(*uv) + np.array([0.0, 0.0, 0.1])
    new = regional_push(
        wavy_surface, ((u0, 0.45), (v0, 0.55)), uv, target, continuity=continuity, snap=0.0
    )
    order = k + 1
    # across u = U0 (d^j/du^j) at v inside the region, and across v = V0 (d^j/dv^j)
    vs = np.array([0.48, 0.5, 0.52])
    dn = new.derivatives(np.full(3, u0), vs, order)
    do = wavy_surface.derivatives(np.full(3, u0), vs, order)
    ju = np.array([np.abs(dn[:, j, 0] - do[:, j, 0]).max() for j in range(order + 1)])
    us = np.array([0.38, 0.4, 0.42])
    dn = new.derivatives(us, np.full(3, v0), order)
    do = wavy_surface.derivatives(us, np.full(3, v0), order)
    jv = np.array([np.abs(dn[:, 0, j] - do[:, 0, j]).max() for j in range(order + 1)])
    for jumps in (ju, jv):
        assert np.all(jumps[:order] <= 1e-10 * 10.0 ** np.arange(order)), jumps
        assert jumps[order] > 1e-2, jumps


def test_min_movable_inserts_knots_in_a_narrow_region(plane_curve):
    lo, hi = 0.50, 0.52  # inside one knot span of the input
    for need in (1, 3, 5):
        new = regional_push(plane_curve, (lo, hi), 0.51, [0.5, 0.3], min_movable=need)
        plan = RegionPush.prepare(plane_curve, (lo, hi), min_movable=need)
        assert len(plan.movable[0]) >= need
        np.testing.assert_allclose(new.evaluate(0.51), [0.5, 0.3], atol=1e-12)
        ts = np.linspace(0, 1, 2001)
        out = (ts < lo) | (ts > hi)
        assert np.abs(new.evaluate(ts[out]) - plane_curve.evaluate(ts[out])).max() <= 1e-12


def test_region_at_domain_edge_can_push_the_edge(flat_surface):
    target = flat_surface.evaluate(0.0, 0.5) + np.array([0.0, 0.0, 0.1])
    new = regional_push(flat_surface, ((0.0, 0.3), (0.3, 0.7)), (0.0, 0.5), target)
    np.testing.assert_allclose(new.evaluate(0.0, 0.5), target, atol=1e-12)


@pytest.mark.parametrize(
    ("region", "params", "words"),
    [
        ((0.6, 0.3), 0.4, "empty"),
        ((0.2, 1.3), 0.4, "leaves the parameter domain"),
        ((0.2, 0.3), 0.4, "not inside the region"),
        ((0.2, 0.3), 0.2, "not inside the region"),
        (((0.2, 0.3), (0.1, 0.2)), 0.25, "region must be"),
    ],
)
def test_bad_region_is_named(plane_curve, region, params, words):
    with pytest.raises(DeformationError, match=words):
        regional_push(plane_curve, region, params, [0.0, 0.0])


def test_continuity_above_degree_is_rejected(plane_curve):
    with pytest.raises(DeformationError, match="C3 is not possible for degree 3"):
        regional_push(plane_curve, (TB, TE), 0.4, [0.0, 0.0], continuity=3)


def test_region_push_fast_path_matches_and_keeps_knots(wavy_surface):
    region = ((U0, U1), (V0, V1))
    plan = RegionPush.prepare(wavy_surface, region)
    form = plan.form
    rng = np.random.default_rng(1)
    for _ in range(20):
        uv = (rng.uniform(0.3, 0.5), rng.uniform(0.4, 0.7))
        target = form.evaluate(*uv) + rng.normal(0, 0.02, 3)
        fast = plan.push(form, uv, target)
        slow = regional_push(form, region, uv, target)
        np.testing.assert_allclose(fast.control_points, slow.control_points, atol=1e-14)
        np.testing.assert_allclose(fast.evaluate(*uv), target, atol=1e-12)
        assert fast.knots[0] is form.knots[0] and fast.shape == form.shape
        form = fast
    with pytest.raises(DeformationError, match="prepared for"):
        plan.push(wavy_surface, (0.4, 0.5), [0, 0, 0])


def test_grid_tessellator_matches_full_tessellation():
    surf = flat_patch(32, 32)
    plan = RegionPush.prepare(surf, ((0.4, 0.6), (0.35, 0.65)))
    us = np.linspace(0, 1, 64)
    tess = GridTessellator(us, us)
    form = plan.form
    first_pts, first_nrm = tess.tessellate(form)
    keep = first_pts.copy()
    rng = np.random.default_rng(5)
    for _ in range(30):
        uv = (rng.uniform(0.45, 0.55), rng.uniform(0.4, 0.6))
        form = plan.push(form, uv, form.evaluate(*uv) + rng.normal(0, 0.01, 3))
        pts, nrm = tess.tessellate(form)
        ref_pts, ref_nrm = form.tessellate(us, us)
        np.testing.assert_allclose(pts, ref_pts, atol=1e-12)
        np.testing.assert_allclose(nrm, ref_nrm, atol=1e-12)
        assert not pts.flags.writeable
    np.testing.assert_array_equal(first_pts, keep)  # earlier results never change
    assert math.isclose(float(np.linalg.norm(first_nrm[0, 0])), 1.0)


def test_grid_tessellator_full_paths_rational_and_new_knots(rational_surface, wavy_surface):
    us = np.linspace(0, 1, 33)
    tess = GridTessellator(us, us)
    form = regional_push(rational_surface, ((U0, U1), (V0, V1)), (0.4, 0.5), [0.0, 0.0, 0.2])
    for f in (rational_surface, form):
        pts, nrm = tess.tessellate(f)
        ref_pts, ref_nrm = f.tessellate(us, us)
        np.testing.assert_allclose(pts, ref_pts, atol=1e-12)
        np.testing.assert_allclose(nrm, ref_nrm, atol=1e-12)
    # a form with other knots (a new region) is tessellated in full, correctly
    tess = GridTessellator(us, us)
    tess.tessellate(wavy_surface)
    other = regional_push(wavy_surface, ((0.1, 0.3), (0.6, 0.9)), (0.2, 0.7), [0.0, 0.3, 0.1])
    pts, _ = tess.tessellate(other)
    np.testing.assert_allclose(pts, other.tessellate(us, us)[0], atol=1e-12)


def test_grid_tessellator_follows_knot_changes_given_the_region():
    """The form node's path: pushes that insert knots, compaction that removes some."""
    us = np.linspace(0.0, 1.0, 57)
    vs = np.linspace(0.0, 1.0, 43)
    tess = GridTessellator(us, vs)
    form = flat_patch(16, 16)
    tess.tessellate(form)
    rng = np.random.default_rng(9)
    for _ in range(25):
        c = rng.uniform(0.1, 0.9, 2)
        half = rng.uniform(0.03, 0.2, 2)
        region = tuple((max(0.0, c[i] - half[i]), min(1.0, c[i] + half[i])) for i in range(2))
        pushed = regional_push(form, region, tuple(c), form.evaluate(*c) + rng.normal(0, 0.02, 3))
        form = remove_knots(pushed, 1e-9, within=region).form
        pts, nrm = tess.tessellate(form, changed=region)
        ref_pts, ref_nrm = form.tessellate(us, vs)
        np.testing.assert_allclose(pts, ref_pts, atol=1e-12)
        np.testing.assert_allclose(nrm, ref_nrm, atol=1e-12)
    # without the region, other knots take the full path, the same knots the net diff
    other = regional_push(form, ((0.2, 0.4), (0.2, 0.4)), (0.3, 0.3), [0.0, 0.0, 0.3])
    np.testing.assert_allclose(tess.tessellate(other)[0], other.tessellate(us, vs)[0], atol=1e-12)
    moved = other.with_control_points(other.control_points + 0.01)
    np.testing.assert_allclose(tess.tessellate(moved)[0], moved.tessellate(us, vs)[0], atol=1e-12)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    lo=st.floats(0.0, 0.8),
    width=st.floats(0.02, 0.5),
    where=st.floats(0.05, 0.95),
    dx=st.floats(-0.2, 0.2),
    dy=st.floats(-0.2, 0.2),
    continuity=st.sampled_from([None, 0, 1, 2]),
)
def test_curve_push_properties(lo, width, where, dx, dy, continuity):
    """Any region, any push inside it: lands exactly, unchanged outside the snapped region.

    Each bound moves at most DEFAULT_KNOT_SNAP of the knot span it fell in,
    never across the pushed parameter.
    """
    xs = np.linspace(0.0, 1.0, 9)
    curve = curve_through_points(np.c_[xs, 0.2 * np.cos(4 * xs)], degree=3)
    hi = min(1.0, lo + width)
    t = lo + where * (hi - lo)
    target = curve.evaluate(t) + np.array([dx, dy])
    plan = RegionPush.prepare(curve, (lo, hi), continuity=continuity, inside=t)
    new = plan.push(plan.form, t, target)
    np.testing.assert_allclose(new.evaluate(t), target, atol=1e-12)
    assert new == regional_push(curve, (lo, hi), t, target, continuity=continuity)
    ((slo, shi),) = plan.region
    assert slo <= t <= shi
    distinct = np.unique(curve.knots)
    for asked, got in ((lo, slo), (hi, shi)):
        if got != asked:  # snapped onto a knot of the span it fell in
            assert got in distinct
            span = distinct[
                np.searchsorted(distinct, asked) - 1 : np.searchsorted(distinct, asked) + 1
            ]
            assert abs(got - asked) <= DEFAULT_KNOT_SNAP * float(np.ptp(span)) + 1e-15
    lo, hi = slo, shi
    ts = np.linspace(0.0, 1.0, 1201)
    out = (ts < lo) | (ts > hi)
    if np.any(out):
        assert np.abs(new.evaluate(ts[out]) - curve.evaluate(ts[out])).max() <= 1e-12


# --- continuity at a bound that already is a multiple knot (issue 15) ----------------------

#: The issue's reproduction: a cubic with a double knot at 0.5, pushed over (0.5, 0.62).
REPRO_KNOTS = [0, 0, 0, 0, 0.2, 0.5, 0.5, 0.7, 1, 1, 1, 1]


def _repro_curve() -> BSplineCurve:
    return BSplineCurve(3, REPRO_KNOTS, np.c_[np.linspace(0, 1, 8), 0.2 * np.sin(np.arange(8))])


@pytest.mark.parametrize(("continuity", "k"), [(None, 2), (0, 0), (1, 1), (2, 2)])
def test_continuity_holds_at_an_existing_double_knot(continuity, k):
    """Jumps of the change's derivatives (scipy's one-sided limits) vanish up to order k.

    Before the fix the default push was only C1 across the double knot at
    0.5 (its second derivative jumped by 263.6) while C2 at the simple bound.
    """
    c = _repro_curve()
    target = c.evaluate(0.55) + np.array([0, 0.1])
    new = regional_push(c, (0.5, 0.62), 0.55, target, continuity=continuity)
    np.testing.assert_allclose(new.evaluate(0.55), target, atol=1e-12)
    above = []
    for bound in (0.5, 0.62):
        jumps = curve_change_jumps(c, new, bound, k + 1)
        assert np.all(jumps[: k + 1] <= 1e-9), (bound, jumps)
        above.append(jumps[k + 1])
    assert max(above) > 1.0  # and no more than asked: the next order does jump


def _plate_with_double_knots() -> BSplineSurface:
    """A wavy bicubic patch whose u and v knot vectors hold 0.5 twice."""
    ku = kv = np.r_[0, 0, 0, 0, 0.2, 0.35, 0.5, 0.5, 0.65, 0.8, 1, 1, 1, 1]
    n = ku.size - 4
    g = np.linspace(0.0, 1.0, n)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    net = np.stack((uu, vv, 0.05 * np.sin(3 * uu) * np.cos(2 * vv)), axis=-1)
    return BSplineSurface((3, 3), (ku, kv), net)


@pytest.mark.parametrize(("continuity", "k"), [(None, 2), (0, 0), (1, 1), (2, 2)])
def test_surface_continuity_holds_at_existing_double_knots(continuity, k):
    surf = _plate_with_double_knots()
    region = ((0.5, 0.74), (0.5, 0.74))
    uv = (0.6, 0.6)
    target = surf.evaluate(*uv) + np.array([0.0, 0.0, 0.08])
    new = regional_push(surf, region, uv, target, continuity=continuity)
    np.testing.assert_allclose(new.evaluate(*uv), target, atol=1e-12)
    across = np.linspace(0.52, 0.72, 5)
    above = []
    for direction in ("u", "v"):
        for bound in (0.5, 0.74):
            jumps = surface_change_jumps(surf, new, direction, bound, across, k + 1)
            assert np.all(jumps[: k + 1] <= 1e-9), (direction, bound, jumps)
            above.append(jumps[k + 1])
    assert max(above) > 1e-2


def test_push_beside_a_c1_dimple_stays_c2():
    """The issue's tool path: a C1 curving dimple, then a default push whose bound lands on its double knot."""
    plate = flat_patch(16, 16)
    dimpled = CurvingTool(radius_m=0.05, continuity=1).deform(plate, Locus((0.0, 0.0, -0.01)))
    form = dimpled.form
    (_, u1), _ = dimpled.region
    assert np.count_nonzero(form.knots[0] == u1) == 2
    tool = PushTool(size_m=0.04)
    locus = Locus((u1 - 0.5 + 0.043, 0.0, 0.004))  # region lo = u1 + 0.003 snaps to u1
    pushed = tool.deform(form, locus)
    assert pushed.changed
    (p0, p1), (q0, q1) = pushed.region
    assert p0 == u1  # the push's bound snapped onto the dimple's double knot
    across = np.linspace(q0, q1, 7)[1:-1]
    for bound in (p0, p1):
        jumps = surface_change_jumps(form, pushed.form, "u", bound, across, 3)
        assert np.all(jumps[:3] <= 1e-8), (bound, jumps)


def test_a_bound_beside_a_knot_snaps_onto_it_unless_exact():
    c = _repro_curve()  # distinct knots ... 0.2, 0.5, 0.7 ...
    span = 0.7 - 0.5
    lo, hi = 0.5 + 0.05 * span, 0.7 - 0.3 * span  # lo within 10 % of the span, hi not
    snapped = RegionPush.prepare(c, (lo, hi), inside=0.58)
    assert snapped.region == ((0.5, hi),)
    exact = RegionPush.prepare(c, (lo, hi), snap=0.0, inside=0.58)
    assert exact.region == ((lo, hi),)
    assert exact.form.n_control == snapped.form.n_control + 1  # the sliver knot at lo
    # a bound never snaps across the pushed parameter: 0.69 would snap up onto 0.7
    assert RegionPush.prepare(c, (0.69, 0.95), inside=0.8).region == ((0.7, 0.95),)
    assert RegionPush.prepare(c, (0.69, 0.95), inside=0.695).region == ((0.69, 0.95),)
    with pytest.raises(DeformationError, match="snap"):
        RegionPush.prepare(c, (lo, hi), snap=0.5)


def test_a_push_changes_the_form_within_its_reach_only():
    surf = flat_patch(30, 30)
    plan = RegionPush.prepare(surf, ((0.2, 0.8), (0.3, 0.7)))
    uv = (0.47, 0.52)
    (u0, u1), (v0, v1) = plan.reach(uv)
    (r0, r1), (s0, s1) = plan.region
    assert r0 <= u0 < uv[0] < u1 <= r1 and s0 <= v0 < uv[1] < v1 <= s1
    assert (u1 - u0) < 0.5 * (r1 - r0)  # a fine net: far smaller than the region
    new = plan.push(plan.form, uv, plan.form.evaluate(*uv) + np.array([0.0, 0.0, 0.05]))
    g = np.linspace(0.0, 1.0, 301)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    out = (uu < u0) | (uu > u1) | (vv < v0) | (vv > v1)
    moved = np.abs(new.evaluate_grid(g, g) - plan.form.evaluate_grid(g, g)).max(axis=2)
    assert moved[out].max() == 0.0 and moved.max() > 0.01
