"""Fixtures for the deformation tests: curves and surfaces with some shape."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.forms import BSplineCurve, BSplineSurface, curve_through_points, flat_patch


@pytest.fixture
def wavy_surface() -> BSplineSurface:
    """A bicubic 10x12 patch over [-0.5, 0.5]^2 with z = 0.05 sin(3x) cos(2y) at the net."""
    flat = flat_patch(10, 12, (3, 3))
    net = np.array(flat.control_points)
    net[..., 2] = 0.05 * np.sin(3 * net[..., 0]) * np.cos(2 * net[..., 1])
    return flat.with_control_points(net)


@pytest.fixture(scope="module")
def plate() -> BSplineSurface:
    """A flat 1 m bicubic plate in z = 0, parameters (u, v) = (x + 0.5, y + 0.5)."""
    return flat_patch(16, 16)


@pytest.fixture
def flat_surface() -> BSplineSurface:
    """A flat bicubic 12x12 patch, 1 m x 1 m in z = 0 (linear parametrisation)."""
    return flat_patch(12, 12, (3, 3))


@pytest.fixture
def rational_surface(wavy_surface: BSplineSurface) -> BSplineSurface:
    w = 1.0 + 0.3 * np.random.default_rng(3).random(wavy_surface.shape)
    return wavy_surface.with_control_points(wavy_surface.control_points, w)


@pytest.fixture
def plane_curve() -> BSplineCurve:
    """A cubic planar curve through 12 points of y = 0.1 sin(3x), x in [0, 1]."""
    xs = np.linspace(0.0, 1.0, 12)
    return curve_through_points(np.c_[xs, 0.1 * np.sin(3 * xs)], degree=3)


@pytest.fixture
def space_curve() -> BSplineCurve:
    """A cubic helix-like space curve through 10 points."""
    s = np.linspace(0.0, 2.0, 10)
    return curve_through_points(np.c_[np.cos(s), np.sin(s), 0.3 * s], degree=3)


@pytest.fixture
def rational_curve(plane_curve: BSplineCurve) -> BSplineCurve:
    w = 1.0 + 0.5 * np.random.default_rng(7).random(plane_curve.n_control)
    return plane_curve.with_control_points(plane_curve.control_points, w)
