"""Knot removal (A5.8) against independent knot insertion (scipy/FITPACK) and dense sampling."""

from __future__ import annotations

import numpy as np
import pytest
from forms_helpers import random_curve, random_surface
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline, insert

from visurf.errors import InvalidFormError
from visurf.forms import BSplineCurve, BSplineSurface, remove_knot, remove_knots


def scipy_insert_curve(curve: BSplineCurve, t: float, times: int) -> BSplineCurve:
    """Insert ``t`` with FITPACK (scipy.interpolate.insert), coordinate by coordinate.

    A rational curve is inserted in homogeneous coordinates (w P, w).
    """
    hom = curve.homogeneous
    cols = []
    knots = None
    for d in range(hom.shape[1]):
        spl = insert(t, BSpline(curve.knots, hom[:, d], curve.degree), m=times)
        knots = spl.t
        cols.append(spl.c[: spl.t.size - curve.degree - 1])
    out = np.array(cols).T
    w = out[:, -1]
    ctrl = out[:, :-1] / w[:, None]
    return BSplineCurve(curve.degree, knots, ctrl, w if curve.is_rational else None)


def scipy_insert_surface_u(surface: BSplineSurface, t: float, times: int) -> BSplineSurface:
    """Insert ``t`` in u with FITPACK, column by column of the net (polynomial surfaces)."""
    p = surface.degree[0]
    net = surface.control_points
    cols = np.empty((net.shape[0] + times, net.shape[1], 3))
    knots = surface.knots[0]
    for j in range(net.shape[1]):
        for d in range(3):
            spl = insert(t, BSpline(surface.knots[0], net[:, j, d], p), m=times)
            knots = spl.t
            cols[:, j, d] = spl.c[: spl.t.size - p - 1]
    return BSplineSurface(surface.degree, (knots, surface.knots[1]), cols)


def scipy_points(curve: BSplineCurve, ts: np.ndarray) -> np.ndarray:
    """Points of a (rational) curve evaluated by scipy, independent of ViSurf."""
    hom = BSpline(curve.knots, curve.homogeneous, curve.degree)(ts)
    return hom[:, :-1] / hom[:, -1:]


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    degree=st.integers(1, 5),
    extra=st.integers(0, 6),
    where=st.floats(0.05, 0.95),
    times=st.integers(1, 5),
    rational=st.booleans(),
)
def test_insert_then_remove_gives_the_curve_back(seed, degree, extra, where, times, rational):
    curve = random_curve(seed, degree, degree + 1 + extra, dim=3, rational=rational)
    lo, hi = curve.domain
    t = lo + where * (hi - lo)
    have = int(np.count_nonzero(curve.knots == t))
    times = min(times, degree - have)
    if times < 1:
        return
    inserted = scipy_insert_curve(curve, t, times)
    back, removed = remove_knot(inserted, t, times=times, tol_m=1e-9)
    assert removed == times
    np.testing.assert_array_equal(back.knots, curve.knots)
    np.testing.assert_allclose(back.control_points, curve.control_points, atol=1e-9)
    if rational:
        np.testing.assert_allclose(back.weights, curve.weights, rtol=1e-9)
    # and a knot the curve needs stays: a random curve needs its own knots
    interior = np.unique(curve.knots[degree + 1 : curve.n_control])
    for k in interior:
        same, none = remove_knot(curve, float(k), tol_m=1e-9)
        assert none == 0 and same is curve


def _transposed(surface: BSplineSurface) -> BSplineSurface:
    return BSplineSurface(
        surface.degree[::-1], surface.knots[::-1], surface.control_points.transpose(1, 0, 2)
    )


@pytest.mark.parametrize("times", [1, 2, 3])
def test_insert_then_remove_gives_the_surface_back(times):
    surface = random_surface(5, (3, 3), (7, 6))
    t = 0.4321
    for direction in ("u", "v"):
        if direction == "u":
            inserted = scipy_insert_surface_u(surface, t, times)
        else:  # insert along v as along u of the transposed surface
            inserted = _transposed(scipy_insert_surface_u(_transposed(surface), t, times))
        back, removed = remove_knot(inserted, t, direction, times=times, tol_m=1e-9)
        assert removed == times and back.shape == surface.shape
        np.testing.assert_array_equal(back.knots[0], surface.knots[0])
        np.testing.assert_array_equal(back.knots[1], surface.knots[1])
        np.testing.assert_allclose(back.control_points, surface.control_points, atol=1e-9)


