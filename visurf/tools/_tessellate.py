"""Incremental re-tessellation after a local deformation (the viz/haptic fast path).

A regional push changes a surface over its region's support only; only the
grid samples there change. :class:`GridTessellator` keeps the last
tessellation (points, S_u, S_v, normals) and each direction's basis at its
samples in sparse form (span index and the p + 1 non-zero values with their
derivatives), so re-tessellating a new form evaluates the changed block of
samples from the (p + 1)(q + 1) control points over each, whatever the size of
the net:

* with ``changed`` (the deformed region, as a form node reports it) the block
  is that region's support, widened over any knots that differ between the
  two forms (inserted or removed); a direction whose knots changed gets its
  sparse basis again (a few hundred values);
* without it, a form with the same knots is compared with the last one
  control point by control point, and one with other knots is tessellated in
  full.

Results equal :meth:`BSplineSurface.tessellate` to round-off; rational
surfaces and degenerate normals take the full path.
"""

from __future__ import annotations

import logging

import numpy as np

from visurf.forms import BSplineSurface
from visurf.forms.lowlevel import Box, changed_box, sample_basis
from visurf.tools import _kernels
from visurf.typing import ArrayLike, FloatArray

logger = logging.getLogger(__name__)


class _Samples:
    """One direction's samples with their sparse basis for the current knots."""

    __slots__ = ("knots", "spans", "ts", "values")

    def __init__(self, ts: FloatArray) -> None:
        self.ts = ts
        self.knots: FloatArray | None = None
        self.spans = np.empty(ts.size, dtype=np.intp)
        self.values = np.empty((ts.size, 2, 1))

    def update(self, knots: FloatArray, degree: int) -> bool:
        """Take ``knots``; returns whether they differ from the ones held."""
        if self.knots is not None and (
            self.knots is knots
            or (self.values.shape[2] == degree + 1 and np.array_equal(self.knots, knots))
        ):
            self.knots = knots
            return False
        n = knots.size - degree - 1
        self.values = np.empty((self.ts.size, 2, degree + 1))
        sample_basis(self.ts, knots, degree, n, self.spans, self.values)
        self.knots = knots
        return True

    def rows(self, lo: float, hi: float) -> tuple[int, int]:
        """Sample index range ``[a0, a1)`` with ``lo <= t <= hi``."""
        return int(np.searchsorted(self.ts, lo, "left")), int(np.searchsorted(self.ts, hi, "right"))

    def touching(self, first: int, stop: int, degree: int) -> tuple[int, int]:
        """Sample range whose basis reaches control points ``first .. stop - 1``."""
        hit = np.flatnonzero((self.spans >= first) & (self.spans - degree < stop))
        return (int(hit[0]), int(hit[-1]) + 1) if hit.size else (0, 0)


class GridTessellator:
    """Points and normals of successive surfaces on one fixed grid ``us x vs``.

    Not thread-safe: one tessellator per consumer. The arrays it returns are
    read-only and never changed afterwards (callers may keep them).

    Args:
        us: grid parameters along u, shape (N_u,), increasing.
        vs: grid parameters along v, shape (N_v,), increasing.
    """

    def __init__(self, us: ArrayLike, vs: ArrayLike) -> None:
        self._us = np.asarray(us, dtype=np.float64).reshape(-1)
        self._vs = np.asarray(vs, dtype=np.float64).reshape(-1)
        self._samples = (_Samples(self._us), _Samples(self._vs))
        self._last: BSplineSurface | None = None
        self._pts = np.empty((self._us.size, self._vs.size, 3))
        self._su = np.empty_like(self._pts)
        self._sv = np.empty_like(self._pts)
        self._nrm = np.empty_like(self._pts)

    def tessellate(
        self, form: BSplineSurface, changed: Box | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Return ``(points, normals)`` of ``form`` on the grid, each (N_u, N_v, 3).

        Args:
            form: the surface.
            changed: the parameter region ``((u0, u1), (v0, v1))`` outside whose
                support ``form`` has the last form's geometry (what a
                deformation reports as its region); None to find out.

        Raises:
            ParameterDomainError: if the grid leaves the form's domain.
        """
        last = self._last
        if (
            last is None
            or form.is_rational
            or form.dim != 3
            or form.degree != last.degree
            or form.domain != last.domain
        ):
            return self._full(form)
        block = self._block(form, last, changed)
        if block is None:
            return self._full(form)
        return self._fill(form, block)

    def _block(
        self, form: BSplineSurface, last: BSplineSurface, changed: Box | None
    ) -> tuple[int, int, int, int] | None:
        """The grid block to evaluate again, or None for the full path."""
        if changed is None:
            if any(
                a is not b and not np.array_equal(a, b)
                for a, b in zip(form.knots, last.knots, strict=True)
            ):
                return None
            i0, i1, j0, j1 = _kernels.differing_box(form.control_points, last.control_points)
            if i1 == 0:
                return (0, 0, 0, 0)
            (su, sv), (p, q) = self._samples, form.degree
            return (*su.touching(i0, i1, p), *sv.touching(j0, j1, q))
        if len(changed) != 2:
            return None
        box = changed_box(last.knots, form.knots, form.degree, changed)
        (a0, a1), (b0, b1) = (
            s.rows(lo, hi) for s, (lo, hi) in zip(self._samples, box, strict=True)
        )
        return (a0, a1, b0, b1)

    def _full(self, form: BSplineSurface) -> tuple[FloatArray, FloatArray]:
        if form.is_rational or form.dim != 3:
            self._last = None
            return form.tessellate(self._us, self._vs)
        return self._fill(form, (0, self._us.size, 0, self._vs.size), fresh=True)

    def _fill(
        self, form: BSplineSurface, block: tuple[int, int, int, int], fresh: bool = False
    ) -> tuple[FloatArray, FloatArray]:
        for axis, samples in enumerate(self._samples):
            samples.update(form.knots[axis], form.degree[axis])
        # points and normals are handed out (read-only), so they are new arrays;
        # S_u and S_v are private and updated in place
        if fresh:
            pts, nrm = np.empty_like(self._pts), np.empty_like(self._nrm)
        else:
            pts, nrm = self._pts.copy(), self._nrm.copy()
        (su, sv), net = self._samples, form.control_points
        a0, a1, b0, b1 = block
        if a1 > a0 and b1 > b0:
            ok = _kernels.grid_block(
                net, su.spans, su.values, sv.spans, sv.values, block, pts, self._su, self._sv, nrm
            )
            if not ok:  # a degenerate normal: the form's own fallback handles it
                self._last = None
                return form.tessellate(self._us, self._vs)
        self._last, self._pts, self._nrm = form, pts, nrm
        return _frozen(pts), _frozen(nrm)

    def __repr__(self) -> str:
        return f"GridTessellator({self._us.size}x{self._vs.size})"


def _frozen(arr: FloatArray) -> FloatArray:
    arr.flags.writeable = False
    return arr
