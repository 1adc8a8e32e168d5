"""Every bad input gets a ValueError subclass whose message names the value and the rule."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.errors import GeometryError, InvalidFormError, ParameterDomainError
from visurf.forms import BSplineCurve, BSplineSurface, flat_patch

CTRL = [[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]]


@pytest.mark.parametrize(
    ("knots", "pattern"),
    [
        ([0, 0, 0, 0.6, 0.4, 1, 1], r"non-decreasing \(knots\[3\]=0\.6 > knots\[4\]=0\.4\)"),
        ([0, 0, 0, 0.5, 1, 1, 1, 1], r"has 8 knots.*needs n \+ p \+ 1 = 7"),
        ([0, 0, 0, 1, 1, 1], r"has 6 knots.*= 7"),
        ([0, 0, 0, 0, 1, 1, 1], r"value 0\.0 has multiplicity 4, above degree \+ 1 = 3"),
        ([0, 0, 0, float("nan"), 1, 1, 1], r"knots\[3\]=nan is not finite"),
        ([0, 0.5, 0.7, 0.7, 0.7, 1, 1], r"empty parameter domain \[0\.7, 0\.7\]"),
    ],
)
def test_bad_knot_vectors(knots: list[float], pattern: str) -> None:
    with pytest.raises(InvalidFormError, match=pattern) as info:
        BSplineCurve(2, knots, CTRL)
    assert isinstance(info.value, ValueError) and isinstance(info.value, GeometryError)


def test_bad_surface_knots_name_the_direction() -> None:
    net = np.zeros((4, 3, 3))
    with pytest.raises(InvalidFormError, match=r"knots_v has 4 knots"):
        BSplineSurface((2, 1), ([0, 0, 0, 0.5, 1, 1, 1], [0, 0, 1, 1]), net)
    with pytest.raises(InvalidFormError, match=r"knots_u must be non-decreasing"):
        BSplineSurface((2, 1), ([0, 0, 0, 0.7, 0.5, 1, 1], [0, 0, 0.5, 1, 1]), net)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_control_points(bad: float) -> None:
    ctrl = np.array(CTRL)
    ctrl[2, 1] = bad
    with pytest.raises(InvalidFormError, match=rf"control_points\[2, 1\]={bad}"):
        BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], ctrl)
    net = np.zeros((3, 3, 3))
    net[1, 2, 0] = bad
    with pytest.raises(InvalidFormError, match=rf"\[1, 2, 0\]={bad}"):
        BSplineSurface((1, 1), ([0, 0, 0.5, 1, 1], [0, 0, 0.5, 1, 1]), net)


@pytest.mark.parametrize("bad", [0.0, -1.5, float("nan")])
def test_non_positive_weights(bad: float) -> None:
    weights = [1.0, bad, 1.0, 1.0]
    with pytest.raises(InvalidFormError, match=rf"weights\[1\]={bad} must be a positive"):
        BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], CTRL, weights)
    patch = flat_patch(3, 3, (1, 1))
    w = np.ones((3, 3))
    w[2, 0] = bad
    with pytest.raises(InvalidFormError, match=rf"weights\[2, 0\]={bad}"):
        patch.with_control_points(patch.control_points, w)


def test_weights_and_points_of_the_wrong_shape() -> None:
    with pytest.raises(InvalidFormError, match=r"weights must have shape \(4,\).*\(3,\)"):
        BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], CTRL, [1, 1, 1])
    with pytest.raises(InvalidFormError, match=r"at least 3 control points, got 2"):
        BSplineCurve(2, [0, 0, 0, 1, 1, 1], CTRL[:2])
    with pytest.raises(TypeError, match="degree must be an int"):
        BSplineCurve(2.0, [0, 0, 0, 0.5, 1, 1, 1], CTRL)  # type: ignore[arg-type]
    with pytest.raises(InvalidFormError, match="degree must be >= 1, got 0"):
        BSplineCurve(0, [0, 0, 1, 1], CTRL[:2])


def test_parameters_outside_the_domain() -> None:
    curve = BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], CTRL)
    with pytest.raises(
        ParameterDomainError, match=r"t\[1\]=1\.25 is outside the parameter domain \[0\.0, 1\.0\]"
    ):
        curve.evaluate([0.5, 1.25])
    with pytest.raises(ParameterDomainError, match=r"-0\.5"):
        curve.derivatives(-0.5)
    with pytest.raises(ParameterDomainError, match="nan"):
        curve.evaluate(float("nan"))
    patch = flat_patch(4, 4)
    with pytest.raises(ParameterDomainError, match=r"v\[0\]=2\.0"):
        patch.evaluate(0.5, 2.0)
    with pytest.raises(ParameterDomainError, match=r"u=-1\.0"):
        patch.point_derivatives(-1.0, 0.5)
    # round-off just outside the domain is clamped, not rejected
    np.testing.assert_allclose(curve.evaluate(1.0 + 1e-15), curve.evaluate(1.0))
