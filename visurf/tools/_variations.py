"""The paper's variations of direct deformation: swell (figure 4-b) and angle (figure 2-c).

* :func:`swell`: a region that swells out when pushed. Inside the RDDM region
  every point moves along its own normal by ``h * b(s)``, where ``h`` is the
  push depth along the normal at the pushed point and ``b`` a smooth bump
  that is 1 at the pushed parameter and falls to 0 (with zero first and
  second derivatives) at the region borders: ``b = prod (1 - r^2)^3`` with
  ``r`` the parameter's relative distance from the pushed one toward each
  border. The movable control points are fitted to that displacement field
  by least squares, with the pushed point landing on the cursor exactly.
  Normals are the surface normals, the in-plane normals of a planar (2-D)
  curve, and the push direction for a space curve.
* :func:`make_angle`: three parameters ``t_start < t_corner < t_end`` on a
  curve. Knots of multiplicity p are inserted at all three, so the curve
  interpolates a control point at each and may have a corner (C0) at
  ``t_corner``; the control points of each leg are then placed on a straight
  segment (at their Greville abscissae, so the legs are also uniformly
  parametrised) with the requested leg lengths and corner angle. The corner
  stays where it was; the first leg keeps its direction and the second is
  turned about the plane normal. The end control points are shared with the
  rest of the curve, so the change reaches one knot span beyond ``t_start``
  and ``t_end`` (and no further).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from visurf.errors import DeformationError
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.forms.lowlevel import multiplicity
from visurf.tools._formops import (
    Form,
    basis_row,
    check_form,
    flat_control,
    param_tuple,
    point_at,
    target_point,
    with_flat_control,
)
from visurf.tools._rddm import check_inside, form_domain, movable_mask, prepared_region
from visurf.tools._region import (
    DEFAULT_KNOT_SNAP,
    DEFAULT_MIN_MOVABLE,
    curve_basis_rows,
    solve_displacements,
    surface_basis_rows,
)
from visurf.typing import ArrayLike, FloatArray

logger = logging.getLogger(__name__)

#: Fit samples per movable control point and direction for the swell.
SWELL_SAMPLES_PER_CONTROL = 4


def bump(values: FloatArray, lo: float, centre: float, hi: float) -> FloatArray:
    """The swell profile along one direction: 1 at ``centre``, 0 (C2) at ``lo`` and ``hi``.

    ``(1 - r^2)^3`` with ``r = (t - centre) / (centre - lo)`` below the centre
    and ``(t - centre) / (hi - centre)`` above it; 0 outside ``[lo, hi]``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # centre on a domain edge
        below = (values - centre) / (centre - lo)
        above = (values - centre) / (hi - centre)
    r = np.where(values < centre, below, above)
    return np.where(np.abs(r) < 1.0, (1.0 - r * r) ** 3, 0.0)


def swell(
    form: Form,
    region: Any,
    params: float | Sequence[float],
    target: ArrayLike,
    *,
    continuity: int | None = None,
    min_movable: int = DEFAULT_MIN_MOVABLE,
    snap: float = DEFAULT_KNOT_SNAP,
) -> Form:
    """Swell ``region`` out so that ``F(params)`` lands on ``target`` (figure 4-b).

    Args:
        form: a curve or surface.
        region: ``(tb, te)`` or ``((u0, u1), (v0, v1))``.
        params: the pushed parameter, strictly inside the region.
        target: the cursor, ``dim`` coordinates.
        continuity: border continuity k (C^k), or None for C^(p-1).
        min_movable: least number of movable control points per direction.
        snap: bounds this close (fraction of the local knot span) to a knot
            snap onto it, as in :func:`regional_push`; 0 keeps them exact.

    Returns:
        The deformed form with the region's knots inserted; unchanged outside
        the region (as snapped).

    Raises:
        DeformationError: for a bad region, parameter, target or continuity.
    """
    refined, reg, ranges = prepared_region(
        form,
        region,
        continuity=continuity,
        min_movable=min_movable,
        snap=snap,
        inside=param_tuple(check_form(form), params),
    )
    s = param_tuple(refined, params)
    check_inside(reg, s, form_domain(refined))
    x = target_point(refined, target)
    delta = x - point_at(refined, s)
    mask = movable_mask(refined, ranges)
    axes = [
        np.linspace(lo, hi, SWELL_SAMPLES_PER_CONTROL * len(rng) + 3)
        for (lo, hi), rng in zip(reg, ranges, strict=True)
    ]
    if isinstance(refined, BSplineSurface):
        uu, vv = (g.reshape(-1) for g in np.meshgrid(*axes, indexing="ij"))
        rows = surface_basis_rows(refined, uu, vv)
        profile = bump(uu, reg[0][0], s[0], reg[0][1]) * bump(vv, reg[1][0], s[1], reg[1][1])
        dirs = np.asarray(refined.normal(uu, vv))
        n0 = np.asarray(refined.normal(s[0], s[1]))
    else:
        tt = axes[0]
        rows = curve_basis_rows(refined, tt)
        profile = bump(tt, reg[0][0], s[0], reg[0][1])
        dirs, n0 = _curve_directions(refined, tt, s[0], delta)
    depth = float(delta @ n0)
    if depth < 0.0:  # orient the normals toward the push
        dirs, depth = -dirs, -depth
    residuals = (profile * depth)[:, None] * dirs
    disp = solve_displacements(
        rows,
        residuals,
        mask.astype(np.float64),
        exact_rows=basis_row(refined, s)[None, :],
        exact_residuals=delta[None, :],
    )
    return with_flat_control(refined, flat_control(refined) + disp)


