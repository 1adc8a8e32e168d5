"""Run an experiment: check the spec against its base, run the variants on Dask, write the results.

:func:`run_experiment` is ``visurf experiment`` without the command line:

1. the spec is read and every axis value checked against the base's own
   schema (a tool's spec, a launch file's), so a mistake is one line before
   anything starts;
2. the variants are expanded (grid or seeded draws) and each keyed by the
   hash of its resolved parameters, the base and the ViSurf version; a
   variant already finished in the output folder is not run again;
3. the base runs first, unedited (deviations are measured from its form, and
   its compute time sizes the batches: one Dask task does at least
   ``batch_min_s`` of work);
4. the batches go to the cluster with explicit keys (identical calls would
   otherwise merge) and their results are written as they come, by the
   client only; a failing variant is a row with its error, and the sweep goes on;
5. the table (``results.parquet``, ``results.csv``), ``summary.png`` and
   the contact sheet are written in sweep order, whatever the completion order.

A cancel (Ctrl-C, or ``cancel.set()``) cancels the tasks not yet finished,
writes the table of what finished and closes the cluster; a re-run resumes.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import distributed

import visurf
from visurf import _schema
from visurf._atomic import write_json_atomically
from visurf.errors import ConfigError, DisplayError, ExperimentError, ExportError
from visurf.experiments._engine import open_client
from visurf.experiments._launch_base import LaunchBase
from visurf.experiments._metrics import BUILTIN_METRICS, default_metrics
from visurf.experiments._paths import parse_path
from visurf.experiments._process_base import ProcessBase
from visurf.experiments._results import ID_COLUMNS, RUN_COLUMNS, ResultStore, plain
from visurf.experiments._run import (
    BASE_INDEX,
    Job,
    LaunchPayload,
    Payload,
    ProcessPayload,
    VariantResult,
    run_batch,
)
from visurf.experiments._spec import (
    ExperimentSpec,
    Variant,
    column_names,
    expand,
    load_spec,
    variant_key,
)
from visurf.forms import load_form
from visurf.tools import default_registry

logger = logging.getLogger(__name__)

#: How often the client looks at the cluster while it waits, s.
POLL_S = 0.25

#: Process bases' contact force defaults: the tool node's stiffness, the form node's hardness.
DEFAULT_STIFFNESS_N_PER_M = 1000.0
DEFAULT_HARDNESS_N = 2.0


@dataclass(frozen=True, slots=True)
class Progress:
    """Where a sweep is, for a progress bar.

    Attributes:
        total: variants in the sweep.
        done: finished ok (resumed ones included).
        failed: finished with an error.
        running: variants in tasks a worker is running now.
        resumed: variants found finished in the output folder.
    """

    total: int
    done: int
    failed: int
    running: int
    resumed: int


@dataclass(slots=True)
class ExperimentRun:
    """What a sweep did.

    Attributes:
        name: the experiment's name.
        out: the output folder.
        variants: variants in the sweep.
        ran: variants run now.
        resumed: variants found finished.
        failed: variants that failed.
        cancelled: whether it was cancelled (Ctrl-C).
        batch_size: variants per Dask task.
        cluster_s: seconds to get the cluster ready (0 with a given client).
        base_s: the base's compute seconds (None when resumed).
        first_result_s: seconds from submitting the variants to the first result.
        wall_s: seconds of the whole run.
        rows: the results rows, in sweep order.
        files: every file of the table and figures.
        notes: things worth telling (a contact sheet that could not render).
    """

    name: str
    out: Path
    variants: int = 0
    ran: int = 0
    resumed: int = 0
    failed: int = 0
    cancelled: bool = False
    batch_size: int = 1
    cluster_s: float = 0.0
    base_s: float | None = None
    first_result_s: float | None = None
    wall_s: float = 0.0
    rows: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


class Experiment:
    """A spec with its base loaded and every axis value checked.

    Args:
        spec: the validated spec.

    Raises:
        ConfigError: the base cannot be read, a metric is unknown, or an axis
            value does not fit the base (one line naming the axis value).
    """

    def __init__(self, spec: ExperimentSpec) -> None:
        self.spec = spec
        src = spec.source
        self.base: ProcessBase | LaunchBase
        if spec.base.launch is not None:
            self.base = LaunchBase(spec.resolve(spec.base.launch))
        else:
            self.base = ProcessBase(
                spec.resolve(spec.base.process or ""),
                stiffness_n_per_m=spec.base.stiffness_n_per_m or DEFAULT_STIFFNESS_N_PER_M,
                hardness_n=(
                    spec.base.hardness_n if spec.base.hardness_n is not None else DEFAULT_HARDNESS_N
                ),
            )
        registry = default_metrics()
        self.metrics = spec.metrics or BUILTIN_METRICS
        for i, name in enumerate(self.metrics):
            try:
                registry.load(name)
            except ConfigError as err:
                _schema.fail(ConfigError, src, f"$.metrics[{i}]", str(err))
        self._check_axes()
        self.axes = column_names(spec)
        self.variants = expand(spec, self.base.digest, tuple(self.metrics))
        self.base_key = variant_key(self.base.digest, (), spec.sweep.seed, tuple(self.metrics))

    def _check_axes(self) -> None:
        tools = default_registry()
        for i, axis in enumerate(self.spec.axes):
            tokens = parse_path(axis.path)
            values = axis.listed()
            probes = values if values is not None else (axis.uniform or axis.log_uniform or ())
            for k, value in enumerate(probes):
                where = f"$.axes[{i}].values[{k}]" if values is not None else f"$.axes[{i}]"
                try:
                    self.base.check([(tokens, value)], tools)
                except ValueError as err:
                    reason = f"{axis.path} = {_schema.show(value)}: {err}"
                    _schema.fail(ConfigError, self.spec.source, where, reason)

    def payload(self) -> Payload:
        """The base as the workers get it."""
        metrics = tuple(self.metrics)
        if isinstance(self.base, LaunchBase):
            b = self.base
            return LaunchPayload(dict(b.data), b.path.name, str(b.path.parent), metrics)
        p = self.base
        return ProcessPayload(p.process, p.path.name, p.stiffness_n_per_m, p.hardness_n, metrics)

    @property
    def columns(self) -> list[str]:
        """The table's columns."""
        return [*ID_COLUMNS, *self.axes, *self.metrics, *RUN_COLUMNS]

    def row(
        self, variant: Variant, result: VariantResult | None, stored: dict[str, Any] | None
    ) -> dict[str, Any]:
        """The table row of a variant, from its result or its stored row."""
        row: dict[str, Any] = {"variant": variant.index, "key": variant.key}
        for name, (_path, value) in zip(self.axes, variant.params, strict=True):
            row[name] = plain(value)
        row["seed"] = variant.seed
        if result is not None:
            row.update(status=result.status, error=result.error)
            for m in self.metrics:
                row[m] = result.metrics.get(m, math.nan)
            row.update(
                compute_s=result.compute_s, sim_time_s=result.sim_time_s, worker=result.worker
            )
        elif stored is not None:
            for k in ("status", "error", "compute_s", "sim_time_s", "worker", *self.metrics):
                value = stored.get(k)
                row[k] = (
                    math.nan if value is None and k not in ("status", "error", "worker") else value
                )
        return row


