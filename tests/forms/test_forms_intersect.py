"""Segment and ray crossings with curves (2-D) and surfaces (3-D)."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.errors import InvalidFormError, InvalidQueryError
from visurf.forms import (
    BSplineCurve,
    Crossing,
    curve_through_points,
    flat_patch,
    intersect_curve_ray,
    intersect_curve_segment,
    intersect_surface_ray,
    intersect_surface_segment,
    surface_from_grid,
)

W = np.sqrt(0.5)
CIRCLE = BSplineCurve(
    2,
    [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1],
    [[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]],
    [1, W, 1, W, 1, W, 1, W, 1],
)


def test_line_through_the_unit_circle() -> None:
    # y = 1/2 meets x^2 + y^2 = 1 at x = +-sqrt(3)/2
    hits = intersect_curve_segment(CIRCLE, [-2.0, 0.5], [2.0, 0.5])
    assert len(hits) == 2 and all(isinstance(h, Crossing) for h in hits)
    assert hits[0].params[0] < hits[1].params[0]  # curve-parameter order
    np.testing.assert_allclose(hits[0].point, [np.sqrt(3) / 2, 0.5], atol=1e-12)
    np.testing.assert_allclose(hits[1].point, [-np.sqrt(3) / 2, 0.5], atol=1e-12)
    # fraction along the segment: x = -2 + 4 s
    assert hits[0].line_s == pytest.approx((np.sqrt(3) / 2 + 2) / 4, abs=1e-12)
    assert hits[1].line_s == pytest.approx((-np.sqrt(3) / 2 + 2) / 4, abs=1e-12)
    for hit in hits:
        np.testing.assert_allclose(CIRCLE.evaluate(hit.params[0]), hit.point, atol=1e-12)


def test_ray_from_the_centre_hits_once_at_distance_one() -> None:
    for angle in np.linspace(0.1, 6.2, 9):
        direction = [3 * np.cos(angle), 3 * np.sin(angle)]
        hits = intersect_curve_ray(CIRCLE, [0.0, 0.0], direction)
        assert len(hits) == 1
        assert hits[0].line_s == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(hits[0].point, [np.cos(angle), np.sin(angle)], atol=1e-12)


def test_tangent_line_touches_once_and_a_near_miss_not_at_all() -> None:
    touch = intersect_curve_segment(CIRCLE, [-2.0, 1.0], [2.0, 1.0])
    assert len(touch) == 1
    np.testing.assert_allclose(touch[0].point, [0.0, 1.0], atol=1e-6)
    assert intersect_curve_segment(CIRCLE, [-2.0, 1.001], [2.0, 1.001]) == ()
    # a segment that stops short of the curve
    assert intersect_curve_segment(CIRCLE, [-0.5, 0.0], [0.5, 0.0]) == ()
    # a ray pointing away from it
    assert intersect_curve_ray(CIRCLE, [2.0, 0.0], [1.0, 0.0]) == ()


def test_wiggly_curve_crossings_match_sign_changes_in_order() -> None:
    xs = np.linspace(0, 4 * np.pi, 30)
    curve = curve_through_points(np.column_stack((xs, np.sin(xs))), 3)
    start, end = np.array([-1.0, 0.1]), np.array([14.0, 0.3])
    hits = intersect_curve_segment(curve, start, end)
    # independent count: sign changes of the signed distance along a dense sample
    lo, hi = curve.domain
    ts = np.linspace(lo, hi, 200001)
    pts = curve.evaluate(ts)
    d = end - start
    normal = np.array([-d[1], d[0]])
    signed = (pts - start) @ normal
    assert len(hits) == int(np.count_nonzero(np.diff(np.sign(signed)))) >= 4
    params = [h.params[0] for h in hits]
    assert params == sorted(params)
    for hit in hits:
        # on the line and on the curve
        assert abs((np.array(hit.point) - start) @ normal) < 1e-10
        np.testing.assert_allclose(start + hit.line_s * d, hit.point, atol=1e-10)
        np.testing.assert_allclose(curve.evaluate(hit.params[0]), hit.point, atol=1e-12)


def test_polyline_crossing_is_exact() -> None:
    # a degree-1 curve is its polygon: the crossing of y = x with the step is (0.5, 0.5)
    curve = BSplineCurve(1, [0, 0, 0.5, 1, 1], [[0.0, 0.5], [1.0, 0.5], [1.0, 2.0]])
    hits = intersect_curve_segment(curve, [0.0, 0.0], [2.0, 2.0])
    assert len(hits) == 2
    assert hits[0].point == pytest.approx((0.5, 0.5), abs=1e-14)
    assert hits[1].point == pytest.approx((1.0, 1.0), abs=1e-14)
    assert hits[0].params[0] == pytest.approx(0.25, abs=1e-14)


def test_segment_through_a_flat_patch() -> None:
    patch = flat_patch(6, 6, (3, 3))
    hits = intersect_surface_segment(patch, [0.1, -0.2, -1.0], [0.1, -0.2, 3.0])
    assert len(hits) == 1
    np.testing.assert_allclose(hits[0].point, [0.1, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(hits[0].params, [0.6, 0.3], atol=1e-12)
    assert hits[0].line_s == pytest.approx(0.25, abs=1e-12)
    ray = intersect_surface_ray(patch, [0.1, -0.2, 2.0], [0.0, 0.0, -5.0])
    assert len(ray) == 1 and ray[0].line_s == pytest.approx(2.0, abs=1e-12)
    assert intersect_surface_ray(patch, [0.1, -0.2, 2.0], [0.0, 0.0, 1.0]) == ()
    assert intersect_surface_segment(patch, [0.1, -0.2, 2.0], [0.1, -0.2, 1.0]) == ()
    # outside the patch's rectangle
    assert intersect_surface_segment(patch, [0.7, 0.0, -1.0], [0.7, 0.0, 1.0]) == ()


def half_tube():
    """A half cylinder of radius 1 about the x axis (z >= 0), interpolated."""
    x, theta = np.meshgrid(np.linspace(0, 2, 7), np.linspace(0, np.pi, 13), indexing="ij")
    grid = np.stack((x, np.cos(theta), np.sin(theta)), axis=-1)
    return surface_from_grid(grid, (3, 3))


def test_ray_across_a_half_tube_crosses_twice_in_order() -> None:
    tube = half_tube()
    hits = intersect_surface_ray(tube, [1.0, -3.0, 0.5], [0.0, 1.0, 0.0])
    assert len(hits) == 2
    assert hits[0].line_s < hits[1].line_s
    for hit in hits:
        np.testing.assert_allclose(tube.evaluate(*hit.params), hit.point, atol=1e-10)
        np.testing.assert_allclose(np.array([1.0, -3.0 + hit.line_s, 0.5]), hit.point, atol=1e-10)
    # the interpolated tube is close to the true circle: y = -+sqrt(3)/2
    assert hits[0].point[1] == pytest.approx(-np.sqrt(0.75), abs=1e-3)
    assert hits[1].point[1] == pytest.approx(np.sqrt(0.75), abs=1e-3)
    # above the tube: nothing
    assert intersect_surface_ray(tube, [1.0, -3.0, 1.2], [0.0, 1.0, 0.0]) == ()


def test_vertical_segments_hit_a_wavy_surface_at_its_height() -> None:
    x, y = np.meshgrid(np.linspace(0, 1, 15), np.linspace(0, 1, 15), indexing="ij")
    grid = np.stack((x, y, 0.2 * np.sin(5 * x) * np.cos(4 * y)), axis=-1)
    surface = surface_from_grid(grid, (3, 3))
    rng = np.random.default_rng(2)
    for px, py in rng.uniform(0.05, 0.95, (20, 2)):
        hits = intersect_surface_segment(surface, [px, py, -1.0], [px, py, 1.0])
        assert len(hits) == 1
        hit = hits[0]
        assert hit.point[0] == pytest.approx(px, abs=1e-10)
        assert hit.point[1] == pytest.approx(py, abs=1e-10)
        np.testing.assert_allclose(surface.evaluate(*hit.params), hit.point, atol=1e-10)


def test_bad_lines_and_forms_are_rejected() -> None:
    with pytest.raises(InvalidQueryError, match="zero length"):
        intersect_curve_segment(CIRCLE, [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(InvalidQueryError, match="zero vector"):
        intersect_surface_ray(flat_patch(4, 4), [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    with pytest.raises(InvalidQueryError, match=r"start must have shape \(2,\)"):
        intersect_curve_segment(CIRCLE, [1.0, 1.0, 0.0], [1.0, 2.0])
    with pytest.raises(InvalidQueryError, match="nan"):
        intersect_surface_segment(flat_patch(4, 4), [0.0, float("nan"), 1.0], [0.0, 0.0, 0.0])
    curve3d = BSplineCurve(1, [0, 0, 1, 1], [[0, 0, 0], [1, 1, 1]])
    with pytest.raises(InvalidFormError, match="dim=3"):
        intersect_curve_segment(curve3d, [0, 0, 0], [1, 0, 0])


def test_grazing_segment_over_a_graph_surface_finds_every_crossing_in_order() -> None:
    # a flat patch with only z changed stays a graph z = f(x, y) with x, y linear
    # in (u, v), so along the segment the height gap h(s) = z(s) - f(x(s), y(s))
    # changes sign exactly where the segment crosses
    patch = flat_patch(14, 10, (3, 3), size_m=(1.0, 1.0), center_m=(0.5, 0.5, 0.0))
    net = patch.control_points.copy()
    net[..., 2] = 0.05 * np.sin(9 * net[..., 0]) * np.cos(3 * net[..., 1])
    surface = patch.with_control_points(net)
    start, end = np.array([0.02, 0.1, -0.01]), np.array([0.98, 0.9, 0.012])
    hits = intersect_surface_segment(surface, start, end)
    s = np.linspace(0, 1, 100001)
    line = start + s[:, None] * (end - start)
    heights = surface.evaluate(line[:, 0], line[:, 1])[:, 2]  # u = x, v = y here
    gap = line[:, 2] - heights
    assert len(hits) == int(np.count_nonzero(np.diff(np.sign(gap)))) >= 3
    assert [h.line_s for h in hits] == sorted(h.line_s for h in hits)
    for hit in hits:
        np.testing.assert_allclose(start + hit.line_s * (end - start), hit.point, atol=1e-10)
        np.testing.assert_allclose(surface.evaluate(*hit.params), hit.point, atol=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_unclamped_rational_curves_cross_where_the_distance_changes_sign(seed: int) -> None:
    from forms_helpers import random_curve

    curve = random_curve(seed, 1 + seed % 4, 9, dim=2, clamped=False, rational=seed % 2 == 1)
    start, end = np.array([-1.5, -0.2]), np.array([1.5, 0.3])
    hits = intersect_curve_segment(curve, start, end)
    lo, hi = curve.domain
    pts = curve.evaluate(np.linspace(lo, hi, 200001))
    d = end - start
    normal = np.array([-d[1], d[0]])
    along = (pts - start) @ d / (d @ d)
    signed = (pts - start) @ normal
    flips = np.flatnonzero(np.diff(np.sign(signed)))
    inside = [i for i in flips if 0.0 <= along[i] <= 1.0]
    assert len(hits) == len(inside)
    for hit in hits:
        assert abs((np.array(hit.point) - start) @ normal) < 1e-10
        np.testing.assert_allclose(curve.evaluate(hit.params[0]), hit.point, atol=1e-12)


def test_rational_surface_crossings_lie_on_the_line_and_the_surface() -> None:
    patch = flat_patch(7, 6, (3, 2))
    rng = np.random.default_rng(8)
    net = patch.control_points.copy()
    net[..., 2] = rng.uniform(-0.1, 0.1, net.shape[:2])
    surface = patch.with_control_points(net, rng.uniform(0.5, 2.0, patch.shape))
    for px, py in rng.uniform(-0.45, 0.45, (10, 2)):
        hits = intersect_surface_ray(surface, [px, py, 1.0], [0.0, 0.0, -1.0])
        assert len(hits) == 1
        np.testing.assert_allclose(hits[0].point[:2], [px, py], atol=1e-10)
        np.testing.assert_allclose(surface.evaluate(*hits[0].params), hits[0].point, atol=1e-10)
        assert hits[0].line_s == pytest.approx(1.0 - hits[0].point[2], abs=1e-10)
