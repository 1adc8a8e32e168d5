"""Fixtures for the command-line tests: one sculpted plate, made once per session.

The demo's own launch file runs on a simulated clock (as fast as the machine
goes, the same deformations every time) and leaves a recording and the form
files the ``render`` and ``export`` commands are tested on.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from pathlib import Path

import pytest

from visurf.actors import SimClock, load_launch, make_form, run_launch
from visurf.cli._demo import demo_config
from visurf.forms import BSplineSurface, save_form


@dataclass(frozen=True)
class Sculpted:
    """The outputs of one sculpting run."""

    recording: Path
    initial_path: Path
    final_path: Path
    initial: BSplineSurface
    final: BSplineSurface
    versions: int


@pytest.fixture(scope="session")
def sculpted(tmp_path_factory: pytest.TempPathFactory) -> Sculpted:
    folder = tmp_path_factory.mktemp("sculpted")
    with demo_config() as path:
        spec = load_launch(path)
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
