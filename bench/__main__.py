"""Benchmark runner: ``python -m bench SUITE [--json OUT.json] [--seconds S]``.

Run from the repository root. Each suite is a module ``bench/_<suite>.py``
exposing ``run(args) -> dict`` that returns ``{"suite": NAME, "cases": {...}}``;
each case holds ``visurf_s`` (median seconds) and, for every peer measured in
the same run, ``<peer>_s`` and ``ratio_vs_<peer>`` (peer time / ViSurf time, so
larger is better for ViSurf), plus suite-specific figures. Register a suite in
:data:`SUITES`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Any

from visurf._atomic import write_json_atomically

SUITES: tuple[str, ...] = (
    "geometry",
    "actors",
    "drivers",
    "deform",
    "viz",
    "foxglove",
    "haptics",
    "busfuzz",
    "transport",
    "experiments",
)


def _print_table(result: dict[str, Any]) -> None:
    print(f"\n== suite: {result['suite']} ==")
    for case, figures in result["cases"].items():
        print(f"[{case}]")
        for key, value in figures.items():
            if isinstance(value, float):
                shown = f"{value:.3e}" if abs(value) < 1e-2 or abs(value) >= 1e5 else f"{value:.4g}"
            else:
                shown = str(value)
            print(f"  {key:<28} {shown}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    parser.add_argument("suite", choices=[*SUITES, "all"], help="which suite to run")
    parser.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    parser.add_argument(
        "--seconds", type=float, default=None, help="shorten long suites (seconds per case)"
    )
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    args = parser.parse_args(argv)
    names = SUITES if args.suite == "all" else (args.suite,)
    results = []
    for name in names:
        module = importlib.import_module(f"bench._{name}")
        result = module.run(args)
        _print_table(result)
        results.append(result)
    if args.json:
        write_json_atomically(
            args.json, results[0] if len(results) == 1 else results, indent=2, allow_nan=True
        )
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
