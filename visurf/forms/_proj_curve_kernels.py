"""Compiled point inversion for curves (numba, ``cache=True``, ``nogil``).

Same scheme as the surface kernel in ``_proj_kernels``: the best discrete
local minima of the sampled distance seed a bounded Newton; a start that
cannot beat the best foot point found so far is skipped.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.forms._kernels import curve_ders_into, curve_work_size
from visurf.forms._proj_kernels import (
    MAX_HALVINGS,
    MAX_NEWTON,
    MAX_SEEDS,
    NOISE_REL,
    STEP_TOL_REL,
    _point_dist2,
    _push_seed,
    _size,
)
from visurf.typing import FloatArray


@njit(cache=True, nogil=True)
def _curve_newton(
    t: float,
    lo: float,
    hi: float,
    degree: int,
    knots: FloatArray,
    cpw: FloatArray,
    rational: bool,
    q: FloatArray,
    ders: FloatArray,
    trial: FloatArray,
    work: FloatArray,
) -> tuple[float, float]:
    """Minimise |C(t) - q|^2 over [lo, hi] from t; returns (t, squared distance).

    On return ``ders`` holds C, C', C'' at the returned t.
    """
    dim = q.shape[0]
    curve_ders_into(t, degree, knots, cpw, 2, rational, ders, work)
    f = _point_dist2(ders, q)
    tol = STEP_TOL_REL * (hi - lo)
    noise = 2.0 * NOISE_REL * _size(ders[0], q)
    for _ in range(MAX_NEWTON):
        g = 0.0
        h = 0.0
        tt = 0.0
        for c in range(dim):
            r = ders[0, c] - q[c]
            g += ders[1, c] * r
            tt += ders[1, c] * ders[1, c]
            h += ders[2, c] * r
        h += tt
        if g == 0.0:
            break
        # Newton where the model is convex, else a Gauss-Newton step downhill.
        step = -g / h if h > 0.0 else -g / (tt + 1e-300)
        accepted = False
        tn = t
        fn = f
        for _ in range(MAX_HALVINGS):
            tn = min(max(t + step, lo), hi)
            curve_ders_into(tn, degree, knots, cpw, 2, rational, trial, work)
            fn = _point_dist2(trial, q)
            if fn <= f + noise * np.sqrt(f):
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        moved = abs(tn - t)
        t = tn
        f = fn
        ders[:, :] = trial
        if moved <= tol:
            break
    return t, f


@njit(cache=True, nogil=True)
def project_curve_points(
    queries: FloatArray,
    degree: int,
    knots: FloatArray,
    cpw: FloatArray,
    rational: bool,
    sample_t: FloatArray,
    sample_pts: FloatArray,
    reach: float,
    out_t: FloatArray,
    out_pts: FloatArray,
    out_d: FloatArray,
    out_edge: np.ndarray,
) -> None:
    """Project each row of ``queries`` (N, dim) onto the curve.

    Args:
        sample_t: sample parameters, shape (M,), increasing over the whole domain.
        sample_pts: the curve at ``sample_t``, shape (M, dim).
        reach: an upper bound on how far a curve point lies from its nearest
            sample; a start whose sample is farther than the best foot point
            found plus ``reach`` cannot beat it and is skipped.
        out_t, out_pts, out_d, out_edge: results, shapes (N,), (N, dim), (N,), (N,).
    """
    n_q = queries.shape[0]
    dim = queries.shape[1]
    m = sample_t.shape[0]
    lo = sample_t[0]
    hi = sample_t[m - 1]
    d2 = np.empty(m)
    ders = np.empty((3, dim))
    trial = np.empty((3, dim))
    work = np.empty(curve_work_size(degree, 2, cpw.shape[1]))
    seeds_d = np.empty(MAX_SEEDS)
    seeds_a = np.empty(MAX_SEEDS, dtype=np.int64)
    seeds_b = np.zeros(MAX_SEEDS, dtype=np.int64)
    for k in range(n_q):
        q = queries[k]
        for i in range(m):
            acc = 0.0
            for c in range(dim):
                r = sample_pts[i, c] - q[c]
                acc += r * r
            d2[i] = acc
        seeds_d[:] = np.inf
        for i in range(m):
            if (i == 0 or d2[i] <= d2[i - 1]) and (i == m - 1 or d2[i] <= d2[i + 1]):
                _push_seed(seeds_d, seeds_a, seeds_b, d2[i], i, 0)
        best_t = sample_t[0]
        best_f = np.inf
        for s in range(MAX_SEEDS):
            if seeds_d[s] == np.inf or np.sqrt(seeds_d[s]) > np.sqrt(best_f) + reach:
                break
            t, f = _curve_newton(
                sample_t[seeds_a[s]], lo, hi, degree, knots, cpw, rational, q, ders, trial, work
            )
            if f < best_f:
                best_f = f
                best_t = t
                out_pts[k, :] = ders[0]
        out_t[k] = best_t
        out_d[k] = np.sqrt(best_f)
        out_edge[k] = best_t <= lo or best_t >= hi
