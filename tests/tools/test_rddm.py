"""RDDM regional push: locality, border continuity, exact landing, the fast path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface, curve_through_points, flat_patch
from visurf.tools import GridTessellator, RegionPush, regional_push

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
    new = regional_push(surf, ((U0, U1), (V0, V1)), uv, target, continuity=continuity)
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
    new = regional_push(wavy_surface, ((u0, 0.45), (v0, 0.55)), uv, target, continuity=continuity)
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
    """Any region, any push inside it: lands exactly, unchanged outside."""
    xs = np.linspace(0.0, 1.0, 9)
    curve = curve_through_points(np.c_[xs, 0.2 * np.cos(4 * xs)], degree=3)
    hi = min(1.0, lo + width)
    t = lo + where * (hi - lo)
    target = curve.evaluate(t) + np.array([dx, dy])
    new = regional_push(curve, (lo, hi), t, target, continuity=continuity)
    np.testing.assert_allclose(new.evaluate(t), target, atol=1e-12)
    ts = np.linspace(0.0, 1.0, 1201)
    out = (ts < lo) | (ts > hi)
    if np.any(out):
        assert np.abs(new.evaluate(ts[out]) - curve.evaluate(ts[out])).max() <= 1e-12
