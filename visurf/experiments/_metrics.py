"""The built-in metrics of an experiment, and the metric registry (entry points ``visurf.metrics``).

Every metric is ``metric(outcome: Outcome) -> float`` (see
:mod:`visurf.experiments._outcome`), NaN where it does not apply. The
geometric ones read the forms on a grid of :data:`SAMPLES_PER_DIRECTION`
squared parameters over the initial form's domain (surfaces; a curve gets
NaN but for the deviation and the net size):

==========================  ============================================================
metric                      what
==========================  ============================================================
``max_deviation_m``         largest distance of the final form from the base's (closest
                            point on the base's final form; 0 for the same net), m
``rms_deviation_m``         root mean square of the same distances, m
``groove_depth_m``          deepest press into the form, along its initial normal, m
``flatness_m``              peak to valley of the pressed floor about its least-squares
                            plane, m (the floor: where the press is at least half the
                            groove depth)
``straightness_m``          largest distance of the floor's deepest line (the deepest
                            sample across the floor, in 16 slices along its length)
                            from its least-squares line, m
``dimple_radius_m``         radius of a disc of the floor's area, m
``control_points``          control points of the final form
``knots``                   knots of the final form (every direction)
``peak_contact_force_n``    largest contact force fed back, N
``mean_contact_force_n``    mean contact force while in contact, N
``time_in_contact_s``       time the tool touched a form, s
``penetration_p99_m``       99th percentile of the penetration while in contact, m
``deformations_applied``    deformations the form applied
``deformations_refused``    deformations the form refused
==========================  ============================================================

A user metric is a callable registered under entry-point group
``visurf.metrics`` (``[project.entry-points."visurf.metrics"] sag =
"mypkg.metrics:sag"``) and named in a spec's ``metrics``; every worker must
have the package installed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from visurf._plugins import Registry
from visurf.errors import ConfigError
from visurf.experiments._outcome import Outcome, Samples
from visurf.forms import BSplineCurve, BSplineSurface, project_curve, project_surface
from visurf.typing import FloatArray

#: Entry-point group of user metrics.
METRIC_ENTRY_POINT_GROUP = "visurf.metrics"

#: A sample counts as deformed when it moved more than this share of the largest move.
DEFORMED_SHARE = 0.01
#: ... and more than this, m (below it the form did not change but for rounding).
DEFORMED_MIN_M = 1e-7
#: The floor is where the press is at least this share of the groove depth.
FLOOR_SHARE = 0.5
#: Slices along the floor for its deepest line.
STRAIGHTNESS_SLICES = 16

Metric = Callable[[Outcome], float]


def _deviations(outcome: Outcome) -> FloatArray | None:
    base = outcome.base_form
    form = outcome.form
    if base is None or form == base:  # the same net: 0, not the projection's rounding
        return np.zeros(1)
    if isinstance(form, BSplineSurface) and isinstance(base, BSplineSurface):
        samples = outcome.samples
        points = (
            samples.points if samples is not None else form.evaluate_grid([0.5], [0.5])
        ).reshape(-1, 3)
        return np.atleast_1d(np.asarray(project_surface(base, points).distances))
    if isinstance(form, BSplineCurve) and isinstance(base, BSplineCurve):
        (t0, t1) = form.domain
        points = np.asarray(form.evaluate(np.linspace(t0, t1, 4 * 49)))
        return np.atleast_1d(np.asarray(project_curve(base, points).distances))
    return None


def max_deviation_m(outcome: Outcome) -> float:
    """Largest distance from the base's final form, m."""
    d = _deviations(outcome)
    return math.nan if d is None else float(np.max(d))


def rms_deviation_m(outcome: Outcome) -> float:
    """Root mean square distance from the base's final form, m."""
    d = _deviations(outcome)
    return math.nan if d is None else float(np.sqrt(np.mean(d * d)))


def _floor(samples: Samples) -> tuple[np.ndarray, float]:
    """The floor mask (n_u, n_v) and the groove depth, m."""
    moved = samples.moved_m
    deformed = moved > max(DEFORMED_MIN_M, DEFORMED_SHARE * float(moved.max(initial=0.0)))
    depth = -samples.displacement_m
    groove = float(depth[deformed].max(initial=0.0))
    if groove <= 0.0:
        return np.zeros_like(deformed), 0.0
    return deformed & (depth >= FLOOR_SHARE * groove), groove


def groove_depth_m(outcome: Outcome) -> float:
    """Deepest press into the form along its initial normal, m (0 when nothing was pressed)."""
    samples = outcome.samples
    return math.nan if samples is None else _floor(samples)[1]


def _floor_points(outcome: Outcome) -> tuple[FloatArray, FloatArray] | None:
    """The floor's points (k, 3) and press depths (k,), m; None for a curve or under 3 points."""
    samples = outcome.samples
    if samples is None:
        return None
    floor, _ = _floor(samples)
    if int(floor.sum()) < 3:
        return None
    return samples.points[floor], -samples.displacement_m[floor]


