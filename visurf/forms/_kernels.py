"""Compiled single-point kernels (numba, ``cache=True``).

numpy's per-call overhead (~100 microseconds for a handful of small array
operations) dominates single-point work such as the haptic loop's contact
queries, so those go through these scalar kernels instead. They assume
validated inputs (parameters already in the domain); the public methods of
the forms check first. Compilation happens once per machine (cached on disk)
and :func:`warm_up` triggers it outside any hot path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from visurf.typing import FloatArray


@njit(cache=True, nogil=True)
def find_span(t: float, knots: FloatArray, degree: int, n_control: int) -> int:
    """Span i with knots[i] <= t < knots[i+1], clamped to the domain's spans (A2.1)."""
    hi_value = knots[n_control]
    if t >= hi_value:
        # last non-empty span
        i = n_control - 1
        while i > degree and knots[i] >= hi_value:
            i -= 1
        return i
    if t <= knots[degree]:
        i = degree
        while knots[i + 1] <= t:
            i += 1
        return i
    low = degree
    high = n_control
    mid = (low + high) // 2
    while t < knots[mid] or t >= knots[mid + 1]:
        if t < knots[mid]:
            high = mid
        else:
            low = mid
        mid = (low + high) // 2
    return mid


@njit(cache=True, nogil=True)
def ders_basis(
    span: int, t: float, degree: int, order: int, knots: FloatArray, out: FloatArray
) -> None:
    """Fill ``out[k, j]`` with the k-th derivative of N_{span-p+j,p}(t) (A2.3).

    ``out`` has shape (order + 1, p + 1); orders above p are set to zero.
    """
    p = degree
    work = np.empty(work_size(p))
    ders_basis_into(span, t, p, order, knots, out, work)


@njit(cache=True, nogil=True)
def work_size(degree: int) -> int:
    """Length of the scratch array :func:`ders_basis_into` needs for ``degree``."""
    return (degree + 1) * (degree + 5)


@njit(cache=True, nogil=True)
def ders_basis_into(
    span: int,
    t: float,
    degree: int,
    order: int,
    knots: FloatArray,
    out: FloatArray,
    work: FloatArray,
) -> None:
    """:func:`ders_basis` without allocation: ``work`` has :func:`work_size` entries."""
    p = degree
    n = min(order, p)
    m = p + 1
    ndu = work[: m * m].reshape((m, m))
    left = work[m * m : m * m + m]
    right = work[m * m + m : m * m + 2 * m]
    a = work[m * m + 2 * m : m * m + 4 * m].reshape((2, m))
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = t - knots[span + 1 - j]
        right[j] = knots[span + j] - t
        saved = 0.0
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    for k in range(order + 1):
        for j in range(p + 1):
            out[k, j] = 0.0
    for j in range(p + 1):
        out[0, j] = ndu[j, p]
    for r in range(p + 1):
        s1 = 0
        s2 = 1
        a[0, 0] = 1.0
        for k in range(1, n + 1):
            d = 0.0
            rk = r - k
            pk = p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d += a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d += a[s2, k] * ndu[r, pk]
            out[k, r] = d
            tmp = s1
            s1 = s2
            s2 = tmp
    factor = float(p)
    for k in range(1, n + 1):
        for j in range(p + 1):
            out[k, j] *= factor
        factor *= p - k