def _jobs(variants: Sequence[Variant]) -> list[Job]:
    return [Job(v.index, v.key, v.params, v.seed) for v in variants]


def batch_size(variants: int, workers: int, variant_s: float, min_task_s: float) -> int:
    """Variants per task: at least ``min_task_s`` of work, yet a task for every worker."""
    if variants <= 0:
        return 1
    wanted = 1 if variant_s <= 0 else math.ceil(min_task_s / max(variant_s, 1e-6))
    fair = math.ceil(variants / max(1, workers))
    return max(1, min(wanted, fair))


def _task_key(name: str, run_id: str, what: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name)[:40]
    return f"visurf-experiment-{safe}-{run_id}-{what}"


def run_experiment(
    spec: ExperimentSpec | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    cancel: threading.Event | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    figures: bool = True,
    only_workers: Sequence[str] | None = None,
    submit_order: Callable[[list[list[Job]]], list[list[Job]]] | None = None,
) -> ExperimentRun:
    """Run every variant of ``spec`` not finished yet in ``out``, and write the results.

    Args:
        spec: the spec, or its file.
        out: the output folder (created).
        scheduler: ``tcp://host:port`` of a running Dask scheduler (None: a
            LocalCluster on 127.0.0.1, no dashboard).
        workers: worker processes of the LocalCluster (default: one per core).
        client: a ``distributed.Client`` to use as it is (tests, benchmarks).
        cancel: set it to stop the sweep (as Ctrl-C does).
        on_progress: called (on this thread) as results come in.
        figures: write ``summary.png`` and the contact sheet.
        only_workers: run the variants on these worker addresses only.
        submit_order: reorders the batches before submission (tests: any
            completion order gives the same results).

    Raises:
        ConfigError: a bad spec (one line naming file, path and reason).
        ExperimentError: the cluster cannot be used, or the base itself failed.
    """
    started = time.perf_counter()
    if not isinstance(spec, ExperimentSpec):
        spec = load_spec(spec)
    experiment = Experiment(spec)
    store = ResultStore(Path(out))
    run = ExperimentRun(spec.name or "experiment", store.out, variants=len(experiment.variants))
    write_json_atomically(
        store.out / "experiment.json",
        {
            "name": run.name,
            "spec": spec.source,
            "base": str(experiment.base.path),
            "base_digest": experiment.base.digest,
            "axes": experiment.axes,
            "paths": [a.path for a in spec.axes],
            "metrics": list(experiment.metrics),
            "variants": len(experiment.variants),
            "visurf": visurf.__version__,
        },
        indent=1,
    )
    stored = {v.key: store.done(v.key) for v in experiment.variants}
    todo = [v for v in experiment.variants if stored[v.key] is None]
    run.resumed = len(experiment.variants) - len(todo)
    results: dict[str, VariantResult] = {}
    base_stored = store.done(experiment.base_key, store.base_folder)
    try:
        if todo or base_stored is None:
            with _client(client, scheduler, workers) as (dask, cluster_s):
                run.cluster_s = cluster_s
                _sweep(
                    experiment,
                    store,
                    run,
                    dask,
                    todo,
                    base_stored,
                    results,
                    cancel,
                    on_progress,
                    only_workers,
                    submit_order,
                )
    except KeyboardInterrupt:
        run.cancelled = True
    finally:
        run.rows = [
            experiment.row(v, results.get(v.key), stored[v.key]) for v in experiment.variants
        ]
        run.rows = [r for r in run.rows if "status" in r]
        run.failed = sum(1 for r in run.rows if r["status"] != "ok")
        run.files.extend(store.write_table(run.rows, experiment.columns))
        if figures and not run.cancelled:
            _figures(experiment, store, run)
        run.wall_s = time.perf_counter() - started
    return run


