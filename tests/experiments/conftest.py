"""Fixtures of the experiment tests: small processes and specs, and one Dask cluster started here.

The cluster is a real one reached by address, as a user's would be: a
``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (random
ports, the address read from a scheduler file), started once for the whole
session (a Dask cluster takes seconds to start). The workers also see a
package that declares a ``visurf.metrics`` entry point (``fragile``), as a
user's metric plugin would be installed on a cluster.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

BIN = Path(sys.executable).parent
START_TIMEOUT_S = 90.0

#: A user's metric plugin: fails for one trowel width, as a buggy metric would.
PLUGIN = """
import math

def fragile(outcome):
    width = outcome.params.get("steps[kind=trowel].tool.width_m")
    if width == 0.07:
        raise ValueError("this metric cannot take a 7 cm trowel")
    return float(outcome.applied) * 2.0
"""


@pytest.fixture(scope="session")
def plugin_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding an installed metric plugin (module and dist-info with its entry point)."""
    folder = tmp_path_factory.mktemp("metric_plugin")
    (folder / "fake_metrics.py").write_text(PLUGIN)
    dist = folder / "fake_metrics-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-metrics\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text("[visurf.metrics]\nfragile = fake_metrics:fragile\n")
    return folder


@pytest.fixture()
def with_plugin(plugin_dir: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The metric plugin installed here too (the client checks the spec's metric names)."""
    monkeypatch.syspath_prepend(str(plugin_dir))
    return plugin_dir


def _env(plugin_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(plugin_dir), env.get("PYTHONPATH")) if p)
    return env


@pytest.fixture(scope="session")
def scheduler_address(tmp_path_factory: pytest.TempPathFactory, plugin_dir: Path) -> Iterator[str]:
    """A Dask scheduler and two single-threaded workers on 127.0.0.1; yields the address."""
    folder = tmp_path_factory.mktemp("dask")
    info = folder / "scheduler.json"
    env = _env(plugin_dir)
    common = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
    procs = [
        subprocess.Popen(
            [
                str(BIN / "dask"),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--scheduler-file",
                str(info),
                *common,
            ],
            env=env,
            cwd=folder,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = str(json.loads(info.read_text())["address"])
        procs.append(
            subprocess.Popen(
                [
                    str(BIN / "dask"),
                    "worker",
                    "--scheduler-file",
                    str(info),
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    *common,
                ],
                env=env,
                cwd=folder,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.fixture(scope="module")
def client(scheduler_address: str) -> Iterator[Any]:
    """A client of that cluster (both workers up, versions checked, warmed)."""
    from distributed import Client

    from visurf.experiments import check_versions
    from visurf.experiments._engine import WarmUpPlugin

    with Client(scheduler_address, set_as_default=False) as c:
        c.wait_for_workers(2, timeout=START_TIMEOUT_S)
        check_versions(c, scheduler_address)
        c.register_plugin(WarmUpPlugin())
        yield c
