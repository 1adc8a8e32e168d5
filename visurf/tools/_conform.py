"""Make a surface region take a target shape, RDDM-style (shared by curving and twisting tools).

A face tool knows, for any surface point, where that point should go (pressed
onto a sphere, rotated about an axis, or left where it is). This module turns
such a point map into a new surface: knots are inserted at the region's
bounds (and inside, until ``min_movable`` control points move per direction,
:func:`visurf.tools._region.prepare_surface_region`), the region is sampled
on a grid, and the movable control points are displaced by least squares so
the samples land on their targets (:func:`solve_displacements`). Control
points whose support leaves the region never move, so the surface outside the
region is unchanged exactly, and the border keeps the requested continuity.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms.lowlevel import basis_matrix
from visurf.tools._region import (
    curve_basis_rows,
    prepare_curve_region,
    prepare_surface_region,
    solve_displacements,
    surface_basis_rows,
)
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: Fit samples per knot span of the prepared region, per direction.
SAMPLES_PER_SPAN = 3

#: Where each of N points (N, dim) should go, (N, dim).
PointMap = Callable[[FloatArray], FloatArray]


def conform_region(
    surface: BSplineSurface,
    box: tuple[tuple[float, float], tuple[float, float]],
    targets: PointMap,
    *,
    spacing_m: float,
    min_movable: int,
    continuity: int | None = None,
    regularization: float = 1e-9,
) -> tuple[BSplineSurface, tuple[tuple[float, float], tuple[float, float]]]:
    """Fit the region ``box`` of ``surface`` to the point map ``targets``.

    Args:
        surface: the surface to deform (3D).
        box: ``((u0, u1), (v0, v1))`` inside the domain.
        targets: maps points (N, dim) of the form to where they should go (N, dim).
        spacing_m: the widest knot spacing (metres along the surface) the
            region may keep; it sets how fine a shape the region can take.
        min_movable: movable control points guaranteed per direction at least.
        continuity: border continuity C^k (None for C^(p-1)).
        regularization: Tikhonov weight of the least-squares solve.

    Returns:
        The new surface (refined knots) and the region fitted: ``box`` with
        its bounds snapped onto nearby knots; unchanged outside that region.

    Raises:
        DeformationError: if the region cannot be set up or the solve fails.
    """
    lengths = _box_lengths(surface, box)
    count = max(min_movable, *(math.ceil(length / spacing_m) for length in lengths))
    region = prepare_surface_region(
        surface, box[0], box[1], continuity=continuity, min_movable=count
    )
    form = region.form
    (p, q), (ku, kv), (n_u, n_v) = form.degree, form.knots, form.shape
    us = _samples(ku, *region.bounds[0])
    vs = _samples(kv, *region.bounds[1])
    grid = form.evaluate_grid(us, vs)
    residuals = targets(grid.reshape(-1, 3)).reshape(grid.shape) - grid
    mu, mv = list(region.movable_u), list(region.movable_v)
    if form.is_rational:
        uu, vv = np.meshgrid(us, vs, indexing="ij")
        full = surface_basis_rows(form, uu.reshape(-1), vv.reshape(-1))
        rows = full[:, region.mask().reshape(-1)]
        moved = solve_displacements(
            rows,
            residuals.reshape(-1, 3),
            np.ones(rows.shape[1], dtype=bool),
            regularization=regularization,
        ).reshape(len(mu), len(mv), 3)
    else:
        # The rows are the Kronecker product Bu x Bv, whose least-squares
        # inverse is Bu+ x Bv+: two small solves instead of one dense one.
        left = _pseudo_inverse(basis_matrix(us, ku, p, n_u)[0][:, mu], regularization)
        right = _pseudo_inverse(basis_matrix(vs, kv, q, n_v)[0][:, mv], regularization)
        moved = np.moveaxis(left @ np.moveaxis(residuals, -1, 0) @ right.T, 0, -1)
    ctrl = np.array(form.control_points)
    ctrl[np.ix_(mu, mv)] += moved
    if not np.all(np.isfinite(ctrl)):
        raise DeformationError(
            "the region fit produced a non-finite control point; nothing changed"
        )
    logger.debug("conform: box %s, %d x %d movable, %d samples", box, len(mu), len(mv), grid.size)
    return form.with_control_points(ctrl), region.bounds


def conform_curve_region(
    curve: BSplineCurve,
    interval: tuple[float, float],
    targets: PointMap,
    *,
    spacing_m: float,
    min_movable: int,
    continuity: int | None = None,
    regularization: float = 1e-9,
) -> tuple[BSplineCurve, tuple[float, float]]:
    """The curve analogue of :func:`conform_region` over ``interval`` = (t0, t1).

    Returns:
        The new curve and the interval fitted (bounds snapped onto nearby knots).

    Raises:
        DeformationError: if the region cannot be set up or the solve fails.
    """
    lo, hi = interval
    probe = curve.evaluate(np.linspace(lo, hi, 17))
    length = float(np.linalg.norm(np.diff(probe, axis=0), axis=1).sum())
    count = max(min_movable, math.ceil(length / spacing_m))
    region = prepare_curve_region(curve, lo, hi, continuity=continuity, min_movable=count)
    form = region.form
    ts = _samples(form.knots, *region.bounds)
    points = form.evaluate(ts)
    mask = np.zeros(form.n_control, dtype=bool)
    mask[list(region.movable)] = True
    moved = solve_displacements(
        curve_basis_rows(form, ts), targets(points) - points, mask, regularization=regularization
    )
    ctrl = form.control_points + moved
    if not np.all(np.isfinite(ctrl)):
        raise DeformationError(
            "the region fit produced a non-finite control point; nothing changed"
        )
    return form.with_control_points(ctrl), region.bounds


def _pseudo_inverse(rows: FloatArray, regularization: float) -> FloatArray:
    """(A^T A + r I)^-1 A^T for basis rows A (M, k)."""
    gram = rows.T @ rows + regularization * np.eye(rows.shape[1])
    try:
        return np.asarray(np.linalg.solve(gram, rows.T), dtype=np.float64)
    except np.linalg.LinAlgError as err:
        raise DeformationError("the region fit is singular; enlarge the region") from err


def _box_lengths(
    surface: BSplineSurface, box: tuple[tuple[float, float], tuple[float, float]]
) -> tuple[float, float]:
    """Lengths (metres) of the iso-curves through the box centre, along u and along v."""
    (u0, u1), (v0, v1) = box
    s = np.linspace(0.0, 1.0, 17)
    along_u = surface.evaluate(u0 + s * (u1 - u0), np.full(s.size, 0.5 * (v0 + v1)))
    along_v = surface.evaluate(np.full(s.size, 0.5 * (u0 + u1)), v0 + s * (v1 - v0))
    return (
        float(np.linalg.norm(np.diff(along_u, axis=0), axis=1).sum()),
        float(np.linalg.norm(np.diff(along_v, axis=0), axis=1).sum()),
    )


def _samples(knots: FloatArray, lo: float, hi: float) -> FloatArray:
    """Parameters over [lo, hi]: SAMPLES_PER_SPAN per knot span, span ends included."""
    breaks = np.unique(np.concatenate(([lo, hi], knots[(knots > lo) & (knots < hi)])))
    frac = np.arange(SAMPLES_PER_SPAN) / SAMPLES_PER_SPAN
    inner = (breaks[:-1, None] + frac[None, :] * np.diff(breaks)[:, None]).reshape(-1)
    return np.append(inner, hi)


def widened_box(
    surface: BSplineSurface,
    box: tuple[tuple[float, float], tuple[float, float]],
    fraction: float,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """``box`` widened by ``fraction`` of its size on every side, clipped to the domain."""
    out = []
    for (lo, hi), (d0, d1) in zip(box, surface.domain, strict=True):
        pad = fraction * (hi - lo)
        out.append((max(d0, lo - pad), min(d1, hi + pad)))
    return out[0], out[1]


#: A box is widened onto existing knots up to this fraction of its extent (per
#: side) instead of inserting new knots next to them.
SNAP_FRACTION = 0.25


def snap_box(
    surface: BSplineSurface, box: tuple[tuple[float, float], ...]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Widen each side of ``box`` onto the nearest existing knot within ``SNAP_FRACTION``.

    A tool's box comes from probes, so it is only known to a probe spacing;
    widening it onto knots already there (from earlier pushes of a stroke)
    keeps it covering the pushed part while adding no knots.
    """
    out = []
    for knots, degree, n, (lo, hi) in zip(
        surface.knots, surface.degree, surface.shape, box, strict=True
    ):
        reach = SNAP_FRACTION * (hi - lo)
        distinct = np.unique(knots[degree : n + 1])
        below = distinct[(distinct <= lo) & (distinct >= lo - reach)]
        above = distinct[(distinct >= hi) & (distinct <= hi + reach)]
        out.append((float(below[-1]) if below.size else lo, float(above[0]) if above.size else hi))
    return out[0], out[1]
