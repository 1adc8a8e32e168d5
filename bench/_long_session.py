"""The ``long_session`` case of ``python -m bench deform``: many pushes, one form node.

1000 seeded random regional pushes (``--quick``: 200) on a 16x16 bicubic 1 m
plate, sent as the form node receives them: :class:`~visurf.messages.DeformRequest`
messages asked of a real :class:`~visurf.actors.FormActor` (deform, compact,
keep history at limit 100), each followed by re-tessellating the new state on
a 100x100 grid with a :class:`~visurf.tools.GridTessellator` told the state's
region. A request's tool is :class:`RegionalPush` (registered for the bench):
RDDM's :func:`~visurf.tools.regional_push` over a random region (half-widths
0.03-0.15 of the domain, anywhere), pushing a random point of it to the
locus (a few millimetres off the surface along its normal). The case
``push_tool_session`` does the same with the push tool (``size_m`` 0.03-0.15 m,
0.5-5 mm deep, from either side), which adds its collision (a closest-point
query on the new form) and its own knot snapping.

Figures:

* ``final_knots`` / ``final_net``: knot vector lengths and control net at the end;
  ``removed_knots``: knots compaction removed over the session;
* ``late_vs_early``: median seconds of the last 100 pushes (with the
  re-tessellation) over the first 100 (target <= 1.5), as they happened;
  ``late_vs_early_cpu`` the same from the process's CPU time;
  ``late_vs_early_replayed`` the same pushes replayed afterwards from the forms
  they met, early and late taking turns, best of three each: the first two
  are measured seconds apart and a shared machine's load changes between them;
* ``fast_late_vs_early``: the haptic fast path (:class:`~visurf.tools.RegionPush`
  pushes in one region plus incremental re-tessellation) on the final form
  over the same on the fresh plate, median per push (target <= 2);
* ``history_mb``: the form node's history (limit 100) at the end, and its peak;
* ``compaction_s_per_push``: time the node spent compacting, per push;
* ``compaction_bound_m``: the largest move a compaction allowed itself (its
  rigorous bound), ``compaction_measured_m``: the largest move measured on a
  201x201 grid at every 10th push (the node's result against the same push
  without compaction), both against ``tolerance_m``.

Run on code without compaction (feature-detected), the same session reports
what it can (no compaction figures).
"""

from __future__ import annotations

import asyncio
import inspect
import math
import statistics
import time
from typing import Any

import numpy as np

from visurf.actors import ActorSystem, SimClock
from visurf.forms import BSplineSurface, flat_patch
from visurf.messages import DeformRejected, DeformRequest
from visurf.nodes import FormActor, deform_step
from visurf.tools import (
    ContactInfo,
    DeformResult,
    GridTessellator,
    Locus,
    RegionPush,
    default_registry,
)

GRID = 100
TIP_RADIUS_M = 0.005
FAST_PUSHES = 200
#: Every this many pushes, the compaction's move is measured on a dense grid.
CHECK_EVERY = 10


def _tessellate(tess: GridTessellator, form: BSplineSurface, region: Any) -> None:
    if "changed" in inspect.signature(tess.tessellate).parameters:
        tess.tessellate(form, changed=region)
    else:  # code before the region hint: it finds the change itself
        tess.tessellate(form)


class RegionalPush:
    """A bench tool: RDDM's regional push over a fixed region, of a fixed point, to the locus.

    Args:
        region: ``((u0, u1), (v0, v1))``.
        params: the pushed ``(u, v)``, inside the region.
    """

    kind = "regional"

    def __init__(self, region: list[list[float]], params: list[float]) -> None:
        self.region = tuple((float(lo), float(hi)) for lo, hi in region)
        self.params = (float(params[0]), float(params[1]))

    def spec(self) -> dict[str, Any]:
        """``{"kind", "region", "params"}``."""
        return {
            "kind": self.kind,
            "region": [list(r) for r in self.region],
            "params": list(self.params),
        }

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        """Always in contact: the request itself is the push."""
        return ContactInfo(True, 0.0, (0.0, 0.0, 1.0), tuple(locus.position_m), self.params)

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        """Push ``params`` onto the locus over the region (bounds snapped as RDDM does)."""
        if "inside" in inspect.signature(RegionPush.prepare).parameters:
            plan = RegionPush.prepare(form, self.region, inside=self.params)
        else:  # code before bounds snapped
            plan = RegionPush.prepare(form, self.region)
        new = plan.push(plan.form, self.params, locus.position_m)
        return DeformResult(new, plan.region, True)


