"""Bit-exact differences between two forms, for a history that stores changes, not forms.

A regional deformation changes a form locally: knots inserted or removed in a
few places, and control points moved in a block. :func:`form_delta` records
what turns one form (``source``) back into another (``target``): per
direction the knots that differ (the run between the common prefix and
suffix), the target's control point rows (u) and columns (v) whose knot
windows touch those knots, and the target's values in the bounding box of
the other control points that differ. Everything else is taken from the
source through the index shift the knot change implies. :meth:`FormDelta.apply`
rebuilds the target exactly (the same float64 bits, the same homogeneous net
for a rational form), whatever the two forms are; forms of another degree,
dimension or kind are stored whole.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from visurf.forms import _net_kernels
from visurf.forms._common import frozen
from visurf.forms._curve import BSplineCurve
from visurf.forms._surface import BSplineSurface
from visurf.typing import FloatArray

Form = BSplineCurve | BSplineSurface


@dataclass(frozen=True, slots=True)
class _Axis:
    """One direction of a delta.

    Attributes:
        knots: the target's knot vector (small next to the net).
        source_row: per target row, the source row it equals (its knot
            window is the same run of shared knots), or -1.
        band: the target rows with no source row (their values are stored).
    """

    knots: FloatArray
    source_row: np.ndarray
    band: np.ndarray

    @property
    def count(self) -> int:
        """The target's number of control points in this direction."""
        return int(self.source_row.size)


def _axis(degree: int, source: FloatArray, target: FloatArray) -> _Axis:
    """Match the two sorted knot vectors and find which target rows keep a source row.

    The k-th copy of a value in the target matches the k-th copy in the
    source when the source has that many; a target row (knots ``i .. i+p+1``)
    keeps a source row when all its knots match consecutive source knots.
    """
    lo_s = np.searchsorted(source, target, side="left")
    copy = np.arange(target.size) - np.searchsorted(target, target, side="left")
    matched = copy < np.searchsorted(source, target, side="right") - lo_s
    at = np.where(matched, lo_s + copy, -2)
    width = degree + 2
    ok = matched[:-1] & matched[1:] & (np.diff(at) == 1)  # knot k and k + 1 adjacent in both
    bad = np.concatenate(([0], np.cumsum(~ok)))
    n_t = target.size - degree - 1
    rows = np.arange(n_t)
    keeps = (bad[rows + width - 1] - bad[rows]) == 0
    source_row = np.where(keeps, at[:n_t], -1)
    return _Axis(target.copy(), source_row, np.flatnonzero(~keeps))


def _arrays(form: Form) -> list[FloatArray]:
    """The arrays that make the form's value bit for bit: control points, and the
    homogeneous net for a rational form (weights are its last coordinate)."""
    return [form.control_points, form.homogeneous] if form.is_rational else [form.control_points]


@dataclass(frozen=True, slots=True)
class FormDelta:
    """What rebuilds ``target`` from ``source`` (see the module docstring).

    Build it with :func:`form_delta`; :attr:`nbytes` is what it holds.
    """

    whole: Any
    axes: tuple[_Axis, ...] = ()
    bands: tuple[tuple[FloatArray, ...], ...] = ()
    moved: tuple[np.ndarray, ...] = ()
    moved_values: tuple[FloatArray, ...] = ()

    @property
    def nbytes(self) -> int:
        """Bytes of array data the delta keeps (a whole form: its arrays)."""
        if self.whole is not None:
            return form_nbytes(self.whole)
        total = sum(a.knots.nbytes + a.source_row.nbytes + a.band.nbytes for a in self.axes)
        total += sum(arr.nbytes for band in self.bands for arr in band)
        total += sum(arr.nbytes for arr in self.moved)
        return total + sum(arr.nbytes for arr in self.moved_values)

    def apply(self, source: Any) -> Any:
        """The target, rebuilt from ``source`` (the form the delta was made against)."""
        if self.whole is not None:
            return self.whole
        knots = [frozen(ax.knots.copy()) for ax in self.axes]
        out = [frozen(self._rebuild_array(arr, i)) for i, arr in enumerate(_arrays(source))]
        hom = out[1] if len(out) > 1 else None
        if isinstance(source, BSplineSurface):
            return BSplineSurface._from_parts(source.degree, (knots[0], knots[1]), out[0], hom)
        return BSplineCurve._from_parts(source.degree, knots[0], out[0], hom)

    def _rebuild_array(self, arr: FloatArray, which: int) -> FloatArray:
        shape = tuple(ax.count for ax in self.axes) + arr.shape[len(self.axes) :]
        new = np.empty(shape)
        keep = [np.flatnonzero(ax.source_row >= 0) for ax in self.axes]
        index = [ax.source_row[k] for ax, k in zip(self.axes, keep, strict=True)]
        if len(self.axes) == 2:
            new[np.ix_(keep[0], keep[1])] = arr[np.ix_(index[0], index[1])]
            new[self.axes[0].band, :] = self.bands[0][which]
            new[:, self.axes[1].band] = self.bands[1][which]
        else:
            new[keep[0]] = arr[index[0]]
            new[self.axes[0].band] = self.bands[0][which]
        if self.moved:
            new[self.moved] = self.moved_values[which]
        return new


