"""B-spline basis functions, knot-vector rules and span search (pure numpy).

Algorithms follow Piegl & Tiller, *The NURBS Book* (2nd ed.): A2.1 (span),
A2.2 (basis functions), A2.3 (basis function derivatives), vectorized over
many parameters at once. Single-point scalar kernels live in ``_kernels``.

Conventions: a curve of degree ``p`` with ``n`` control points has a knot
vector of ``n + p + 1`` knots; its parameter domain is
``[knots[p], knots[n]]``, which covers clamped and unclamped knot vectors.
"""

from __future__ import annotations

import math

import numpy as np

from visurf.errors import InvalidFormError, ParameterDomainError
from visurf.typing import ArrayLike, FloatArray, IntArray

#: Relative tolerance within which a parameter just outside the domain is
#: clamped onto it (floating-point round-off from callers), rather than rejected.
DOMAIN_TOLERANCE_REL = 1e-12


def validate_knots(
    knots: ArrayLike, degree: int, n_control: int, *, what: str = "knots"
) -> FloatArray:
    """Check a knot vector against the degree and control point count.

    Args:
        knots: the knot vector, shape (n_control + degree + 1,).
        degree: the degree p >= 1.
        n_control: number of control points in this direction.
        what: name used in error messages (``"knots"``, ``"knots_u"``, ...).

    Returns:
        A read-only float64 copy of the knots.

    Raises:
        InvalidFormError: on wrong count, non-finite or decreasing knots, a
            multiplicity above degree + 1, or an empty parameter domain.
    """
    arr = np.array(knots, dtype=np.float64).reshape(-1) if np.ndim(knots) <= 1 else None
    if arr is None:
        raise InvalidFormError(
            f"{what} must be a 1-D sequence of numbers, got shape {np.shape(knots)}"
        )
    expected = n_control + degree + 1
    if arr.size != expected:
        raise InvalidFormError(
            f"{what} has {arr.size} knots but degree {degree} with {n_control} control points "
            f"needs n + p + 1 = {expected}"
        )
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise InvalidFormError(
            f"{what}[{bad}]={arr[bad]} is not finite; knots must be finite numbers"
        )
    diffs = np.diff(arr)
    if np.any(diffs < 0):
        i = int(np.flatnonzero(diffs < 0)[0])
        raise InvalidFormError(
            f"{what} must be non-decreasing ({what}[{i}]={float(arr[i])!r} > {what}[{i + 1}]={float(arr[i + 1])!r})"
        )
    # Longest run of equal knots.
    starts = np.flatnonzero(np.concatenate(([True], diffs != 0)))
    runs = np.diff(np.concatenate((starts, [arr.size])))
    worst = int(np.argmax(runs))
    if runs[worst] > degree + 1:
        raise InvalidFormError(
            f"{what} value {float(arr[starts[worst]])!r} has multiplicity {runs[worst]}, above "
            f"degree + 1 = {degree + 1}"
        )
    if not arr[degree] < arr[n_control]:
        raise InvalidFormError(
            f"{what} give an empty parameter domain [{float(arr[degree])!r}, {float(arr[n_control])!r}]; "
            f"{what}[p] must be < {what}[n]"
        )
    arr.flags.writeable = False
    return arr


def check_degree(degree: object, *, what: str = "degree") -> int:
    """Return ``degree`` as an int >= 1.

    Raises:
        TypeError: if it is not an integer.
        InvalidFormError: if it is below 1.
    """
    if isinstance(degree, bool) or not isinstance(degree, int | np.integer):
        raise TypeError(f"{what} must be an int, got {type(degree).__name__}")
    if degree < 1:
        raise InvalidFormError(f"{what} must be >= 1, got {degree}")
    return int(degree)


def domain_params(
    t: ArrayLike, knots: FloatArray, degree: int, n_control: int, *, what: str = "t"
) -> FloatArray:
    """Return ``t`` as a 1-D float array inside the domain, clamping round-off.

    Raises:
        ParameterDomainError: if a parameter is non-finite or lies outside
            ``[knots[p], knots[n]]`` by more than round-off.
    """
    arr = np.asarray(t, dtype=np.float64).reshape(-1)
    lo, hi = knots[degree], knots[n_control]
    # fast path: min/max are cheap and NaN fails both comparisons
    if arr.size and lo <= arr.min() and arr.max() <= hi:
        return arr
    tol = DOMAIN_TOLERANCE_REL * max(1.0, abs(lo), abs(hi))
    bad = ~np.isfinite(arr) | (arr < lo - tol) | (arr > hi + tol)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ParameterDomainError(
            f"{what}[{i}]={float(arr[i])!r} is outside the parameter domain "
            f"[{float(lo)!r}, {float(hi)!r}]"
        )
    return np.clip(arr, lo, hi)


