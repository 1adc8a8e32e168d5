"""Parallel deformation experiments: sweep a base's parameters on Dask, tabulate the metrics.

The paper asks what parallel experiments answer ("How much force should be
fed back for comfortable deformation?", which tools span a class of
deformations, what another locus gives) and notes that the tool/form design
suits massively parallel computing. ``visurf experiment SPEC.toml`` runs one:

* :func:`load_spec` / :class:`ExperimentSpec`: a base (a process file
  replayed with edits, or a launch file run closed loop in simulated time)
  and axes over its parameters (``steps[*].tool.radius_m``,
  loci offsets, seeds), combined as a grid or drawn by seed; checked with
  msgspec, one line per mistake naming the file and the key's path.
* :func:`run_experiment`: the variants on a Dask cluster (a loopback
  LocalCluster by default, or ``scheduler="tcp://host:8786"``), batched,
  keyed by content hash so a re-run resumes; the table (parquet, csv),
  per-variant forms and process files, ``summary.png`` and a contact sheet.
* Metrics: the built-ins of :mod:`visurf.experiments._metrics` and user
  metrics by entry point (``visurf.metrics``, :func:`default_metrics`), each
  ``metric(outcome: Outcome) -> float``.
* :func:`format_report`: the table and the lowest and highest variant per metric.
"""

from visurf.experiments._engine import WarmUpPlugin, check_versions, open_client, warm_up_kernels
from visurf.experiments._experiment import (
    Experiment,
    ExperimentRun,
    Progress,
    batch_size,
    run_experiment,
)
from visurf.experiments._metrics import (
    BUILTIN_METRICS,
    METRIC_ENTRY_POINT_GROUP,
    Metric,
    default_metrics,
)
from visurf.experiments._outcome import ContactTrace, Outcome, Samples
from visurf.experiments._paths import format_path, parse_path
from visurf.experiments._results import format_report, read_table
from visurf.experiments._run import Job, VariantResult, run_batch
from visurf.experiments._spec import ExperimentSpec, Variant, expand, load_spec, parse_spec

__all__ = [
    "BUILTIN_METRICS",
    "METRIC_ENTRY_POINT_GROUP",
    "ContactTrace",
    "Experiment",
    "ExperimentRun",
    "ExperimentSpec",
    "Job",
    "Metric",
    "Outcome",
    "Progress",
    "Samples",
    "Variant",
    "VariantResult",
    "WarmUpPlugin",
    "batch_size",
    "check_versions",
    "default_metrics",
    "expand",
    "format_path",
    "format_report",
    "load_spec",
    "open_client",
    "parse_path",
    "parse_spec",
    "read_table",
    "run_batch",
    "run_experiment",
    "warm_up_kernels",
]