@njit(cache=True, nogil=True)
def surface_ders1(
    u: float,
    v: float,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    out: FloatArray,
) -> None:
    """Point and first partials of a surface at (u, v).

    Args:
        cpw: homogeneous control net, shape (n_u, n_v, 4) (w = 1 if polynomial).
        out: filled with S, S_u, S_v as rows, shape (3, 3).
    """
    n_u = cpw.shape[0]
    n_v = cpw.shape[1]
    su = find_span(u, knots_u, degree_u, n_u)
    sv = find_span(v, knots_v, degree_v, n_v)
    nu = np.empty((2, degree_u + 1))
    nv = np.empty((2, degree_v + 1))
    ders_basis(su, u, degree_u, 1, knots_u, nu)
    ders_basis(sv, v, degree_v, 1, knots_v, nv)
    a = np.zeros((3, 4))  # A, A_u, A_v in homogeneous form
    for i in range(degree_u + 1):
        row = su - degree_u + i
        for j in range(degree_v + 1):
            col = sv - degree_v + j
            b00 = nu[0, i] * nv[0, j]
            b10 = nu[1, i] * nv[0, j]
            b01 = nu[0, i] * nv[1, j]
            for c in range(4):
                pc = cpw[row, col, c]
                a[0, c] += b00 * pc
                a[1, c] += b10 * pc
                a[2, c] += b01 * pc
    if rational:
        w = a[0, 3]
        for c in range(3):
            s = a[0, c] / w
            out[0, c] = s
            out[1, c] = (a[1, c] - a[1, 3] * s) / w
            out[2, c] = (a[2, c] - a[2, 3] * s) / w
    else:
        for r in range(3):
            for c in range(3):
                out[r, c] = a[r, c]


@njit(cache=True, nogil=True)
def curve_ders(
    t: float,
    degree: int,
    knots: FloatArray,
    cpw: FloatArray,
    order: int,
    rational: bool,
    out: FloatArray,
) -> None:
    """Point and derivatives of a curve at t up to ``order``.

    Args:
        cpw: homogeneous control points, shape (n, dim + 1).
        out: filled with C^(k)(t) as rows, shape (order + 1, dim).
    """
    work = np.empty(curve_work_size(degree, order, cpw.shape[1]))
    curve_ders_into(t, degree, knots, cpw, order, rational, out, work)


@njit(cache=True, nogil=True)
def curve_work_size(degree: int, order: int, dh: int) -> int:
    """Scratch length :func:`curve_ders_into` needs (dh = dim + 1)."""
    return (order + 1) * (degree + 1) + (order + 1) * dh + work_size(degree)


@njit(cache=True, nogil=True)
def curve_ders_into(
    t: float,
    degree: int,
    knots: FloatArray,
    cpw: FloatArray,
    order: int,
    rational: bool,
    out: FloatArray,
    work: FloatArray,
) -> None:
    """:func:`curve_ders` without allocation (``work``: :func:`curve_work_size` entries)."""
    n = cpw.shape[0]
    dh = cpw.shape[1]
    dim = dh - 1
    span = find_span(t, knots, degree, n)
    k1 = order + 1
    m = degree + 1
    nb = work[: k1 * m].reshape((k1, m))
    a = work[k1 * m : k1 * m + k1 * dh].reshape((k1, dh))
    ders_basis_into(span, t, degree, order, knots, nb, work[k1 * m + k1 * dh :])
    for k in range(k1):
        for c in range(dh):
            a[k, c] = 0.0
    for k in range(k1):
        for j in range(m):
            b = nb[k, j]
            for c in range(dh):
                a[k, c] += b * cpw[span - degree + j, c]
    if not rational:
        for k in range(k1):
            for c in range(dim):
                out[k, c] = a[k, c]
        return
    # A4.2: C^(k) = (A^(k) - sum_{i=1..k} binom(k,i) w^(i) C^(k-i)) / w
    for k in range(k1):
        for c in range(dim):
            val = a[k, c]
            binom = 1.0
            for i in range(1, k + 1):
                binom = binom * (k - i + 1) / i
                val -= binom * a[i, dim] * out[k - i, c]
            out[k, c] = val / a[0, dim]


@njit(cache=True, nogil=True)
def surface_ders2(
    u: float,
    v: float,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    out: FloatArray,
) -> None:
    """Point, first and second partials of a surface at (u, v) (A3.6 + A4.4).

    Args:
        cpw: homogeneous control net, shape (n_u, n_v, dim + 1).
        out: filled with S, S_u, S_v, S_uu, S_uv, S_vv as rows, shape (6, dim).
    """
    work = np.empty(surface_work_size(degree_u, degree_v, cpw.shape[2]))
    surface_ders2_into(u, v, degree_u, degree_v, knots_u, knots_v, cpw, rational, out, work)