def domain_scalar(t: float, lo: float, hi: float, *, what: str = "t") -> float:
    """Scalar version of :func:`domain_params`: check and clamp one parameter."""
    tol = DOMAIN_TOLERANCE_REL * max(1.0, abs(lo), abs(hi))
    if not (lo - tol <= t <= hi + tol) or not math.isfinite(t):
        raise ParameterDomainError(
            f"{what}={float(t)!r} is outside the parameter domain [{float(lo)!r}, {float(hi)!r}]"
        )
    return min(max(t, lo), hi)


def last_span(knots: FloatArray, n_control: int) -> int:
    """The span index used for the domain's upper end (last non-empty span)."""
    return int(np.searchsorted(knots, knots[n_control], side="left")) - 1


def find_spans(t: FloatArray, knots: FloatArray, degree: int, n_control: int) -> IntArray:
    """Span indices i with ``knots[i] <= t < knots[i+1]`` (A2.1, vectorized).

    ``t`` must already lie in the domain; the domain's upper end maps to the
    last non-empty span.
    """
    spans = np.searchsorted(knots, t, side="right") - 1
    return np.clip(spans, degree, last_span(knots, n_control)).astype(np.intp)


def basis_funs(spans: IntArray, t: FloatArray, degree: int, knots: FloatArray) -> FloatArray:
    """Non-zero basis functions N_{span-p..span, p}(t) (A2.2, vectorized).

    Returns:
        Array of shape (N, p + 1).
    """
    p = degree
    count = t.shape[0]
    out = np.zeros((count, p + 1))
    out[:, 0] = 1.0
    left = np.empty((count, p + 1))
    right = np.empty((count, p + 1))
    for j in range(1, p + 1):
        left[:, j] = t - knots[spans + 1 - j]
        right[:, j] = knots[spans + j] - t
        saved = np.zeros(count)
        for r in range(j):
            temp = out[:, r] / (right[:, r + 1] + left[:, j - r])
            out[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        out[:, j] = saved
    return out


def ders_basis_funs(
    spans: IntArray, t: FloatArray, degree: int, order: int, knots: FloatArray
) -> FloatArray:
    """Basis functions and their derivatives up to ``order`` (A2.3, vectorized).

    Returns:
        Array of shape (N, order + 1, p + 1): ``[:, k, j]`` is the k-th
        derivative of N_{span-p+j, p} at t. Orders above p are zero.
    """
    p = degree
    count = t.shape[0]
    n = min(order, p)
    ndu = np.empty((p + 1, p + 1, count))
    ndu[0, 0] = 1.0
    left = np.empty((p + 1, count))
    right = np.empty((p + 1, count))
    for j in range(1, p + 1):
        left[j] = t - knots[spans + 1 - j]
        right[j] = knots[spans + j] - t
        saved = np.zeros(count)
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    ders = np.zeros((count, order + 1, p + 1))
    ders[:, 0, :] = ndu[:, p].T
    a = np.empty((2, p + 1, count))
    for r in range(p + 1):
        s1, s2 = 0, 1
        a[0, 0] = 1.0
        for k in range(1, n + 1):
            d = np.zeros(count)
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d = d + a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d = d + a[s2, k] * ndu[r, pk]
            ders[:, k, r] = d
            s1, s2 = s2, s1
    factor = float(p)
    for k in range(1, n + 1):
        ders[:, k, :] *= factor
        factor *= p - k
    return ders


def basis_matrix(
    t: FloatArray, knots: FloatArray, degree: int, n_control: int, order: int = 0
) -> FloatArray:
    """Dense basis (and derivative) matrices for tessellation.

    Returns:
        Array of shape (order + 1, N, n_control): ``[k] @ control_points`` is
        the k-th derivative of the (homogeneous) curve at every t.
    """
    spans = find_spans(t, knots, degree, n_control)
    ders = ders_basis_funs(spans, t, degree, order, knots)
    count = t.shape[0]
    out = np.zeros((order + 1, count, n_control))
    cols = spans[:, None] - degree + np.arange(degree + 1)[None, :]
    rows = np.broadcast_to(np.arange(count)[:, None], cols.shape)
    for k in range(order + 1):
        out[k, rows, cols] = ders[:, k, :]
    return out


def multiplicity(knots: FloatArray, value: float) -> int:
    """How many times ``value`` occurs exactly in ``knots``."""
    lo = int(np.searchsorted(knots, value, side="left"))
    hi = int(np.searchsorted(knots, value, side="right"))
    return hi - lo
