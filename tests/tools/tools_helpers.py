"""Assertions shared by the tool tests."""

from __future__ import annotations

import json
from typing import Any

import msgspec
import numpy as np

from visurf.forms import BSplineSurface
from visurf.tools import default_registry


def assert_spec_round_trips(tool: Any, kind: str) -> None:
    """``tool.spec()`` survives JSON, rebuilds an equal tool, and the registry makes it too."""
    typed = tool.spec()
    text = msgspec.json.encode(typed)
    assert msgspec.json.decode(text, type=type(typed)) == typed  # the typed spec, exactly
    spec = json.loads(text)  # and as plain data
    assert spec["kind"] == kind == typed.kind
    rebuilt = type(tool)(**{k: v for k, v in spec.items() if k != "kind"})
    assert rebuilt == tool and rebuilt.spec() == tool.spec()
    # the registry builds it from the spec by its lazy import path
    assert default_registry().make(spec) == tool


def changed_outside(
    old: BSplineSurface,
    new: BSplineSurface,
    region: tuple[tuple[float, float], ...],
    samples: int = 151,
) -> float:
    """Largest move (m) of a point outside ``region`` on a ``samples``^2 grid of the unit domain."""
    g = np.linspace(0.0, 1.0, samples)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    (u0, u1), (v0, v1) = region
    out = (uu < u0) | (uu > u1) | (vv < v0) | (vv > v1)
    return float(np.abs(new.evaluate(uu[out], vv[out]) - old.evaluate(uu[out], vv[out])).max())


def _one_sided(
    knots: np.ndarray, coef: np.ndarray, degree: int, at: float, order: int
) -> np.ndarray:
    """Left and right limits of d^k/dt^k at ``at`` for k = 0..order, shape (2, order + 1).

    Independent of ViSurf: scipy's piecewise-polynomial form of the spline,
    each side evaluated on its own polynomial piece (exact one-sided limits).
    """
    from scipy.interpolate import BSpline, PPoly

    pp = PPoly.from_spline(BSpline(knots, coef, degree, extrapolate=False))
    x = pp.x
    left = int(np.searchsorted(x, at, side="left")) - 1  # the piece ending at `at`
    right = int(np.searchsorted(x, at, side="right")) - 1  # the piece starting at `at`
    right = min(right, x.size - 2)
    out = np.zeros((2, order + 1))
    for k in range(order + 1):
        der = pp.derivative(k) if k else pp
        c = der.c
        out[0, k] = np.polyval(c[:, left], at - x[left])
        out[1, k] = np.polyval(c[:, right], at - x[right])
    return out


def curve_change_jumps(old: Any, new: Any, at: float, order: int) -> np.ndarray:
    """|jump| across ``at`` of the k-th derivative of the change ``new - old``, k = 0..order.

    The jump of the change is the jump of ``new`` minus that of ``old``
    (each from its own knots, via scipy); the largest over the coordinates.
    """
    jumps = np.zeros((old.dim, order + 1))
    for d in range(old.dim):
        for sign, form in ((1.0, new), (-1.0, old)):
            lim = _one_sided(form.knots, form.control_points[:, d], form.degree, at, order)
            jumps[d] += sign * (lim[1] - lim[0])
    return np.abs(jumps).max(axis=0)


def surface_change_jumps(
    old: BSplineSurface, new: BSplineSurface, direction: str, at: float, across: Any, order: int
) -> np.ndarray:
    """Largest |jump| of d^k/du^k (or dv) of ``new - old`` across ``u = at`` (or v), k = 0..order.

    Taken on the iso-curves at the other parameter's values ``across``: the
    iso-curve's control points are the net's rows (or columns) evaluated
    with scipy along the other direction.
    """
    from scipy.interpolate import BSpline

    axis = 0 if direction == "u" else 1
    worst = np.zeros(order + 1)
    for w in np.atleast_1d(across):
        jumps = np.zeros((3, order + 1))
        for sign, form in ((1.0, new), (-1.0, old)):
            net = form.control_points if axis == 0 else form.control_points.transpose(1, 0, 2)
            other_knots, other_degree = form.knots[1 - axis], form.degree[1 - axis]
            iso = np.array(
                [BSpline(other_knots, row, other_degree)(w) for row in net]
            )  # (n, 3): control points of the iso-curve
            for d in range(3):
                lim = _one_sided(form.knots[axis], iso[:, d], form.degree[axis], at, order)
                jumps[d] += sign * (lim[1] - lim[0])
        worst = np.maximum(worst, np.abs(jumps).max(axis=0))
    return worst
