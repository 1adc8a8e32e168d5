"""Triangle meshes and polylines of forms for display: sampled per knot span.

A B-spline is a polynomial on each knot span and may be only C0 or C1 at a
knot (RDDM inserts knots at every region bound; a sharp imprint puts several
close together). A grid of uniform samples misses those knots, so a crease
drawn from it wanders between them and a round rim looks scalloped. Here
every distinct knot is a sample and each span gets the same number of
sub-intervals (the textbook way to tessellate a spline, one span at a time),
within a bound on the samples per direction; past that bound a subset of the
knots, spread evenly, is kept.

The normals are the B-spline's own (``surface.tessellate``), never re-derived
from the triangles, so the shading shows the surface and not its mesh.
Pure numpy: the vispy scene and the Foxglove encoder both draw from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int32]
BoolArray = npt.NDArray[np.bool_]

#: Sub-intervals per knot span by default (a cubic looks smooth at 4).
DEFAULT_PER_SPAN = 4
#: Most samples per parametric direction by default.
DEFAULT_MAX_SAMPLES = 256


def _check_count(value: object, what: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise ValueError(f"{what} must be an int >= {least}, got {value!r}")
    return int(value)


def span_breaks(knots: npt.ArrayLike, lo: float, hi: float) -> FloatArray:
    """The distinct knots within ``[lo, hi]``, with ``lo`` and ``hi``, ascending."""
    k = np.asarray(knots, dtype=np.float64)
    inside = k[(k > lo) & (k < hi)]
    return np.unique(np.concatenate(([lo], inside, [hi])))


#: The least gap between two samples, in ulps of the larger: far enough apart
#: that ``b[i] + w * j / c`` never rounds onto its neighbour.
SAMPLE_GAP_ULPS = 4


def _room(b: FloatArray) -> npt.NDArray[np.int64]:
    """The most sub-intervals each span between breaks ``b`` holds, distinct in float64."""
    ulp = np.spacing(np.maximum(np.abs(b[:-1]), np.abs(b[1:])))
    return np.maximum(1, np.floor(np.diff(b) / (SAMPLE_GAP_ULPS * ulp))).astype(np.int64)


def _share(widths: FloatArray, room: npt.NDArray[np.int64], total: int) -> npt.NDArray[np.int64]:
    """``total`` sub-intervals shared out over spans: evenly, the remainder to the
    longest, none past a span's ``room`` (what is left over goes to the others)."""
    if total > int(room.sum()):
        raise ValueError(f"{total + 1} samples do not fit between breaks this close")
    counts = np.minimum(np.full(widths.size, total // widths.size, dtype=np.int64), room)
    by_width = np.argsort(-widths, kind="stable")
    while (left := total - int(counts.sum())) > 0:
        open_ = by_width[counts[by_width] < room[by_width]]
        even = max(1, left // open_.size)
        grow = np.minimum(room[open_] - counts[open_], even)
        if left < open_.size * even:  # the last few, one each to the longest
            grow = np.minimum(grow, 1)
            grow[np.cumsum(grow) > left] = 0
        counts[open_] += grow
    return counts


def span_samples(breaks: npt.ArrayLike, n: int) -> FloatArray:
    """``n`` ascending samples that contain every break, shared out per span.

    Each span between consecutive breaks gets ``(n - 1) // spans``
    sub-intervals; the remainder goes to the longest spans. A span too narrow
    to hold that many distinct float64 samples (breaks a few ulps apart) gets
    what it can hold, and the others share the rest. With fewer than
    ``spans + 1`` samples, ``n`` breaks spread evenly (the ends included) are
    the samples.

    Args:
        breaks: span ends, ascending and distinct, at least two.
        n: the number of samples, >= 2.

    Raises:
        ValueError: for fewer than two breaks, ``n`` < 2, or more samples than
            the breaks' interval holds distinct float64 values.
    """
    b = np.asarray(breaks, dtype=np.float64)
    n = _check_count(n, "n", 2)
    if b.ndim != 1 or b.size < 2:
        raise ValueError(f"breaks must hold at least two values, got {b.size}")
    spans = b.size - 1
    if n < spans + 1:
        return b[np.round(np.linspace(0, spans, n)).astype(np.int64)]
    counts = _share(np.diff(b), _room(b), n - 1)
    # span i holds b[i] + (b[i+1] - b[i]) * j / counts[i], j = 0 .. counts[i] - 1
    span = np.repeat(np.arange(spans), counts)
    j = np.arange(n - 1) - np.repeat(np.cumsum(counts) - counts, counts)
    inner = b[span] + (b[span + 1] - b[span]) * (j / counts[span])
    return np.concatenate((inner, b[-1:]))


def sample_count(breaks: npt.ArrayLike, per_span: int, max_samples: int) -> int:
    """Samples for ``per_span`` sub-intervals in every span, at most ``max_samples``."""
    spans = np.asarray(breaks).size - 1
    return max(2, min(_check_count(max_samples, "max_samples", 2), spans * per_span + 1))


def axis_samples(
    knots: npt.ArrayLike,
    lo: float,
    hi: float,
    *,
    per_span: int = DEFAULT_PER_SPAN,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    samples: int | None = None,
) -> FloatArray:
    """Display samples of one parametric direction over ``[lo, hi]``.

    Args:
        knots: the direction's knot vector.
        lo, hi: the domain.
        per_span: sub-intervals per knot span (ignored when ``samples`` is given).
        max_samples: the bound on the samples.
        samples: exactly this many samples instead (still every knot while
            there are enough).

    Raises:
        ValueError: for a count that is not an int >= 1 (``per_span``) or >= 2.
    """
    breaks = span_breaks(knots, lo, hi)
    if samples is None:
        n = sample_count(breaks, _check_count(per_span, "per_span", 1), max_samples)
    else:
        n = _check_count(samples, "samples", 2)
    return span_samples(breaks, n)


def grid_faces(n_u: int, n_v: int) -> IntArray:
    """Triangles of an (n_u, n_v) vertex grid laid out row-major, shape (2 (n_u-1)(n_v-1), 3)."""
    i, j = np.meshgrid(np.arange(n_u - 1), np.arange(n_v - 1), indexing="ij")
    a = (i * n_v + j).reshape(-1)
    b, c = a + 1, a + n_v
    d = c + 1
    return np.concatenate((np.stack((a, c, b), 1), np.stack((b, c, d), 1))).astype(np.int32)


def clip_interval(interval: Any, lo: float, hi: float) -> tuple[float, ...]:
    """``interval`` clipped to [lo, hi]; () when it is malformed or empty there."""
    try:
        a, b = (float(x) for x in interval)
    except (TypeError, ValueError):
        return ()
    a, b = max(a, lo), min(b, hi)
    return (a, b) if a < b else ()


def net_segments(ctrl: npt.ArrayLike) -> FloatArray:
    """Line-segment endpoints (2K, 3) of a control net (n_u, n_v, 3)."""
    c = np.asarray(ctrl, dtype=np.float64)
    along_u = np.stack((c[:-1, :], c[1:, :]), axis=2).reshape(-1, 3)
    along_v = np.stack((c[:, :-1], c[:, 1:]), axis=2).reshape(-1, 3)
    return np.concatenate((along_u, along_v))


@dataclass(frozen=True, slots=True)
class SurfaceMesh:
    """A surface sampled for display.

    Attributes:
        us, vs: the parameter samples, shapes (n_u,), (n_v,).
        points_m: the surface at the samples, shape (n_u, n_v, 3), metres.
        normals: unit normals there, shape (n_u, n_v, 3).
        faces: triangles over the row-major vertex grid, shape (M, 3).
        region: the region drawn highlighted, ``((u0, u1), (v0, v1))`` clipped
            to the domain, or ``()``.
        in_region: per vertex, whether it lies in the region, shape (n_u, n_v).
    """

    us: FloatArray
    vs: FloatArray
    points_m: FloatArray
    normals: FloatArray
    faces: IntArray
    region: tuple[tuple[float, float], ...]
    in_region: BoolArray

    def region_faces(self) -> BoolArray:
        """Per triangle, whether all its corners lie in the region, shape (M,)."""
        inside = self.in_region.reshape(-1)
        return np.asarray(inside[self.faces].all(axis=1))

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Axis-aligned ``(lower, upper)`` corners of the sampled points."""
        flat = self.points_m.reshape(-1, 3)
        return flat.min(axis=0), flat.max(axis=0)

    def region_outline(self, lift_m: float) -> FloatArray:
        """The region's border as a closed polyline on the surface, lifted ``lift_m`` along the
        normal (so it is not hidden), shape (K, 3); empty without a region.

        The region's bounds are samples of the mesh, so the border is its
        rows and columns there: no evaluation.
        """
        if not self.region:
            return np.zeros((0, 3))
        (a, b), (c, d) = self.region
        i0, i1 = int(np.searchsorted(self.us, a)), int(np.searchsorted(self.us, b))
        j0, j1 = int(np.searchsorted(self.vs, c)), int(np.searchsorted(self.vs, d))
        lifted = self.points_m + lift_m * self.normals
        return np.concatenate(
            (
                lifted[i0 : i1 + 1, j0],
                lifted[i1, j0 : j1 + 1],
                lifted[i1 : i0 - 1 if i0 else None : -1, j1],
                lifted[i0, j1 : j0 - 1 if j0 else None : -1],
            )
        )


def surface_mesh(
    form: Any,
    region: tuple[tuple[float, float], ...] = (),
    *,
    per_span: int = DEFAULT_PER_SPAN,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    samples: tuple[int, int] | None = None,
) -> SurfaceMesh:
    """Sample a B-spline surface per knot span: points, normals, triangles, region.

    Args:
        form: a ``BSplineSurface`` (3-D control points).
        region: the parameter region to highlight (a FormState's ``region``);
            its bounds become samples too.
        per_span: sub-intervals per knot span.
        max_samples: the bound on samples per direction.
        samples: exactly ``(n_u, n_v)`` samples instead.

    Raises:
        ValueError: for a surface whose control points are not 3-D, or a bad count.
    """
    if form.dim != 3:
        raise ValueError(f"a surface needs 3-D control points to be drawn, got dim {form.dim}")
    (u0, u1), (v0, v1) = form.domain
    ru: tuple[float, ...] = ()
    rv: tuple[float, ...] = ()
    if len(region) == 2:
        ru, rv = clip_interval(region[0], u0, u1), clip_interval(region[1], v0, v1)
        if not (ru and rv):
            ru = rv = ()
    ku, kv = form.knots
    n_u, n_v = (None, None) if samples is None else samples
    us = axis_samples(ku, u0, u1, per_span=per_span, max_samples=max_samples, samples=n_u)
    vs = axis_samples(kv, v0, v1, per_span=per_span, max_samples=max_samples, samples=n_v)
    if ru:
        us = np.unique(np.concatenate((us, ru)))
        vs = np.unique(np.concatenate((vs, rv)))
    pts, nrm = form.tessellate(us, vs)
    if ru:
        inside = np.logical_and.outer((us >= ru[0]) & (us <= ru[1]), (vs >= rv[0]) & (vs <= rv[1]))
    else:
        inside = np.zeros((us.size, vs.size), dtype=bool)
    return SurfaceMesh(
        us=us,
        vs=vs,
        points_m=np.asarray(pts, dtype=np.float64),
        normals=np.asarray(nrm, dtype=np.float64),
        faces=grid_faces(us.size, vs.size),
        region=(ru, rv) if ru else (),  # type: ignore[arg-type]
        in_region=inside,
    )


def as_3d(points: npt.ArrayLike) -> FloatArray:
    """Points (N, d) as (N, 3): padded with zeros (d < 3) or cut (d > 3)."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[1] == 3:
        return p
    out = np.zeros((p.shape[0], 3))
    out[:, : min(3, p.shape[1])] = p[:, :3]
    return out


def curve_points(
    form: Any,
    interval: tuple[float, float] | None = None,
    *,
    per_span: int = 4 * DEFAULT_PER_SPAN,
    max_samples: int = 4 * DEFAULT_MAX_SAMPLES,
) -> FloatArray:
    """A curve (or its part over ``interval``) as a polyline through every knot, shape (N, 3)."""
    t0, t1 = form.domain if interval is None else interval
    ts = axis_samples(form.knots, t0, t1, per_span=per_span, max_samples=max_samples)
    return as_3d(np.asarray(form.evaluate_many(ts), dtype=np.float64))
