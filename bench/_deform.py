"""Deformation benchmarks: ``python -m bench deform [--json OUT.json] [--quick]``.

Cases:

* ``regional_push``: one haptic update = an RDDM regional push on a 32x32
  bicubic surface (region 0.2 x 0.2 of the domain, cursor moving on a small
  circle) INCLUDING re-tessellation to 64x64 points with normals. ViSurf runs
  its fast path: :class:`visurf.tools.RegionPush` (knots inserted once, then a
  closed-form least-norm update of the movable control points on a form that
  shares the basis cache) and :class:`visurf.tools.GridTessellator`
  (incremental re-tessellation of the changed block). ``visurf_s`` is the
  median seconds per update, ``updates_per_s`` its inverse (target >= 4,000
  on one core). ``visurf_general_s`` is the same update through the general
  path (``regional_push`` planning the region every time, full
  ``tessellate``), for reference. The peer, geomdl 5.4 (pure Python), does the
  same update: the same moved control points set on a geomdl surface with the
  same knots, then the 64x64 points and unit normals evaluated
  (``operations.normal``); ``ratio_vs_geomdl`` = geomdl time / ViSurf time.
  ``max_point_diff_m`` checks both tessellate the same surface.
  ``cpu_updates_per_s`` is the same rate from process CPU time, and
  ``load_average_1min`` the machine's load: on a shared machine the wall
  clock rate drops when other processes take the core.
* ``trowel_stroke``: a stroke of 100 locus samples of the trowel
  (:class:`visurf.tools._trowel.TrowelTool`) sliding over a wavy 32x32
  surface, each sample a full collide + deform; ``visurf_s`` is the median
  seconds per stroke.
* ``long_session``: 1000 random regional pushes through a form node, each
  re-tessellated (see :mod:`bench._long_session` for its figures and targets);
  ``push_tool_session`` the same with push-tool requests (collision included).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import statistics
import time
from typing import Any

import numpy as np

from bench._long_session import long_session, push_tool_session
from visurf.forms import BSplineSurface, flat_patch
from visurf.tools import GridTessellator, Locus, RegionPush, regional_push

GRID = 64
REGION = ((0.4, 0.6), (0.4, 0.6))


def _surface() -> BSplineSurface:
    flat = flat_patch(32, 32, (3, 3))
    net = np.array(flat.control_points)
    net[..., 2] = 0.03 * np.sin(4 * net[..., 0]) * np.cos(3 * net[..., 1])
    return flat.with_control_points(net)


def _cursor(k: int, base: np.ndarray) -> tuple[tuple[float, float], np.ndarray]:
    a = 0.05 * k
    uv = (0.5 + 0.03 * math.cos(a), 0.5 + 0.03 * math.sin(a))
    return uv, base + np.array(
        [0.01 * math.cos(a), 0.01 * math.sin(a), 0.02 + 0.005 * math.sin(3 * a)]
    )


def _visurf_fast(n: int, batch: int) -> tuple[list[float], list[float], BSplineSurface, np.ndarray]:
    surf = _surface()
    plan = RegionPush.prepare(surf, REGION)
    us = np.linspace(0.0, 1.0, GRID)
    tess = GridTessellator(us, us)
    form = plan.form
    tess.tessellate(form)
    base = np.asarray(surf.evaluate(0.5, 0.5))
    per: list[float] = []
    cpu: list[float] = []
    k = 0
    pts = np.empty(0)
    for _ in range(max(1, n // batch)):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(batch):
            uv, target = _cursor(k, base)
            form = plan.push(form, uv, target)  # type: ignore[assignment]
            pts, _nrm = tess.tessellate(form)
            k += 1
        per.append((time.perf_counter() - t0) / batch)
        cpu.append((time.process_time() - c0) / batch)
    return per, cpu, form, pts


def _visurf_general(n: int) -> list[float]:
    surf = _surface()
    us = np.linspace(0.0, 1.0, GRID)
    base = np.asarray(surf.evaluate(0.5, 0.5))
    form: Any = regional_push(surf, REGION, (0.5, 0.5), base)
    out = []
    for k in range(n):
        uv, target = _cursor(k, base)
        t0 = time.perf_counter()
        form = regional_push(form, REGION, uv, target)
        form.tessellate(us, us)
        out.append(time.perf_counter() - t0)
    return out


def _geomdl(form: BSplineSurface, reps: int) -> tuple[list[float], np.ndarray] | None:
    try:
        from geomdl import BSpline, operations
    except ImportError:
        return None
    (p, q), (ku, kv), (n_u, n_v) = form.degree, form.knots, form.shape
    surf = BSpline.Surface()
    surf.degree_u, surf.degree_v = p, q
    surf.ctrlpts_size_u, surf.ctrlpts_size_v = n_u, n_v
    moved = form.control_points.reshape(-1, 3).tolist()
    surf.ctrlpts = moved
    surf.knotvector_u, surf.knotvector_v = ku.tolist(), kv.tolist()
    us = np.linspace(0.0, 1.0, GRID)
    params = [(float(u), float(v)) for u in us for v in us]
    times = []
    pts = np.empty(0)
    for _ in range(reps):
        t0 = time.perf_counter()
        surf.ctrlpts = moved  # the same update: the moved control points
        pairs = operations.normal(surf, params)
        pts = np.array([pair[0] for pair in pairs])
        times.append(time.perf_counter() - t0)
    return times, pts.reshape(GRID, GRID, 3)


def _regional_push(quick: bool) -> dict[str, Any]:
    n, batch = (400, 100) if quick else (8000, 200)
    _visurf_fast(200, 100)  # warm up compiled kernels and caches
    per, cpu, form, pts = _visurf_fast(n, batch)
    visurf_s = statistics.median(per)
    general_s = statistics.median(_visurf_general(50 if quick else 300))
    out: dict[str, Any] = {
        "visurf_s": visurf_s,
        "updates_per_s": 1.0 / visurf_s,
        "cpu_updates_per_s": 1.0 / statistics.median(cpu),
        "load_average_1min": os.getloadavg()[0],
        "visurf_general_s": general_s,
        "grid": f"{GRID}x{GRID}",
        "control_net": f"{form.shape[0]}x{form.shape[1]}",
    }
    peer = _geomdl(form, 1 if quick else 3)
    if peer is None:
        out["geomdl"] = "skipped: geomdl not installed (pip install visurf[bench])"
    else:
        times, gpts = peer
        out["geomdl_s"] = statistics.median(times)
        out["ratio_vs_geomdl"] = out["geomdl_s"] / visurf_s
        out["max_point_diff_m"] = float(np.abs(gpts - pts).max())
    return out


def _trowel_stroke(quick: bool) -> dict[str, Any]:
    try:
        trowel = importlib.import_module("visurf.tools._trowel").TrowelTool
    except (ImportError, AttributeError) as err:
        return {"skipped": f"TrowelTool not available: {err}"}
    samples = 100
    reps = 1 if quick else 5
    times = []
    changed = 0
    for _ in range(reps):
        tool = trowel(length_m=0.1, width_m=0.05)
        form: Any = _surface()
        t0 = time.perf_counter()
        for k in range(samples):
            x = -0.2 + 0.4 * k / (samples - 1)
            locus = Locus((x, 0.05, 0.005), (0.0, 0.0, 0.0, 1.0), 0.002 * k)
            result = tool.deform(form, locus)
            form = result.form
            changed += int(result.changed)
        times.append(time.perf_counter() - t0)
    visurf_s = statistics.median(times)
    return {
        "visurf_s": visurf_s,
        "samples": samples,
        "per_sample_s": visurf_s / samples,
        "changed_samples": changed // reps,
        "final_control_net": f"{form.shape[0]}x{form.shape[1]}",
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the deformation suite (see the module docstring)."""
    quick = bool(getattr(args, "quick", False))
    cases = {
        "regional_push": _regional_push(quick),
        "trowel_stroke": _trowel_stroke(quick),
        "long_session": long_session(quick),
        "push_tool_session": push_tool_session(quick),
    }
    if "skipped" in cases["trowel_stroke"]:
        print(f"trowel_stroke skipped: {cases['trowel_stroke']['skipped']}")
    return {"suite": "deform", "cases": cases}
