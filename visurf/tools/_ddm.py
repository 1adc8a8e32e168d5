"""DDM, the Direct Deformation Method: push one point of a form onto a cursor.

Paper, section 2.1.1 and figure 2. ``new_form = f(old_form, cursor)`` where
the pushed point ``F(s)`` (``s = t`` on a curve, ``(u, v)`` on a surface)
must land on the cursor ``X``. With rational basis functions ``R_k(s)``
(weights kept fixed) the form is linear in its control points,
``F(s) = sum_k R_k(s) P_k``, so moving control points by ``D_k`` moves the
pushed point by ``sum_k R_k(s) D_k``. Two deforming functions:

* :func:`push_nearest` (figure 2-a): move one control point, the one with the
  largest basis weight ``R_k(s)`` at the pushed point ("nearest" in the
  parameter sense: the control point that pulls hardest on that point, not
  the one nearest in space, which can lie far from the curve), by
  ``D = (X - F(s)) / R_k(s)``.
* :func:`push_weighted` (figure 2-b, Bartels-Beatty): move every control point
  that influences the pushed point in proportion to its basis weight, the
  least-norm solution ``D_k = R_k(s) (X - F(s)) / sum_j R_j(s)^2``. A wider
  area deforms for one push.

Both land the pushed point on the cursor exactly (to round-off) and work on
curves and surfaces, rational or not. Knots and weights are unchanged.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from visurf.errors import DeformationError
from visurf.tools._formops import (
    Form,
    basis_row,
    check_form,
    flat_control,
    least_norm,
    param_tuple,
    point_at,
    target_point,
    with_flat_control,
)
from visurf.typing import ArrayLike

logger = logging.getLogger(__name__)


def nearest_control_point(form: Form, params: float | Sequence[float]) -> int:
    """Flat index of the control point with the largest basis weight at ``params``.

    A surface's flat index is ``i * n_v + j``. Ties go to the lower index.

    Raises:
        DeformationError: for a bad parameter.
    """
    s = param_tuple(check_form(form), params)
    return int(np.argmax(basis_row(form, s)))


def push_nearest(form: Form, params: float | Sequence[float], target: ArrayLike) -> Form:
    """Figure 2-a: move the nearest control point so ``F(params)`` lands on ``target``.

    Args:
        form: a curve or surface.
        params: the pushed parameter, ``t`` or ``(u, v)``.
        target: the cursor position, ``dim`` coordinates.

    Returns:
        The deformed form (same knots and weights).

    Raises:
        DeformationError: for a bad parameter or target.
    """
    s = param_tuple(check_form(form), params)
    x = target_point(form, target)
    row = basis_row(form, s)
    k = int(np.argmax(row))
    flat = np.array(flat_control(form))
    flat[k] += (x - point_at(form, s)) / row[k]
    logger.debug("push_nearest: moved control point %d", k)
    return with_flat_control(form, flat)


def push_weighted(form: Form, params: float | Sequence[float], target: ArrayLike) -> Form:
    """Figure 2-b: move all influencing control points, least-norm, onto ``target``.

    Args:
        form: a curve or surface.
        params: the pushed parameter, ``t`` or ``(u, v)``.
        target: the cursor position, ``dim`` coordinates.

    Returns:
        The deformed form; control point k moved by
        ``R_k (target - F) / sum_j R_j^2``.

    Raises:
        DeformationError: for a bad parameter or target.
    """
    s = param_tuple(check_form(form), params)
    x = target_point(form, target)
    row = basis_row(form, s)
    idx = np.flatnonzero(row > 0.0)
    if idx.size == 0:  # pragma: no cover - a partition of unity is never all zero
        raise DeformationError(f"no control point influences the form at {s}")
    disp = least_norm(row[None, idx], (x - point_at(form, s))[None, :])
    flat = np.array(flat_control(form))
    flat[idx] += disp
    return with_flat_control(form, flat)