@contextlib.contextmanager
def _client(client: Any, scheduler: str | None, workers: int | None) -> Iterator[tuple[Any, float]]:
    if client is not None:
        yield client, 0.0
        return
    t0 = time.perf_counter()
    with open_client(scheduler, workers) as made:
        yield made, time.perf_counter() - t0


def _sweep(
    experiment: Experiment,
    store: ResultStore,
    run: ExperimentRun,
    client: Any,
    todo: list[Variant],
    base_stored: dict[str, Any] | None,
    results: dict[str, VariantResult],
    cancel: threading.Event | None,
    on_progress: Callable[[Progress], None] | None,
    only_workers: Sequence[str] | None,
    submit_order: Callable[[list[list[Job]]], list[list[Job]]] | None,
) -> None:
    run_id = uuid.uuid4().hex[:8]
    place: dict[str, Any] = (
        {"workers": list(only_workers), "allow_other_workers": False} if only_workers else {}
    )
    payload = client.scatter(experiment.payload(), broadcast=True, hash=False)
    if base_stored is None:
        base_job = Job(BASE_INDEX, experiment.base_key, (), experiment.spec.sweep.seed)
        future = client.submit(
            run_batch, payload, [base_job], None, key=_task_key(run.name, run_id, "base"), **place
        )
        (base,) = future.result()
        if base.status != "ok" or base.form is None:
            raise ExperimentError(f"the unedited base {experiment.base.path} failed: {base.error}")
        store.save(
            base,
            {"key": base.key, "status": "ok", "compute_s": base.compute_s, **base.metrics},
            store.base_folder,
        )
        base_form = base.form
        run.base_s = base.compute_s
        variant_s = base.compute_s
    else:
        base_form = load_form(store.base_folder / "form.json")
        variant_s = float(base_stored.get("compute_s") or 0.0)
    if not todo:
        return
    n_workers = (
        len(only_workers) if only_workers else max(1, len(client.scheduler_info()["workers"]))
    )
    run.batch_size = batch_size(len(todo), n_workers, variant_s, experiment.spec.batch_min_s)
    jobs = _jobs(todo)
    batches = [jobs[i : i + run.batch_size] for i in range(0, len(jobs), run.batch_size)]
    if submit_order is not None:
        batches = submit_order(batches)
    base_future = client.scatter(base_form, broadcast=True, hash=False)
    submitted = time.perf_counter()
    pending = {
        client.submit(
            run_batch,
            payload,
            batch,
            base_future,
            key=_task_key(run.name, run_id, f"{b:05d}"),
            **place,
        ): batch
        for b, batch in enumerate(batches)
    }
    done = run.resumed
    failed = 0
    last_poll = 0.0
    try:
        while pending:
            if cancel is not None and cancel.is_set():
                raise KeyboardInterrupt
            try:
                with client.as_current():  # wait() asks for the current client
                    finished, _ = distributed.wait(
                        list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED"
                    )
            except TimeoutError:  # nothing finished within POLL_S
                finished = set()
            for fut in finished:
                batch = pending.pop(fut)
                for result in _batch_results(fut, batch):
                    if run.first_result_s is None:
                        run.first_result_s = time.perf_counter() - submitted
                    results[result.key] = result
                    run.ran += 1
                    variant = experiment.variants[result.index]
                    store.save(result, experiment.row(variant, result, None))
                    if result.status == "ok":
                        done += 1
                    else:
                        failed += 1
            now = time.perf_counter()
            if on_progress is not None and (finished or now - last_poll > 1.0):
                last_poll = now
                on_progress(
                    Progress(run.variants, done, failed, _running(client, pending), run.resumed)
                )
    finally:
        if pending:
            client.cancel(list(pending))


