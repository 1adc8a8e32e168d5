"""Sweeps on a real Dask cluster: determinism, resumption, failures, cancellation, the command.

The cluster is the session's (see conftest: a scheduler and two workers on
127.0.0.1, reached by address), but for the LocalCluster test.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil
import pytest
from experiments_helpers import GRID as AXES
from experiments_helpers import write_spec

from visurf.errors import ExperimentError
from visurf.experiments import Progress, check_versions, open_client, read_table, run_experiment
from visurf.forms import load_form
from visurf.tools import default_registry, load_process, replay_process

GRID = "batch_min_s = 0.0\n" + AXES


VISURF = [sys.executable, "-m", "visurf"]


def _same(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> None:
    """Rows equal but for where and how long they ran (NaN equal to NaN)."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        for k in ra:
            if k in ("compute_s", "worker"):
                continue
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and math.isnan(va):
                assert isinstance(vb, float) and math.isnan(vb), (k, va, vb)
            else:
                assert va == vb, (k, va, vb)


def test_the_same_forms_and_metrics_on_one_worker_or_two_in_any_order(
    client: Any, tmp_path: Path
) -> None:
    spec = write_spec(tmp_path, GRID)
    workers = sorted(client.scheduler_info()["workers"])
    one = run_experiment(spec, tmp_path / "one", client=client, only_workers=workers[:1])
    two = run_experiment(
        spec,
        tmp_path / "two",
        client=client,
        submit_order=lambda batches: list(reversed(batches)),
        figures=False,
    )
    assert one.batch_size == 1 and one.variants == two.variants == 6
    assert {r["worker"] for r in two.rows} != {r["worker"] for r in one.rows} or len(workers) < 2
    _same(one.rows, two.rows)
    assert [r["variant"] for r in two.rows] == list(range(6))
    for row in one.rows:
        assert row["status"] == "ok", row["error"]
        name = row["key"][:16]
        a = (tmp_path / "one" / "variants" / name / "form.json").read_bytes()
        assert a == (tmp_path / "two" / "variants" / name / "form.json").read_bytes()
    # a variant's process file replays to its form, bit for bit
    folder = tmp_path / "one" / "variants" / one.rows[1]["key"][:16]
    replayed = replay_process(load_process(folder / "process.json"), default_registry())
    assert replayed == load_form(folder / "form.json")
    table, meta = read_table(tmp_path / "one")
    assert table.num_rows == 6 and meta["axes"] == ["width_m", "offset_m"]
    assert table.column("width_m").to_pylist() == [0.03, 0.03, 0.05, 0.05, 0.07, 0.07]
    assert (tmp_path / "one" / "results.csv").read_text().count("\n") == 7
    assert (tmp_path / "one" / "summary.png").stat().st_size > 0
    assert (tmp_path / "one" / "contact_sheet.png").stat().st_size > 0
    # the base's own variant (width 0.05, no offset) lies on the base's form
    base_like = next(r for r in one.rows if r["width_m"] == 0.05 and r["offset_m"] == "[0,0,0]")
    assert base_like["max_deviation_m"] < 1e-9


def test_a_cancelled_sweep_writes_what_finished_and_a_rerun_resumes(
    client: Any, tmp_path: Path
) -> None:
    spec = write_spec(tmp_path, GRID.replace("[0, 0, -0.001]]", "[0, 0, -0.001], [0, 0, 0.001]]"))
    cancel = threading.Event()

    def stop_after_the_first(p: Progress) -> None:
        if p.done >= 1:
            cancel.set()

    first = run_experiment(
        spec, tmp_path / "out", client=client, cancel=cancel, on_progress=stop_after_the_first
    )
    assert first.cancelled and first.variants == 9
    assert 1 <= len(first.rows) < 9
    assert read_table(tmp_path / "out")[0].num_rows == len(first.rows)
    assert not (tmp_path / "out" / "summary.png").exists()
    finished = {r["key"] for r in first.rows if r["status"] == "ok"}
    again = run_experiment(spec, tmp_path / "out", client=client, figures=False)
    assert not again.cancelled
    assert again.resumed == len(finished) and again.ran == 9 - len(finished)
    assert [r["status"] for r in again.rows] == ["ok"] * 9
    # nothing left to do: a third run submits nothing
    third = run_experiment(spec, tmp_path / "out", client=client, figures=False)
    assert third.ran == 0 and third.resumed == 9
    _same(again.rows, third.rows)


def test_a_failing_variant_is_recorded_and_the_sweep_goes_on(
    client: Any, tmp_path: Path, with_plugin: Path
) -> None:
    body = 'metrics = ["fragile", "groove_depth_m"]\n' + GRID
    run = run_experiment(write_spec(tmp_path, body), tmp_path / "out", client=client, figures=False)
    failed = [r for r in run.rows if r["status"] == "failed"]
    assert [r["width_m"] for r in failed] == [0.07, 0.07]
    assert all(
        "metric 'fragile': ValueError: this metric cannot take a 7 cm trowel" in r["error"]
        for r in failed
    )
    ok = [r for r in run.rows if r["status"] == "ok"]
    assert len(ok) == 4 and all(r["fragile"] > 0 for r in ok)
    assert run.failed == 2 and all(math.isnan(r["fragile"]) for r in failed)
    # a failed variant is not done: a re-run tries it again
    again = run_experiment(
        write_spec(tmp_path, body), tmp_path / "out", client=client, figures=False
    )
    assert again.resumed == 4 and again.ran == 2


