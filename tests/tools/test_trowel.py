"""Trowel: the pushed region becomes flat; the change reaches exactly as far as documented."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tools_helpers import assert_spec_round_trips, changed_outside

from visurf.forms import BSplineCurve, BSplineSurface, curve_through_points, flat_patch
from visurf.tools._protocol import Locus
from visurf.tools._trowel import TrowelTool

#: Flatness required of the pushed region, as a fraction of the tool size.
FLAT_REL = 1e-9
LOCAL_ABS = 1e-12


def bump_curve() -> BSplineCurve:
    """A cubic 2D curve through y = 0.3 exp(-x^2 / 0.1) on x in [-1, 1]."""
    xs = np.linspace(-1.0, 1.0, 15)
    return curve_through_points(np.c_[xs, 0.3 * np.exp(-(xs**2) / 0.1)], degree=3)


def bump_surface() -> BSplineSurface:
    s = flat_patch(16, 16)
    net = np.array(s.control_points)
    net[..., 2] = 0.05 * np.exp(-(net[..., 0] ** 2 + net[..., 1] ** 2) / 0.02)
    return s.with_control_points(net)


def about(axis: int, angle: float) -> tuple[float, float, float, float]:
    q = [0.0, 0.0, 0.0, math.cos(angle / 2)]
    q[axis] = math.sin(angle / 2)
    return (q[0], q[1], q[2], q[3])


def line_distance(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    d = (end - start) / np.linalg.norm(end - start)
    rel = points - start
    return np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])


def crossings(curve: BSplineCurve, start: np.ndarray, end: np.ndarray) -> tuple[float, float]:
    ts = sorted(c.params[0] for c in curve.intersect_segment(start, end))
    return ts[0], ts[-1]


def curve_change(old: BSplineCurve, new: BSplineCurve, ts: np.ndarray) -> float:
    return float(np.abs(new.evaluate(ts) - old.evaluate(ts)).max()) if ts.size else 0.0


CURVE_LOCI = [
    pytest.param(Locus((0.0, 0.15, 0.0)), id="level"),
    pytest.param(Locus((0.0, 0.15, 0.0), about(2, 0.15)), id="rotated"),
]


def blade_ends(locus: Locus, length: float) -> tuple[np.ndarray, np.ndarray]:
    a = 2 * math.atan2(locus.orientation_xyzw[2], locus.orientation_xyzw[3])
    d = 0.5 * length * np.array([math.cos(a), math.sin(a)])
    c = np.array(locus.position_m[:2])
    return c - d, c + d


class TestCurvePaper:
    @pytest.mark.parametrize("locus", CURVE_LOCI)
    def test_region_between_crossings_is_straight(self, locus: Locus) -> None:
        curve, tool = bump_curve(), TrowelTool(length_m=1.0)
        start, end = blade_ends(locus, 1.0)
        t1, t2 = crossings(curve, start, end)
        result = tool.deform(curve, locus)
        assert result.changed
        new = result.form
        # knots inserted at both crossings
        assert np.min(np.abs(new.knots - t1)) == 0.0 and np.min(np.abs(new.knots - t2)) == 0.0
        ts = np.linspace(t1, t2, 401)
        assert line_distance(new.evaluate(ts), start, end).max() <= FLAT_REL * 1.0

    @pytest.mark.parametrize("locus", CURVE_LOCI)
    def test_change_reaches_degree_knots_beyond_the_crossings(self, locus: Locus) -> None:
        curve, tool = bump_curve(), TrowelTool(length_m=1.0)
        start, end = blade_ends(locus, 1.0)
        t1, t2 = crossings(curve, start, end)
        result = tool.deform(curve, locus)
        k, p = result.form.knots, curve.degree
        # documented bound: [knots[s1 - d], knots[s2 + d]], s1, s2 the indices of t1, t2
        s1 = int(np.flatnonzero(k == t1)[0])
        s2 = int(np.flatnonzero(k == t2)[0])
        lo, hi = float(k[s1 - p]), float(k[s2 + p])
        assert result.region == ((lo, hi),)
        d0, d1 = curve.domain
        outside = np.r_[np.linspace(d0, lo, 200), np.linspace(hi, d1, 200)]
        assert curve_change(curve, result.form, outside) <= LOCAL_ABS
        # and it does reach outside [t1, t2]: the paper's trowel is not strictly local
        assert curve_change(curve, result.form, np.linspace(lo, t1, 50)) > 1e-6
        assert curve_change(curve, result.form, np.linspace(t2, hi, 50)) > 1e-6

    def test_moved_control_points_evenly_on_pt1_pt2(self) -> None:
        curve, tool = bump_curve(), TrowelTool(length_m=1.0)
        locus = Locus((0.0, 0.15, 0.0))
        start, end = blade_ends(locus, 1.0)
        t1, t2 = crossings(curve, start, end)
        new = tool.deform(curve, locus).form
        refined = curve.refine([t1, t2])
        moved = np.flatnonzero(np.any(new.control_points != refined.control_points, axis=1))
        ctrl = new.control_points[moved[0] : moved[-1] + 1]
        assert ctrl[0] == pytest.approx(curve.evaluate(t1), abs=1e-12)
        assert ctrl[-1] == pytest.approx(curve.evaluate(t2), abs=1e-12)
        steps = np.diff(ctrl, axis=0)
        assert steps == pytest.approx(np.broadcast_to(steps[0], steps.shape), abs=1e-12)
        # n1 = span(t1) - d and n2 = index(t2): every control point of [t1, t2] moved
        k = new.knots
        assert moved[0] == int(np.searchsorted(k, t1, side="right")) - 1 - curve.degree
        assert moved[-1] + 1 == int(np.searchsorted(k, t2, side="left"))

    def test_crossings_at_existing_knots_insert_nothing(self) -> None:
        # y = 1 - x^2 as a quadratic with knots 0.25, 0.5, 0.75 (x = -2 + 4t): the
        # blade y = 0 crosses it at x = -1 and x = 1, i.e. exactly at t = 0.25, 0.75
        curve = BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[-2.0, -3.0], [0.0, 5.0], [2.0, -3.0]])
        curve = curve.refine([0.25, 0.5, 0.75])
        result = TrowelTool(length_m=3.0).deform(curve, Locus((0.0, 0.0, 0.0)))
        assert np.array_equal(result.form.knots, curve.knots)
        ts = np.linspace(0.25, 0.75, 101)
        assert np.abs(result.form.evaluate(ts)[:, 1]).max() <= FLAT_REL * 3.0
        # knots[s1 - 2] = 0 and knots[s2 + 2] = 1: the change reaches the ends
        assert result.region == ((0.0, 1.0),)

    def test_collide_reports_depth_and_normal(self) -> None:
        curve, tool = bump_curve(), TrowelTool(length_m=1.0)
        c = tool.collide(curve, Locus((0.0, 0.15, 0.0)))
        top = float(curve.evaluate(0.5)[1])  # symmetric bump: apex at the middle parameter
        assert c.in_contact
        assert c.penetration_m == pytest.approx(top - 0.15, abs=1e-9)
        assert c.normal == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
        flattened = tool.deform(curve, Locus((0.0, 0.15, 0.0))).form
        assert tool.collide(flattened, Locus((0.0, 0.15, 0.0))).penetration_m <= 1e-9
        # the blade now only touches the flat part: pushing again changes nothing
        again = tool.deform(flattened, Locus((0.0, 0.15, 0.0)))
        assert not again.changed and again.form is flattened


class TestCurveStrict:
    @pytest.mark.parametrize("locus", CURVE_LOCI)
    def test_unchanged_outside_crossings_and_flat_inside_margin(self, locus: Locus) -> None:
        curve = bump_curve()
        tool = TrowelTool(length_m=1.0, confine="strict", margin=0.15)
        start, end = blade_ends(locus, 1.0)
        t1, t2 = crossings(curve, start, end)
        result = tool.deform(curve, locus)
        assert result.region == ((t1, t2),)
        d0, d1 = curve.domain
        outside = np.r_[np.linspace(d0, t1, 300), np.linspace(t2, d1, 300)]
        assert curve_change(curve, result.form, outside) <= LOCAL_ABS
        m = 0.15 * (t2 - t1)
        flat = np.linspace(t1 + m, t2 - m, 401)
        assert line_distance(result.form.evaluate(flat), start, end).max() <= FLAT_REL * 1.0

    def test_border_keeps_c2(self) -> None:
        # C^(d-1) at the borders needs simple knots there: none of t1, t2 repeated
        curve = bump_curve()
        locus = Locus((0.0, 0.15, 0.0))
        start, end = blade_ends(locus, 1.0)
        t1, t2 = crossings(curve, start, end)
        new = TrowelTool(length_m=1.0, confine="strict").deform(curve, locus).form
        assert np.count_nonzero(new.knots == t1) == 1
        assert np.count_nonzero(new.knots == t2) == 1
        # and the C^2 join is real: second derivatives just either side agree
        h = 1e-9
        left, right = new.derivatives(t1 - h, 2), new.derivatives(t1 + h, 2)
        assert np.abs(left[2] - right[2]).max() <= 1e-4 * np.abs(left[2]).max()


class TestSurface:
    LOCUS = Locus((0.02, 0.01, 0.03), about(0, 0.2))

    def penetrating_params(self, surface: BSplineSurface, tool: TrowelTool) -> np.ndarray:
        """(u, v) of a dense sample of the surface that lies inside the blade (brute force)."""
        g = np.linspace(0.0, 1.0, 401)
        uu, vv = np.meshgrid(g, g, indexing="ij")
        pts = surface.evaluate_grid(g, g).reshape(-1, 3)
        rot = np.array(self.LOCUS.rotation())
        local = (pts - np.array(self.LOCUS.position_m)) @ rot
        inside = (
            (np.abs(local[:, 0]) <= tool.length_m / 2)
            & (np.abs(local[:, 1]) <= tool.width_m / 2)
            & (local[:, 2] > 0)
        )
        return np.c_[uu.reshape(-1), vv.reshape(-1)][inside]

    def plane_distance(self, surface: BSplineSurface, uv: np.ndarray) -> float:
        rot = np.array(self.LOCUS.rotation())
        pts = surface.evaluate(uv[:, 0], uv[:, 1])
        return float(np.abs((pts - np.array(self.LOCUS.position_m)) @ rot[:, 2]).max())

    def test_paper_flattens_everything_pushed(self) -> None:
        s, tool = bump_surface(), TrowelTool(length_m=0.3, width_m=0.2)
        pushed = self.penetrating_params(s, tool)
        assert len(pushed) > 100
        box = tool.pushed_region(s, self.LOCUS)
        result = tool.deform(s, self.LOCUS)
        assert box is not None and result.changed
        assert self.plane_distance(result.form, pushed) <= FLAT_REL * 0.2
        (a, b), (c, d) = box
        uu, vv = np.meshgrid(np.linspace(a, b, 41), np.linspace(c, d, 41), indexing="ij")
        box_uv = np.c_[uu.reshape(-1), vv.reshape(-1)]
        assert self.plane_distance(result.form, box_uv) <= FLAT_REL * 0.2
        assert tool.collide(result.form, self.LOCUS).penetration_m <= 1e-9
        assert not tool.deform(result.form, self.LOCUS).changed

    def test_paper_reach_is_degree_knots_beyond_the_box(self) -> None:
        s, tool = bump_surface(), TrowelTool(length_m=0.3, width_m=0.2)
        box = tool.pushed_region(s, self.LOCUS)
        result = tool.deform(s, self.LOCUS)
        assert box is not None
        for k, (lo, hi), (r0, r1), p in zip(
            result.form.knots, box, result.region, result.form.degree, strict=True
        ):
            i_lo = int(np.flatnonzero(k == lo)[-1])
            i_hi = int(np.flatnonzero(k == hi)[0])
            assert r0 == k[i_lo - p] and r1 == k[i_hi + p]
        assert changed_outside(s, result.form, result.region, samples=201) <= LOCAL_ABS

    def test_strict_confined_to_box_and_flat_inside_margin(self) -> None:
        s = bump_surface()
        tool = TrowelTool(length_m=0.3, width_m=0.2, confine="strict", margin=0.1)
        box = tool.pushed_region(s, self.LOCUS)
        result = tool.deform(s, self.LOCUS)
        assert box is not None and result.region == box
        assert changed_outside(s, result.form, box, samples=201) <= LOCAL_ABS
        (a, b), (c, d) = box
        ma, mc = 0.1 * (b - a), 0.1 * (d - c)
        uu, vv = np.meshgrid(
            np.linspace(a + ma, b - ma, 41), np.linspace(c + mc, d - mc, 41), indexing="ij"
        )
        inner = np.c_[uu.reshape(-1), vv.reshape(-1)]
        assert self.plane_distance(result.form, inner) <= FLAT_REL * 0.2

    def test_no_contact_leaves_form(self) -> None:
        s, tool = bump_surface(), TrowelTool(length_m=0.3, width_m=0.2)
        above = Locus((0.0, 0.0, 0.2))
        assert not tool.collide(s, above).in_contact
        result = tool.deform(s, above)
        assert not result.changed and result.form is s
        assert tool.pushed_region(s, above) is None


def test_curve_blade_missing_leaves_form() -> None:
    curve, tool = bump_curve(), TrowelTool(length_m=1.0)
    for locus in (Locus((0.0, 0.5, 0.0)), Locus((0.4, 0.15, 0.0))):  # above; one crossing
        result = tool.deform(curve, locus)
        assert not result.changed and result.form is curve
        assert not tool.collide(curve, locus).in_contact


def test_stroke_of_loci_keeps_flattening() -> None:
    # a blade sweeping down over the bump: after every step the pushed part is straight
    curve, tool = bump_curve(), TrowelTool(length_m=1.2)
    for y in np.linspace(0.28, 0.1, 10):
        locus = Locus((0.0, float(y), 0.0))
        region = tool.pushed_region(curve, locus)
        curve = tool.deform(curve, locus).form
        if region is not None:
            ((t1, t2),) = region
            ts = np.linspace(t1, t2, 101)
            assert np.abs(curve.evaluate(ts)[:, 1] - y).max() <= FLAT_REL * 1.2


@pytest.mark.parametrize("confine", ["paper", "strict"])
def test_surface_stroke_stays_flat_and_reuses_knots(confine: str) -> None:
    # 30 loci sliding and sinking over the bump: each pushed box ends up flat,
    # and the boxes snap onto knots of earlier steps instead of adding new ones
    s = bump_surface()
    tool = TrowelTool(length_m=0.2, width_m=0.1, confine=confine)  # type: ignore[arg-type]
    for k in range(30):
        locus = Locus((0.004 * k - 0.06, 0.0, 0.045 - 0.0008 * k))
        box = tool.pushed_region(s, locus)
        s = tool.deform(s, locus).form
        if box is None or confine == "strict":
            continue
        (a, b), (c, d) = box
        uu, vv = np.meshgrid(np.linspace(a, b, 15), np.linspace(c, d, 15), indexing="ij")
        pts = s.evaluate(uu.reshape(-1), vv.reshape(-1))
        assert np.abs(pts[:, 2] - locus.position_m[2]).max() <= FLAT_REL * 0.1
    if confine == "paper":  # strict leaves its margins where they were
        assert tool.collide(s, locus).penetration_m <= 1e-9
    # without reuse: 2 (paper) or 2 (d + 1) (strict) new knots per step and direction
    grown = np.array(s.shape) - 16
    assert np.all(grown <= (20 if confine == "paper" else 80))


def test_spec_round_trips_through_json() -> None:
    tool = TrowelTool(length_m=0.4, width_m=0.1, confine="strict", margin=0.2)
    assert_spec_round_trips(tool, "trowel")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"length_m": 0.0},
        {"width_m": -1.0},
        {"length_m": math.nan},
        {"confine": "loose"},
        {"margin": 0.5},
        {"margin": 0.0},
    ],
)
def test_bad_parameters_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        TrowelTool(**kwargs)  # type: ignore[arg-type]


def test_wrong_forms_are_rejected() -> None:
    curve3d = BSplineCurve(1, [0, 0, 1, 1], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    with pytest.raises(TypeError, match="dim 2"):
        TrowelTool().deform(curve3d, Locus((0.0, 0.0, 0.0)))
    with pytest.raises(TypeError, match="BSplineCurve"):
        TrowelTool().collide("not a form", Locus((0.0, 0.0, 0.0)))
