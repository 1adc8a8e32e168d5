"""Bounded undo/redo over immutable forms."""

from __future__ import annotations

import numpy as np
import pytest

from visurf.errors import DeformationError
from visurf.tools import History, push_weighted


def test_undo_redo_walks_the_forms(plane_curve):
    h = History(limit=10, initial=plane_curve)
    a = push_weighted(plane_curve, 0.3, [0.3, 0.2])
    b = push_weighted(a, 0.6, [0.6, -0.1])
    h.push(a)
    h.push(b)
    assert h.current is b and h.can_undo and not h.can_redo
    assert h.undo() is a and h.undo() is plane_curve
    assert not h.can_undo
    assert h.redo() is a and h.current is a and h.can_redo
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
    assert h.undo() is plane_curve


def test_limit_bounds_memory_and_keeps_the_newest(plane_curve):
    h = History(limit=3)
    forms = [push_weighted(plane_curve, 0.5, [0.5, 0.01 * i]) for i in range(6)]
    for f in forms:
        h.push(f)
    assert len(h) == 3 and h.current is forms[-1]
    assert h.undo() is forms[-2] and h.undo() is forms[-3]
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
