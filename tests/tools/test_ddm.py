"""DDM point push (figures 2-a, 2-b): exact landing, which control points move, least norm."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools import nearest_control_point, push_nearest, push_weighted
from visurf.tools._formops import basis_row


def _moved(before: BSplineCurve | BSplineSurface, after: BSplineCurve | BSplineSurface):
    d = (after.control_points - before.control_points).reshape(-1, before.dim)
    return np.flatnonzero(np.any(d != 0.0, axis=1)), d


@pytest.mark.parametrize("name", ["plane_curve", "space_curve", "rational_curve"])
def test_push_nearest_curve_lands_and_moves_one_point(name, request):
    curve = request.getfixturevalue(name)
    t = 0.37
    target = curve.evaluate(t) + np.r_[0.05, -0.08, 0.02][: curve.dim]
    new = push_nearest(curve, t, target)
    np.testing.assert_allclose(new.evaluate(t), target, atol=1e-12)
    idx, _ = _moved(curve, new)
    row = basis_row(curve, (t,))
    assert idx.tolist() == [int(np.argmax(row))]
    assert nearest_control_point(curve, t) == idx[0]
    np.testing.assert_array_equal(new.knots, curve.knots)


@pytest.mark.parametrize("name", ["wavy_surface", "rational_surface"])
def test_push_nearest_surface(name, request):
    surf: BSplineSurface = request.getfixturevalue(name)
    uv = (0.31, 0.62)
    target = surf.evaluate(*uv) + np.array([0.01, 0.02, 0.1])
    new = push_nearest(surf, uv, target)
    np.testing.assert_allclose(new.evaluate(*uv), target, atol=1e-12)
    idx, _ = _moved(surf, new)
    assert idx.size == 1 and idx[0] == nearest_control_point(surf, uv)


@pytest.mark.parametrize(
    "name", ["plane_curve", "rational_curve", "wavy_surface", "rational_surface"]
)
def test_push_weighted_is_least_norm_and_proportional(name, request):
    form = request.getfixturevalue(name)
    params = (0.43,) if isinstance(form, BSplineCurve) else (0.43, 0.58)
    delta = np.r_[0.03, -0.04, 0.07][: form.dim]
    target = (form.evaluate(*params)) + delta
    new = push_weighted(form, params, target)
    np.testing.assert_allclose(new.evaluate(*params), target, atol=1e-12)
    idx, d = _moved(form, new)
    row = basis_row(form, params)
    # Exactly the control points whose basis function is non-zero at the point move...
    assert idx.tolist() == np.flatnonzero(row > 0).tolist()
    if isinstance(form, BSplineCurve):
        assert idx.size == form.degree + 1  # figure 2-b: four points for a cubic
    # ...each by R_k delta / sum R^2 (Bartels-Beatty least norm).
    np.testing.assert_allclose(d[idx], np.outer(row[idx], delta) / np.sum(row**2), atol=1e-14)
    # Least norm: smaller than the one-point push that reaches the same target.
    _, d_one = _moved(form, push_nearest(form, params, target))
    assert np.linalg.norm(d) < np.linalg.norm(d_one)
    # A wider area deforms: far from the point still moves under push_weighted.


def test_push_weighted_deforms_wider_area_than_nearest(plane_curve):
    t = 0.5
    target = plane_curve.evaluate(t) + np.array([0.0, 0.1])
    ts = np.linspace(0, 1, 401)
    one = np.linalg.norm(
        push_nearest(plane_curve, t, target).evaluate(ts) - plane_curve.evaluate(ts), axis=1
    )
    many = np.linalg.norm(
        push_weighted(plane_curve, t, target).evaluate(ts) - plane_curve.evaluate(ts), axis=1
    )
    assert np.count_nonzero(many > 1e-3) > np.count_nonzero(one > 1e-3)


@pytest.mark.parametrize(
    ("params", "target", "words"),
    [
        ((1.5,), (0.0, 0.0), "outside the domain"),
        ((0.2, 0.3), (0.0, 0.0), "1 value"),
        ((0.2,), (0.0, np.nan), "finite"),
        ((0.2,), (0.0, 0.0, 0.0), "2 finite"),
    ],
)
def test_bad_push_input_is_named(plane_curve, params, target, words):
    with pytest.raises(DeformationError, match=words):
        push_weighted(plane_curve, params, target)
