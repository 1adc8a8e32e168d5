"""Small helpers that let every deformation treat curves and surfaces alike.

A deformation moves control points; these helpers view a form's control net
as a flat ``(n, dim)`` array (surface index ``i * n_v + j``), give the
rational basis row at one parameter, and rebuild the form from a new flat net
while sharing the basis cache (same knots).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools._region import curve_basis_rows, surface_basis_rows
from visurf.typing import ArrayLike, FloatArray

Form = BSplineCurve | BSplineSurface
Region = tuple[tuple[float, float], ...]
BoolArray = npt.NDArray[np.bool_]


def check_form(form: Any) -> Form:
    """Return ``form`` if it is a curve or a surface.

    Raises:
        TypeError: for anything else.
    """
    if not isinstance(form, BSplineCurve | BSplineSurface):
        raise TypeError(f"expected a BSplineCurve or BSplineSurface, got {type(form).__name__}")
    return form


def param_tuple(form: Form, params: float | Sequence[float] | ArrayLike) -> tuple[float, ...]:
    """Validate a pushed parameter: ``t`` (or ``(t,)``) on a curve, ``(u, v)`` on a surface.

    Raises:
        DeformationError: for a wrong count, a non-finite value, or a value
            outside the parameter domain.
    """
    arr = np.asarray(params, dtype=np.float64).reshape(-1)
    want = 2 if isinstance(form, BSplineSurface) else 1
    if arr.size != want:
        raise DeformationError(
            f"pushed parameter must have {want} value(s) for a "
            f"{'surface (u, v)' if want == 2 else 'curve (t,)'}, got {arr.size}"
        )
    domain = form.domain if isinstance(form, BSplineSurface) else (form.domain,)
    names = ("u", "v") if want == 2 else ("t",)
    for value, (lo, hi), name in zip(arr, domain, names, strict=True):
        if not math.isfinite(value) or not lo <= value <= hi:
            raise DeformationError(
                f"pushed parameter {name}={value!r} is outside the domain [{lo!r}, {hi!r}]"
            )
    return tuple(float(x) for x in arr)


def target_point(form: Form, target: ArrayLike, *, what: str = "target") -> FloatArray:
    """Validate a cursor target: ``dim`` finite coordinates.

    Raises:
        DeformationError: for a wrong length or a non-finite coordinate.
    """
    arr = np.asarray(target, dtype=np.float64).reshape(-1)
    if arr.size != form.dim or not np.all(np.isfinite(arr)):
        raise DeformationError(
            f"{what} must be {form.dim} finite coordinates, got {np.asarray(target).tolist()!r}"
        )
    return arr


def region_tuple(form: Form, region: Any) -> Region:
    """Normalise a region: ``(t0, t1)`` or ``((t0, t1),)`` on a curve, ``((u0, u1), (v0, v1))`` on a surface.

    Raises:
        DeformationError: if the region does not have that layout.
    """
    try:
        arr = np.asarray(region, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DeformationError(f"region {region!r} is not a list of (lo, hi) pairs") from err
    want = 2 if isinstance(form, BSplineSurface) else 1
    if arr.shape == (2,) and want == 1:
        arr = arr.reshape(1, 2)
    if arr.shape != (want, 2):
        layout = "((u0, u1), (v0, v1))" if want == 2 else "(t0, t1)"
        raise DeformationError(f"region must be {layout}, got {region!r}")
    return tuple((float(lo), float(hi)) for lo, hi in arr)


def flat_control(form: Form) -> FloatArray:
    """The control points as an (n, dim) array (a view, read-only)."""
    return form.control_points.reshape(-1, form.dim)


def with_flat_control(form: Form, flat: FloatArray) -> Form:
    """The same form (knots, weights, basis cache) with the flat net ``flat`` (n, dim).

    Raises:
        DeformationError: if a coordinate is not finite (nothing is built).
    """
    if not np.all(np.isfinite(flat)):
        raise DeformationError("the deformation produced a non-finite control point")
    net = np.ascontiguousarray(flat).reshape(form.control_points.shape)
    try:
        return form.with_control_points(net)
    except ValueError as err:  # pragma: no cover - shape is ours
        raise DeformationError(str(err)) from err


def basis_row(form: Form, params: tuple[float, ...]) -> FloatArray:
    """Rational basis row R at one parameter, shape (n,): ``point = R @ flat_control``."""
    if isinstance(form, BSplineSurface):
        return surface_basis_rows(form, np.array([params[0]]), np.array([params[1]]))[0]
    return curve_basis_rows(form, np.array([params[0]]))[0]


def point_at(form: Form, params: tuple[float, ...]) -> FloatArray:
    """The form's point at ``params``, shape (dim,)."""
    if isinstance(form, BSplineSurface):
        return np.asarray(form.evaluate(params[0], params[1]))
    return np.asarray(form.evaluate(params[0]))


def least_norm(rows: FloatArray, residuals: FloatArray) -> FloatArray:
    """Least-norm D with ``rows @ D = residuals`` exactly: ``D = rows^T (rows rows^T)^-1 r``.

    Args:
        rows: constraint rows over the movable control points, shape (K, m).
        residuals: shape (K, dim).

    Raises:
        DeformationError: if the rows are rank deficient (a constraint no
            movable control point influences).
    """
    gram = rows @ rows.T
    if rows.shape[0] == 1:
        g = float(gram[0, 0])
        if not g > 1e-28:
            raise DeformationError(
                "the pushed point is not influenced by any movable control point; "
                "push inside the region"
            )
        return rows.T @ (residuals / g)
    if np.linalg.matrix_rank(gram) < gram.shape[0]:
        raise DeformationError("the constraints cannot all be met by the movable control points")
    return rows.T @ np.linalg.solve(gram, residuals)
