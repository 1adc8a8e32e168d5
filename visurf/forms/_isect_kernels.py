"""Compiled line-crossing kernels (numba, ``cache=True``, ``nogil``).

Curves (2-D): the signed distance of C(t) from the line, times the weight,
is a scalar polynomial spline whose coefficients are those of the control
points. Spans whose control points lie strictly on one side of the line (or
beyond the segment's ends) are culled by the strong convex hull property;
the rest are converted to Bezier form and their roots isolated by the
variation-diminishing property (one sign change in the Bernstein
coefficients means one simple root, solved by safeguarded Newton), with
de Casteljau subdivision where that does not yet hold.

Surfaces (3-D): the line is the meet of two planes; a span patch survives
only if its control net straddles both planes and overlaps the segment's
extent. Surviving patches are converted to Bezier form and subdivided (with
the same culling) to small leaves, each refined by Newton on
S(u, v) = O + s d. Inputs are assumed validated by ``_intersect``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.forms._kernels import (
    curve_ders_into,
    curve_work_size,
    surface_ders2_into,
    surface_work_size,
)
from visurf.forms._types import FloatArray

#: Relative tolerance (of the form's size) for "on the line" and for duplicates.
LINE_TOL_REL = 1e-12
#: Smallest local parameter interval a curve root search subdivides to.
MIN_INTERVAL = 1e-13
#: Local-parameter gap that separates two runs of touching leaves (two touches).
TOUCH_GAP = 1e-4
#: Points sampled across a touching leaf to place the touch where |distance| is least.
TOUCH_SAMPLES = 8
#: Subdivision depth of a surface Bezier patch before Newton takes over.
SURFACE_LEAF_DEPTH = 2
#: Newton iterations for a surface crossing.
SURFACE_NEWTON_ITERS = 30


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
def _patch_straddles(
    net: FloatArray,
    origin: FloatArray,
    n1: FloatArray,
    n2: FloatArray,
    direction: FloatArray,
    s_max: float,
    tol: float,
    tol_s: float,
) -> bool:
    """Whether a homogeneous net's hull may meet the segment (both planes, s-range)."""
    inv_l2 = 1.0 / (direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2)
    pos1 = neg1 = pos2 = neg2 = below = above = False
    for i in range(net.shape[0]):
        for j in range(net.shape[1]):
            inv_w = 1.0 / net[i, j, 3]
            x = net[i, j, 0] * inv_w - origin[0]
            y = net[i, j, 1] * inv_w - origin[1]
            z = net[i, j, 2] * inv_w - origin[2]
            f1 = n1[0] * x + n1[1] * y + n1[2] * z
            f2 = n2[0] * x + n2[1] * y + n2[2] * z
            s = (direction[0] * x + direction[1] * y + direction[2] * z) * inv_l2
            pos1 = pos1 or f1 >= -tol
            neg1 = neg1 or f1 <= tol
            pos2 = pos2 or f2 >= -tol
            neg2 = neg2 or f2 <= tol
            below = below or s <= s_max + tol_s
            above = above or s >= -tol_s
    return pos1 and neg1 and pos2 and neg2 and below and above


@njit(cache=True, nogil=True)
def _segment_meets_box(
    box: FloatArray,
    origin: FloatArray,
    direction: FloatArray,
    inv_direction: FloatArray,
    s_max: float,
    tol: float,
) -> bool:
    """Slab test: does O + s d, 0 <= s <= s_max, meet the box grown by ``tol``?

    ``inv_direction`` holds 1 / d per axis (unused where d is 0).
    """
    lo = 0.0
    hi = s_max
    for c in range(3):
        b0 = box[c] - tol
        b1 = box[3 + c] + tol
        if direction[c] == 0.0:
            if origin[c] < b0 or origin[c] > b1:
                return False
            continue
        t0 = (b0 - origin[c]) * inv_direction[c]
        t1 = (b1 - origin[c]) * inv_direction[c]
        if t0 > t1:
            t0, t1 = t1, t0
        lo = max(lo, t0)
        hi = min(hi, t1)
        if lo > hi:
            return False
    return True