def _curve_directions(
    curve: BSplineCurve, ts: FloatArray, t: float, delta: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Swell directions at ``ts`` and at ``t``: in-plane normals (2-D) or the push direction."""
    if curve.dim == 2:
        tan = np.asarray(curve.tangent(ts))
        t0 = np.asarray(curve.tangent(np.array([t])))[0]
        return np.stack((-tan[:, 1], tan[:, 0]), axis=1), np.array([-t0[1], t0[0]])
    size = float(np.linalg.norm(delta))
    unit = delta / size if size > 0.0 else np.zeros_like(delta)
    return np.broadcast_to(unit, (ts.size, curve.dim)).copy(), unit


def make_angle(
    curve: BSplineCurve,
    t_start: float,
    t_corner: float,
    t_end: float,
    *,
    angle_rad: float | None = None,
    lengths_m: tuple[float | None, float | None] = (None, None),
    plane_normal: ArrayLike | None = None,
) -> BSplineCurve:
    """Make a corner at ``t_corner`` with two straight legs (figure 2-c).

    Args:
        curve: the curve (dim 2 or 3).
        t_start: start of the first leg.
        t_corner: the corner, ``t_start < t_corner < t_end``.
        t_end: end of the second leg.
        angle_rad: angle between the legs at the corner, in (0, pi]; None
            keeps the angle between the current chords.
        lengths_m: lengths of the first and second leg; None keeps the
            current chord length.
        plane_normal: for a space curve whose chords are collinear, the
            normal of the plane the second leg turns in (ignored for 2-D
            curves, which turn counter-clockwise when the chords are
            collinear).

    Returns:
        The new curve, with knots of multiplicity p at the three parameters.

    Raises:
        DeformationError: for parameters out of order or outside the domain,
            a degenerate chord, an angle or length out of range, or collinear
            chords of a space curve without ``plane_normal``.
    """
    if not isinstance(curve, BSplineCurve):
        raise TypeError(f"make_angle needs a BSplineCurve, got {type(curve).__name__}")
    if curve.dim not in (2, 3):
        raise DeformationError(f"make_angle needs a 2-D or 3-D curve, got dim {curve.dim}")
    ts = [param_tuple(curve, t)[0] for t in (t_start, t_corner, t_end)]
    if not ts[0] < ts[1] < ts[2]:
        raise DeformationError(
            f"angle parameters must satisfy t_start < t_corner < t_end, got {ts}"
        )
    p = curve.degree
    extra: list[float] = []
    for t in ts:
        extra += [t] * max(0, p - multiplicity(curve.knots, t))
    refined = curve.refine(extra) if extra else curve
    rows = curve_basis_rows(refined, np.array(ts))
    a, c, b = (int(np.argmax(r)) for r in rows)
    ps, pc, pe = (point_at(refined, (t,)) for t in ts)
    e1, e2 = _unit(ps - pc, "first chord"), _unit(pe - pc, "second chord")
    lengths = [
        float(np.linalg.norm(ps - pc)) if lengths_m[0] is None else float(lengths_m[0]),
        float(np.linalg.norm(pe - pc)) if lengths_m[1] is None else float(lengths_m[1]),
    ]
    for i, length in enumerate(lengths):
        if not math.isfinite(length) or length <= 0.0:
            raise DeformationError(f"lengths_m[{i}] must be a positive length, got {length!r}")
    theta = math.acos(min(1.0, max(-1.0, float(e1 @ e2)))) if angle_rad is None else angle_rad
    if not math.isfinite(theta) or not 0.0 < theta <= math.pi:
        raise DeformationError(f"angle_rad must lie in (0, pi], got {angle_rad!r}")
    turn = _turn_direction(e1, e2, plane_normal)
    new_end2 = pc + lengths[1] * (math.cos(theta) * e1 + math.sin(theta) * turn)
    new_end1 = pc + lengths[0] * e1
    g = refined.greville()
    flat = np.array(flat_control(refined))
    for idx, tip, end in ((np.arange(a, c + 1), a, new_end1), (np.arange(c, b + 1), b, new_end2)):
        # Greville placement: the leg is the straight map t -> linear in t.
        frac = (g[idx] - g[c]) / (g[tip] - g[c])
        flat[idx] = pc + frac[:, None] * (end - pc)[None, :]
    return with_flat_control(refined, flat)  # type: ignore[return-value]


def _unit(vec: FloatArray, what: str) -> FloatArray:
    size = float(np.linalg.norm(vec))
    if not size > 1e-12:
        raise DeformationError(f"the {what} of the angle has zero length; spread the points")
    return vec / size


def _turn_direction(e1: FloatArray, e2: FloatArray, plane_normal: ArrayLike | None) -> FloatArray:
    """Unit vector perpendicular to ``e1``, in the legs' plane, on the side of ``e2``."""
    if e1.size == 2:
        perp = np.array([-e1[1], e1[0]])
        return -perp if float(perp @ e2) < -1e-12 else perp
    if plane_normal is not None:
        k = np.asarray(plane_normal, dtype=np.float64).reshape(-1)
        if k.size != 3 or not np.all(np.isfinite(k)):
            raise DeformationError(f"plane_normal must be 3 finite numbers, got {plane_normal!r}")
    else:
        k = np.cross(e1, e2)
        if float(np.linalg.norm(k)) < 1e-9:
            raise DeformationError(
                "the chords are collinear, so the angle's plane is undefined; give plane_normal"
            )
    perp = np.cross(k, e1)
    return _unit(perp, "plane normal (parallel to the first leg)")