def test_the_command_runs_a_sweep_on_a_scheduler_by_address_and_reports(
    scheduler_address: str, tmp_path: Path
) -> None:
    spec = write_spec(tmp_path, GRID)
    out = tmp_path / "out"
    done = subprocess.run(
        [
            *VISURF,
            "experiment",
            str(spec),
            "--scheduler",
            scheduler_address,
            "--out",
            str(out),
            "--no-figures",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "6 variants, 6 run, 0 already done, 0 failed" in done.stdout
    assert (out / "results.parquet").is_file() and (out / "results.csv").is_file()
    report = subprocess.run(
        [*VISURF, "experiment", "--report", str(out)], capture_output=True, text=True, timeout=120
    )
    assert report.returncode == 0, report.stderr
    assert "6 variants, 6 ok, 0 failed" in report.stdout
    assert "groove_depth_m: lowest" in report.stdout
    bad = subprocess.run(
        [*VISURF, "experiment", "--report", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "no experiment results here" in bad.stderr
    assert bad.stderr.count("\n") == 1


def test_ctrl_c_cancels_writes_what_finished_and_exits_130(
    scheduler_address: str, tmp_path: Path
) -> None:
    body = GRID.replace(
        "[0, 0, -0.001]]", "[0, 0, -0.001], [0, 0, -0.0005], [0, 0, 0.0005], [0, 0, 0.001]]"
    )
    spec = write_spec(tmp_path, body, steps=10)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*VISURF, "experiment", str(spec), "--scheduler", scheduler_address, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not list((out / "variants").glob("*/result.json")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "interrupted; run it again to resume" in stderr
    rows = read_table(out)[0].num_rows
    assert 1 <= rows < 15


class _FakeClient:
    """Answers ``get_versions`` as a cluster of two workers would."""

    def __init__(self, workers: dict[str, dict[str, Any]]) -> None:
        self.workers = workers

    def get_versions(self, packages: list[str]) -> dict[str, Any]:
        from visurf import __version__

        mine = {"visurf": __version__, "numba": "1", "numpy": "1"}
        return {
            "client": {"packages": mine},
            "scheduler": {"packages": mine},
            "workers": self.workers,
        }


def test_a_cluster_with_another_visurf_is_refused_at_connect() -> None:
    from visurf import __version__

    good = {"packages": {"visurf": __version__, "numba": "1", "numpy": "1"}}
    assert check_versions(_FakeClient({"tcp://a:1": good}), "tcp://s:8786") == {
        "tcp://a:1": __version__
    }
    wrong = _FakeClient(
        {
            "tcp://a:1": good,
            "tcp://b:2": {"packages": {"visurf": "0.0.1"}},
            "tcp://c:3": {"packages": {}},
        }
    )
    with pytest.raises(ExperimentError) as err:
        check_versions(wrong, "tcp://s:8786")
    text = str(err.value)
    assert "tcp://b:2 has visurf 0.0.1" in text and "tcp://c:3 has no visurf" in text
    assert f"pip install visurf=={__version__}" in text and "tcp://a:1" not in text


def test_an_unreachable_scheduler_is_one_clear_error() -> None:
    with (
        pytest.raises(
            ExperimentError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"
        ),
        open_client("tcp://127.0.0.1:9", timeout_s=1.0),
    ):
        pass


def _listening(proc: psutil.Process) -> list[str]:
    out = []
    for p in [proc, *proc.children(recursive=True)]:
        try:
            conns = p.net_connections(kind="inet")
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        out.extend(c.laddr.ip for c in conns if c.status == psutil.CONN_LISTEN)
    return out


def test_the_default_local_cluster_listens_on_loopback_only(tmp_path: Path) -> None:
    me = psutil.Process(os.getpid())
    with open_client(workers=1) as client:
        info = client.scheduler_info()
        assert info["address"].startswith("tcp://127.0.0.1:")
        assert all(a.startswith("tcp://127.0.0.1:") for a in info["workers"])
        run = run_experiment(
            write_spec(tmp_path, GRID), tmp_path / "out", client=client, figures=False
        )
        assert [r["status"] for r in run.rows] == ["ok"] * 6
        # the scheduler, the nanny, the worker and their HTTP servers: all on loopback
        listening = _listening(me)
    assert len(listening) >= 3 and set(listening) == {"127.0.0.1"}, listening


def test_a_closed_loop_sweep_in_simulated_time(client: Any, tmp_path: Path) -> None:
    # the hand pushes a trowel with 4 N; the plate yields beyond its hardness (3 N)
    launch = Path(__file__).resolve().parents[1] / "data" / "push_trowel.toml"
    (tmp_path / "sweep.toml").write_text(
        """
base = { launch = "LAUNCH" }
[[axes]]
path = 'params."/forms/plate/hardness_n"'
name = "hardness_n"
values = [3.0, 3.9]
""".replace("LAUNCH", str(launch)),
        encoding="utf-8",
    )
    run = run_experiment(tmp_path / "sweep.toml", tmp_path / "out", client=client, figures=False)
    same, harder = run.rows
    assert same["status"] == harder["status"] == "ok", (same["error"], harder["error"])
    assert same["max_deviation_m"] < 1e-12  # the base's own hardness: the base's plate
    assert 0 < harder["deformations_applied"] < same["deformations_applied"]
    assert 1.7 <= same["sim_time_s"] <= 2.0  # the 1.5 s script and 0.3 s settling
    for row in run.rows:
        assert 0 < row["peak_contact_force_n"] <= row["hardness_n"] + 1e-9
        assert row["time_in_contact_s"] > 0 and row["penetration_p99_m"] > 0
    assert not (launch.parent / "push.mcap").exists()  # tasks write nothing
    folder = tmp_path / "out" / "variants" / harder["key"][:16]
    replayed = replay_process(load_process(folder / "process.json"), default_registry())
    assert replayed == load_form(folder / "form.json")
