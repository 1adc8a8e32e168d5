"""Knot insertion and refinement leave the shape unchanged (to 1e-12)."""

from __future__ import annotations

import numpy as np
import pytest
from forms_helpers import random_curve, random_surface
from hypothesis import given, settings
from hypothesis import strategies as st

from visurf.errors import InvalidFormError, ParameterDomainError
from visurf.forms._basis import multiplicity

TOL = 1e-12
EXAMPLES = settings(max_examples=25, deadline=None)
seeds = st.integers(0, 2**31 - 1)


def insertable(knots: np.ndarray, degree: int, value: float) -> int:
    """How many more times ``value`` may be inserted (multiplicity stays <= degree)."""
    return degree - multiplicity(knots, value)


@EXAMPLES
@given(
    seed=seeds,
    degree=st.integers(1, 5),
    extra=st.integers(0, 6),
    clamped=st.booleans(),
    rational=st.booleans(),
    at_knot=st.booleans(),
)
def test_curve_insertion_keeps_shape(
    seed: int, degree: int, extra: int, clamped: bool, rational: bool, at_knot: bool
) -> None:
    curve = random_curve(seed, degree, degree + 1 + extra, 3, clamped, rational)
    rng = np.random.default_rng(seed)
    lo, hi = curve.domain
    inner = curve.knots[(curve.knots > lo) & (curve.knots < hi)]
    value = float(rng.choice(inner)) if at_knot and inner.size else float(rng.uniform(lo, hi))
    times = insertable(curve.knots, degree, value)
    if times < 1:
        return
    times = int(rng.integers(1, times + 1))
    refined = curve.insert_knot(value, times)
    assert refined.n_control == curve.n_control + times
    assert multiplicity(refined.knots, value) == multiplicity(curve.knots, value) + times
    ts = np.concatenate(([lo, hi], rng.uniform(lo, hi, 60)))
    np.testing.assert_allclose(refined.evaluate(ts), curve.evaluate(ts), rtol=0, atol=TOL)
    assert refined.is_rational == rational


@EXAMPLES
@given(
    seed=seeds,
    degree=st.integers(1, 4),
    clamped=st.booleans(),
    rational=st.booleans(),
    count=st.integers(1, 6),
)
def test_curve_refinement_keeps_shape_and_equals_repeated_insertion(
    seed: int, degree: int, clamped: bool, rational: bool, count: int
) -> None:
    curve = random_curve(seed, degree, degree + 4, 2, clamped, rational)
    rng = np.random.default_rng(seed)
    lo, hi = curve.domain
    new = np.clip(np.round(rng.uniform(lo, hi, count), 3), lo, hi)
    # keep only knots whose final multiplicity stays within the degree
    merged = np.sort(np.concatenate((curve.knots, new)))
    new = np.array([k for k in new if multiplicity(merged, float(k)) <= degree])
    refined = curve.refine(new)
    stepwise = curve
    for value in new:
        stepwise = stepwise.insert_knot(float(value))
    np.testing.assert_array_equal(refined.knots, stepwise.knots)
    np.testing.assert_allclose(refined.control_points, stepwise.control_points, atol=TOL)
    if rational:
        assert refined.weights is not None and stepwise.weights is not None
        np.testing.assert_allclose(refined.weights, stepwise.weights, atol=TOL)
    ts = rng.uniform(lo, hi, 60)
    np.testing.assert_allclose(refined.evaluate(ts), curve.evaluate(ts), rtol=0, atol=TOL)


@EXAMPLES
@given(
    seed=seeds,
    p=st.integers(1, 3),
    q=st.integers(1, 3),
    direction=st.sampled_from(["u", "v"]),
    clamped=st.booleans(),
    rational=st.booleans(),
)
def test_surface_insertion_and_refinement_keep_shape(
    seed: int, p: int, q: int, direction: str, clamped: bool, rational: bool
) -> None:
    surface = random_surface(seed, (p, q), (p + 3, q + 2), clamped, rational)
    rng = np.random.default_rng(seed)
    axis = 0 if direction == "u" else 1
    (u0, u1), (v0, v1) = surface.domain
    lo, hi = ((u0, u1), (v0, v1))[axis]
    uv = np.column_stack((rng.uniform(u0, u1, 40), rng.uniform(v0, v1, 40)))
    before = surface.evaluate(uv[:, 0], uv[:, 1])
    value = float(rng.uniform(lo, hi))
    once = surface.insert_knot(value, 1, direction)  # type: ignore[arg-type]
    assert once.shape[axis] == surface.shape[axis] + 1
    assert once.shape[1 - axis] == surface.shape[1 - axis]
    np.testing.assert_allclose(once.evaluate(uv[:, 0], uv[:, 1]), before, rtol=0, atol=TOL)
    new = rng.uniform(lo, hi, 3)
    refined = surface.refine(new, direction)  # type: ignore[arg-type]
    np.testing.assert_allclose(refined.evaluate(uv[:, 0], uv[:, 1]), before, rtol=0, atol=TOL)
    stepwise = surface
    for v in new:
        stepwise = stepwise.insert_knot(float(v), 1, direction)  # type: ignore[arg-type]
    np.testing.assert_allclose(refined.control_points, stepwise.control_points, atol=TOL)


def test_insertion_up_to_degree_makes_the_curve_interpolate_there() -> None:
    # inserting a knot p times puts a control point on the curve (NURBS Book 5.2)
    curve = random_curve(11, 3, 7)
    t = 0.37
    refined = curve.insert_knot(t, 3)
    point = curve.evaluate(t)
    assert np.min(np.linalg.norm(refined.control_points - point, axis=1)) < TOL


def test_insertion_beyond_degree_is_rejected_and_names_the_knot() -> None:
    curve = random_curve(2, 2, 5)
    with pytest.raises(InvalidFormError, match=r"0\.3.*multiplicity"):
        curve.insert_knot(0.3, 3)
    twice = curve.insert_knot(0.3, 2)
    with pytest.raises(InvalidFormError, match=r"0\.3"):
        twice.insert_knot(0.3)


def test_insertion_outside_the_domain_is_rejected() -> None:
    curve = random_curve(2, 2, 5)
    with pytest.raises(ParameterDomainError, match=r"1\.5"):
        curve.insert_knot(1.5)
    surface = random_surface(3, (2, 2), (4, 4))
    with pytest.raises(ParameterDomainError, match=r"-0\.25"):
        surface.insert_knot(-0.25, 1, "v")
    with pytest.raises(InvalidFormError, match="'w'"):
        surface.insert_knot(0.5, 1, "w")  # type: ignore[arg-type]
