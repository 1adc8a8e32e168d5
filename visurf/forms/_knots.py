"""Knot insertion and refinement on homogeneous control points.

Both work along one axis of a control net of any shape: a curve passes its
homogeneous points (n, D); a surface passes its net (n_u, n_v, D) and the
axis of the direction, and the compiled kernel works on a view of it in that
direction, so nothing is transposed or copied to reorder it. Insertion is
*The NURBS Book*'s A5.4 (refinement with many knots in one pass); inserting
one knot ``times`` times is the special case of a run of equal knots.
"""

from __future__ import annotations

import numpy as np

from visurf.errors import InvalidFormError
from visurf.forms import _net_kernels
from visurf.forms._basis import domain_scalar, multiplicity
from visurf.typing import ArrayLike, FloatArray


def insert_knot(
    degree: int, knots: FloatArray, points: FloatArray, t: float, times: int = 1, axis: int = 0
) -> tuple[FloatArray, FloatArray]:
    """Insert knot ``t`` ``times`` times without changing the shape.

    Args:
        degree: the degree p.
        knots: knot vector, shape (n + p + 1,).
        points: homogeneous control points with n along ``axis``.
        t: the knot value, inside the parameter domain.
        times: how many times to insert it (>= 1).
        axis: the axis of ``points`` the knots belong to.

    Returns:
        ``(new_knots, new_points)`` with ``times`` more knots and points.

    Raises:
        InvalidFormError: if ``times`` < 1 or the resulting multiplicity of
            ``t`` would exceed the degree.
        ParameterDomainError: if ``t`` is outside the domain.
    """
    p = degree
    n = points.shape[axis]
    if isinstance(times, bool) or not isinstance(times, int | np.integer) or times < 1:
        raise InvalidFormError(f"knot insertion count must be an int >= 1, got {times!r}")
    t = domain_scalar(float(t), float(knots[p]), float(knots[n]), what="knot")
    s = multiplicity(knots, t)
    if s + times > p:
        raise InvalidFormError(
            f"inserting knot {float(t)!r} {times} time(s) would raise its multiplicity from {s} to "
            f"{s + times}, above degree {p}; insert at most {max(p - s, 0)} more"
        )
    return _refine(p, knots, points, np.full(int(times), t), axis)


def refine_knots(
    degree: int, knots: FloatArray, points: FloatArray, new: ArrayLike, axis: int = 0
) -> tuple[FloatArray, FloatArray]:
    """Insert many knots in one pass without changing the shape (A5.4).

    Args:
        degree: the degree p.
        knots: knot vector, shape (n + p + 1,).
        points: homogeneous control points with n along ``axis``.
        new: knots to insert (any order, repeats allowed), inside the domain.
        axis: the axis of ``points`` the knots belong to.

    Returns:
        ``(new_knots, new_points)``.

    Raises:
        InvalidFormError: if a resulting multiplicity would exceed the degree.
        ParameterDomainError: if a knot is outside the domain.
    """
    p = degree
    n = points.shape[axis]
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
    return _refine(p, knots, points, x, axis)


def _refine(
    degree: int, knots: FloatArray, points: FloatArray, x: FloatArray, axis: int
) -> tuple[FloatArray, FloatArray]:
    """Run the kernel on views of ``points`` and of the new net along ``axis``."""
    shape = list(points.shape)
    shape[axis] += x.size
    out = np.empty(shape)
    src, dst = np.moveaxis(points, axis, 0), np.moveaxis(out, axis, 0)
    if points.ndim == 2:  # (n, D) -> (n, 1, D)
        src, dst = src[:, None, :], dst[:, None, :]
    out_knots = np.empty(knots.size + x.size)
    p, r, n = degree, x.size - 1, src.shape[0]
    a = int(np.searchsorted(knots, x[0], side="right")) - 1
    b = int(np.searchsorted(knots, x[-1], side="right"))
    dst[: a - p + 1] = src[: a - p + 1]  # untouched rows, copied as blocks
    dst[b + r : n + r + 1] = src[b - 1 : n]
    _net_kernels.refine_into(degree, knots, src, np.ascontiguousarray(x), out_knots, dst)
    return out_knots, out
