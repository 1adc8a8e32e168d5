"""An experiment's output folder: per-variant files, the results table, and the report.

::

    DIR/experiment.json           the spec as run: name, base, axes, metrics, variants
    DIR/results.parquet           one row per variant (pyarrow), in sweep order
    DIR/results.csv               the same table as CSV
    DIR/summary.png               each metric against each axis
    DIR/contact_sheet.png         every variant's final form, rendered headless
    DIR/base/                     the unedited base: form.json, process.json, result.json
    DIR/variants/<key>/           form.json, process.json (replays to form.json), result.json

A row holds ``variant`` (its index), ``key`` (content hash), ``status``
(``ok`` / ``failed``), ``error``, one column per axis, ``seed``, one per
metric, ``compute_s``, ``sim_time_s`` and ``worker``. ``result.json`` is
written last, so a variant folder with an ``ok`` result is complete: a re-run
of the same spec into the same folder skips it (:meth:`ResultStore.done`).
Every file is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from visurf._atomic import write_atomically, write_json_atomically
from visurf.errors import ConfigError
from visurf.experiments._run import VariantResult
from visurf.forms import save_form
from visurf.tools import save_process

#: Leading columns of every row.
ID_COLUMNS = ("variant", "key", "status", "error")
#: Trailing columns of every row.
RUN_COLUMNS = ("seed", "compute_s", "sim_time_s", "worker")
#: Characters of the key in a variant's folder name.
FOLDER_KEY_CHARS = 16


def plain(value: Any) -> Any:
    """A parameter value as a table cell: numbers, text and booleans as they are, else JSON."""
    if isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value, separators=(",", ":"))


class ResultStore:
    """The output folder of one experiment.

    Args:
        out: the folder (created).
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        if out.exists() and not out.is_dir():
            raise ConfigError(f"{out} is a file; give a folder for the results")
        (out / "variants").mkdir(parents=True, exist_ok=True)

    def folder(self, key: str) -> Path:
        """A variant's folder."""
        return self.out / "variants" / key[:FOLDER_KEY_CHARS]

    @property
    def base_folder(self) -> Path:
        """The base run's folder."""
        return self.out / "base"

    def done(self, key: str, folder: Path | None = None) -> dict[str, Any] | None:
        """The stored row of a finished (``ok``) variant with this key, or None."""
        path = (folder or self.folder(key)) / "result.json"
        try:
            row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(row, dict) or row.get("key") != key or row.get("status") != "ok":
            return None
        if not (path.parent / "form.json").is_file():
            return None
        return row

    def save(
        self, result: VariantResult, row: Mapping[str, Any], folder: Path | None = None
    ) -> Path:
        """Write a variant's form, process and row (the row last: it marks the folder done)."""
        where = folder or self.folder(result.key)
        where.mkdir(parents=True, exist_ok=True)
        if result.form is not None:
            save_form(where / "form.json", result.form)
        if result.process is not None:
            save_process(where / "process.json", result.process)
        write_json_atomically(where / "result.json", _jsonable(row), indent=1)
        return where

    def write_table(self, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> list[Path]:
        """``results.parquet`` and ``results.csv`` from ``rows`` (in the order given)."""
        table = to_table(rows, columns)
        parquet = write_atomically(
            self.out / "results.parquet", lambda tmp: pq.write_table(table, tmp), what="parquet"
        )
        csv = write_atomically(
            self.out / "results.csv", lambda tmp: pacsv.write_csv(table, tmp), what="CSV"
        )
        return [parquet, csv]


def _jsonable(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row for JSON: NaN as null (JSON has no NaN)."""
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()
    }


def _column(values: list[Any]) -> pa.Array:
    present = [v for v in values if v is not None]
    if all(isinstance(v, bool) for v in present) and present:
        return pa.array(values, type=pa.bool_())
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        if present and all(isinstance(v, int) for v in present):
            return pa.array(values, type=pa.int64())
        return pa.array([math.nan if v is None else float(v) for v in values], type=pa.float64())
    return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def to_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> pa.Table:
    """The results as a pyarrow table: numbers as int64/float64 (NaN for none), else text."""
    return pa.table({c: _column([row.get(c) for row in rows]) for c in columns})


def read_table(out: Path) -> tuple[pa.Table, dict[str, Any]]:
    """The results table and ``experiment.json`` of an output folder.

    Raises:
        ConfigError: the folder holds no finished experiment.
    """
    try:
        table = pq.read_table(out / "results.parquet")
        meta = json.loads((out / "experiment.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ConfigError(
            f"{out}: no experiment results here ({err}); run visurf experiment SPEC --out {out}"
        ) from err
    return table, meta


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def format_report(out: Path, *, limit: int = 50) -> str:
    """The table of an experiment's results and, per metric, its lowest and highest variant."""
    table, meta = read_table(out)
    rows = table.to_pylist()
    axes: list[str] = list(meta.get("axes", []))
    metrics: list[str] = list(meta.get("metrics", []))
    ok = [r for r in rows if r.get("status") == "ok"]
    failed = [r for r in rows if r.get("status") != "ok"]
    lines = [
        f"experiment {meta.get('name')}: {len(rows)} variants, {len(ok)} ok, {len(failed)} failed "
        f"(base: {meta.get('base')})"
    ]
    shown = ["variant", *axes, "status", *metrics, "compute_s"]
    cells = [[_cell(r.get(c)) for c in shown] for r in rows[:limit]]
    widths = [
        max(len(c), *(len(row[i]) for row in cells)) if cells else len(c)
        for i, c in enumerate(shown)
    ]
    lines.append("  ".join(c.rjust(w) for c, w in zip(shown, widths, strict=True)))
    lines.extend("  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells)
    if len(rows) > limit:
        lines.append(f"... {len(rows) - limit} more rows in {out / 'results.csv'}")
    for metric in metrics:
        have = [r for r in ok if isinstance(r.get(metric), float) and not math.isnan(r[metric])]
        if not have:
            continue
        low = min(have, key=lambda r: r[metric])
        high = max(have, key=lambda r: r[metric])
        lines.append(
            f"{metric}: lowest {_cell(low[metric])} (variant {low['variant']}: {_params(low, axes)}), "
            f"highest {_cell(high[metric])} (variant {high['variant']}: {_params(high, axes)})"
        )
    for r in failed[:10]:
        lines.append(f"failed: variant {r['variant']} ({_params(r, axes)}): {r.get('error')}")
    return "\n".join(lines)


def _params(row: Mapping[str, Any], axes: Sequence[str]) -> str:
    return ", ".join(f"{a}={_cell(row.get(a))}" for a in axes)
