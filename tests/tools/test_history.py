"""Bounded undo/redo over immutable forms, kept as bit-exact deltas."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.errors import DeformationError
from visurf.forms import BSplineSurface, flat_patch, remove_knots
from visurf.tools import History, push_weighted, regional_push


def test_undo_redo_walks_the_forms(plane_curve):
    h = History(limit=10, initial=plane_curve)
    a = push_weighted(plane_curve, 0.3, [0.3, 0.2])
    b = push_weighted(a, 0.6, [0.6, -0.1])
    h.push(a)
    h.push(b)
    assert h.current is b and h.can_undo and not h.can_redo
    # undone forms are rebuilt from deltas: equal bit for bit (==), new objects
    assert h.undo() == a and h.undo() == plane_curve
    assert not h.can_undo
    assert h.redo() == a and h.current == a and h.can_redo
    # the undone form is intact: forms are values
    np.testing.assert_allclose(h.current.evaluate(0.3), [0.3, 0.2], atol=1e-12)


def test_push_after_undo_drops_the_redo_branch(plane_curve):
    h = History(initial=plane_curve)
    a = push_weighted(plane_curve, 0.3, [0.3, 0.2])
    h.push(a)
    h.undo()
    c = push_weighted(plane_curve, 0.7, [0.7, 0.0])
    h.push(c)
    assert not h.can_redo and h.current is c and len(h) == 2
    assert h.undo() == plane_curve


def test_limit_bounds_memory_and_keeps_the_newest(plane_curve):
    h = History(limit=3)
    forms = [push_weighted(plane_curve, 0.5, [0.5, 0.01 * i]) for i in range(6)]
    for f in forms:
        h.push(f)
    assert len(h) == 3 and h.current is forms[-1]
    assert h.undo() == forms[-2] and h.undo() == forms[-3]
    assert not h.can_undo


def test_errors_are_clear():
    h = History()
    assert h.current is None and not h.can_undo and not h.can_redo
    with pytest.raises(DeformationError, match="nothing to undo"):
        h.undo()
    with pytest.raises(DeformationError, match="nothing to redo"):
        h.redo()
    with pytest.raises(ValueError, match="limit"):
        History(limit=0)
    with pytest.raises(ValueError, match="None"):
        h.push(None)
    with pytest.raises(ValueError, match="limit_mb"):
        History(limit_mb=0)


def _same_bits(a: BSplineSurface, b: BSplineSurface) -> bool:
    return (
        a == b
        and all(np.array_equal(x, y) for x, y in zip(a.knots, b.knots, strict=True))
        and np.array_equal(a.homogeneous, b.homogeneous)
    )


def _session(count: int, rational: bool = False) -> list[BSplineSurface]:
    """Regional pushes that insert knots, compacted as the form node does."""
    rng = np.random.default_rng(4)
    form = flat_patch(16, 16)
    if rational:
        form = form.with_control_points(form.control_points, 1 + 0.2 * rng.random(form.shape))
    forms = [form]
    for _ in range(count):
        c = rng.uniform(0.1, 0.9, 2)
        half = rng.uniform(0.03, 0.15, 2)
        region = tuple((max(0.0, c[i] - half[i]), min(1.0, c[i] + half[i])) for i in range(2))
        target = form.evaluate(*c) + np.array([0.0, 0.0, rng.normal(0, 0.01)])
        form = regional_push(form, region, tuple(c), target)
        form = remove_knots(form, 1e-9, within=region).form
        forms.append(form)
    return forms


@pytest.mark.parametrize("rational", [False, True])
def test_undo_and_redo_through_knot_changes_are_bit_exact(rational):
    forms = _session(30, rational)
    h = History(limit=100, initial=forms[0])
    for f in forms[1:]:
        h.push(f)
    for f in reversed(forms[:-1]):  # all the way back ...
        assert _same_bits(h.undo(), f)
    for f in forms[1:]:  # ... and forward again
        assert _same_bits(h.redo(), f)
    assert not h.can_redo and h.current == forms[-1]


def test_deltas_keep_memory_far_below_whole_forms_and_the_mb_limit_bounds_it():
    forms = _session(40)
    whole = sum(f.control_points.nbytes + sum(k.nbytes for k in f.knots) for f in forms)
    h = History(limit=100, initial=forms[0])
    for f in forms[1:]:
        h.push(f)
    assert len(h) == 41 and h.nbytes < 0.25 * whole
    budget_mb = 2 * h.nbytes / 1e6 / 3
    small = History(limit=100, initial=forms[0], limit_mb=budget_mb)
    for f in forms[1:]:
        small.push(f)
        assert small.nbytes <= budget_mb * 1e6
    assert 1 < len(small) < 41 and small.current is forms[-1]
    # what is kept is the newest: undo walks back through them exactly
    steps = len(small) - 1
    for f in reversed(forms[-1 - steps : -1]):
        assert _same_bits(small.undo(), f)
    assert not small.can_undo