@njit(cache=True, nogil=True)
def _split_patch(
    net: FloatArray, axis: int, left: FloatArray, right: FloatArray, scratch: FloatArray
) -> None:
    """de Casteljau split of a Bezier patch at 1/2 along ``axis`` (0 = u, 1 = v).

    ``scratch`` has shape (4, max(p, q) + 1).
    """
    mu, mv, dh = net.shape
    if axis == 0:
        row = scratch[0, :mu]
        lo = scratch[1, :mu]
        hi = scratch[2, :mu]
        b = scratch[3, :mu]
        for j in range(mv):
            for c in range(dh):
                for i in range(mu):
                    row[i] = net[i, j, c]
                _split(row, lo, hi, b)
                for i in range(mu):
                    left[i, j, c] = lo[i]
                    right[i, j, c] = hi[i]
    else:
        col = scratch[0, :mv]
        lo = scratch[1, :mv]
        hi = scratch[2, :mv]
        b = scratch[3, :mv]
        for i in range(mu):
            for c in range(dh):
                for j in range(mv):
                    col[j] = net[i, j, c]
                _split(col, lo, hi, b)
                for j in range(mv):
                    left[i, j, c] = lo[j]
                    right[i, j, c] = hi[j]


@njit(cache=True, nogil=True)
def _det3(a: FloatArray, col: int, rhs: FloatArray) -> float:
    """Determinant of ``a`` (3x3) with column ``col`` replaced by ``rhs`` (col = -1: none)."""
    m00 = rhs[0] if col == 0 else a[0, 0]
    m10 = rhs[1] if col == 0 else a[1, 0]
    m20 = rhs[2] if col == 0 else a[2, 0]
    m01 = rhs[0] if col == 1 else a[0, 1]
    m11 = rhs[1] if col == 1 else a[1, 1]
    m21 = rhs[2] if col == 1 else a[2, 1]
    m02 = rhs[0] if col == 2 else a[0, 2]
    m12 = rhs[1] if col == 2 else a[1, 2]
    m22 = rhs[2] if col == 2 else a[2, 2]
    return (
        m00 * (m11 * m22 - m12 * m21)
        - m01 * (m10 * m22 - m12 * m20)
        + m02 * (m10 * m21 - m11 * m20)
    )


@njit(cache=True, nogil=True)
def _solve3(m: FloatArray, rhs: FloatArray, out: FloatArray) -> bool:
    """Solve the 3x3 system m x = rhs by Cramer's rule; False if singular."""
    det = _det3(m, -1, rhs)
    scale = np.abs(m).max()
    if abs(det) <= 1e-14 * scale * scale * scale:
        return False
    for k in range(3):
        out[k] = _det3(m, k, rhs) / det
    return True


