"""Incremental re-tessellation after a local deformation (the viz/haptic fast path).

A regional push moves a few control points; only the grid samples whose
basis functions reach those points change. :class:`GridTessellator` keeps
the last tessellation (points, S_u, S_v, normals) and, for a new form with
the same knots, adds ``Bu[a, I] dP[I, J] Bv[b, J]^T`` to the changed block
only and recomputes the normals there. Results equal
:meth:`BSplineSurface.tessellate` to round-off; rational surfaces, changed
knots or degenerate normals take the full path.
"""

from __future__ import annotations

import logging

import numpy as np

from visurf.forms import BSplineSurface
from visurf.tools import _kernels
from visurf.typing import ArrayLike, FloatArray

logger = logging.getLogger(__name__)

#: Full re-tessellation after this many incremental updates, so round-off
#: from summed increments cannot build up.
REFRESH_EVERY = 512


class GridTessellator:
    """Points and normals of successive surfaces on one fixed grid ``us x vs``.

    Not thread-safe: one tessellator per consumer. The arrays it returns are
    read-only and never changed afterwards (callers may keep them).

    Args:
        us: grid parameters along u, shape (N_u,).
        vs: grid parameters along v, shape (N_v,).
    """

    def __init__(self, us: ArrayLike, vs: ArrayLike) -> None:
        self._us = np.asarray(us, dtype=np.float64).reshape(-1)
        self._vs = np.asarray(vs, dtype=np.float64).reshape(-1)
        self._last: BSplineSurface | None = None
        self._pts: FloatArray | None = None
        self._su: FloatArray | None = None
        self._sv: FloatArray | None = None
        self._nrm: FloatArray | None = None
        self._basis: tuple[FloatArray, FloatArray] = (np.empty((2, 0, 0)), np.empty((2, 0, 0)))
        self._reach: tuple[FloatArray, ...] = ()
        self._updates = 0

    def tessellate(self, form: BSplineSurface) -> tuple[FloatArray, FloatArray]:
        """Return ``(points, normals)`` of ``form`` on the grid, each (N_u, N_v, 3).

        Raises:
            ParameterDomainError: if the grid leaves the form's domain.
        """
        last = self._last
        if (
            last is None
            or self._updates >= REFRESH_EVERY
            or form.is_rational
            or form.degree != last.degree
            or form.shape != last.shape
            or not _same_knots(form, last)
        ):
            return self._full(form)
        out = self._incremental(form, last)
        return self._full(form) if out is None else out

    def _full(self, form: BSplineSurface) -> tuple[FloatArray, FloatArray]:
        bu, bv = form.grid_basis(self._us, self._vs, 1)
        net = form.control_points.transpose(2, 0, 1)  # (3, n_u, n_v)
        if form.is_rational:
            pts, nrm = form.tessellate(self._us, self._vs)
            self._last = None  # rational: always full
            return pts, nrm
        t0, t1 = np.matmul(bu[0], net), np.matmul(bu[1], net)
        pts = np.ascontiguousarray(np.moveaxis(np.matmul(t0, bv[0].T), 0, -1))
        su = np.ascontiguousarray(np.moveaxis(np.matmul(t1, bv[0].T), 0, -1))
        sv = np.ascontiguousarray(np.moveaxis(np.matmul(t0, bv[1].T), 0, -1))
        unit = _normals(su, sv)
        if unit is None:
            self._last = None
            return form.tessellate(self._us, self._vs)
        nrm = unit
        self._last, self._pts, self._su, self._sv, self._nrm = form, pts, su, sv, nrm
        self._basis = (bu, bv)
        self._reach = (*_reach(bu), *_reach(bv))
        self._updates = 0
        return _frozen(pts), _frozen(nrm)

    def _incremental(
        self, form: BSplineSurface, last: BSplineSurface
    ) -> tuple[FloatArray, FloatArray] | None:
        if self._pts is None or self._su is None or self._sv is None or self._nrm is None:
            return None
        i0, i1, j0, j1 = _kernels.changed_box(form.control_points, last.control_points)
        if i1 == 0:
            self._last = form
            return self._pts, self._nrm
        diff = form.control_points - last.control_points
        first_u, stop_u, first_v, stop_v = self._reach
        a0, a1 = int(first_u[i0:i1].min()), int(stop_u[i0:i1].max())
        b0, b1 = int(first_v[j0:j1].min()), int(stop_v[j0:j1].max())
        # points and normals are handed out (read-only), so they are new arrays;
        # S_u and S_v are private and updated in place (a failed block update
        # falls back to the full path, which recomputes them).
        pts, nrm, su, sv = self._pts.copy(), self._nrm.copy(), self._su, self._sv
        if a1 > a0 and b1 > b0:
            bu, bv = self._basis
            if not _kernels.add_block(
                pts, su, sv, nrm, bu, bv, diff, (i0, i1, a0, a1), (j0, j1, b0, b1)
            ):
                return None
        self._last, self._pts, self._su, self._sv, self._nrm = form, pts, su, sv, nrm
        self._updates += 1
        return _frozen(pts), _frozen(nrm)


def _reach(mats: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per control point, the first and one-past-last grid sample its basis reaches."""
    touched = np.any(mats != 0.0, axis=0)  # (N, n)
    count = touched.shape[0]
    any_ = touched.any(axis=0)
    first = np.where(any_, np.argmax(touched, axis=0), count)
    stop = np.where(any_, count - np.argmax(touched[::-1], axis=0), 0)
    return first, stop


def _same_knots(a: BSplineSurface, b: BSplineSurface) -> bool:
    ka, kb = a.knots, b.knots
    if ka[0] is kb[0] and ka[1] is kb[1]:  # forms derived by with_control_points share them
        return True
    return np.array_equal(ka[0], kb[0]) and np.array_equal(ka[1], kb[1])


def _frozen(arr: FloatArray) -> FloatArray:
    arr.flags.writeable = False
    return arr


def _normals(su: FloatArray, sv: FloatArray) -> FloatArray | None:
    """Unit S_u x S_v, or None where it (nearly) vanishes (caller falls back)."""
    cross = np.cross(su, sv)
    length = np.sqrt(np.einsum("...i,...i->...", cross, cross))
    scale = np.sqrt(np.einsum("...i,...i->...", su, su) * np.einsum("...i,...i->...", sv, sv))
    if np.any(length <= 1e-14 * np.maximum(scale, 1e-300)):
        return None
    return cross / length[..., None]
