"""Collision geometry against planar curves (dim 2): the 2D trowel's blade and tool faces.

* **Blade** (2D trowel). The blade is the segment ``a``-``b``; it touches the
  curve when it crosses it twice (the paper's condition, section 2.2). The
  crossings come from :meth:`visurf.forms.BSplineCurve.intersect_segment`; the
  penetration is the largest distance of the curve part between the first and
  the last crossing from the blade line, and the contact normal points from
  the line toward that part (out of the form, toward the tool it has entered).

* **Tool faces** (curving tools on curves). A face acts through its section by
  the tool's local xz plane, laid in the drawing plane (see
  :class:`CurveFaceSamples`); the curve is sampled and the penetration is the
  largest ``h - f(x)``, refined by a parabola, as for surfaces in
  :mod:`visurf.tools._collide`.

Points and normals go into :class:`ContactInfo` in 3D with z = 0.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from visurf.forms import BSplineCurve
from visurf.tools._collide import CONTACT_EPS_M, FaceShape, tool_frame
from visurf.tools._protocol import ContactInfo, Locus
from visurf.typing import FloatArray

logger = logging.getLogger(__name__)

#: Samples of the pushed curve part used to find its deepest point.
CURVE_DEPTH_SAMPLES = 33


# --- blade against a planar curve -----------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CurveBladeHit:
    """A blade crossing a planar curve twice.

    Attributes:
        t1: first crossing parameter; t2: last crossing parameter (t1 < t2).
        point1: curve point at t1 (on the blade), shape (2,).
        point2: curve point at t2, shape (2,).
        depth_m: largest distance of the curve on [t1, t2] from the blade line.
        deepest_t: parameter of that point.
        deepest_point: that point, shape (2,).
        normal: unit blade-line normal toward the pushed part, shape (2,).
    """

    t1: float
    t2: float
    point1: FloatArray
    point2: FloatArray
    depth_m: float
    deepest_t: float
    deepest_point: FloatArray
    normal: FloatArray


def blade_segment_2d(locus: Locus, length_m: float) -> tuple[FloatArray, FloatArray]:
    """End points of a 2D blade: along local x, centred on the locus, in the xy plane."""
    origin, axes = tool_frame(locus)
    direction = axes[0, :2]
    norm = float(np.hypot(direction[0], direction[1]))
    # A blade pointing out of the drawing plane has no 2D extent.
    direction = np.zeros(2) if norm < 1e-12 else direction / norm
    half = 0.5 * length_m * direction
    return origin[:2] - half, origin[:2] + half


def blade_curve_hit(
    curve: BSplineCurve, start: FloatArray, end: FloatArray
) -> CurveBladeHit | None:
    """The trowel's collision test: the blade segment against a 2D curve.

    Returns:
        The hit with the first and last crossings, or None when the blade
        crosses the curve fewer than twice or only touches it (the curve
        between the crossings no farther than ``CONTACT_EPS_M`` from it).
    """
    if not np.any(end != start):
        return None
    crossings = sorted(curve.intersect_segment(start, end), key=lambda c: c.params[0])
    if len(crossings) < 2:
        return None
    first, last = crossings[0], crossings[-1]
    t1, t2 = float(first.params[0]), float(last.params[0])
    if not t2 > t1:
        return None
    direction = (end - start) / float(np.linalg.norm(end - start))
    line_normal = np.array([-direction[1], direction[0]])
    samples = np.linspace(t1, t2, CURVE_DEPTH_SAMPLES)
    points = curve.evaluate(samples)
    signed = (points - start) @ line_normal
    k = int(np.argmax(np.abs(signed)))
    side = 1.0 if signed[k] >= 0.0 else -1.0
    t_deep, depth, deepest = float(samples[k]), float(abs(signed[k])), points[k]
    t_new, d_new, p_new = _refine_curve_depth(curve, start, side * line_normal, t_deep, t1, t2)
    if d_new > depth:
        t_deep, depth, deepest = t_new, d_new, p_new
    if not depth > CONTACT_EPS_M:
        return None  # the blade lies along the curve: touching, not pushing
    return CurveBladeHit(
        t1=t1,
        t2=t2,
        point1=np.asarray(first.point, dtype=np.float64),
        point2=np.asarray(last.point, dtype=np.float64),
        depth_m=depth,
        deepest_t=t_deep,
        deepest_point=np.asarray(deepest, dtype=np.float64),
        normal=side * line_normal,
    )


def _refine_curve_depth(
    curve: BSplineCurve, start: FloatArray, normal: FloatArray, t: float, lo: float, hi: float
) -> tuple[float, float, FloatArray]:
    """Newton on d/dt (normal . C(t)) = 0 from t, kept inside [lo, hi]: (t, depth, point)."""
    best_t, best, best_p = t, -math.inf, np.zeros(2)
    for _ in range(8):
        ders = curve.derivatives(t, 2)
        value = float((ders[0] - start) @ normal)
        if value > best:
            best_t, best, best_p = t, value, ders[0]
        slope, curv = float(ders[1] @ normal), float(ders[2] @ normal)
        if curv >= 0.0:
            break
        t_new = min(max(t - slope / curv, lo), hi)
        if abs(t_new - t) <= 1e-15 * (1.0 + abs(t)):
            break
        t = t_new
    return best_t, best, best_p


def curve_contact(curve: BSplineCurve, locus: Locus, length_m: float) -> ContactInfo:
    """ContactInfo of a 2D blade of ``length_m`` at ``locus`` against a 2D curve.

    The point and normal are reported in 3D with z = 0 (the drawing plane).
    """
    start, end = blade_segment_2d(locus, length_m)
    hit = blade_curve_hit(curve, start, end)
    if hit is None:
        return ContactInfo(in_contact=False)
    point = hit.deepest_point
    return ContactInfo(
        in_contact=True,
        penetration_m=hit.depth_m,
        normal=(float(hit.normal[0]), float(hit.normal[1]), 0.0),
        point_m=(float(point[0]), float(point[1]), 0.0),
        params=(hit.deepest_t,),
    )


# --- tool faces against a planar curve ------------------------------------------------------

#: Curve samples per knot span for a face's contact with a 2D curve.
CURVE_FACE_SAMPLES_PER_SPAN = 16


@dataclass(frozen=True, slots=True)
class CurveFaceSamples:
    """A 2D curve sampled in the frame of a tool face.

    In the drawing plane the face is the section of its 3D height field by
    the tool's local xz plane: in-plane coordinate ``x`` along the tool's x
    axis (projected into the xy plane), height ``h`` along the in-plane
    perpendicular (the tool's y axis for a tool turned about z), and the tool
    pushes along ``-h``.

    Attributes:
        ts: sample parameters, shape (N,).
        points: curve points, shape (N, 2).
        excess: ``h - f(x)`` per sample (-inf outside the footprint), shape (N,).
        origin: tool origin in the plane, shape (2,).
        axes: in-plane axes (x, h) as rows, shape (2, 2).
    """

    ts: FloatArray
    points: FloatArray
    excess: FloatArray
    origin: FloatArray
    axes: FloatArray


def sample_curve_face(curve: BSplineCurve, locus: Locus, shape: FaceShape) -> CurveFaceSamples:
    """Sample ``curve`` and measure how far each sample is inside the face."""
    start, end = blade_segment_2d(locus, 1.0)
    ex = end - start
    axes = np.array([ex, [-ex[1], ex[0]]])
    origin = np.asarray(locus.position_m, dtype=np.float64)[:2]
    breaks = np.unique(curve.knots[curve.degree : curve.n_control + 1])
    frac = np.arange(CURVE_FACE_SAMPLES_PER_SPAN) / CURVE_FACE_SAMPLES_PER_SPAN
    ts = np.append((breaks[:-1, None] + frac * np.diff(breaks)[:, None]).reshape(-1), breaks[-1])
    points = curve.evaluate(ts)
    local = (points - origin) @ axes.T
    excess = local[:, 1] - shape.heights(local[:, 0], np.zeros(ts.size))
    return CurveFaceSamples(ts, points, excess, origin, axes)


def curve_face_contact(curve: BSplineCurve, locus: Locus, shape: FaceShape) -> ContactInfo:
    """Penetration of a tool face into a 2D curve, along the in-plane push axis.

    The deepest sample is refined by the parabola through it and its
    neighbours (in t); the normal is the curve's unit normal there, turned
    toward the tool. Point and normal are reported in 3D with z = 0.
    """
    s = sample_curve_face(curve, locus, shape)
    k = int(np.argmax(s.excess))
    best, t_best = float(s.excess[k]), float(s.ts[k])
    if not best > CONTACT_EPS_M:
        return ContactInfo(in_contact=False)
    if 0 < k < s.ts.size - 1 and np.isfinite(s.excess[k - 1]) and np.isfinite(s.excess[k + 1]):
        t_vertex = _parabola_vertex(s.ts[k - 1 : k + 2], s.excess[k - 1 : k + 2])
        local = (curve.evaluate(t_vertex) - s.origin) @ s.axes.T
        value = float(local[1] - shape.heights(np.array([local[0]]), np.zeros(1))[0])
        if value > best:
            best, t_best = value, t_vertex
    ders = curve.derivatives(t_best, 1)
    tangent = ders[1] / float(np.linalg.norm(ders[1]))
    normal = np.array([-tangent[1], tangent[0]])
    if normal @ s.axes[1] < 0.0:
        normal = -normal
    return ContactInfo(
        in_contact=True,
        penetration_m=best,
        normal=(float(normal[0]), float(normal[1]), 0.0),
        point_m=(float(ders[0][0]), float(ders[0][1]), 0.0),
        params=(t_best,),
    )


def _parabola_vertex(ts: FloatArray, values: FloatArray) -> float:
    """Abscissa of the vertex of the parabola through three points (the middle one if flat)."""
    (t0, t1, t2), (f0, f1, f2) = ts, values
    num = (t1 - t0) ** 2 * (f1 - f2) - (t1 - t2) ** 2 * (f1 - f0)
    den = (t1 - t0) * (f1 - f2) - (t1 - t2) * (f1 - f0)
    if den == 0.0:
        return float(t1)
    return float(min(max(t1 - 0.5 * num / den, t0), t2))


def penetrated_interval(samples: CurveFaceSamples) -> tuple[float, float] | None:
    """Parameters from the first to the last sample inside the face, widened to their neighbours."""
    inside = np.flatnonzero(samples.excess > CONTACT_EPS_M)
    if inside.size == 0:
        return None
    a, b = int(inside[0]), int(inside[-1])
    return float(samples.ts[max(a - 1, 0)]), float(samples.ts[min(b + 1, samples.ts.size - 1)])
