"""Geometry suite: ViSurf forms against geomdl and scipy's NdBSpline.

One bicubic non-uniform surface (32 x 32 control points, random interior
knots in both directions, a bumpy net) is built in all three libraries and
each case is timed side by side in the same run. Times are medians of
repeated measurements after a warm-up (numba compilation, ViSurf's cached
basis matrices and projection samples are built during the warm-up: that
caching is part of the design being measured). Results are cross-checked:
each case records the largest difference between ViSurf and the peer.

geomdl has no closest-point projection worth comparing (its only inversion
is a crude sampled search), so ``closest_point`` is measured for ViSurf
alone, against its 30-microsecond target.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from geomdl import BSpline, operations
from scipy.interpolate import NdBSpline

from visurf.forms import BSplineSurface
from visurf.forms.lowlevel import warm_up

N_CONTROL = 32
DEGREE = 3
GRID = 64
INSERT_AT = 0.37


def _median_per_call(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` batches of the mean time of ``calls`` calls, seconds."""
    fn()  # warm-up, excluded
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def _cycling(fn: Callable[[Any], object], inputs: list[Any]) -> Callable[[], object]:
    """A no-argument call that feeds ``fn`` the next input each time (defeats caching)."""
    state = {"i": 0}

    def call() -> object:
        i = state["i"]
        state["i"] = (i + 1) % len(inputs)
        return fn(inputs[i])

    return call


def _test_surface(rng: np.random.Generator) -> BSplineSurface:
    n, p = N_CONTROL, DEGREE
    knots = []
    for _ in range(2):
        inner = np.sort(rng.uniform(0.0, 1.0, n - p - 1))
        knots.append(np.concatenate(([0.0] * (p + 1), inner, [1.0] * (p + 1))))
    g = np.linspace(0.0, 1.0, n)
    net = np.empty((n, n, 3))
    net[..., 0] = g[:, None]
    net[..., 1] = g[None, :]
    net[..., 2] = 0.1 * np.sin(6 * g[:, None]) * np.cos(5 * g[None, :]) + rng.normal(
        0.0, 0.01, (n, n)
    )
    return BSplineSurface((p, p), (knots[0], knots[1]), net)


def _geomdl_surface(surface: BSplineSurface) -> BSpline.Surface:
    geo = BSpline.Surface()
    geo.degree_u, geo.degree_v = surface.degree
    n_u, n_v = surface.shape
    geo.ctrlpts_size_u, geo.ctrlpts_size_v = n_u, n_v
    geo.ctrlpts = surface.control_points.reshape(-1, 3).tolist()  # v runs fastest
    geo.knotvector_u = surface.knots[0].tolist()
    geo.knotvector_v = surface.knots[1].tolist()
    return geo


def _ratio(peer_s: float, ours_s: float) -> float:
    return peer_s / ours_s


def _tessellate(
    surface: BSplineSurface, geo: BSpline.Surface, nd: NdBSpline, repeats: int
) -> dict[str, Any]:
    us = np.linspace(0.0, 1.0, GRID)
    uu, vv = np.meshgrid(us, us, indexing="ij")
    xi = np.column_stack((uu.ravel(), vv.ravel()))
    params = xi.tolist()
    ours = surface.evaluate_grid(us, us)
    theirs = np.array(geo.evaluate_list(params)).reshape(ours.shape)
    scipy_pts = nd(xi).reshape(ours.shape)
    visurf_s = _median_per_call(lambda: surface.evaluate_grid(us, us), 20, repeats * 5)
    geomdl_s = _median_per_call(lambda: geo.evaluate_list(params), 1, max(repeats, 1))
    nd_s = _median_per_call(lambda: nd(xi), 3, repeats * 2)
    return {
        "grid": f"{GRID}x{GRID}",
        "visurf_s": visurf_s,
        "geomdl_s": geomdl_s,
        "ndbspline_s": nd_s,
        "ratio_vs_geomdl": _ratio(geomdl_s, visurf_s),
        "ratio_vs_ndbspline": _ratio(nd_s, visurf_s),
        "max_abs_diff_vs_geomdl": float(np.abs(ours - theirs).max()),
        "max_abs_diff_vs_ndbspline": float(np.abs(ours - scipy_pts).max()),
        "target": ">= 1000x geomdl and >= 10x NdBSpline",
        "target_met": bool(geomdl_s / visurf_s >= 1000 and nd_s / visurf_s >= 10),
    }