@njit(cache=True, nogil=True)
def surface_work_size(degree_u: int, degree_v: int, dh: int) -> int:
    """Scratch length :func:`surface_ders2_into` needs (dh = dim + 1)."""
    return 3 * (degree_u + 1) + 3 * (degree_v + 1) + 6 * dh + work_size(max(degree_u, degree_v))


@njit(cache=True, nogil=True)
def surface_ders2_into(
    u: float,
    v: float,
    degree_u: int,
    degree_v: int,
    knots_u: FloatArray,
    knots_v: FloatArray,
    cpw: FloatArray,
    rational: bool,
    out: FloatArray,
    work: FloatArray,
) -> None:
    """:func:`surface_ders2` without allocation (``work``: :func:`surface_work_size`)."""
    n_u = cpw.shape[0]
    n_v = cpw.shape[1]
    dh = cpw.shape[2]
    dim = dh - 1
    su = find_span(u, knots_u, degree_u, n_u)
    sv = find_span(v, knots_v, degree_v, n_v)
    mu = degree_u + 1
    mv = degree_v + 1
    nu = work[: 3 * mu].reshape((3, mu))
    nv = work[3 * mu : 3 * mu + 3 * mv].reshape((3, mv))
    off = 3 * mu + 3 * mv
    a = work[off : off + 6 * dh].reshape((6, dh))  # A, A_u, A_v, A_uu, A_uv, A_vv
    scratch = work[off + 6 * dh :]
    ders_basis_into(su, u, degree_u, 2, knots_u, nu, scratch)
    ders_basis_into(sv, v, degree_v, 2, knots_v, nv, scratch)
    for r in range(6):
        for c in range(dh):
            a[r, c] = 0.0
    for i in range(mu):
        row = su - degree_u + i
        for j in range(mv):
            col = sv - degree_v + j
            b0 = nu[0, i] * nv[0, j]
            b1 = nu[1, i] * nv[0, j]
            b2 = nu[0, i] * nv[1, j]
            b3 = nu[2, i] * nv[0, j]
            b4 = nu[1, i] * nv[1, j]
            b5 = nu[0, i] * nv[2, j]
            for c in range(dh):
                pc = cpw[row, col, c]
                a[0, c] += b0 * pc
                a[1, c] += b1 * pc
                a[2, c] += b2 * pc
                a[3, c] += b3 * pc
                a[4, c] += b4 * pc
                a[5, c] += b5 * pc
    if not rational:
        for r in range(6):
            for c in range(dim):
                out[r, c] = a[r, c]
        return
    w = a[0, dim]
    wu = a[1, dim]
    wv = a[2, dim]
    for c in range(dim):
        s = a[0, c] / w
        s_u = (a[1, c] - wu * s) / w
        s_v = (a[2, c] - wv * s) / w
        out[0, c] = s
        out[1, c] = s_u
        out[2, c] = s_v
        out[3, c] = (a[3, c] - 2.0 * wu * s_u - a[3, dim] * s) / w
        out[4, c] = (a[4, c] - wu * s_v - wv * s_u - a[4, dim] * s) / w
        out[5, c] = (a[5, c] - 2.0 * wv * s_v - a[5, dim] * s) / w


