"""Compiled knot removal over a window of a control net (numba, ``cache=True``).

See :mod:`visurf.forms._removal` for the method and the bounds. The kernel
works in place on a copy of a few rows of the net (the window around the
region being compacted), so its cost does not depend on the size of the net.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from visurf.typing import FloatArray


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
    order: np.ndarray,
    inside: np.ndarray,
    budgets: FloatArray,
) -> tuple[bool, float, float]:
    """Remove one copy of ``knots[r]`` into ``temp``, column by column, within the budgets.

    ``temp[k]`` receives new point ``first - 1 + k`` (``first = r - p``) for
    k = 0 .. ``last - first + 1``. Columns go in ``order`` (those inside the
    support first: a knot the edit needs fails there), and the attempt stops
    at the first column whose move exceeds its budget (``budgets[0]`` inside,
    ``budgets[1]`` outside). Returns ``(ok, worst inside, worst outside)``;
    not ok also when a rational removal gives a non-positive weight.
    """
    p = degree
    u = knots[r]
    first = r - p
    last = r - s
    count = last - first
    dim = pts.shape[2]
    left = (count + 1) // 2
    worst_in = 0.0
    worst_out = 0.0
    for c in order:
        for d in range(dim):
            temp[0, c, d] = pts[first - 1, c, d]
            temp[count + 1, c, d] = pts[last + 1, c, d]
        for k in range(1, left + 1):  # from the left: P_i = a_i Q_i + (1 - a_i) Q_{i-1}
            i = first + k - 1
            a = (u - knots[i]) / (knots[i + p + 1] - knots[i])
            for d in range(dim):
                temp[k, c, d] = (pts[i, c, d] - (1.0 - a) * temp[k - 1, c, d]) / a
        for k in range(count, left, -1):  # from the right
            i = first + k
            a = (u - knots[i]) / (knots[i + p + 1] - knots[i])
            for d in range(dim):
                temp[k, c, d] = (pts[i, c, d] - a * temp[k + 1, c, d]) / (1.0 - a)
        w_min = w_floor
        if rational:
            for k in range(1, count + 1):
                w = temp[k, c, dim - 1]
                if not w > 0.0:
                    return False, 0.0, 0.0
                w_min = min(w_min, w)
        move = 0.0
        for k in range(count + 1):  # insert the knot back (A5.1) and compare
            i = first + k
            a = (u - knots[i]) / (knots[i + p + 1] - knots[i])
            if rational:
                dw = a * temp[k + 1, c, dim - 1] + (1.0 - a) * temp[k, c, dim - 1]
                dw -= pts[i, c, dim - 1]
                sq = 0.0
                for d in range(dim - 1):
                    dd = a * temp[k + 1, c, d] + (1.0 - a) * temp[k, c, d] - pts[i, c, d]
                    dd -= dw * centre[d]
                    sq += dd * dd
                here = (math.sqrt(sq) + radius * abs(dw)) / w_min
            else:
                sq = 0.0
                for d in range(dim):
                    dd = a * temp[k + 1, c, d] + (1.0 - a) * temp[k, c, d] - pts[i, c, d]
                    sq += dd * dd
                here = math.sqrt(sq)
            if not here <= move:  # NaN propagates
                move = here
        if not math.isfinite(move):
            return False, 0.0, 0.0
        if inside[c]:
            if move > budgets[0]:
                return False, 0.0, 0.0
            worst_in = max(worst_in, move)
        else:
            if move > budgets[1]:
                return False, 0.0, 0.0
            worst_out = max(worst_out, move)
    return True, worst_in, worst_out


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
    order = np.concatenate((np.flatnonzero(inside), np.flatnonzero(~inside)))
    w_window = w_floor
    if rational:  # the weights near the edit bound the new form's from below
        for i in range(rows):
            for c in range(m):
                w_window = min(w_window, pts[i, c, pts.shape[2] - 1])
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
            ok, worst_in, worst_out = _try_remove(
                knots,
                pts,
                p,
                r,
                s,
                rational,
                centre,
                radius,
                w_window,
                temp,
                order,
                inside,
                budgets,
            )
            if not ok:
                break
            if rational:  # the rows written below carry these new weights
                for k in range(1, last - first + 1):
                    for c in range(m):
                        w_window = min(w_window, temp[k, c, pts.shape[2] - 1])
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
