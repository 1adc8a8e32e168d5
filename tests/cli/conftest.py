"""Fixtures for the command-line tests: one sculpted plate, made once per session.

``sculpt_scripted.toml`` (the demo's three tools on the demo's plate, with
scripted poses in place of the real-time device) runs on a simulated clock,
as fast as the machine goes and the same every time, and leaves a recording
and the form files the ``render`` and ``export`` commands are tested on.
"""

from __future__ import annotations

import asyncio
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from cli_helpers import Sculpted

from visurf.actors import SimClock
from visurf.forms import save_form
from visurf.launch import load_launch, make_form, run_launch

SCRIPTED = Path(__file__).with_name("sculpt_scripted.toml")


@pytest.fixture(scope="session")
def sculpted(tmp_path_factory: pytest.TempPathFactory) -> Sculpted:
    folder = tmp_path_factory.mktemp("sculpted")
    spec = load_launch(SCRIPTED)
    rec = folder / "run.mcap"
    result = asyncio.run(run_launch(spec, clock=SimClock(), record_path=str(rec)))
    assert result.reason == "done" and not result.failures
    (state,) = result.forms.values()
    initial = make_form(spec.forms[0])
    return Sculpted(
        recording=rec,
        initial_path=save_form(folder / "plate-initial.json", initial),
        final_path=save_form(folder / "plate.json", state.form),
        initial=initial,
        final=state.form,
        versions=state.version,
    )


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 96 kB tmpfs, to run out of disk space on (needs root and mount; else skipped)."""
    where = tmp_path / "small-disk"
    where.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a full disk needs a tmpfs mount: root and mount(8)")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(where)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


@pytest.fixture
def read_only_folder(small_disk: Path) -> Path:
    """A folder on a file system mounted read-only (even root cannot write there)."""
    done = subprocess.run(
        ["mount", "-o", "remount,ro", str(small_disk)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        pytest.skip(f"cannot remount the tmpfs read-only: {done.stderr.strip()}")
    return small_disk