@njit(cache=True, nogil=True)
def blossom(
    span: int,
    degree: int,
    knots: FloatArray,
    local: FloatArray,
    args: FloatArray,
    out: FloatArray,
    d: FloatArray,
) -> None:
    """Polar form f(args[0], ..., args[p-1]) of the piece on span ``span`` (de Boor).

    Args:
        local: the span's p + 1 control points (rows ``span-p..span`` of the
            full set), shape (p + 1, D).
        out: shape (D,), the blossom value.
        d: scratch, shape (p + 1, D).
    """
    p = degree
    dh = local.shape[1]
    for i in range(p + 1):
        for c in range(dh):
            d[i, c] = local[i, c]
    for r in range(1, p + 1):
        x = args[r - 1]
        for i in range(p, r - 1, -1):
            lo = knots[span - p + i]
            alpha = (x - lo) / (knots[span + 1 + i - r] - lo)
            for c in range(dh):
                d[i, c] = (1.0 - alpha) * d[i - 1, c] + alpha * d[i, c]
    for c in range(dh):
        out[c] = d[p, c]


@njit(cache=True, nogil=True)
def span_bezier(
    span: int,
    degree: int,
    knots: FloatArray,
    local: FloatArray,
    out: FloatArray,
    args: FloatArray,
    d: FloatArray,
) -> None:
    """Bezier control points of the piece on ``[knots[span], knots[span+1]]``.

    Bezier point k is the blossom at (a,)*(p-k) + (b,)*k, the span's ends a, b.

    Args:
        local: the span's p + 1 control points, shape (p + 1, D).
        out: shape (p + 1, D).
        args, d: scratch, shapes (p,) and (p + 1, D).
    """
    p = degree
    a = knots[span]
    b = knots[span + 1]
    for k in range(p + 1):
        for r in range(p):
            args[r] = a if r < p - k else b
        blossom(span, p, knots, local, args, out[k], d)


@njit(cache=True, nogil=True)
def bezier_operators(degree: int, knots: FloatArray, n_control: int) -> FloatArray:
    """Bezier extraction operators of every span, shape (n - p, p + 1, p + 1).

    ``ops[j - p] @ P[j-p : j+1]`` gives the Bezier control points of the piece on
    span j (zeros for an empty span). They depend on the knots alone, so a
    form computes them once per knot vector.
    """
    p = degree
    ops = np.zeros((n_control - p, p + 1, p + 1))
    eye = np.eye(p + 1)
    args = np.empty(p)
    d = np.empty((p + 1, p + 1))
    for j in range(p, n_control):
        if knots[j] < knots[j + 1]:
            span_bezier(j, p, knots, eye, ops[j - p], args, d)
    return ops


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel once.

    Runs each public single-point path on tiny forms, so the argument types
    (read-only knot and control arrays, rational or not) are those of real use.
    """
    from visurf.forms._curve import BSplineCurve
    from visurf.forms._factories import flat_patch

    knots = np.array([0.0, 0.0, 1.0, 1.0])
    cpw = np.ones((2, 2, 4))
    out = np.empty((3, 3))
    surface_ders1(0.5, 0.5, 1, 1, knots, knots, cpw, False, out)
    ccp = np.ones((2, 3))
    cout = np.empty((2, 2))
    curve_ders(0.5, 1, knots, ccp, 1, False, cout)
    for weights in (None, [1.0, 2.0, 1.0]):
        curve = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0.0, 0.0], [0.5, 1.0], [1.0, 0.0]], weights)
        curve.derivatives(0.5, 2)
        curve.closest_point([0.5, 0.2])
        curve.closest_point([[0.5, 0.2]])
        curve.intersect_segment([0.0, 0.1], [1.0, 0.1])
        curve.intersect_ray([0.0, 0.1], [1.0, 0.0])
    patch = flat_patch(3, 3, (2, 2))
    for surface in (patch, patch.with_control_points(patch.control_points, np.ones((3, 3)))):
        surface.point_derivatives(0.5, 0.5)
        surface.derivatives(0.5, 0.5, 1)
        surface.closest_point([0.1, 0.1, 0.1])
        surface.closest_point([[0.1, 0.1, 0.1]])
        surface.intersect_segment([0.1, 0.1, -1.0], [0.1, 0.1, 1.0])
        surface.intersect_ray([0.1, 0.1, 1.0], [0.0, 0.0, -1.0])