@njit(cache=True, nogil=True)
def _surface_newton_line(
    box: FloatArray,
    domain: FloatArray,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    origin: FloatArray,
    direction: FloatArray,
    tol: float,
    result: FloatArray,
    ders: FloatArray,
    jac: FloatArray,
    work: FloatArray,
) -> bool:
    """Newton on S(u, v) - O - s d = 0 from the centre of ``box`` (u0, u1, v0, v1).

    Returns True (with u, v, s, x, y, z in ``result``) for a root inside the box.
    ``ders`` (6, 3), ``jac`` (5, 3) and ``work`` (:func:`surface_work_size`) are scratch.
    """
    rhs = jac[3]
    step = jac[4]
    u = 0.5 * (box[0] + box[1])
    v = 0.5 * (box[2] + box[3])
    surface_ders2_into(u, v, degree_u, degree_v, knots_u, knots_v, cpw, rational, ders, work)
    l2 = direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2
    s = 0.0
    for c in range(3):
        s += (ders[0, c] - origin[c]) * direction[c]
    s /= l2
    converged = False
    for _ in range(SURFACE_NEWTON_ITERS):
        err = 0.0
        for c in range(3):
            rhs[c] = -(ders[0, c] - origin[c] - s * direction[c])
            err = max(err, abs(rhs[c]))
            jac[c, 0] = ders[1, c]
            jac[c, 1] = ders[2, c]
            jac[c, 2] = -direction[c]
        if err <= tol:
            converged = True
            break
        if not _solve3(jac[:3], rhs, step):
            break
        u = min(max(u + step[0], domain[0]), domain[1])
        v = min(max(v + step[1], domain[2]), domain[3])
        s += step[2]
        # a root this far outside the leaf belongs to (and is found by) another leaf
        wu = box[1] - box[0]
        wv = box[3] - box[2]
        if u < box[0] - wu or u > box[1] + wu or v < box[2] - wv or v > box[3] + wv:
            return False
        surface_ders2_into(u, v, degree_u, degree_v, knots_u, knots_v, cpw, rational, ders, work)
    if not converged:
        return False
    du = 1e-9 * (box[1] - box[0])
    dv = 1e-9 * (box[3] - box[2])
    if u < box[0] - du or u > box[1] + du or v < box[2] - dv or v > box[3] + dv:
        return False
    result[0] = u
    result[1] = v
    result[2] = s
    result[3] = ders[0, 0]
    result[4] = ders[0, 1]
    result[5] = ders[0, 2]
    return True