def _point_derivatives(
    surface: BSplineSurface, geo: BSpline.Surface, rng: np.random.Generator, repeats: int
) -> dict[str, Any]:
    uv = rng.uniform(0.0, 1.0, (256, 2)).tolist()
    ours = np.array([surface.point_derivatives(u, v) for u, v in uv[:8]])
    skl = [geo.derivatives(u, v, order=1) for u, v in uv[:8]]
    theirs = np.array([[s[0][0], s[1][0], s[0][1]] for s in skl])
    visurf_s = _median_per_call(
        _cycling(lambda p: surface.point_derivatives(p[0], p[1]), uv), 2000, repeats * 5
    )
    general_s = _median_per_call(
        _cycling(lambda p: surface.derivatives(p[0], p[1], 1), uv), 200, repeats * 3
    )
    geomdl_s = _median_per_call(
        _cycling(lambda p: geo.derivatives(p[0], p[1], order=1), uv), 50, repeats * 3
    )
    return {
        "visurf_s": visurf_s,
        "visurf_derivatives_s": general_s,
        "geomdl_s": geomdl_s,
        "ratio_vs_geomdl": _ratio(geomdl_s, visurf_s),
        "max_abs_diff_vs_geomdl": float(np.abs(ours - theirs).max()),
        "target": "<= 5 us and >= 15x geomdl",
        "target_met": bool(visurf_s <= 5e-6 and geomdl_s / visurf_s >= 15),
    }


def _closest_point(
    surface: BSplineSurface, rng: np.random.Generator, repeats: int
) -> dict[str, Any]:
    # haptic-style queries: within 2 cm of the surface, along its normal
    uv = rng.uniform(0.0, 1.0, (256, 2))
    feet = surface.evaluate(uv[:, 0], uv[:, 1])
    normals = surface.normal(uv[:, 0], uv[:, 1])
    queries = list(feet + rng.uniform(-0.02, 0.02, (256, 1)) * normals)
    far = list(rng.uniform(-0.5, 1.5, (256, 3)))
    visurf_s = _median_per_call(_cycling(surface.closest_point, queries), 500, repeats * 5)
    far_s = _median_per_call(_cycling(surface.closest_point, far), 200, repeats * 3)
    # a form's first query also samples it (once per form value, e.g. after a deformation)
    fresh = [surface.with_control_points(surface.control_points) for _ in range(10)]
    first_s = _median_per_call(
        _cycling(lambda f: f.closest_point(queries[0]), fresh), len(fresh), 1
    )
    dist = np.array([surface.closest_point(q).distances for q in queries[:64]])
    return {
        "visurf_s": visurf_s,
        "visurf_far_queries_s": far_s,
        "visurf_first_query_on_new_form_s": first_s,
        "median_distance_m": float(np.median(dist)),
        "peers": "geomdl has no closest-point projection worth comparing; ViSurf only",
        "target": "<= 30 us",
        "target_met": bool(visurf_s <= 30e-6),
    }


def _insert_knot(
    surface: BSplineSurface, geo_factory: Callable[[], BSpline.Surface], repeats: int
) -> dict[str, Any]:
    ours = surface.insert_knot(INSERT_AT, 1, "u")
    geo = operations.insert_knot(geo_factory(), [INSERT_AT, None], [1, 0])
    theirs = np.array(geo.ctrlpts).reshape(ours.control_points.shape)
    visurf_s = _median_per_call(lambda: surface.insert_knot(INSERT_AT, 1, "u"), 200, repeats * 5)
    # geomdl inserts in place: time each insertion on a fresh copy, built outside the clock
    samples = []
    for _ in range(max(repeats, 2) * 2):
        fresh = geo_factory()
        start = time.perf_counter()
        operations.insert_knot(fresh, [INSERT_AT, None], [1, 0])
        samples.append(time.perf_counter() - start)
    geomdl_s = statistics.median(samples)
    return {
        "visurf_s": visurf_s,
        "geomdl_s": geomdl_s,
        "ratio_vs_geomdl": _ratio(geomdl_s, visurf_s),
        "max_abs_diff_vs_geomdl": float(np.abs(ours.control_points - theirs).max()),
        "target": ">= 50x geomdl",
        "target_met": bool(geomdl_s / visurf_s >= 50),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the geometry suite; ``args.quick`` cuts the repetitions."""
    repeats = 1 if getattr(args, "quick", False) else 5
    warm_up()
    rng = np.random.default_rng(20260101)
    surface = _test_surface(rng)
    geo = _geomdl_surface(surface)
    nd = NdBSpline(surface.knots, surface.control_points, surface.degree)
    cases = {
        "tessellate": _tessellate(surface, geo, nd, repeats),
        "point_derivatives": _point_derivatives(surface, geo, rng, repeats),
        "closest_point": _closest_point(surface, rng, repeats),
        "insert_knot": _insert_knot(surface, lambda: _geomdl_surface(surface), repeats),
    }
    return {"suite": "geometry", "cases": cases}
