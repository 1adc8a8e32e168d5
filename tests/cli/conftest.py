"""Fixtures for the command-line tests: one sculpted plate, made once per session.

``sculpt_scripted.toml`` (the demo's three tools on the demo's plate, with
scripted poses in place of the real-time device) runs on a simulated clock,
as fast as the machine goes and the same every time, and leaves a recording
and the form files the ``render`` and ``export`` commands are tested on.
"""

from __future__ import annotations

import asyncio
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
