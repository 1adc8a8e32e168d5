"""Random B-spline forms for the geometry tests (seeded, so reproducible)."""

from __future__ import annotations

import numpy as np

from visurf.forms import BSplineCurve, BSplineSurface


def random_knots(rng: np.random.Generator, degree: int, n: int, clamped: bool) -> np.ndarray:
    """A valid knot vector for n control points, with repeated knots likely.

    Values are rounded to a coarse grid so that interior knots repeat (up to
    multiplicity ``degree``); unclamped vectors have distinct-ish end knots.
    """
    m = n + degree + 1
    for _ in range(1000):
        if clamped:
            steps = max(8, 2 * (n - degree))
            inner = np.round(rng.uniform(0.0, 1.0, n - degree - 1) * steps) / steps
            inner = inner[(inner > 0) & (inner < 1)]
            if inner.size != n - degree - 1:
                continue
            knots = np.concatenate(([0.0] * (degree + 1), np.sort(inner), [1.0] * (degree + 1)))
        else:
            steps = max(6, m)
            knots = np.sort(np.round(rng.uniform(-1.0, 2.0, m) * steps) / steps)
        _, counts = np.unique(knots[1:-1], return_counts=True)
        if counts.max(initial=0) <= degree and knots[degree] < knots[n]:
            return knots
    raise RuntimeError("could not draw a knot vector")


def random_curve(
    seed: int, degree: int, n: int, dim: int = 3, clamped: bool = True, rational: bool = False
) -> BSplineCurve:
    rng = np.random.default_rng(seed)
    knots = random_knots(rng, degree, n, clamped)
    ctrl = rng.uniform(-1.0, 1.0, (n, dim))
    weights = rng.uniform(0.3, 3.0, n) if rational else None
    return BSplineCurve(degree, knots, ctrl, weights)


def random_surface(
    seed: int,
    degree: tuple[int, int],
    shape: tuple[int, int],
    clamped: bool = True,
    rational: bool = False,
) -> BSplineSurface:
    rng = np.random.default_rng(seed)
    ku = random_knots(rng, degree[0], shape[0], clamped)
    kv = random_knots(rng, degree[1], shape[1], clamped)
    ctrl = rng.uniform(-1.0, 1.0, (*shape, 3))
    weights = rng.uniform(0.3, 3.0, shape) if rational else None
    return BSplineSurface(degree, (ku, kv), ctrl, weights)


def domain_samples(rng: np.random.Generator, lo: float, hi: float, count: int) -> np.ndarray:
    """Random parameters in [lo, hi] including both ends."""
    return np.concatenate(([lo, hi], rng.uniform(lo, hi, count)))
