"""Compiled knot removal over a window of a control net (numba, ``cache=True``).

See :mod:`visurf.forms._removal` for the method and the bounds. The kernel
works in place on a copy of a few rows of the net (the window around the
region being compacted), so its cost does not depend on the size of the net.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from visurf.forms._types import FloatArray


@njit(cache=True, nogil=True)
def _try_remove(
    knots: FloatArray,
    pts: FloatArray,
    degree: int,
    r: int,
    s: int,
    rational: bool,
    centre: FloatArray,
    radius: float,
    w_floor: float,
    temp: FloatArray,
    bound: FloatArray,
) -> bool:
    """Remove one copy of ``knots[r]`` into ``temp`` and bound the move per column.

    ``temp[k]`` receives new point ``first - 1 + k`` (``first = r - p``) for
    k = 0 .. ``last - first + 1``; ``bound[c]`` the move of column c.
    Returns False when a rational removal gives a non-positive weight.
    """
    p = degree
    u = knots[r]
    first = r - p
    last = r - s
    count = last - first
    m = pts.shape[1]
    dim = pts.shape[2]
    for c in range(m):
        for d in range(dim):
            temp[0, c, d] = pts[first - 1, c, d]
            temp[count + 1, c, d] = pts[last + 1, c, d]
    left = (count + 1) // 2
    for k in range(1, left + 1):
        i = first + k - 1
        a = (u - knots[i]) / (knots[i + p + 1] - knots[i])
        for c in range(m):
            for d in range(dim):
                temp[k, c, d] = (pts[i, c, d] - (1.0 - a) * temp[k - 1, c, d]) / a
    for k in range(count, left, -1):
        i = first + k
        a = (u - knots[i]) / (knots[i + p + 1] - knots[i])
        for c in range(m):
            for d in range(dim):
                temp[k, c, d] = (pts[i, c, d] - a * temp[k + 1, c, d]) / (1.0 - a)
    w_min = w_floor
    if rational:
        for k in range(1, count + 1):
            for c in range(m):
                w = temp[k, c, dim - 1]
                if not w > 0.0:
                    return False
                w_min = min(w_min, w)
        for i in range(pts.shape[0]):
            for c in range(m):
                w_min = min(w_min, pts[i, c, dim - 1])
    for c in range(m):
        bound[c] = 0.0
    # insert the knot back (A5.1) and compare with the points before
    for k in range(count + 1):
        i = first + k
        a = (u - knots[i]) / (knots[i + p + 1] - knots[i])
        for c in range(m):
            if rational:
                dw = a * temp[k + 1, c, dim - 1] + (1.0 - a) * temp[k, c, dim - 1]
                dw -= pts[i, c, dim - 1]
                sq = 0.0
                for d in range(dim - 1):
                    dd = a * temp[k + 1, c, d] + (1.0 - a) * temp[k, c, d] - pts[i, c, d]
                    dd -= dw * centre[d]
                    sq += dd * dd
                move = (math.sqrt(sq) + radius * abs(dw)) / w_min
            else:
                sq = 0.0
                for d in range(dim):
                    dd = a * temp[k + 1, c, d] + (1.0 - a) * temp[k, c, d] - pts[i, c, d]
                    sq += dd * dd
                move = math.sqrt(sq)
            if not move <= bound[c]:  # NaN propagates
                bound[c] = move
    return True


@njit(cache=True, nogil=True)
def remove_pass(
    knots: FloatArray,
    pts: FloatArray,
    degree: int,
    lo: float,
    hi: float,
    only: float,
    max_times: int,
    inside: np.ndarray,
    budgets: FloatArray,
    rational: bool,
    centre: FloatArray,
    radius: float,
    w_floor: float,
) -> tuple[int, int, int]:
    """Remove, in place, every knot in (lo, hi) that fits the budgets.

    Args:
        knots: the window's knots, shape (L,); ``knots[i] .. knots[i+p+1]``
            is the support of window row i.
        pts: the window's rows, shape (W, m, D) with L = W + p + 1; rows
            beyond the new count are garbage on return.
        degree: p.
        lo: lower end of the support the changed rows must stay in.
        hi: upper end.
        only: try this knot value only (NaN: every knot in (lo, hi)).
        max_times: most copies of one value to remove.
        inside: per column, whether its bound counts against ``budgets[0]``
            (else ``budgets[1]``), shape (m,).
        budgets: ``[in_left, out_left]``, decreased by what is used.
        rational: whether the last coordinate is a weight (homogeneous rows).
        centre: centre for the rational bound, shape (D - 1,) (unused otherwise).
        radius: the control points' radius about ``centre``.
        w_floor: the smallest weight of the whole form (inf when polynomial).

    Returns:
        ``(knots_left, rows_left, removed)``.
    """
    p = degree
    n_knots = knots.shape[0]
    rows = pts.shape[0]
    m = pts.shape[1]
    temp = np.empty((p + 2, m, pts.shape[2]))
    bound = np.empty(m)
    removed = 0
    pos = p + 1
    while pos < n_knots - p - 1:
        t = knots[pos]
        if not (lo < t < hi) or (not math.isnan(only) and t != only):
            pos += 1
            continue
        times = 0
        while times < max_times:
            r = pos
            while r + 1 < n_knots and knots[r + 1] == t:
                r += 1
            start = pos
            s = r - start + 1
            first = r - p
            last = r - s
            if first < 1 or last + 1 > rows - 1 or s > p:
                break
            if knots[first] < lo or knots[last + p + 1] > hi:
                break
            if not _try_remove(knots, pts, p, r, s, rational, centre, radius, w_floor, temp, bound):
                break
            worst_in = 0.0
            worst_out = 0.0
            finite = True
            for c in range(m):
                if not math.isfinite(bound[c]):
                    finite = False
                if inside[c]:
                    worst_in = max(worst_in, bound[c])
                else:
                    worst_out = max(worst_out, bound[c])
            if not finite or worst_in > budgets[0] or worst_out > budgets[1]:
                break
            budgets[0] -= worst_in
            budgets[1] -= worst_out
            # rows first .. last become temp[1 .. count]: one row fewer
            count = last - first
            for k in range(count):
                pts[first + k] = temp[k + 1]
            for i in range(last, rows - 1):
                pts[i] = pts[i + 1]
            rows -= 1
            for i in range(r, n_knots - 1):
                knots[i] = knots[i + 1]
            n_knots -= 1
            removed += 1
            times += 1
            if s == 1:
                break
        # next distinct value
        while pos < n_knots and knots[pos] == t:
            pos += 1
    return n_knots, rows, removed