@njit(cache=True, nogil=True)
def surface_line_crossings(
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    origin: FloatArray,
    direction: FloatArray,
    s_max: float,
    boxes_in: FloatArray,
    bounds: FloatArray,
    ops_u: FloatArray,
    ops_v: FloatArray,
    out: FloatArray,
) -> int:
    """Crossings of a 3-D surface with the line O + s d, 0 <= s <= s_max.

    Args:
        cpw: homogeneous control net, shape (n_u, n_v, 4).
        boxes_in: bounding boxes of each span patch's control points, shape
            (n_u - p, n_v - q, 6) as (min xyz, max xyz), indexed by
            (span_u - p, span_v - q); a slab test against them culls first.
        bounds: the box of the whole control net, shape (6,).
        ops_u, ops_v: Bezier extraction operators per span in u and v.
        origin, direction: O and d, shape (3,); s is measured in units of |d|.
        s_max: 1 for a segment (d = end - start), inf for a ray.
        out: shape (cap, 6), rows (u, v, s, x, y, z), filled sorted by s with
            duplicates removed.

    Returns:
        The number of crossings written (capped by ``out``'s length).
    """
    p = degree_u
    q = degree_v
    n_u, n_v = cpw.shape[0], cpw.shape[1]
    length = np.sqrt(direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2)
    dhat = direction / length
    # two unit normals of planes meeting in the line
    k = (
        0
        if abs(dhat[0]) <= abs(dhat[1]) and abs(dhat[0]) <= abs(dhat[2])
        else (1 if abs(dhat[1]) <= abs(dhat[2]) else 2)
    )
    axis = np.zeros(3)
    axis[k] = 1.0
    n1 = np.cross(dhat, axis)
    n1 /= np.sqrt(n1[0] ** 2 + n1[1] ** 2 + n1[2] ** 2)
    n2 = np.cross(dhat, n1)
    # size: farthest corner of the whole control net's box from the origin
    size = 0.0
    for corner in range(8):
        d2 = 0.0
        for c in range(3):
            x = (bounds[3 + c] if (corner >> c) & 1 else bounds[c]) - origin[c]
            d2 += x * x
        size = max(size, np.sqrt(d2))
    inv_direction = np.zeros(3)
    for c in range(3):
        if direction[c] != 0.0:
            inv_direction[c] = 1.0 / direction[c]
    tol = LINE_TOL_REL * max(size, 1e-300)
    tol_s = tol / length
    newton_tol = 1e-10 * max(size, 1e-300)
    domain = np.array([knots_u[p], knots_u[n_u], knots_v[q], knots_v[n_v]])
    cap = 4 * SURFACE_LEAF_DEPTH + 8
    stack = np.empty((cap, p + 1, q + 1, 4))
    boxes = np.empty((cap, 4))
    depth = np.empty(cap, dtype=np.int64)
    tmp = np.empty((p + 1, q + 1, 4))
    result = np.empty(6)
    ders = np.empty((6, 3))
    jac = np.empty((5, 3))
    work = np.empty(surface_work_size(p, q, 4))
    split_scratch = np.empty((4, max(p, q) + 1))
    box = np.empty(4)
    net = np.empty((p + 1, q + 1, 4))
    count = 0
    for su in range(p, n_u):
        if not knots_u[su] < knots_u[su + 1]:
            continue
        for sv in range(q, n_v):
            if not knots_v[sv] < knots_v[sv + 1]:
                continue
            if not _segment_meets_box(
                boxes_in[su - p, sv - q], origin, direction, inv_direction, s_max, tol
            ):
                continue
            local = cpw[su - p : su + 1, sv - q : sv + 1]
            if not _patch_straddles(local, origin, n1, n2, direction, s_max, tol, tol_s):
                continue
            # Bezier form of the span patch: Ou @ local @ Ov^T per coordinate
            opu = ops_u[su - p]
            opv = ops_v[sv - q]
            for k in range(p + 1):
                for j in range(q + 1):
                    for c in range(4):
                        acc = 0.0
                        for i in range(p + 1):
                            acc += opu[k, i] * local[i, j, c]
                        tmp[k, j, c] = acc
            for k in range(p + 1):
                for m in range(q + 1):
                    for c in range(4):
                        acc = 0.0
                        for j in range(q + 1):
                            acc += opv[m, j] * tmp[k, j, c]
                        stack[0, k, m, c] = acc
            boxes[0, 0] = knots_u[su]
            boxes[0, 1] = knots_u[su + 1]
            boxes[0, 2] = knots_v[sv]
            boxes[0, 3] = knots_v[sv + 1]
            depth[0] = 0
            top = 1
            while top > 0:
                top -= 1
                if depth[top] > 0 and not _patch_straddles(
                    stack[top], origin, n1, n2, direction, s_max, tol, tol_s
                ):
                    continue
                box[:] = boxes[top]
                if depth[top] >= 2 * SURFACE_LEAF_DEPTH or top + 2 > cap:
                    found = count < out.shape[0] and _surface_newton_line(
                        box, domain, p, q, knots_u, knots_v, cpw, rational, origin,
                        direction, newton_tol, result, ders, jac, work,
                    )  # fmt: skip
                    if found and -tol_s <= result[2] <= s_max + tol_s:
                        out[count, :] = result
                        out[count, 2] = min(max(result[2], 0.0), s_max)
                        count += 1
                    continue
                net[:] = stack[top]
                axis_split = depth[top] % 2
                d_next = depth[top] + 1
                _split_patch(net, axis_split, stack[top + 1], stack[top], split_scratch)
                if axis_split == 0:
                    mid = 0.5 * (box[0] + box[1])
                    boxes[top, 0] = mid
                    boxes[top, 1] = box[1]
                    boxes[top + 1, 0] = box[0]
                    boxes[top + 1, 1] = mid
                    boxes[top, 2:] = box[2:]
                    boxes[top + 1, 2:] = box[2:]
                else:
                    mid = 0.5 * (box[2] + box[3])
                    boxes[top, :2] = box[:2]
                    boxes[top + 1, :2] = box[:2]
                    boxes[top, 2] = mid
                    boxes[top, 3] = box[3]
                    boxes[top + 1, 2] = box[2]
                    boxes[top + 1, 3] = mid
                depth[top] = d_next
                depth[top + 1] = d_next
                top += 2
    return _dedupe_rows(out, count, 2, 3, 1e-9 * max(size, 1e-300))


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
