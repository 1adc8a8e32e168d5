"""Closest-point projection finds the global minimum and flags the domain boundary."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.errors import InvalidQueryError
from visurf.forms import (
    BSplineCurve,
    BSplineSurface,
    Projection,
    curve_through_points,
    flat_patch,
    project_curve,
    project_surface,
    surface_from_grid,
)

# how much closer than the returned foot point a dense sample may be (round-off)
SLACK = 1e-10


def wavy_surface() -> BSplineSurface:
    """z = 0.25 sin(3 pi x) sin(3 pi y) over the unit square: many hills and pits."""
    x, y = np.meshgrid(np.linspace(0, 1, 19), np.linspace(0, 1, 19), indexing="ij")
    grid = np.stack((x, y, 0.25 * np.sin(3 * np.pi * x) * np.sin(3 * np.pi * y)), axis=-1)
    return surface_from_grid(grid, (3, 3))


def hairpin_curve() -> BSplineCurve:
    """A curve that runs right, turns, and comes back 0.02 above itself."""
    xs = np.linspace(0.0, 1.0, 12)
    out = np.column_stack((xs, 0.01 * np.sin(7 * xs)))
    back = np.column_stack((xs[::-1], 0.02 + 0.01 * np.sin(7 * xs[::-1])))
    turn = np.array([[1.03, 0.01]])
    return curve_through_points(np.vstack((out, turn, back)), 3)


def dense_surface_distances(surface: BSplineSurface, queries: np.ndarray) -> np.ndarray:
    (u0, u1), (v0, v1) = surface.domain
    grid = surface.evaluate_grid(np.linspace(u0, u1, 301), np.linspace(v0, v1, 301))
    flat = grid.reshape(-1, 3)
    return np.array([np.linalg.norm(flat - q, axis=1).min() for q in queries])


def test_wavy_surface_projection_is_globally_optimal() -> None:
    surface = wavy_surface()
    rng = np.random.default_rng(7)
    queries = np.column_stack(
        (rng.uniform(-0.2, 1.2, 150), rng.uniform(-0.2, 1.2, 150), rng.uniform(-0.4, 0.4, 150))
    )
    proj = surface.closest_point(queries)
    dense = dense_surface_distances(surface, queries)
    assert np.all(proj.distances <= dense + SLACK)
    # the foot point is the surface at the returned parameters, at the returned distance
    np.testing.assert_allclose(
        surface.evaluate(proj.params[:, 0], proj.params[:, 1]), proj.points, atol=1e-12
    )
    np.testing.assert_allclose(
        np.linalg.norm(queries - proj.points, axis=1), proj.distances, atol=1e-12
    )


def test_interior_foot_points_are_orthogonal_and_boundary_ones_are_flagged() -> None:
    surface = wavy_surface()
    rng = np.random.default_rng(3)
    queries = np.column_stack(
        (rng.uniform(-0.3, 1.3, 80), rng.uniform(-0.3, 1.3, 80), rng.uniform(-0.3, 0.3, 80))
    )
    proj = surface.closest_point(queries)
    (u0, u1), (v0, v1) = surface.domain
    uv = proj.params
    on_edge = (uv[:, 0] <= u0) | (uv[:, 0] >= u1) | (uv[:, 1] <= v0) | (uv[:, 1] >= v1)
    np.testing.assert_array_equal(proj.on_boundary, on_edge)
    assert proj.on_boundary.any() and not proj.on_boundary.all()
    inner = ~proj.on_boundary
    ders = surface.derivatives(uv[inner, 0], uv[inner, 1], 1)
    r = queries[inner] - proj.points[inner]
    for k, ell in ((1, 0), (0, 1)):
        tangent = ders[:, k, ell]
        cos = np.einsum("nd,nd->n", r, tangent) / (
            np.linalg.norm(tangent, axis=1) * np.maximum(np.linalg.norm(r, axis=1), 1e-300)
        )
        assert np.all(np.abs(cos[np.linalg.norm(r, axis=1) > 1e-9]) < 1e-8)


def test_queries_off_the_patch_land_on_its_edge() -> None:
    patch = flat_patch(6, 5, (3, 2), size_m=(2.0, 1.0))  # x in [-1, 1], y in [-0.5, 0.5]
    proj = patch.closest_point(np.array([3.0, 0.1, 0.4]))
    assert proj.on_boundary is True
    np.testing.assert_allclose(proj.params, [1.0, 0.6], atol=1e-12)
    np.testing.assert_allclose(proj.points, [1.0, 0.1, 0.0], atol=1e-12)
    assert proj.distances == pytest.approx(np.hypot(2.0, 0.4), abs=1e-12)
    corner = patch.closest_point([-5.0, -5.0, 1.0])
    assert corner.on_boundary is True
    np.testing.assert_allclose(corner.params, [0.0, 0.0], atol=0)
    above = patch.closest_point([0.2, -0.1, 0.3])
    assert above.on_boundary is False
    assert above.distances == pytest.approx(0.3, abs=1e-12)


def test_hairpin_curve_picks_the_right_branch() -> None:
    curve = hairpin_curve()
    lo, hi = curve.domain
    dense = curve.evaluate(np.linspace(lo, hi, 20001))
    rng = np.random.default_rng(5)
    queries = np.column_stack((rng.uniform(-0.1, 1.1, 300), rng.uniform(-0.02, 0.04, 300)))
    proj = curve.closest_point(queries)
    best = np.array([np.linalg.norm(dense - q, axis=1).min() for q in queries])
    assert np.all(proj.distances <= best + SLACK)
    np.testing.assert_allclose(curve.evaluate(proj.params[:, 0]), proj.points, atol=1e-12)


def test_curve_ends_are_flagged() -> None:
    curve = BSplineCurve(2, [0, 0, 0, 0.5, 1, 1, 1], [[0, 0], [1, 1], [2, 0], [3, 1]])
    beyond = project_curve(curve, [-1.0, -1.0])
    assert beyond.on_boundary is True and beyond.params.tolist() == [0.0]
    assert beyond.distances == pytest.approx(np.sqrt(2.0), abs=1e-12)
    end = project_curve(curve, [5.0, 1.5])
    assert end.on_boundary is True and end.params.tolist() == [1.0]
    mid = project_curve(curve, [1.5, 2.0])
    assert mid.on_boundary is False


def test_rational_circle_projection_is_exact() -> None:
    # full NURBS circle (9 control points); the closest point of q is q / |q|
    w = np.sqrt(0.5)
    ctrl = [[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]]
    circle = BSplineCurve(
        2,
        [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1],
        ctrl,
        [1, w, 1, w, 1, w, 1, w, 1],
    )
    rng = np.random.default_rng(1)
    angles = rng.uniform(0, 2 * np.pi, 50)
    radii = rng.uniform(0.2, 3.0, 50)
    queries = np.column_stack((radii * np.cos(angles), radii * np.sin(angles)))
    proj = circle.closest_point(queries)
    np.testing.assert_allclose(proj.distances, np.abs(radii - 1.0), atol=1e-12)
    np.testing.assert_allclose(
        proj.points, queries / np.linalg.norm(queries, axis=1)[:, None], atol=1e-12
    )


def test_rational_surface_projection_matches_dense_sampling() -> None:
    surface = wavy_surface()
    rng = np.random.default_rng(9)
    weighted = surface.with_control_points(
        surface.control_points, rng.uniform(0.5, 2.0, surface.shape)
    )
    queries = rng.uniform(-0.2, 1.2, (60, 3)) * [1, 1, 0.5]
    proj = weighted.closest_point(queries)
    assert np.all(proj.distances <= dense_surface_distances(weighted, queries) + SLACK)


def test_result_shapes_for_one_and_many_queries() -> None:
    surface = flat_patch(4, 4)
    one = project_surface(surface, [0.1, 0.2, 0.3])
    assert isinstance(one, Projection)
    assert one.params.shape == (2,) and one.points.shape == (3,)
    assert isinstance(one.distances, float) and isinstance(one.on_boundary, bool)
    many = project_surface(surface, np.zeros((5, 3)))
    assert many.params.shape == (5, 2) and many.points.shape == (5, 3)
    assert many.distances.shape == (5,) and many.on_boundary.dtype == np.bool_  # type: ignore[union-attr]
    curve = BSplineCurve(1, [0, 0, 1, 1], [[0, 0, 0], [1, 0, 0]])
    c_one = curve.closest_point([0.5, 1.0, 0.0])
    assert c_one.params.shape == (1,) and c_one.distances == pytest.approx(1.0)
    c_many = curve.closest_point(np.ones((4, 3)))
    assert c_many.params.shape == (4, 1)
    with pytest.raises(AttributeError):
        one.distances = 0.0  # type: ignore[misc]


def test_bad_queries_are_rejected_with_the_value() -> None:
    surface = flat_patch(4, 4)
    with pytest.raises(InvalidQueryError, match=r"\(3,\) or \(N, 3\).*\(2,\)"):
        surface.closest_point([0.0, 1.0])
    with pytest.raises(InvalidQueryError, match="nan"):
        surface.closest_point([0.0, float("nan"), 1.0])
    with pytest.raises(InvalidQueryError, match="inf"):
        surface.closest_point(np.full((20, 3), np.inf))
    curve = BSplineCurve(1, [0, 0, 1, 1], [[0, 0], [1, 0]])
    with pytest.raises(InvalidQueryError, match=r"\(2,\) or \(N, 2\)"):
        curve.closest_point(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError):  # still a ValueError for generic callers
        curve.closest_point([1.0])


def test_unclamped_surface_projection_matches_dense_sampling() -> None:
    from forms_helpers import random_surface

    surface = random_surface(21, (3, 2), (7, 6), clamped=False)
    rng = np.random.default_rng(21)
    queries = rng.uniform(-1.2, 1.2, (60, 3))
    proj = surface.closest_point(queries)
    assert np.all(proj.distances <= dense_surface_distances(surface, queries) + SLACK)


def test_warm_up_compiles_the_single_point_paths() -> None:
    # in a fresh interpreter, so nothing else in this test run has compiled them
    import subprocess
    import sys

    script = """
from visurf.forms import _isect_kernels, _isect_surface_kernels, _kernels, _proj_kernels
from visurf.forms import _proj_curve_kernels
_kernels.warm_up()
kernels = (
    _proj_curve_kernels.project_curve_points,
    _proj_kernels.project_surface_points,
    _proj_kernels.block_spheres,
    _isect_kernels.curve_line_crossings,
    _isect_surface_kernels.surface_line_crossings,
    _kernels.surface_ders1,
    _kernels.surface_ders2,
    _kernels.curve_ders,
)
missing = [k.__name__ for k in kernels if not k.signatures]
print(",".join(missing))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True
    )
    assert done.stdout.strip() == "", f"not compiled by warm_up: {done.stdout}"
