"""What the form node does after each deformation: compaction, and reuse of the closest-point samples."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.forms import BSplineSurface, flat_patch
from visurf.tools import regional_push
from visurf.tools._compact import compact_deformed, reuse_samples


def _fresh(form: BSplineSurface) -> BSplineSurface:
    """The same value without any cached data."""
    return BSplineSurface(form.degree, form.knots, form.control_points)


def test_compaction_removes_unneeded_knots_and_stays_within_the_tolerance():
    plate = flat_patch(40, 40)  # fine: a push moves only the control points around it
    region = ((0.3, 0.62), (0.35, 0.6))
    pushed = regional_push(plate, region, (0.46, 0.47), [-0.04, -0.03, 0.05])
    out = compact_deformed(pushed, region, 1e-9)
    assert sum(out.removed) > 0
    assert sum(k.size for k in out.form.knots) < sum(k.size for k in pushed.knots)
    g = np.linspace(0.0, 1.0, 301)
    moved = np.abs(out.form.evaluate_grid(g, g) - pushed.evaluate_grid(g, g))
    assert moved.max() <= out.deviation_m <= 1e-9
    # nothing to do for no tolerance, no region or a degenerate one
    for tol, reg in ((0.0, region), (1e-9, ()), (1e-9, ((0.3, 0.3), (0.35, 0.6)))):
        none = compact_deformed(pushed, reg, tol)
        assert none.form is pushed and none.removed == (0, 0)


@pytest.mark.parametrize("size", [12, 30])
def test_closest_points_after_a_push_match_a_fresh_form(size):
    """The new form reuses the old one's samples outside the push's reach: same answers."""
    rng = np.random.default_rng(size)
    form = flat_patch(size, size)
    queries = np.c_[rng.uniform(-0.5, 0.5, (200, 2)), rng.uniform(-0.1, 0.1, 200)]
    form.closest_point(queries)  # the form has sampled itself
    for _ in range(6):
        c = rng.uniform(0.15, 0.85, 2)
        half = rng.uniform(0.05, 0.15, 2)
        region = tuple((c[i] - half[i], c[i] + half[i]) for i in range(2))
        target = form.evaluate(*c) + np.array([0.0, 0.0, 0.05])
        pushed = regional_push(form, region, tuple(c), target)
        new = compact_deformed(pushed, region, 1e-9).form
        reuse_samples(new, form, region)
        got = new.closest_point(queries)
        want = _fresh(new).closest_point(queries)
        np.testing.assert_allclose(got.distances, want.distances, atol=1e-12)
        np.testing.assert_allclose(got.points, want.points, atol=1e-9)
        form = new