def form_nbytes(form: Any) -> int:
    """Bytes of array data a form value holds (knots, control points, weights, homogeneous net)."""
    if not isinstance(form, BSplineCurve | BSplineSurface):
        return 0
    knots = form.knots if isinstance(form, BSplineSurface) else (form.knots,)
    total = sum(k.nbytes for k in knots) + form.control_points.nbytes
    if form._hom is not None:
        total += form._hom.nbytes
    if form.weights is not None:
        total += form.weights.nbytes
    return total


def _comparable(source: Any, target: Any) -> bool:
    return (
        isinstance(target, BSplineCurve | BSplineSurface)
        and type(source) is type(target)
        and source.degree == target.degree
        and source.dim == target.dim
        and source.is_rational == target.is_rational
    )


def form_delta(source: Any, target: Any) -> FormDelta:
    """The delta that rebuilds ``target`` from ``source``, bit for bit.

    Anything but two forms of one kind, degree, dimension and rationality is
    kept whole.
    """
    if not _comparable(source, target):
        return FormDelta(whole=target)
    degrees: tuple[int, ...]
    s_knots: tuple[FloatArray, ...]
    t_knots: tuple[FloatArray, ...]
    if isinstance(target, BSplineSurface):
        degrees, s_knots, t_knots = target.degree, source.knots, target.knots
    else:
        degrees, s_knots, t_knots = (target.degree,), (source.knots,), (target.knots,)
    axes = tuple(_axis(d, s, t) for d, s, t in zip(degrees, s_knots, t_knots, strict=True))
    t_arrays, s_arrays = _arrays(target), _arrays(source)
    bands = []
    for i, ax in enumerate(axes):
        sl = (slice(None),) * i + (ax.band,)
        bands.append(tuple(arr[sl] for arr in t_arrays))  # fancy indexing copies
    # the rest: compare through the row maps; keep each control point that differs
    surface = len(axes) == 2
    rows = axes[0].source_row
    cols = axes[1].source_row if surface else np.zeros(1, dtype=np.intp)
    marks = np.zeros((rows.size, cols.size), dtype=np.bool_)
    found = 0
    for t_arr, s_arr in zip(t_arrays, s_arrays, strict=True):
        t3, s3 = (t_arr, s_arr) if surface else (t_arr[:, None, :], s_arr[:, None, :])
        mask = np.empty_like(marks)
        found += _net_kernels.differing(t3, s3, rows, cols, mask)
        marks |= mask
    moved: tuple[np.ndarray, ...] = ()
    values: tuple[FloatArray, ...] = ()
    if found:
        hit = np.nonzero(marks)
        moved = tuple(h.astype(np.int32) for h in hit[: len(axes)])
        values = tuple(arr[moved] for arr in t_arrays)
    return FormDelta(None, axes, tuple(bands), moved, values)