def _regional_request(rng: np.random.Generator, form: BSplineSurface, seq: int) -> DeformRequest:
    centre = rng.uniform(0.05, 0.95, 2)
    half = rng.uniform(0.03, 0.15, 2)
    region = [[max(0.0, c - h), min(1.0, c + h)] for c, h in zip(centre, half, strict=True)]
    uv = [float(x) for x in centre]
    target = np.asarray(form.evaluate(*uv)) + rng.normal(0.0, 0.003) * np.asarray(form.normal(*uv))
    tool = {"kind": "regional", "region": region, "params": uv}
    return DeformRequest(0.001 * seq, "plate", tool, tuple(float(x) for x in target), seq=seq)  # type: ignore[arg-type]


def _push_request(rng: np.random.Generator, form: BSplineSurface, seq: int) -> DeformRequest:
    u, v = (float(x) for x in rng.uniform(0.05, 0.95, 2))
    size_m = float(rng.uniform(0.03, 0.15))
    depth_m = float(rng.uniform(0.0005, 0.005))
    side = 1.0 if rng.random() < 0.5 else -1.0
    point = np.asarray(form.evaluate(u, v))
    normal = np.asarray(form.normal(u, v))
    centre = point + side * (TIP_RADIUS_M - depth_m) * normal
    tool = {"kind": "push", "size_m": size_m, "tip_radius_m": TIP_RADIUS_M}
    return DeformRequest(0.001 * seq, "plate", tool, tuple(float(x) for x in centre), seq=seq)  # type: ignore[arg-type]


def _fast_path(form: BSplineSurface, seed: int) -> float:
    """Median seconds per RegionPush.push + incremental re-tessellation in one region."""
    rng = np.random.default_rng(seed)
    region = ((0.4, 0.6), (0.4, 0.6))
    plan = RegionPush.prepare(form, region)
    grid = np.linspace(0.0, 1.0, GRID)
    tess = GridTessellator(grid, grid)
    current: Any = plan.form
    tess.tessellate(current)
    times = []
    for k in range(FAST_PUSHES + 20):
        a = 0.05 * k
        uv = (0.5 + 0.05 * math.cos(a), 0.5 + 0.05 * math.sin(a))
        target = np.asarray(current.evaluate(*uv)) + rng.normal(0.0, 0.002, 3)
        t0 = time.perf_counter()
        current = plan.push(current, uv, target)
        reach = plan.reach(uv) if hasattr(plan, "reach") else plan.region
        _tessellate(tess, current, reach)
        if k >= 20:  # after warm-up
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _replayed(
    early: list[tuple[BSplineSurface, DeformRequest]],
    late: list[tuple[BSplineSurface, DeformRequest]],
    registry: Any,
    tol_m: float,
) -> tuple[float, float]:
    """Median seconds of the node's step plus re-tessellation for the early and the late pushes.

    Each push is replayed from the form it met, early and late ones taking
    turns and each the best of three, so both medians see the same moments
    of a shared machine. The step is the node's own (:func:`deform_step`, the
    sample reuse, the history) on a history holding the form before.
    """
    from visurf.tools import History, reuse_samples

    grid = np.linspace(0.0, 1.0, GRID)

    def once(form: BSplineSurface, req: DeformRequest) -> float:
        tool = registry.make(req.tool)
        locus = Locus(req.position_m, req.orientation_xyzw, req.stamp_s)
        history = History(100, form)
        tess = GridTessellator(grid, grid)
        tess.tessellate(form)
        t0 = time.perf_counter()
        result, compaction, _ = deform_step(tool, form, locus, tol_m)
        new = result.form if compaction is None else compaction.form
        reuse_samples(new, form, result.region)
        history.push(new)
        _tessellate(tess, new, result.region)
        return time.perf_counter() - t0

    best_early, best_late = [], []
    for (fe, re), (fl, rl) in zip(early, late, strict=True):
        best_early.append(min(once(fe, re) for _ in range(3)))
        best_late.append(min(once(fl, rl) for _ in range(3)))
    return statistics.median(best_early), statistics.median(best_late)


