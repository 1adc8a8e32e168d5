"""Helpers shared by the exporters: 3D control data and form checks."""

from __future__ import annotations

import logging

import numpy as np

from visurf.errors import ExportError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)


def points_3d(points: FloatArray, *, what: str) -> FloatArray:
    """Control points padded with zeros to 3 coordinates (a plane curve gets z = 0).

    Args:
        points: shape (..., dim) with dim <= 3.
        what: the format's name, for messages.

    Raises:
        ExportError: if dim > 3, which no CAD exchange format holds.
    """
    dim = points.shape[-1]
    if dim > 3:
        raise ExportError(
            f"{what} holds forms in 3D space only, but this form's control points have "
            f"{dim} coordinates; project it to 3 coordinates first"
        )
    if dim == 3:
        return np.asarray(points, dtype=np.float64)
    pad = np.zeros((*points.shape[:-1], 3 - dim))
    return np.concatenate((points, pad), axis=-1)


def check_form(form: object, *, what: str) -> BSplineCurve | BSplineSurface:
    """Return ``form`` if it is a curve or a surface.

    Raises:
        TypeError: for anything else.
    """
    if not isinstance(form, BSplineCurve | BSplineSurface):
        raise TypeError(
            f"{what} export needs a BSplineCurve or BSplineSurface, got {type(form).__name__}"
        )
    return form


def active_range(degree: int, knots: FloatArray, n_control: int) -> tuple[int, int]:
    """The control points ``[start, stop)`` that shape the domain ``[t_p, t_n]``.

    With unclamped knots the domain may begin (or end) on an empty span,
    ``t_p == t_(p+1)``: control point 0 is then supported on ``[t_0, t_(p+1)]``,
    which touches the domain only at its first point, where its basis function
    is 0. It does not shape the form, and openNURBS and OpenCASCADE reject
    such a knot vector, so writers drop it, with knot ``t_0``; likewise at
    the end. The form is unchanged on its domain.
    """
    p = degree
    start, stop = 0, n_control
    while stop - start > p + 1 and knots[start + p] == knots[start + p + 1]:
        start += 1
    while stop - start > p + 1 and knots[stop - 1] == knots[stop]:
        stop -= 1
    return start, stop
