"""Display tessellation per knot span: every knot a sample, bounded, true normals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from visurf import forms
from visurf.drawing import (
    axis_samples,
    curve_points,
    grid_faces,
    net_segments,
    span_samples,
    surface_mesh,
)


def _creased_plate() -> forms.BSplineSurface:
    """A plate with a C0 crease: a triple knot at u = 0.37, the line pushed down there."""
    plate = forms.flat_patch(8, 8, degree=(3, 3), size_m=(0.2, 0.2))
    creased = plate.insert_knot(0.37, times=3, direction="u")
    ctrl = np.array(creased.control_points)
    ku = creased.knots[0]
    # the control row whose basis function is 1 at the triple knot sits on the crease
    row = int(np.searchsorted(ku, 0.37, side="left")) - 1
    ctrl[row, :, 2] -= 0.02
    return creased.with_control_points(ctrl)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.001, 0.999), min_size=1, max_size=30, unique=True),
    st.integers(2, 300),
)
@example(inner=[0.001, 0.0010000000000000002], n=7)  # knots one ulp apart
def test_span_samples_hold_every_knot_while_there_are_enough(inner: list[float], n: int) -> None:
    breaks = np.unique(np.concatenate(([0.0], inner, [1.0])))
    samples = span_samples(breaks, n)
    assert samples.size == n
    assert np.all(np.diff(samples) > 0)
    assert samples[0] == 0.0 and samples[-1] == 1.0
    if n >= breaks.size:
        assert set(breaks.tolist()) <= set(samples.tolist())
        # each span gets its share: the counts per span differ by at most one,
        # but for spans too narrow to hold distinct samples (a few ulps wide)
        per_span = np.diff(np.searchsorted(samples, breaks))
        roomy = per_span[np.diff(breaks) > 1e-12]
        assert roomy.max() - roomy.min() <= 1
    else:
        assert set(samples.tolist()) <= set(breaks.tolist())


def test_axis_samples_are_bounded_and_scale_with_the_spans() -> None:
    knots = np.concatenate(([0.0] * 4, np.linspace(0.0, 1.0, 30)[1:-1], [1.0] * 4))
    assert axis_samples(knots, 0.0, 1.0, per_span=4).size == 29 * 4 + 1
    assert axis_samples(knots, 0.0, 1.0, per_span=4, max_samples=64).size == 64
    assert axis_samples(knots, 0.0, 1.0, samples=64).size == 64
    with pytest.raises(ValueError, match="per_span"):
        axis_samples(knots, 0.0, 1.0, per_span=0)


def test_a_crease_at_a_knot_is_drawn_where_it_is() -> None:
    """Uniform samples cut across a C0 crease; samples per span put a vertex on it."""
    plate = _creased_plate()
    mesh = surface_mesh(plate, samples=(48, 48))
    assert 0.37 in mesh.us
    row = int(np.flatnonzero(mesh.us == 0.37)[0])
    deepest = plate.evaluate(0.37, 0.5)[2]
    assert mesh.points_m[row, :, 2].min() == pytest.approx(deepest, abs=1e-12)
    # the uniform grid of old misses the bottom of the crease by a visible amount
    (u0, u1), (v0, v1) = plate.domain
    pts, _ = plate.tessellate(np.linspace(u0, u1, 48), np.linspace(v0, v1, 48))
    assert pts[..., 2].min() > deepest + 1e-4


def test_surface_mesh_shapes_normals_and_region() -> None:
    plate = forms.flat_patch(6, 6, size_m=(0.2, 0.2)).insert_knot(0.3, direction="u")
    region = ((0.25, 0.6), (0.1, 0.4))
    mesh = surface_mesh(plate, region, per_span=3)
    n_u, n_v = mesh.us.size, mesh.vs.size
    assert mesh.points_m.shape == mesh.normals.shape == (n_u, n_v, 3)
    assert mesh.faces.shape == (2 * (n_u - 1) * (n_v - 1), 3)
    assert np.allclose(np.linalg.norm(mesh.normals, axis=-1), 1.0)
    assert np.allclose(mesh.normals[..., 2], 1.0)  # a flat plate faces +z everywhere
    assert {0.25, 0.6} <= set(mesh.us.tolist()) and {0.1, 0.4} <= set(mesh.vs.tolist())
    inside = mesh.region_faces()
    assert 0 < inside.sum() < inside.size
    corner_u = mesh.us[mesh.faces[inside] // n_v]
    assert corner_u.min() >= 0.25 and corner_u.max() <= 0.6
    outline = mesh.region_outline(lift_m=1e-3)
    n_u_in = int(np.count_nonzero((mesh.us >= 0.25) & (mesh.us <= 0.6)))
    n_v_in = int(np.count_nonzero((mesh.vs >= 0.1) & (mesh.vs <= 0.4)))
    assert outline.shape == (2 * (n_u_in + n_v_in), 3) and np.allclose(outline[:, 2], 1e-3)
    # it runs round the region: its corners are the region's, on the surface
    corners = {tuple(np.round(p[:2], 9)) for p in outline}
    for u, v in ((0.25, 0.1), (0.6, 0.1), (0.6, 0.4), (0.25, 0.4)):
        assert tuple(np.round(plate.evaluate(u, v)[:2], 9)) in corners


def test_grid_faces_and_net_segments() -> None:
    faces = grid_faces(3, 4)
    assert faces.shape == (12, 3) and faces.max() == 11
    ctrl = np.zeros((3, 4, 3))
    assert net_segments(ctrl).shape == (2 * (2 * 4 + 3 * 3), 3)


def test_curve_points_pass_through_every_knot() -> None:
    curve = forms.BSplineCurve(
        3,
        [0.0, 0.0, 0.0, 0.0, 0.45, 1.0, 1.0, 1.0, 1.0],
        [[0.0, 0.0], [1.0, 2.0], [2.0, -1.0], [3.0, 1.0], [4.0, 0.0]],
    )
    pts = curve_points(curve, per_span=5)
    assert pts.shape == (11, 3) and np.all(pts[:, 2] == 0.0)
    assert np.allclose(pts[5, :2], curve.evaluate(0.45))
