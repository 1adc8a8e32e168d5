"""Compiled kernels over whole control nets (numba, ``cache=True``).

They take nets as (n, m, D) arrays of any memory layout, so a surface's v
direction is passed as a transposed *view* and nothing is copied to
reorder it: knot refinement along one direction (A5.4) and the mask of the
control points that differ between two nets matched row by row.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.forms._kernels import ders_basis, find_span
from visurf.typing import FloatArray


@njit(cache=True, nogil=True)
def refine_into(
    degree: int,
    knots: FloatArray,
    points: FloatArray,
    new: FloatArray,
    out_knots: FloatArray,
    out: FloatArray,
) -> None:
    """Insert the sorted knots ``new`` along axis 0 of ``points`` (A5.4, *The NURBS Book*).

    Args:
        degree: p.
        knots: knot vector, shape (n + p + 1,).
        points: control points, shape (n, m, D), any layout.
        new: knots to insert, sorted, inside the domain, shape (r + 1,).
        out_knots: filled, shape (n + p + r + 2,).
        out: filled, shape (n + r + 1, m, D), any layout, except its rows
            ``[0, a - p + 1)`` and ``[b + r, n + r + 1)`` (``a``, ``b`` the
            insertion spans of the first and last new knot): those are the
            input's rows ``[0, a - p + 1)`` and ``[b - 1, n)``, for the caller
            to copy.
    """
    p = degree
    n = points.shape[0]
    r = new.shape[0] - 1
    m_last = n + p
    a = np.searchsorted(knots, new[0], side="right") - 1
    b = np.searchsorted(knots, new[r], side="right")
    # rows below a - p + 1 and from b - 1 on are copied by the caller (plain
    # block copies, fast whatever the layout); the rest is A5.4's
    for j in range(a + 1):
        out_knots[j] = knots[j]
    for j in range(b + p, m_last + 1):
        out_knots[j + r + 1] = knots[j]
    i = b + p - 1
    k = b + p + r
    for j in range(r, -1, -1):
        while new[j] <= knots[i] and i > a:
            out[k - p - 1] = points[i - p - 1]
            out_knots[k] = knots[i]
            k -= 1
            i -= 1
        out[k - p - 1] = out[k - p]
        for ell in range(1, p + 1):
            ind = k - p + ell
            alpha = out_knots[k + ell] - new[j]
            if alpha == 0.0:
                out[ind - 1] = out[ind]
            else:
                alpha = alpha / (out_knots[k + ell] - knots[i - p + ell])
                out[ind - 1] = alpha * out[ind - 1] + (1.0 - alpha) * out[ind]
        out_knots[k] = new[j]
        k -= 1


@njit(cache=True, nogil=True)
def differing(
    target: FloatArray,
    source: FloatArray,
    rows: np.ndarray,
    cols: np.ndarray,
    out: np.ndarray,
) -> int:
    """Mark the target control points that differ from the source ones they map to.

    ``target`` is (n, m, D), ``source`` (n', m', D); ``rows[i]`` / ``cols[j]``
    give the source row / column of target row i / column j, or -1 (then the
    point is not compared and not marked). ``out`` (n, m) receives the marks;
    returns how many.
    """
    count = 0
    for i in range(target.shape[0]):
        si = rows[i]
        for j in range(target.shape[1]):
            sj = cols[j]
            hit = False
            if si >= 0 and sj >= 0:
                for d in range(target.shape[2]):
                    if target[i, j, d] != source[si, sj, d]:
                        hit = True
                        break
            out[i, j] = hit
            if hit:
                count += 1
    return count


@njit(cache=True, nogil=True)
def sample_basis(
    ts: FloatArray,
    knots: FloatArray,
    degree: int,
    n_control: int,
    spans: np.ndarray,
    values: FloatArray,
) -> None:
    """Span and the non-zero basis functions with first derivatives at each sample.

    ``spans[k]`` is the span of ``ts[k]`` (:func:`find_span`); ``values[k, 0, j]``
    is N_{span-p+j}(t) and ``values[k, 1, j]`` its derivative. ``ts`` must lie in
    the domain.
    """
    out = np.empty((2, degree + 1))
    for k in range(ts.shape[0]):
        span = find_span(ts[k], knots, degree, n_control)
        ders_basis(span, ts[k], degree, 1, knots, out)
        spans[k] = span
        for r in range(2):
            for j in range(degree + 1):
                values[k, r, j] = out[r, j]


@njit(cache=True, nogil=True)
def grid_points(
    net: FloatArray,
    spans_u: np.ndarray,
    bu: FloatArray,
    spans_v: np.ndarray,
    bv: FloatArray,
    rows: np.ndarray,
    cols: np.ndarray,
    out: FloatArray,
) -> None:
    """Points of a polynomial net at the grid samples ``rows`` x ``cols`` into ``out``.

    ``net`` is (n_u, n_v, D); ``spans_*`` and ``b*`` come from
    :func:`sample_basis`; ``out`` is (N_u, N_v, D), only the listed samples
    are written. Each reads the (p+1)(q+1) control points over it.
    """
    p = bu.shape[2] - 1
    q = bv.shape[2] - 1
    dim = net.shape[2]
    for a in rows:
        iu = spans_u[a] - p
        for b in cols:
            jv = spans_v[b] - q
            for d in range(dim):
                acc = 0.0
                for k in range(p + 1):
                    part = 0.0
                    for m in range(q + 1):
                        part += bv[b, 0, m] * net[iu + k, jv + m, d]
                    acc += bu[a, 0, k] * part
                out[a, b, d] = acc


@njit(cache=True, nogil=True)
def gather_grid(
    source: FloatArray,
    rows: np.ndarray,
    cols: np.ndarray,
    at_rows: np.ndarray,
    at_cols: np.ndarray,
    out: FloatArray,
) -> None:
    """``out[at_rows[a], at_cols[b]] = source[rows[a], cols[b]]`` for every a, b."""
    dim = source.shape[2]
    for a in range(rows.shape[0]):
        i, k = rows[a], at_rows[a]
        for b in range(cols.shape[0]):
            j, m = cols[b], at_cols[b]
            for d in range(dim):
                out[k, m, d] = source[i, j, d]