def flatness_m(outcome: Outcome) -> float:
    """Peak to valley of the pressed floor about its least-squares plane, m."""
    found = _floor_points(outcome)
    if found is None:
        return math.nan
    pts = found[0]
    centred = pts - pts.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    dist = centred @ normal
    return float(dist.max() - dist.min())


def straightness_m(outcome: Outcome) -> float:
    """Largest distance of the floor's deepest line from its least-squares line, m."""
    found = _floor_points(outcome)
    if found is None:
        return math.nan
    pts, depth = found
    centred = pts - pts.mean(axis=0)
    along = centred @ np.linalg.svd(centred, full_matrices=False)[2][0]
    edges = np.linspace(along.min(), along.max(), STRAIGHTNESS_SLICES + 1)
    slot = np.clip(np.searchsorted(edges, along, side="right") - 1, 0, STRAIGHTNESS_SLICES - 1)
    line = [
        pts[slot == s][np.argmax(depth[slot == s])]
        for s in range(STRAIGHTNESS_SLICES)
        if np.any(slot == s)
    ]
    if len(line) < 3:
        return math.nan
    arr = np.asarray(line)
    c = arr - arr.mean(axis=0)
    direction = np.linalg.svd(c, full_matrices=False)[2][0]
    off = c - np.outer(c @ direction, direction)
    return float(np.linalg.norm(off, axis=1).max())


def dimple_radius_m(outcome: Outcome) -> float:
    """Radius of a disc of the pressed floor's area, m (NaN without a floor)."""
    samples = outcome.samples
    if samples is None:
        return math.nan
    floor, _ = _floor(samples)
    quads = floor[:-1, :-1] & floor[1:, :-1] & floor[:-1, 1:] & floor[1:, 1:]
    if not quads.any():
        return math.nan
    p = samples.points
    a = p[1:, :-1] - p[:-1, :-1]
    b = p[:-1, 1:] - p[:-1, :-1]
    area = float(np.linalg.norm(np.cross(a, b), axis=-1)[quads].sum())
    return math.sqrt(area / math.pi)


def control_points(outcome: Outcome) -> float:
    """Control points of the final form."""
    form = outcome.form
    if isinstance(form, BSplineSurface):
        return float(form.shape[0] * form.shape[1])
    return float(form.n_control)


def knots(outcome: Outcome) -> float:
    """Knots of the final form, every direction."""
    form = outcome.form
    if isinstance(form, BSplineSurface):
        return float(sum(k.size for k in form.knots))
    return float(form.knots.size)


def peak_contact_force_n(outcome: Outcome) -> float:
    """Largest contact force fed back, N (0 without contact)."""
    return float(outcome.contacts.force_n.max(initial=0.0))


def mean_contact_force_n(outcome: Outcome) -> float:
    """Mean contact force while in contact, N (NaN without contact)."""
    c = outcome.contacts
    return float(c.force_n[c.in_contact].mean()) if c.in_contact.any() else math.nan


def time_in_contact_s(outcome: Outcome) -> float:
    """Time the tool touched a form, s."""
    c = outcome.contacts
    return float(c.dt_s[c.in_contact].sum())


def penetration_p99_m(outcome: Outcome) -> float:
    """99th percentile of the penetration while in contact, m (NaN without contact)."""
    c = outcome.contacts
    if not c.in_contact.any():
        return math.nan
    return float(np.percentile(c.penetration_m[c.in_contact], 99.0))


def deformations_applied(outcome: Outcome) -> float:
    """Deformations the form applied."""
    return float(outcome.applied)


def deformations_refused(outcome: Outcome) -> float:
    """Deformations the form refused."""
    return float(outcome.refused)


#: The built-in metrics, in the order of the results' columns.
BUILTIN_METRICS: tuple[str, ...] = (
    "max_deviation_m",
    "rms_deviation_m",
    "groove_depth_m",
    "flatness_m",
    "straightness_m",
    "dimple_radius_m",
    "control_points",
    "knots",
    "peak_contact_force_n",
    "mean_contact_force_n",
    "time_in_contact_s",
    "penetration_p99_m",
    "deformations_applied",
    "deformations_refused",
)


def _callable(obj: object) -> str:
    return "" if callable(obj) else f"{obj!r} is not callable; a metric is f(outcome) -> float"


def default_metrics(*, entry_points: bool = True) -> Registry[Metric]:
    """A new registry of the built-in metrics and (by default) the installed entry points."""
    registry: Registry[Metric] = Registry(
        "metric",
        ConfigError,
        group=METRIC_ENTRY_POINT_GROUP,
        builtins={name: f"{__name__}:{name}" for name in BUILTIN_METRICS},
        check=_callable,
        hint="known:",
    )
    if entry_points:
        registry.add_entry_points()
    return registry
