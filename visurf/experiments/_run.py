"""A worker's side of an experiment: run a batch of variants, return their results, write nothing.

A Dask task calls :func:`run_batch` with the base (a :class:`Payload`, sent
to every worker once) and a few :class:`Job`\\ s; each variant runs, its
metrics are taken, and a :class:`VariantResult` comes back with the final
form and its process. A variant that fails is a result too (status
``"failed"`` and the error's one line): the batch goes on. Nothing here
writes a file, so a task lost with its worker can simply run again elsewhere.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from visurf.experiments._launch_base import edited_launch, run_closed_loop
from visurf.experiments._metrics import default_metrics
from visurf.experiments._outcome import ContactTrace, Outcome
from visurf.experiments._paths import parse_path
from visurf.experiments._process_base import edited_process, replay_variant
from visurf.forms import BSplineCurve, BSplineSurface
from visurf.tools import DeformationProcess, ToolRegistry, default_registry

logger = logging.getLogger(__name__)

Form = BSplineCurve | BSplineSurface

#: Index of the base's own run (no edits): its result is what deviations are measured from.
BASE_INDEX = -1


@dataclass(frozen=True, slots=True)
class Job:
    """One variant to run.

    Attributes:
        index: its place in the sweep (:data:`BASE_INDEX` for the base).
        key: its content hash.
        params: ``(path, value)`` per axis.
        seed: its seed.
    """

    index: int
    key: str
    params: tuple[tuple[str, Any], ...]
    seed: int


@dataclass(frozen=True, slots=True)
class Simulated:
    """What running a variant gave, before its metrics.

    Attributes:
        initial_form: the form before the first deformation.
        form: the final form.
        process: the deformations applied, as a process (replays to ``form``).
        contacts: the contact trace.
        applied: deformations applied.
        refused: deformations refused.
        sim_time_s: simulated seconds covered (0 for a replay).
    """

    initial_form: Form
    form: Form
    process: DeformationProcess
    contacts: ContactTrace
    applied: int
    refused: int
    sim_time_s: float = 0.0


class Payload(Protocol):
    """The base as workers get it (pickled once per worker): it runs one variant.

    Attributes:
        metrics: the metric names to take.
    """

    @property
    def metrics(self) -> tuple[str, ...]:
        """The metric names to take."""
        ...

    def simulate(self, job: Job, registry: ToolRegistry) -> Simulated:
        """Run ``job``'s variant of the base.

        Raises:
            Exception: anything; the variant is then recorded as failed.
        """
        ...


@dataclass(frozen=True, slots=True)
class ProcessPayload:
    """A process base for the workers (see :mod:`visurf.experiments._process_base`).

    Attributes:
        process: the base process.
        source: its file name, for messages.
        stiffness_n_per_m: the tool's stiffness for the contact force, N/m.
        hardness_n: the form's hardness, N.
        metrics: the metric names to take.
    """

    process: DeformationProcess
    source: str
    stiffness_n_per_m: float
    hardness_n: float
    metrics: tuple[str, ...]

    def simulate(self, job: Job, registry: ToolRegistry) -> Simulated:
        """Replay the process with ``job``'s edits, as a form node would."""
        edits = [(parse_path(p), v) for p, v in job.params]
        process = edited_process(self.process, edits, job.seed, registry, source=self.source)
        out = replay_variant(
            process, registry, stiffness_n_per_m=self.stiffness_n_per_m, hardness_n=self.hardness_n
        )
        return Simulated(
            process.initial_form, out.form, out.process, out.contacts, out.applied, out.refused
        )


@dataclass(frozen=True, slots=True)
class LaunchPayload:
    """A launch base for the workers (see :mod:`visurf.experiments._launch_base`).

    Attributes:
        data: the launch file's data as parsed.
        source: its file name, for messages.
        folder: its folder (relative rig and form paths).
        metrics: the metric names to take.
    """

    data: dict[str, Any]
    source: str
    folder: str
    metrics: tuple[str, ...]

    def simulate(self, job: Job, registry: ToolRegistry) -> Simulated:
        """Run the launch file closed loop in simulated time with ``job``'s edits."""
        edits = [(parse_path(p), v) for p, v in job.params]
        spec = edited_launch(
            self.data, edits, source=self.source, folder=Path(self.folder), registry=registry
        )
        out = run_closed_loop(spec, registry)
        return Simulated(
            out.initial_form,
            out.form,
            out.process,
            out.contacts,
            out.applied,
            out.refused,
            out.sim_time_s,
        )


@dataclass(slots=True)
class VariantResult:
    """The result of one variant, as the client stores it.

    Attributes:
        index: its place in the sweep.
        key: its content hash.
        status: ``"ok"`` or ``"failed"``.
        error: why it failed (one line), "" when ok.
        metrics: metric name -> value (NaN where it does not apply).
        form: the final form (None when failed).
        process: the deformations applied, replaying to ``form`` (None when failed).
        compute_s: seconds the worker spent on it (the variant and its metrics).
        sim_time_s: simulated seconds it covered (closed loop), else 0.
        worker: where it ran (``host:pid``).
    """

    index: int
    key: str
    status: str
    error: str = ""
    metrics: dict[str, float] = field(default_factory=dict)
    form: Form | None = None
    process: DeformationProcess | None = None
    compute_s: float = 0.0
    sim_time_s: float = 0.0
    worker: str = ""


def _here() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_variant(payload: Payload, job: Job, base_form: Form | None) -> VariantResult:
    """Run one variant and take its metrics; a failure is returned, never raised."""
    started = time.perf_counter()
    registry = default_registry()
    metrics = default_metrics()
    try:
        sim = payload.simulate(job, registry)
        outcome = Outcome(
            sim.form,
            sim.initial_form,
            None if job.index == BASE_INDEX else base_form,
            params=dict(job.params),
            seed=job.seed,
            contacts=sim.contacts,
            applied=sim.applied,
            refused=sim.refused,
            sim_time_s=sim.sim_time_s,
        )
        values = {}
        for name in payload.metrics:
            try:
                values[name] = float(metrics.load(name)(outcome))
            except Exception as err:  # a user metric may fail any way: name it
                raise RuntimeError(f"metric {name!r}: {type(err).__name__}: {err}") from err
    except Exception as err:  # a variant may fail any way; the sweep goes on
        logger.info("variant %d failed: %s", job.index, err)
        return VariantResult(
            job.index,
            job.key,
            "failed",
            error=_one_line(err),
            compute_s=time.perf_counter() - started,
            worker=_here(),
        )
    return VariantResult(
        job.index,
        job.key,
        "ok",
        metrics=values,
        form=sim.form,
        process=sim.process,
        compute_s=time.perf_counter() - started,
        sim_time_s=sim.sim_time_s,
        worker=_here(),
    )


def _one_line(err: BaseException) -> str:
    text = f"{type(err).__name__}: {err}"
    return " ".join(text.split())


def run_batch(payload: Payload, jobs: Sequence[Job], base_form: Form | None) -> list[VariantResult]:
    """Run every job of a batch in order (a Dask task; returns results, writes nothing)."""
    return [run_variant(payload, job, base_form) for job in jobs]


def nan_metrics(names: Sequence[str]) -> dict[str, float]:
    """Every metric NaN (a failed variant's row)."""
    return {n: math.nan for n in names}
