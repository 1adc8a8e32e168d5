"""Experiment benchmarks: ``python -m bench experiments [--json OUT.json] [--quick]``.

Case ``sweep``: 64 variants (8 trowel widths x 8 press depths) of a 20-step
process (a 12 x 12 plate pressed by a trowel and a push in turn, 3 locus
samples a step), run by :func:`visurf.experiments.run_experiment` on a
LocalCluster of 1 and of 2 workers (127.0.0.1, no dashboard), and the same
batches on a ``concurrent.futures.ProcessPoolExecutor`` of 2 processes in the
same run (its processes warmed as the Dask workers are, by
:func:`visurf.experiments.warm_up_kernels`). Figures:

* ``visurf_s``: wall seconds of the sweep on 2 workers (from the first
  submission to the table written; the cluster's start is ``cluster_start_s``);
* ``dask_1_worker_s`` and ``scaling_2_workers`` = 1-worker / 2-worker time
  (target >= 1.7 on 2 cores);
* ``process_pool_s`` and ``ratio_vs_process_pool`` = pool time / Dask time
  (target >= 0.8). The pool only computes; the Dask figure includes the
  client writing each variant's form and process files;
* ``time_to_first_result_s``: from submitting the variants to the first
  result, 2 workers; ``variant_s`` the base's compute time, ``batch_size``
  the variants per task.

Case ``closed_loop``: the demo's sculpting (``configs/launch/demo.toml``, the
base of ``configs/experiments/hardness_stiffness.toml``) run closed loop in
simulated time in this process, the scripted hand on the simulated rig in
lockstep; ``sim_speed_vs_real_time`` = simulated seconds / wall seconds
(target >= 5), the better of two runs (the first loads the kernels).

Each configuration of ``sweep`` runs twice, in turn, and its best wall time is kept (the
load of other processes drifts over minutes). On this shared 2-core machine
that load still lowers the scaling: ``load_average_1min`` is reported beside it.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import multiprocessing
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from visurf.experiments import (
    Experiment,
    Job,
    load_spec,
    open_client,
    run_batch,
    run_experiment,
    warm_up_kernels,
)
from visurf.forms import default_tolerance_m, flat_patch
from visurf.tools import (
    DeformationProcess,
    Locus,
    ProcessStep,
    default_registry,
    replay_process,
    save_process,
)

STEPS = 20
ROUNDS = 2
WIDTHS_M = [0.03 + 0.005 * k for k in range(8)]
DEPTHS_M = [-0.0004 * k for k in range(8)]


def _process(steps: int) -> DeformationProcess:
    plate = flat_patch(12, 12, (3, 3), (0.2, 0.2), (0.0, 0.0, -0.01))
    tools = [
        {"kind": "trowel", "length_m": 0.03, "width_m": 0.05},
        {"kind": "push", "size_m": 0.04, "tip_radius_m": 0.005},
    ]
    out = []
    for i in range(steps):
        x, y = -0.07 + 0.035 * (i % 5), -0.06 + 0.04 * (i // 5 % 4)
        loci = tuple(
            Locus((x, y + 0.004 * k, -0.0095 - 0.0005 * k), (0.0, 0.0, 0.0, 1.0), 0.1 * k)
            for k in range(3)
        )
        out.append(ProcessStep(tools[i % 2], loci))
    return DeformationProcess(plate, tuple(out), default_tolerance_m(plate))


def _spec(folder: Path, widths: list[float], depths: list[float]) -> Path:
    save_process(folder / "bench.process.json", _process(STEPS))
    spec = folder / "sweep.toml"
    spec.write_text(
        'base = { process = "bench.process.json" }\ncontact_sheet = false\n'
        f'[[axes]]\npath = "steps[kind=trowel].tool.width_m"\nvalues = {widths}\n'
        f'[[axes]]\npath = "steps[*].loci.offset_m"\nvalues = {[[0.0, 0.0, d] for d in depths]}\n',
        encoding="utf-8",
    )
    return spec


def _dask(spec: Path, out: Path, workers: int) -> dict[str, float]:
    t0 = time.perf_counter()
    with open_client(workers=workers) as client:
        cluster_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        run = run_experiment(spec, out, client=client, figures=False)
        wall = time.perf_counter() - t1
    if run.failed or run.ran != run.variants:
        raise RuntimeError(f"the sweep did not run clean: {run.rows[:1]}")
    return {
        "wall_s": wall,
        "cluster_s": cluster_s,
        "first_s": run.first_result_s or float("nan"),
        "batch": float(run.batch_size),
        "base_s": run.base_s or float("nan"),
    }


def _pool(spec_path: Path, batch: int, workers: int) -> float:
    experiment = Experiment(load_spec(spec_path))
    payload = experiment.payload()
    base = replay_process(experiment.base.process, default_registry())
    jobs = [Job(v.index, v.key, v.params, v.seed) for v in experiment.variants]
    batches = [jobs[i : i + batch] for i in range(0, len(jobs), batch)]
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=warm_up_kernels
    ) as pool:
        list(pool.map(_noop, range(workers)))  # every process up and warmed before the clock
        t0 = time.perf_counter()
        futures = [pool.submit(run_batch, payload, b, base) for b in batches]
        results = [r for f in futures for r in f.result()]
        wall = time.perf_counter() - t0
    errors = [r.error for r in results if r.status != "ok"]
    if errors:
        raise RuntimeError(f"the pool's variants failed: {errors[0]}")
    return wall


def _noop(_: int) -> None:
    time.sleep(0.2)


def _sweep(quick: bool) -> dict[str, Any]:
    widths, depths = (WIDTHS_M[:4], DEPTHS_M[:4]) if quick else (WIDTHS_M, DEPTHS_M)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spec = _spec(folder, widths, depths)
        # rounds in turn, the best of each kept: other processes' load drifts over minutes
        twos, ones, pools = [], [], []
        for k in range(1 if quick else ROUNDS):
            twos.append(_dask(spec, folder / f"two{k}", 2))
            ones.append(_dask(spec, folder / f"one{k}", 1))
            pools.append(_pool(spec, int(twos[-1]["batch"]), 2))
        two = min(twos, key=lambda r: r["wall_s"])
        one = min(ones, key=lambda r: r["wall_s"])
        pool_s = min(pools)
    return {
        "variants": len(widths) * len(depths),
        "steps": STEPS,
        "visurf_s": two["wall_s"],
        "dask_1_worker_s": one["wall_s"],
        "scaling_2_workers": one["wall_s"] / two["wall_s"],
        "process_pool_s": pool_s,
        "ratio_vs_process_pool": pool_s / two["wall_s"],
        "time_to_first_result_s": two["first_s"],
        "variant_s": two["base_s"],
        "batch_size": int(two["batch"]),
        "cluster_start_s": two["cluster_s"],
        "load_average_1min": os.getloadavg()[0],
    }


def _closed_loop(quick: bool) -> dict[str, Any]:
    """The demo's sculpting closed loop in simulated time: one variant of the hardness sweep."""
    spec = (
        Path(__file__).resolve().parents[1] / "configs" / "experiments" / "hardness_stiffness.toml"
    )
    experiment = Experiment(load_spec(spec))
    payload = experiment.payload()
    job = Job(0, "", (), 0)
    runs = []
    for _ in range(1 if quick else 2):  # the first also imports and loads numba's cache
        t0 = time.perf_counter()
        sim = payload.simulate(job, default_registry())
        runs.append((time.perf_counter() - t0, sim.sim_time_s, sim.applied))
    wall, sim_s, applied = min(runs)
    return {
        "visurf_s": wall,
        "simulated_s": sim_s,
        "sim_speed_vs_real_time": sim_s / wall,
        "deformations_applied": applied,
        "load_average_1min": os.getloadavg()[0],
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the experiment suite (see the module docstring)."""
    quick = bool(getattr(args, "quick", False))
    return {
        "suite": "experiments",
        "cases": {"sweep": _sweep(quick), "closed_loop": _closed_loop(quick)},
    }
