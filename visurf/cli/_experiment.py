"""``visurf experiment SPEC.toml``: a parameter sweep of deformations, on Dask.

The spec names a base (a process file replayed with edits, or a launch file
run closed loop in simulated time) and axes over its parameters (``steps[*].tool.radius_m = [0.01, 0.02]``, loci offsets, seeds),
combined as a grid or drawn by seed (see ``configs/experiments/``). Every
variant runs on a Dask cluster: by default a LocalCluster on 127.0.0.1 with
no dashboard, one worker process per core (``--workers N``); ``--scheduler
tcp://host:8786`` uses a running cluster whose workers have the same ViSurf
installed. Into ``--out DIR`` (default ``visurf-out/experiments/NAME``):

* ``results.parquet`` and ``results.csv``: one row per variant (parameters,
  metrics, status, error, content hash, compute seconds);
* ``variants/<key>/form.json`` and ``process.json`` (replays to the form);
* ``summary.png`` (each metric against each axis) and ``contact_sheet.png``.

A re-run into the same folder skips the variants already done (each is keyed
by the hash of its parameters, the base and the ViSurf version); Ctrl-C
cancels what is pending, writes the table of what finished, closes the
cluster and exits 130. A variant that fails is recorded with its error and
the sweep goes on (exit 1 at the end). ``--report DIR`` prints the table of a
finished sweep and the lowest and highest variant of each metric.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path
from typing import Any

from visurf.cli._args import add_command, int_at_least
from visurf.cli._progress import bar
from visurf.errors import UsageError

#: Where results go without ``--out``: this folder, then the experiment's name.
DEFAULT_OUT = Path("visurf-out") / "experiments"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        subparsers,
        "experiment",
        "run a parameter sweep of deformations on Dask (or --report DIR)",
        __doc__ or "",
    )
    parser.add_argument("spec", nargs="?", type=Path, help="the experiment spec (.toml)")
    parser.add_argument("--out", type=Path, help=f"output folder ({DEFAULT_OUT}/NAME/)")
    parser.add_argument(
        "--scheduler", metavar="ADDR", help="a running Dask scheduler, tcp://host:8786"
    )
    parser.add_argument(
        "--workers",
        type=int_at_least(1, "--workers"),
        help="worker processes of the local cluster (default: one per core)",
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="skip summary.png and the contact sheet"
    )
    parser.add_argument(
        "--report", type=Path, metavar="DIR", help="print the results of a finished sweep"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from visurf.experiments import format_report, load_spec, run_experiment

    # Dask logs every start and stop at INFO on its own handlers: keep to warnings unless -v
    logging.getLogger("distributed").setLevel(logging.INFO if args.verbose else logging.WARNING)

    if args.report is not None:
        if args.spec is not None:
            raise UsageError("give a spec to run, or --report DIR, not both")
        print(format_report(args.report))
        return 0
    if args.spec is None:
        raise UsageError("give the experiment spec (SPEC.toml), or --report DIR")
    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--workers sizes the local cluster; an existing --scheduler has its own")
    spec = load_spec(args.spec)
    out = args.out or DEFAULT_OUT / (spec.name or args.spec.stem)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {os.fspath(out)!r} is a file; give a folder")
    with bar(None, f"experiment {spec.name}", "variant") as progress:

        def show(p: Any) -> None:
            progress.total = p.total
            progress.initial = p.resumed  # done before this run: not in the rate, nor the ETA
            progress.n = p.done + p.failed
            progress.set_postfix(done=p.done, failed=p.failed, running=p.running, refresh=False)
            progress.refresh()

        result = run_experiment(
            spec,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            on_progress=show,
            figures=not args.no_figures,
        )
    first = "--" if result.first_result_s is None else f"{result.first_result_s:.1f} s"
    print(
        f"visurf experiment: {result.name}: {result.variants} variants, {result.ran} run, "
        f"{result.resumed} already done, {result.failed} failed "
        f"({result.batch_size} per task; first result after {first}; {result.wall_s:.1f} s in all)"
    )
    print(f"  results in {result.out}{os.sep}: " + ", ".join(p.name for p in result.files))
    for note in result.notes:
        print(f"  note: {note}")
    if result.cancelled:
        print("visurf experiment: interrupted; run it again to resume", file=sys.stderr)
        return 130
    return 1 if result.failed else 0
