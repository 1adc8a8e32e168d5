"""Compiled line-crossing kernels for 2-D curves (numba, ``cache=True``, ``nogil``).

The signed distance of C(t) from the line, times the weight, is a scalar
polynomial spline whose coefficients are those of the control points. Spans
whose control points lie strictly on one side of the line (or beyond the
segment's ends) are culled by the strong convex hull property; the rest are
converted to Bezier form and their roots isolated by the variation-diminishing
property (one sign change in the Bernstein coefficients means one simple
root, solved by safeguarded Newton), with de Casteljau subdivision where that
does not yet hold. The surface kernel (``_isect_surface_kernels``) shares the
Bernstein helpers and the duplicate filter. Inputs are assumed validated by
``_intersect``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.forms._kernels import curve_ders_into, curve_work_size
from visurf.typing import FloatArray

#: Relative tolerance (of the form's size) for "on the line" and for duplicates.
LINE_TOL_REL = 1e-12
#: Smallest local parameter interval a curve root search subdivides to.
MIN_INTERVAL = 1e-13
#: Local-parameter gap that separates two runs of touching leaves (two touches).
TOUCH_GAP = 1e-4
#: Points sampled across a touching leaf to place the touch where |distance| is least.
TOUCH_SAMPLES = 8


@njit(cache=True, nogil=True)
def _bernstein(c: FloatArray, x: float, b: FloatArray) -> tuple[float, float]:
    """Value and derivative at x in [0, 1] of the Bernstein polynomial with coefficients c.

    ``b`` is scratch of c's length.
    """
    p = c.shape[0] - 1
    b[:] = c
    deriv = 0.0
    for r in range(1, p + 1):
        if r == p:
            deriv = p * (b[1] - b[0])
        for i in range(p - r + 1):
            b[i] = (1.0 - x) * b[i] + x * b[i + 1]
    if p == 1:
        deriv = c[1] - c[0]
    return b[0], deriv


@njit(cache=True, nogil=True)
def _simple_root(c: FloatArray, b: FloatArray) -> float:
    """The one root in [0, 1] of a Bernstein polynomial with c[0] * c[-1] < 0."""
    lo = 0.0
    hi = 1.0
    f_lo = c[0]
    x = c[0] / (c[0] - c[-1])  # secant through the ends
    for _ in range(100):
        f, df = _bernstein(c, x, b)
        if f == 0.0:
            return x
        if (f < 0.0) == (f_lo < 0.0):
            lo = x
            f_lo = f
        else:
            hi = x
        step = -f / df if df != 0.0 else 0.0
        xn = x + step
        if df == 0.0 or xn <= lo or xn >= hi:
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-16 or hi - lo <= 1e-16:
            return xn
        x = xn
    return x


@njit(cache=True, nogil=True)
def _split(c: FloatArray, left: FloatArray, right: FloatArray, b: FloatArray) -> None:
    """de Casteljau split of Bernstein coefficients c at 1/2 (``b``: scratch)."""
    p = c.shape[0] - 1
    b[:] = c
    left[0] = b[0]
    right[p] = b[p]
    for r in range(1, p + 1):
        for i in range(p - r + 1):
            b[i] = 0.5 * (b[i] + b[i + 1])
        left[r] = b[0]
        right[p - r] = b[p - r]


@njit(cache=True, nogil=True)
def _record_curve(
    t: float,
    degree: int,
    knots: FloatArray,
    cpw: FloatArray,
    rational: bool,
    origin: FloatArray,
    direction: FloatArray,
    s_max: float,
    tol_s: float,
    point: FloatArray,
    work: FloatArray,
    out: FloatArray,
    count: int,
) -> int:
    if count >= out.shape[0]:
        return count
    curve_ders_into(t, degree, knots, cpw, 0, rational, point, work)
    l2 = direction[0] * direction[0] + direction[1] * direction[1]
    s = ((point[0, 0] - origin[0]) * direction[0] + (point[0, 1] - origin[1]) * direction[1]) / l2
    if s < -tol_s or s > s_max + tol_s:
        return count
    out[count, 0] = t
    out[count, 1] = min(max(s, 0.0), s_max)
    out[count, 2] = point[0, 0]
    out[count, 3] = point[0, 1]
    return count + 1


@njit(cache=True, nogil=True)
def curve_line_crossings(
    degree: int,
    knots: FloatArray,
    cpw: FloatArray,
    rational: bool,
    origin: FloatArray,
    direction: FloatArray,
    s_max: float,
    ops: FloatArray,
    out: FloatArray,
) -> int:
    """Crossings of a 2-D curve with the line O + s d, 0 <= s <= s_max.

    Args:
        cpw: homogeneous control points, shape (n, 3).
        origin, direction: O and d, shape (2,); s is measured in units of |d|.
        s_max: 1 for a segment (d = end - start), inf for a ray.
        ops: Bezier extraction operators per span (``_kernels.bezier_operators``).
        out: shape (cap, 4), filled with rows (t, s, x, y) sorted by t,
            duplicates (the same point twice) removed.

    Returns:
        The number of crossings written (capped by the outputs' length).
    """
    p = degree
    n = cpw.shape[0]
    length = np.sqrt(direction[0] * direction[0] + direction[1] * direction[1])
    nx = -direction[1] / length
    ny = direction[0] / length
    size = 0.0
    for i in range(n):
        x = cpw[i, 0] / cpw[i, 2] - origin[0]
        y = cpw[i, 1] / cpw[i, 2] - origin[1]
        size = max(size, np.sqrt(x * x + y * y))
    tol = LINE_TOL_REL * max(size, 1e-300)
    tol_s = tol / length
    inv_l2 = 1.0 / (length * length)
    # weighted signed distances: the coefficients of w(t) * dist(C(t), line)
    coef = np.empty((n, 1))
    wmax = 0.0
    for i in range(n):
        coef[i, 0] = nx * cpw[i, 0] + ny * cpw[i, 1] - (nx * origin[0] + ny * origin[1]) * cpw[i, 2]
        wmax = max(wmax, cpw[i, 2])
    tol_h = tol * wmax
    scratch = np.empty(p + 1)
    c = np.empty(p + 1)
    cap = 2 * 64
    stack = np.empty((cap, p + 1))
    stack_a = np.empty(cap)
    stack_b = np.empty(cap)
    point = np.empty((1, 2))
    work = np.empty(curve_work_size(p, 0, 3))
    count = 0
    last = n - 1
    for j in range(p, last + 1):
        a = knots[j]
        b = knots[j + 1]
        if not a < b:
            continue
        # strong convex hull: the span lies in the hull of P_{j-p..j}
        pos = False
        neg = False
        below = False
        above = False
        for i in range(j - p, j + 1):
            inv_w = 1.0 / cpw[i, 2]
            f = coef[i, 0] * inv_w
            pos = pos or f >= -tol
            neg = neg or f <= tol
            s = (
                (cpw[i, 0] * inv_w - origin[0]) * direction[0]
                + (cpw[i, 1] * inv_w - origin[1]) * direction[1]
            ) * inv_l2
            below = below or s <= s_max + tol_s
            above = above or s >= -tol_s
        if not (pos and neg and below and above):
            continue
        op = ops[j - p]
        for r in range(p + 1):
            acc = 0.0
            for i in range(p + 1):
                acc += op[r, i] * coef[j - p + i, 0]
            stack[0, r] = acc
        stack_a[0] = 0.0
        stack_b[0] = 1.0
        top = 1
        touch_h = -1.0
        touch_t = a
        touch_end = 0.0
        while top > 0:
            top -= 1
            c[:] = stack[top]
            xa = stack_a[top]
            xb = stack_b[top]
            cmin = c.min()
            cmax = c.max()
            if cmin > tol_h or cmax < -tol_h:
                continue
            flat = cmax <= tol_h and cmin >= -tol_h
            if flat and xb - xa > TOUCH_GAP:
                # the piece runs along the line: report its ends
                count = _record_curve(
                    a + xa * (b - a), p, knots, cpw, rational, origin, direction, s_max,
                    tol_s, point, work, out, count,
                )  # fmt: skip
                count = _record_curve(
                    a + xb * (b - a), p, knots, cpw, rational, origin, direction, s_max,
                    tol_s, point, work, out, count,
                )  # fmt: skip
                continue
            changes = 0
            prev = 0.0
            for i in range(p + 1):
                if abs(c[i]) > tol_h:
                    if prev != 0.0 and (c[i] < 0.0) != (prev < 0.0):
                        changes += 1
                    prev = c[i]
            if changes == 1 and abs(c[0]) > tol_h and abs(c[p]) > tol_h and c[0] * c[p] < 0.0:
                x = _simple_root(c, scratch)
                count = _record_curve(
                    a + (xa + x * (xb - xa)) * (b - a), p, knots, cpw, rational, origin,
                    direction, s_max, tol_s, point, work, out, count,
                )  # fmt: skip
                continue
            if flat or xb - xa <= MIN_INTERVAL or top + 2 > cap:
                # a touching (double) root: the leaves near it within tolerance form
                # one run; keep the leaf where |h| is least
                value = np.inf
                x_touch = 0.5
                for step in range(TOUCH_SAMPLES + 1):
                    x = step / TOUCH_SAMPLES
                    h, _ = _bernstein(c, x, scratch)
                    if abs(h) < value:
                        value = abs(h)
                        x_touch = x
                if value <= tol_h:
                    if touch_h >= 0.0 and xa - touch_end > TOUCH_GAP:
                        count = _record_curve(
                            touch_t, p, knots, cpw, rational, origin, direction, s_max,
                            tol_s, point, work, out, count,
                        )  # fmt: skip
                        touch_h = -1.0
                    if touch_h < 0.0 or value < touch_h:
                        touch_h = value
                        touch_t = a + (xa + x_touch * (xb - xa)) * (b - a)
                    touch_end = xb
                continue
            mid = 0.5 * (xa + xb)
            # push the right half first so the left one is searched first
            _split(c, stack[top + 1], stack[top], scratch)
            stack_a[top] = mid
            stack_b[top] = xb
            stack_a[top + 1] = xa
            stack_b[top + 1] = mid
            top += 2
        if touch_h >= 0.0:
            count = _record_curve(
                touch_t, p, knots, cpw, rational, origin, direction, s_max, tol_s, point,
                work, out, count,
            )  # fmt: skip
    return _dedupe_rows(out, count, 0, 2, 1e-9 * max(size, 1e-300))


@njit(cache=True, nogil=True)
def _dedupe_rows(out: FloatArray, count: int, key: int, first: int, gap: float) -> int:
    """Sort rows by column ``key``; drop rows whose point repeats an earlier one.

    The point of a row is its columns from ``first`` on: curve rows are
    (t, s, x, y) with ``first`` = 2, surface rows (u, v, s, x, y, z) with 3.
    """
    for i in range(1, count):
        row = out[i].copy()
        j = i - 1
        while j >= 0 and out[j, key] > row[key]:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = row
    kept = 0
    for i in range(count):
        dup = False
        for m in range(kept):
            d2 = 0.0
            for c in range(first, out.shape[1]):
                d2 += (out[i, c] - out[m, c]) ** 2
            if d2 <= gap * gap:
                dup = True
                break
        if not dup:
            out[kept] = out[i]
            kept += 1
    return kept
