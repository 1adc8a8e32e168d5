"""Validation helpers and the value core shared by curves and surfaces."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from visurf.errors import InvalidFormError
from visurf.typing import ArrayLike, FloatArray

_T = TypeVar("_T")

#: Entries a form's shared basis cache holds before it is cleared.
BASIS_CACHE_LIMIT = 32


class SplineForm:
    """What a curve and a surface share: their arrays, caches and rational flag.

    Subclasses set every slot in their ``_init``; the arrays are read-only.
    """

    __slots__ = ("_cache", "_ctrl", "_degree", "_hom", "_knots", "_memo", "_weights")

    _degree: Any
    _knots: Any
    _ctrl: FloatArray
    _weights: FloatArray | None
    _hom: FloatArray | None
    _cache: dict[Any, Any]
    _memo: dict[str, Any]

    @property
    def control_points(self) -> FloatArray:
        """Control points (read-only): shape (n, dim) on a curve, (n_u, n_v, dim) on a surface."""
        return self._ctrl

    @property
    def weights(self) -> FloatArray | None:
        """Weights (read-only), one per control point, or None for a polynomial form."""
        return self._weights

    @property
    def homogeneous(self) -> FloatArray:
        """Weighted control points (w P, w): the control points' shape with dim + 1."""
        return self._cpw

    @property
    def _cpw(self) -> FloatArray:
        """The homogeneous net; a polynomial form builds it on first use (w = 1 exactly).

        Lazy because a deformation step that only moves control points and
        re-tessellates never needs it, and building it copies the whole net.
        """
        hom = self._hom
        if hom is None:
            ctrl = self._ctrl
            hom = frozen(np.concatenate((ctrl, np.ones((*ctrl.shape[:-1], 1))), axis=-1))
            self._hom = hom
        return hom

    @property
    def is_rational(self) -> bool:
        """Whether the form has weights."""
        return self._weights is not None

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickle the value only (degree, knots, control points, homogeneous net if rational).

        The caches are not part of the value and are left behind, so a form
        sent to another process costs its arrays and nothing more.
        """
        hom = self._hom if self._weights is not None else None
        # each subclass has a _from_parts(degree, knots, ctrl, hom) classmethod
        rebuild = getattr(type(self), "_from_parts")  # noqa: B009
        return (rebuild, (self._degree, self._knots, self._ctrl, hom))

    def _same_weights(self, other: SplineForm) -> bool:
        """Whether both are polynomial, or both rational with equal weights."""
        if self._weights is None or other._weights is None:
            return self._weights is None and other._weights is None
        return bool(np.array_equal(self._weights, other._weights))

    def _cached_basis(self, key: Any, build: Callable[[], _T]) -> _T:
        """``self._cache[key]``, built by ``build()`` (and frozen by it) on a miss."""
        found = self._cache.get(key)
        if found is None:
            found = build()
            if len(self._cache) > BASIS_CACHE_LIMIT:
                self._cache.clear()
            self._cache[key] = found
        return found  # type: ignore[no-any-return]


def frozen(arr: FloatArray) -> FloatArray:
    """Mark an array read-only and return it (forms are immutable values)."""
    arr.flags.writeable = False
    return arr


def check_points(points: ArrayLike, head_ndim: int, *, what: str, layout: str) -> FloatArray:
    """Return a float64 copy of ``points`` with ``head_ndim`` index axes plus coordinates.

    Args:
        points: the control points.
        head_ndim: number of index axes (1 for a curve, 2 for a surface).
        what: name used in messages.
        layout: the expected shape, spelled for messages (``"(n, dim)"``).

    Raises:
        InvalidFormError: on a wrong shape or a NaN/inf coordinate.
    """
    arr = np.array(points, dtype=np.float64)
    if arr.ndim != head_ndim + 1 or arr.shape[-1] < 1:
        raise InvalidFormError(f"{what} must have shape {layout}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InvalidFormError(
            f"{what}{list(idx)}={arr[idx]} is not finite; control points must be finite numbers"
        )
    return arr


def check_weights(
    weights: ArrayLike | None, shape: tuple[int, ...], *, what: str = "weights"
) -> FloatArray | None:
    """Return a float64 copy of positive finite ``weights`` of ``shape``, or None.

    Raises:
        InvalidFormError: on a wrong shape or a non-positive or non-finite weight.
    """
    if weights is None:
        return None
    arr = np.array(weights, dtype=np.float64)
    if arr.shape != shape:
        raise InvalidFormError(
            f"{what} must have shape {shape} (one per control point), got {arr.shape}"
        )
    bad = ~np.isfinite(arr) | (arr <= 0)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidFormError(f"{what}{list(idx)}={arr[idx]} must be a positive finite number")
    return arr


def rational_derivatives_1d(aders: FloatArray, wders: FloatArray) -> FloatArray:
    """Derivatives of a rational curve from those of its homogeneous form (A4.2).

    Args:
        aders: derivatives of the weighted coordinates, shape (N, K + 1, dim).
        wders: derivatives of the weight, shape (N, K + 1).

    Returns:
        Shape (N, K + 1, dim).
    """
    from math import comb

    order = aders.shape[1] - 1
    out = np.empty_like(aders)
    for k in range(order + 1):
        val = aders[:, k].copy()
        for i in range(1, k + 1):
            val -= comb(k, i) * wders[:, i, None] * out[:, k - i]
        out[:, k] = val / wders[:, 0, None]
    return out


def rational_derivatives_2d(aders: FloatArray, wders: FloatArray) -> FloatArray:
    """Partial derivatives of a rational surface from its homogeneous form (A4.4).

    Args:
        aders: shape (N, K + 1, K + 1, 3), ``[:, k, l]`` = d^(k+l) A / du^k dv^l.
        wders: shape (N, K + 1, K + 1).

    Returns:
        Shape (N, K + 1, K + 1, 3).
    """
    from math import comb

    order = aders.shape[1] - 1
    out = np.empty_like(aders)
    for k in range(order + 1):
        for ell in range(order + 1):
            val = aders[:, k, ell].copy()
            for j in range(1, ell + 1):
                val -= comb(ell, j) * wders[:, 0, j, None] * out[:, k, ell - j]
            for i in range(1, k + 1):
                val -= comb(k, i) * wders[:, i, 0, None] * out[:, k - i, ell]
                acc = np.zeros_like(val)
                for j in range(1, ell + 1):
                    acc += comb(ell, j) * wders[:, i, j, None] * out[:, k - i, ell - j]
                val -= comb(k, i) * acc
            out[:, k, ell] = val / wders[:, 0, 0, None]
    return out