@pytest.mark.parametrize("rational", [False, True])
def test_approximate_removal_stays_within_its_bound_and_the_tolerance(rational):
    """Nudge the net so the inserted knots are not exactly removable; sample the move densely."""
    curve = random_curve(11, 3, 9, dim=3, rational=rational)
    inserted = scipy_insert_curve(curve, 0.37, 1)
    inserted = scipy_insert_curve(inserted, 0.61, 2)
    ctrl = np.array(inserted.control_points)
    ctrl[5] += 2e-6  # next to 0.37 and 0.61
    nudged = inserted.with_control_points(ctrl)
    ts = np.linspace(*curve.domain, 20_001)
    for tol in (1e-8, 1e-6, 1e-4, 1e-2):
        out = remove_knots(nudged, tol)
        moved = float(
            np.linalg.norm(scipy_points(out.form, ts) - scipy_points(nudged, ts), axis=1).max()
        )
        assert moved <= out.deviation_m * (1 + 1e-9) + 1e-15
        assert out.deviation_m <= tol
        if out.removed == (0,):
            assert out.form is nudged and out.box == ()
    # a tolerance above the nudge takes the three inserted copies out (the curve's
    # own knots need far more), one below it keeps some of them
    loose = remove_knots(nudged, 1e-4)
    np.testing.assert_array_equal(loose.form.knots, curve.knots)
    assert remove_knots(nudged, 1e-9).removed[0] < 3


def test_surface_compaction_within_a_region_leaves_the_rest_exactly():
    surface = random_surface(8, (3, 3), (12, 12))
    grown = surface.refine([0.43, 0.45, 0.47], "u").refine([0.5, 0.52], "v")
    net = np.array(grown.control_points)
    net[5:8, 6:8, 2] += 1e-7  # moves the part above (0.43..0.47) x (0.5..0.52) a little
    nudged = grown.with_control_points(net)
    region = ((0.4, 0.5), (0.45, 0.58))
    out = remove_knots(nudged, 1e-5, within=region)
    assert sum(out.removed) >= 1 and out.deviation_m <= 1e-5
    (su0, su1), (sv0, sv1) = out.box
    assert su0 <= 0.4 and su1 >= 0.5 and sv0 <= 0.45 and sv1 >= 0.58
    g = np.linspace(0.0, 1.0, 241)
    diff = np.linalg.norm(out.form.evaluate_grid(g, g) - nudged.evaluate_grid(g, g), axis=2)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    outside = (uu < su0) | (uu > su1) | (vv < sv0) | (vv > sv1)
    assert diff[outside].max() <= 1e-12
    assert diff.max() <= out.deviation_m + 1e-15


def test_compaction_of_the_whole_form_removes_what_insertion_added():
    surface = random_surface(3, (3, 3), (8, 9))
    grown = surface.refine([0.2, 0.35, 0.35, 0.8], "u").refine([0.1, 0.6], "v")
    out = remove_knots(grown, 1e-10)
    assert out.removed == (4, 2) and out.form.shape == surface.shape
    np.testing.assert_allclose(out.form.control_points, surface.control_points, atol=1e-10)


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda c: remove_knot(c, 0.123456), "not a knot"),
        (lambda c: remove_knot(c, 0.0), "not a knot"),
        (lambda c: remove_knot(c, float(c.knots[4]), direction="v"), "one direction"),
        (lambda c: remove_knot(c, float(c.knots[4]), times=0), "times"),
        (lambda c: remove_knots(c, -1.0), "tolerance"),
        (lambda c: remove_knots(c, float("nan")), "tolerance"),
        (lambda c: remove_knots(c, 1e-9, within=((0.5, 0.2),)), "within"),
    ],
)
def test_bad_requests_are_named(call, words):
    curve = random_curve(2, 3, 8)
    with pytest.raises(InvalidFormError, match=words):
        call(curve)