def _batch_results(fut: Any, batch: list[Job]) -> list[VariantResult]:
    """A finished task's results; a task that failed as a whole fails each of its variants."""
    try:
        out: list[VariantResult] = fut.result()
        return out
    except Exception as err:  # the task itself failed (a worker lost too often, ...)
        text = " ".join(f"the task failed: {type(err).__name__}: {err}".split())
        return [VariantResult(j.index, j.key, "failed", error=text) for j in batch]


def _running(client: Any, pending: dict[Any, list[Job]]) -> int:
    try:
        busy = {k for keys in client.processing().values() for k in keys}
    except Exception:  # progress only: a scheduler that does not answer shows 0
        return 0
    return sum(len(batch) for fut, batch in pending.items() if fut.key in busy)


def _figures(experiment: Experiment, store: ResultStore, run: ExperimentRun) -> None:
    from visurf.experiments._figures import contact_sheet, summary_png

    run.files.append(
        summary_png(
            run.rows, experiment.axes, [*experiment.metrics, "compute_s"], store.out / "summary.png"
        )
    )
    if not experiment.spec.contact_sheet:
        return
    tiles = []
    for row in run.rows:
        path = store.folder(row["key"]) / "form.json"
        if row["status"] == "ok" and path.is_file():
            caption = f"#{row['variant']} " + " ".join(f"{a}={row[a]}" for a in experiment.axes)
            tiles.append((caption, load_form(path)))
    if not tiles:
        return
    try:
        run.files.append(contact_sheet(tiles, store.out / "contact_sheet.png"))
    except (DisplayError, ExportError) as err:
        run.notes.append(f"no contact sheet: {err}")
