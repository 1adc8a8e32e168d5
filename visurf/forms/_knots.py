"""Knot insertion and refinement on homogeneous control points (pure numpy).

Both work on control points flattened to shape (n, D): a curve passes its
homogeneous points (D = dim + 1); a surface passes its net reshaped along the
direction of insertion, so one implementation serves curves and both surface
directions. Algorithms: A5.1 (insert a knot r times) and A5.4 (refine with
many knots in one pass) of *The NURBS Book*.
"""

from __future__ import annotations

import numpy as np

from visurf.errors import InvalidFormError
from visurf.forms._basis import domain_scalar, multiplicity
from visurf.typing import ArrayLike, FloatArray


def _insertion_span(knots: FloatArray, t: float) -> int:
    """Index k with ``knots[k] <= t < knots[k+1]``: the last index of t's run."""
    return int(np.searchsorted(knots, t, side="right")) - 1


def insert_knot(
    degree: int, knots: FloatArray, points: FloatArray, t: float, times: int = 1
) -> tuple[FloatArray, FloatArray]:
    """Insert knot ``t`` ``times`` times without changing the shape (A5.1).

    Args:
        degree: the degree p.
        knots: knot vector, shape (n + p + 1,).
        points: homogeneous control points, shape (n, D).
        t: the knot value, inside the parameter domain.
        times: how many times to insert it (>= 1).

    Returns:
        ``(new_knots, new_points)`` with ``times`` more knots and points.

    Raises:
        InvalidFormError: if ``times`` < 1 or the resulting multiplicity of
            ``t`` would exceed the degree.
        ParameterDomainError: if ``t`` is outside the domain.
    """
    p = degree
    n = points.shape[0]
    if isinstance(times, bool) or not isinstance(times, int | np.integer) or times < 1:
        raise InvalidFormError(f"knot insertion count must be an int >= 1, got {times!r}")
    t = domain_scalar(float(t), float(knots[p]), float(knots[n]), what="knot")
    s = multiplicity(knots, t)
    if s + times > p:
        raise InvalidFormError(
            f"inserting knot {float(t)!r} {times} time(s) would raise its multiplicity from {s} to "
            f"{s + times}, above degree {p}; insert at most {max(p - s, 0)} more"
        )
    r = int(times)
    # A5.1 wants k with knots[k] <= t < knots[k+1] (the last index of t's run when t
    # is already a knot); unlike evaluation this need not be a non-empty domain span.
    k = _insertion_span(knots, t)
    new_knots = np.concatenate((knots[: k + 1], np.full(r, t), knots[k + 1 :]))
    out = np.empty((n + r, points.shape[1]))
    out[: k - p + 1] = points[: k - p + 1]
    out[k - s + r :] = points[k - s :]
    temp = points[k - p : k - s + 1].copy()
    left = 0
    for j in range(1, r + 1):
        left = k - p + j
        # one simultaneous update per level (each new temp[i] reads the old i, i + 1)
        m = p - j - s + 1
        lows = knots[left : left + m]
        alpha = ((t - lows) / (knots[k + 1 : k + 1 + m] - lows))[:, None]
        temp[:m] = alpha * temp[1 : m + 1] + (1.0 - alpha) * temp[:m]
        out[left] = temp[0]
        out[k + r - j - s] = temp[p - j - s]
    for i in range(left + 1, k - s):
        out[i] = temp[i - left]
    return new_knots, out


def refine_knots(
    degree: int, knots: FloatArray, points: FloatArray, new: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Insert many knots in one pass without changing the shape (A5.4).

    Args:
        degree: the degree p.
        knots: knot vector, shape (n + p + 1,).
        points: homogeneous control points, shape (n, D).
        new: knots to insert (any order, repeats allowed), inside the domain.

    Returns:
        ``(new_knots, new_points)``.

    Raises:
        InvalidFormError: if a resulting multiplicity would exceed the degree.
        ParameterDomainError: if a knot is outside the domain.
    """
    p = degree
    n = points.shape[0]
    x = np.sort(np.asarray(new, dtype=np.float64).reshape(-1))
    if x.size == 0:
        return knots, points
    x = np.array(
        [domain_scalar(float(v), float(knots[p]), float(knots[n]), what="knot") for v in x]
    )
    merged = np.sort(np.concatenate((knots, x)))
    for value in np.unique(x):
        m = multiplicity(merged, float(value))
        if m > p:
            raise InvalidFormError(
                f"refinement would give knot {float(value)!r} multiplicity {m}, above degree {p}"
            )
    r = x.size - 1
    m_last = n + p  # index of the last knot
    a = _insertion_span(knots, float(x[0]))
    b = _insertion_span(knots, float(x[-1])) + 1
    q = np.empty((n + r + 1, points.shape[1]))
    ubar = np.empty(m_last + r + 2)
    q[: a - p + 1] = points[: a - p + 1]
    q[b + r : n + r + 1] = points[b - 1 : n]
    ubar[: a + 1] = knots[: a + 1]
    ubar[b + p + r + 1 :] = knots[b + p :]
    i = b + p - 1
    k = b + p + r
    for j in range(r, -1, -1):
        while x[j] <= knots[i] and i > a:
            q[k - p - 1] = points[i - p - 1]
            ubar[k] = knots[i]
            k -= 1
            i -= 1
        q[k - p - 1] = q[k - p]
        for ell in range(1, p + 1):
            ind = k - p + ell
            alpha = ubar[k + ell] - x[j]
            if alpha == 0.0:
                q[ind - 1] = q[ind]
            else:
                alpha = alpha / (ubar[k + ell] - knots[i - p + ell])
                q[ind - 1] = alpha * q[ind - 1] + (1.0 - alpha) * q[ind]
        ubar[k] = x[j]
        k -= 1
    return ubar, q
