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

from visurf.forms._types import FloatArray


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
    n = min(order, p)
    ndu = np.empty((p + 1, p + 1))
    left = np.empty(p + 1)
    right = np.empty(p + 1)
    a = np.empty((2, p + 1))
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
    n = cpw.shape[0]
    dim = cpw.shape[1] - 1
    span = find_span(t, knots, degree, n)
    nb = np.empty((order + 1, degree + 1))
    ders_basis(span, t, degree, order, knots, nb)
    a = np.zeros((order + 1, dim + 1))
    for k in range(order + 1):
        for j in range(degree + 1):
            b = nb[k, j]
            for c in range(dim + 1):
                a[k, c] += b * cpw[span - degree + j, c]
    if not rational:
        for k in range(order + 1):
            for c in range(dim):
                out[k, c] = a[k, c]
        return
    # A4.2: C^(k) = (A^(k) - sum_{i=1..k} binom(k,i) w^(i) C^(k-i)) / w
    for k in range(order + 1):
        for c in range(dim):
            val = a[k, c]
            binom = 1.0
            for i in range(1, k + 1):
                binom = binom * (k - i + 1) / i
                val -= binom * a[i, dim] * out[k - i, c]
            out[k, c] = val / a[0, dim]


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel once."""
    knots = np.array([0.0, 0.0, 1.0, 1.0])
    cpw = np.ones((2, 2, 4))
    out = np.empty((3, 3))
    surface_ders1(0.5, 0.5, 1, 1, knots, knots, cpw, False, out)
    ccp = np.ones((2, 3))
    cout = np.empty((2, 2))
    curve_ders(0.5, 1, knots, ccp, 1, False, cout)