async def _session(pushes: int, window: int, request: Any) -> dict[str, Any]:
    rng = np.random.default_rng(15)
    plate = flat_patch(16, 16)
    registry = default_registry()
    registry.register("regional", RegionalPush)
    compacting = "compaction_tol_m" in inspect.signature(FormActor.__init__).parameters
    grid = np.linspace(0.0, 1.0, GRID)
    tess = GridTessellator(grid, grid)
    tess.tessellate(plate)
    fast_early = _fast_path(plate, 1)
    times: list[float] = []
    cpu: list[float] = []
    kept: list[tuple[BSplineSurface, DeformRequest]] = []
    peak_mb = 0.0
    measured = 0.0
    rejected = 0
    async with ActorSystem(clock=SimClock(), auto_advance=True) as system:
        actor = FormActor("plate", plate, registry=registry, history_limit=100)
        system.spawn(actor)
        form = plate
        for k in range(pushes):
            req = request(rng, form, k + 1)
            if k < window or k >= pushes - window:
                kept.append((form, req))
            t0, c0 = time.perf_counter(), time.process_time()
            state = await actor.ask(req, timeout_s=600.0)
            if isinstance(state, DeformRejected):
                rejected += 1
                continue
            _tessellate(tess, state.form, state.region)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            if compacting and k % CHECK_EVERY == 0 and state.version > 0:
                tool = registry.make(req.tool)
                plain = tool.deform(form, Locus(req.position_m, req.orientation_xyzw, req.stamp_s))
                dense = np.linspace(0.0, 1.0, 201)
                move = np.abs(
                    plain.form.evaluate_grid(dense, dense) - state.form.evaluate_grid(dense, dense)
                )
                measured = max(measured, float(move.max()))
            form = state.form
            nbytes = getattr(actor.history, "nbytes", None)
            if nbytes is not None:
                peak_mb = max(peak_mb, nbytes / 1e6)
        final = actor.form
        out: dict[str, Any] = {
            "pushes": pushes,
            "rejected": rejected,
            "final_knots": f"{final.knots[0].size}x{final.knots[1].size}",
            "final_net": f"{final.shape[0]}x{final.shape[1]}",
            "early_s": statistics.median(times[:window]),
            "late_s": statistics.median(times[-window:]),
        }
        out["late_vs_early"] = out["late_s"] / out["early_s"]
        # process CPU time: what other processes on a shared machine take does not count
        out["late_vs_early_cpu"] = statistics.median(cpu[-window:]) / statistics.median(
            cpu[:window]
        )
        early, late = _replayed(kept[:window], kept[window:], registry, actor.compaction_tol_m)
        out["early_replayed_s"], out["late_replayed_s"] = early, late
        out["late_vs_early_replayed"] = late / early
        fast_late = _fast_path(final, 2)
        out["fast_early_s"] = fast_early
        out["fast_late_s"] = fast_late
        out["fast_late_vs_early"] = fast_late / fast_early
        if peak_mb:
            out["history_mb"] = actor.history.nbytes / 1e6
            out["history_peak_mb"] = max(peak_mb, out["history_mb"])
        if compacting:
            out["removed_knots"] = actor.removed_knots
            out["compaction_s_per_push"] = actor.compaction_s / pushes
            out["tolerance_m"] = actor.compaction_tol_m
            out["compaction_bound_m"] = actor.compaction_deviation_m
            out["compaction_measured_m"] = measured
        out["session_s"] = sum(times)
    return out


def _counts(quick: bool, pushes: int | None) -> tuple[int, int]:
    if pushes is not None:
        return pushes, max(10, pushes // 10)
    return (200, 50) if quick else (1000, 100)


def long_session(quick: bool, pushes: int | None = None) -> dict[str, Any]:
    """Run the case with raw regional pushes (see the module docstring)."""
    return asyncio.run(_session(*_counts(quick, pushes), _regional_request))


def push_tool_session(quick: bool, pushes: int | None = None) -> dict[str, Any]:
    """The same session with push-tool requests (collision and the tool's snapping)."""
    return asyncio.run(_session(*_counts(quick, pushes), _push_request))
