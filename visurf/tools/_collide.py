"""Collision geometry shared by the tools: tool faces against surfaces.

Used by the 3D trowel, the curving and the twisting tools; the planar-curve
counterparts (the 2D trowel's blade, faces on curves) are in
:mod:`visurf.tools._curve_contact`.

Every face is a height field over a footprint in the tool frame: a point at
tool coordinates ``(x, y, z)`` is inside the tool when ``(x, y)`` lies in
the footprint and ``z > f(x, y)``. The faces are

  ========  ================================  ==================================
  face      footprint                          height ``f(x, y)``
  ========  ================================  ==================================
  flat      ``|x| <= a``, ``|y| <= b``         ``0``
  sphere    ``x^2 + y^2 <= r^2``               ``r - sqrt(r^2 - x^2 - y^2)``
  cylinder  ``rho <= r``, rho as below           ``r - sqrt(r^2 - rho^2)``
  ========  ================================  ==================================

The cylinder is a capsule: a straight part ``|x| <= a - r`` with
``rho = |y|`` and hemispherical ends with ``rho^2 = (|x| - (a - r))^2 + y^2``,
so a pushed groove ends in rounded walls instead of vertical steps (which a
smooth surface cannot take).

The tool frame is the locus: origin at ``Locus.position_m`` (the face's
lowest point), axes the columns of ``Locus.rotation()``; the tool pushes
along its local ``-z``. The surface is probed on a regular grid of points
over the footprint: for each probe ``(x, y)`` a 2x2 Newton solve finds the
surface point whose in-plane tool coordinates are ``(x, y)`` (compiled,
seeded from the previous probe or from the control net). The penetration is
``max(z - f(x, y))`` over the probes, refined by a parabola through the
deepest probe's neighbours; it is measured along the tool axis ``z``. The
contact normal is the surface's unit normal at that point turned toward
``+z`` (out of the form, toward the tool).

Limits: features narrower than the probe spacing (footprint / (probes - 1))
can be missed, and where the surface folds over itself along ``z`` the sheet
found is the one Newton reaches from its seed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from visurf.forms import BSplineSurface
from visurf.tools._probe_kernels import probe_grid
from visurf.tools._protocol import ContactInfo, Locus
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: Penetrations up to this (metres) are rounding, not contact: a form already
#: pressed onto the face is touching it, and pressing again changes nothing.
CONTACT_EPS_M = 1e-9
#: Probes per footprint side for the haptic loop's contact query.
CONTACT_PROBES = 9
#: Probes per footprint side when a deformation sizes its region.
REGION_PROBES = 25
#: A probe's Newton solve is accepted below this in-plane residual, metres.
PROBE_ACCEPT_M = 1e-9
#: Newton iterations per probe.
PROBE_MAX_ITER = 30


class Face(IntEnum):
    """Shape of a tool face (see the module docstring for the height fields)."""

    FLAT = 0
    SPHERE = 1
    CYLINDER = 2


@dataclass(frozen=True, slots=True)
class FaceShape:
    """A tool face in its tool frame.

    Attributes:
        face: the height-field family.
        half_x_m: footprint half extent along local x (sphere: its radius;
            cylinder: half its straight length plus the radius).
        half_y_m: footprint half extent along local y (sphere, cylinder: the radius).
        radius_m: radius of a sphere or cylinder face (0 for a flat face).
    """

    face: Face
    half_x_m: float
    half_y_m: float
    radius_m: float = 0.0

    def heights(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """Face height ``f(x, y)`` (tool frame), ``+inf`` outside the footprint."""
        return _face_heights(int(self.face), self.half_x_m, self.half_y_m, self.radius_m, x, y)


def _face_heights(
    face: int, hx: float, hy: float, r: float, x: FloatArray, y: FloatArray
) -> FloatArray:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    out = np.full(np.broadcast(x, y).shape, np.inf)
    if face == Face.FLAT:
        inside = np.broadcast_to((np.abs(x) <= hx) & (np.abs(y) <= hy), out.shape)
        out[inside] = 0.0
        return out
    # sphere: straight part 0; cylinder (a capsule): straight part hx - r along x
    straight = 0.0 if face == Face.SPHERE else hx - r
    rho2 = np.maximum(np.abs(x) - straight, 0.0) ** 2 + y * y
    inside = np.broadcast_to(rho2 <= r * r, out.shape)
    out[inside] = np.broadcast_to(r - np.sqrt(np.maximum(r * r - rho2, 0.0)), out.shape)[inside]
    return out


def tool_frame(locus: Locus) -> tuple[FloatArray, FloatArray]:
    """Origin (3,) and axes (3, 3) of the tool frame; ``axes[k]`` is local axis k in the world."""
    rot = np.asarray(locus.rotation(), dtype=np.float64)
    origin = np.asarray(locus.position_m, dtype=np.float64).reshape(3)
    return origin, np.ascontiguousarray(rot.T)


@dataclass(frozen=True, slots=True)
class SurfaceProbes:
    """The surface under a tool face, probed on a grid.

    Attributes:
        xs: probe x coordinates (tool frame), shape (nx,).
        ys: probe y coordinates, shape (ny,).
        uv: surface parameters per probe, shape (nx, ny, 2).
        z: surface height along the tool axis per probe, shape (nx, ny).
        normals: unit surface normals (world, toward +z of the tool), shape (nx, ny, 3).
        found: whether the probe reached the surface, shape (nx, ny).
        excess: ``z - f(x, y)``, the probe's penetration (-inf where not found
            or outside the footprint), shape (nx, ny).
    """

    xs: FloatArray
    ys: FloatArray
    uv: FloatArray
    z: FloatArray
    normals: FloatArray
    found: np.ndarray
    excess: FloatArray


def probe_surface(
    surface: BSplineSurface,
    origin: FloatArray,
    axes: FloatArray,
    shape: FaceShape,
    n_probes: int,
    *,
    extend_x_m: float = 0.0,
    extend_y_m: float = 0.0,
) -> SurfaceProbes:
    """Probe ``surface`` under the face's footprint (optionally extended on each side).

    Args:
        surface: a surface in 3D.
        origin: tool origin, shape (3,), metres.
        axes: tool axes as rows, shape (3, 3).
        shape: the tool face.
        n_probes: probes per side of the (extended) footprint rectangle.
        extend_x_m: extra margin probed beyond the footprint along local x.
        extend_y_m: same along local y.
    """
    hx, hy = shape.half_x_m + extend_x_m, shape.half_y_m + extend_y_m
    xs = np.linspace(-hx, hx, n_probes)
    ys = np.linspace(-hy, hy, n_probes)
    out, ok = probe_points(surface, origin, axes, xs, ys)
    heights = shape.heights(xs[:, None], ys[None, :])
    excess = np.where(ok, out[..., 4] - heights, -np.inf)
    return SurfaceProbes(xs, ys, out[..., :2], out[..., 4], out[..., 5:], ok, excess)


def probe_points(
    surface: BSplineSurface,
    origin: FloatArray,
    axes: FloatArray,
    xs: FloatArray,
    ys: FloatArray,
    seed_uv: FloatArray | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """Probe the surface at the tool-plane grid xs x ys.

    ``seed_uv`` (a surface parameter near the first probe's answer) saves the
    search of the control net for the first probe.

    Returns:
        ``(out, found)``: out has shape (nx, ny, 8) with ``(u, v, x, y, z,
        normal)`` per probe (tool-frame x, y, z; world unit normal toward the
        tool's +z), found has shape (nx, ny).
    """
    out = np.zeros((xs.size, ys.size, 8))
    ok = np.zeros((xs.size, ys.size), dtype=np.bool_)
    (p, q), (ku, kv) = surface.degree, surface.knots
    probe_grid(
        surface.homogeneous,
        ku,
        kv,
        p,
        q,
        surface.is_rational,
        origin,
        axes,
        xs,
        ys,
        PROBE_ACCEPT_M,
        PROBE_MAX_ITER,
        np.full(2, np.nan) if seed_uv is None else np.asarray(seed_uv, dtype=np.float64),
        out,
        ok,
    )
    return out, ok


def _parabola_offset(left: float, mid: float, right: float) -> float:
    """Vertex offset (in probe steps, within +-0.5) of the parabola through three samples."""
    curv = left - 2.0 * mid + right
    if not (math.isfinite(left) and math.isfinite(right)) or curv >= 0.0:
        return 0.0
    return max(-0.5, min(0.5, 0.5 * (left - right) / curv))


def surface_contact(
    surface: BSplineSurface,
    locus: Locus,
    shape: FaceShape,
    n_probes: int = CONTACT_PROBES,
) -> ContactInfo:
    """Penetration of a tool face into a surface (see the module docstring).

    Args:
        surface: a surface in 3D.
        locus: the tool's pose.
        shape: the tool face in its frame.
        n_probes: probes per footprint side.

    Returns:
        The contact; ``in_contact`` is False (and nothing else is meaningful)
        when no probe lies above the face.
    """
    origin, axes = tool_frame(locus)
    net = surface.control_points.reshape(-1, 3)
    if float(np.max((net - origin) @ axes[2])) <= 0.0:
        # convex hull: the whole surface lies below the face's lowest point
        return ContactInfo(in_contact=False)
    probes = probe_surface(surface, origin, axes, shape, n_probes)
    flat = int(np.argmax(probes.excess))
    a, b = divmod(flat, n_probes)
    best = float(probes.excess[a, b])
    if not best > CONTACT_EPS_M:
        return ContactInfo(in_contact=False)
    ex = probes.excess
    fa = _parabola_offset(
        ex[a - 1, b] if a > 0 else -math.inf, best, ex[a + 1, b] if a + 1 < n_probes else -math.inf
    )
    fb = _parabola_offset(
        ex[a, b - 1] if b > 0 else -math.inf, best, ex[a, b + 1] if b + 1 < n_probes else -math.inf
    )
    uv = probes.uv[a, b]
    normal = probes.normals[a, b]
    local = np.array([probes.xs[a], probes.ys[b], probes.z[a, b]])
    if fa or fb:
        step_x = probes.xs[1] - probes.xs[0]
        step_y = probes.ys[1] - probes.ys[0]
        px = np.array([probes.xs[a] + fa * step_x])
        py = np.array([probes.ys[b] + fb * step_y])
        out, ok = probe_points(surface, origin, axes, px, py, uv)
        if ok[0, 0]:
            refined = float(out[0, 0, 4] - shape.heights(px, py)[0])
            if refined > best:
                best, uv, normal, local = refined, out[0, 0, :2], out[0, 0, 5:], out[0, 0, 2:5]
    point = origin + local @ axes
    return ContactInfo(
        in_contact=True,
        penetration_m=best,
        normal=(float(normal[0]), float(normal[1]), float(normal[2])),
        point_m=(float(point[0]), float(point[1]), float(point[2])),
        params=(float(uv[0]), float(uv[1])),
    )


def penetrated_box(
    surface: BSplineSurface, probes: SurfaceProbes
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Parameter box around the penetrated probes and their found neighbours.

    The neighbours bound the penetrated set from outside (its border lies
    between a penetrated probe and its neighbour), so the box covers all of it
    that the probes resolve. Returns None when no probe penetrates.
    """
    hit = probes.excess > CONTACT_EPS_M
    if not np.any(hit):
        return None
    grown = hit.copy()
    grown[1:, :] |= hit[:-1, :]
    grown[:-1, :] |= hit[1:, :]
    grown[:, 1:] |= grown[:, :-1].copy()
    grown[:, :-1] |= grown[:, 1:].copy()
    grown &= probes.found
    us = probes.uv[..., 0][grown]
    vs = probes.uv[..., 1][grown]
    (u0, u1), (v0, v1) = surface.domain
    return _nonempty(float(us.min()), float(us.max()), u0, u1), _nonempty(
        float(vs.min()), float(vs.max()), v0, v1
    )


def _nonempty(lo: float, hi: float, d0: float, d1: float) -> tuple[float, float]:
    """Widen a degenerate interval to a small one inside the domain [d0, d1]."""
    if hi - lo > 1e-9 * (d1 - d0):
        return lo, hi
    half = 1e-3 * (d1 - d0)
    lo, hi = max(d0, lo - half), min(d1, hi + half)
    return lo, hi
