"""Done-when: a launch file pushes a trowel and a curving tool through actors; record, replay, export."""

from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from visurf.actors import ActorState, ActorSystem, SimClock
from visurf.cli import main
from visurf.forms import flat_patch
from visurf.launch import load_launch, run_launch
from visurf.messages import Contact, DeformRequest
from visurf.recording import export_process, read_recording, replay_file, replay_process_file
from visurf.tools import default_registry, load_process, replay_process, save_process

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "configs" / "launch" / "push_trowel_curving.toml"
SIZE_M = 0.2


def uv(x: float, y: float) -> tuple[float, float]:
    """Parameters of world (x, y) on the undeformed 0.2 m plate centred at 0."""
    return x / SIZE_M + 0.5, y / SIZE_M + 0.5


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path, list[ActorSystem]]:
    rec = tmp_path_factory.mktemp("launch") / "run.mcap"
    systems: list[ActorSystem] = []
    result = asyncio.run(
        run_launch(
            load_launch(CONFIG), clock=SimClock(), record_path=str(rec), on_started=systems.append
        )
    )
    return result, rec, systems


def test_launch_ends_with_expected_form(run: tuple[Any, Path, list[ActorSystem]]) -> None:
    result, _rec, _ = run
    assert result.reason == "done" and result.failures == []
    final = result.forms["plate"].form
    initial = flat_patch(16, 16, size_m=(SIZE_M, SIZE_M))
    assert final != initial
    # trowel at (-0.05, 0), 40 x 40 mm blade pushed to z = -10 mm: the region is flat,
    # at the depth where the 2 N hardness stopped yielding (within 2 mm of -10 mm)
    us = np.linspace(uv(-0.065, 0)[0], uv(-0.035, 0)[0], 7)
    vs = np.linspace(uv(0, -0.015)[1], uv(0, 0.015)[1], 7)
    z = final.evaluate_grid(us, vs)[..., 2]
    assert np.ptp(z) < 1e-9
    assert -0.0101 < z.mean() < -0.0079
    # curving tool (30 mm sphere) at (0.05, 0): the lowest point, and the sphere's profile
    zc = final.evaluate(np.array(uv(0.05, 0.0)[0]), np.array(0.5))[2]
    assert -0.0101 < zc < -0.0079
    zs = final.evaluate(np.array(uv(0.04, 0.0)[0]), np.array(0.5))[2]
    sphere_rise = 0.03 - np.sqrt(0.03**2 - 0.01**2)  # 1.72 mm at 10 mm from the lowest point
    assert zs - zc == pytest.approx(sphere_rise, rel=0.3)
    # far from both pushes the plate did not move (knot insertion is exact up to rounding)
    far = np.linspace(0.0, 1.0, 9)
    edge_v = np.array([0.0, 0.1, 0.9, 1.0])
    np.testing.assert_allclose(
        final.evaluate_grid(far, edge_v), initial.evaluate_grid(far, edge_v), rtol=0, atol=1e-12
    )


def test_shutdown_is_clean(run: tuple[Any, Path, list[ActorSystem]]) -> None:
    result, rec, systems = run
    assert all(a.state is ActorState.STOPPED for a in systems[0].actors())
    msgs, reader = read_recording(rec)
    assert not reader.truncated  # the recorder closed the file
    kinds = [m.message.tool.kind for m in msgs if isinstance(m.message, DeformRequest)]
    assert "trowel" in kinds and "curving" in kinds
    assert kinds.index("curving") > len(kinds) - 1 - kinds[::-1].index("trowel")  # switched once
    assert any(isinstance(m.message, Contact) and m.message.deformed for m in msgs)
    nodes = {n.name for n in result.info.nodes}
    assert nodes == {"form:plate", "hand", "script", "recorder"}


def test_replay_reproduces_final_form_bit_identically(
    run: tuple[Any, Path, list[ActorSystem]],
) -> None:
    result, rec, _ = run
    report, finals = asyncio.run(replay_file(rec))
    assert report.applied > 0 and report.rejected == 0 and not report.truncated
    # the replaying node compacts with the recorded node's tolerance (the launch file's)
    assert finals["plate"].compaction_tol_m == result.forms["plate"].compaction_tol_m == 1e-10
    assert finals["plate"].form == result.forms["plate"].form
    assert finals["plate"].version == result.forms["plate"].version
    assert report.recorded_final["plate"].form == result.forms["plate"].form


def test_process_export_round_trip(
    run: tuple[Any, Path, list[ActorSystem]], tmp_path: Path
) -> None:
    result, rec, _ = run
    process = export_process(rec)
    assert [s.tool["kind"] for s in process.steps] == ["trowel", "curving"]
    assert process.compaction_tol_m == 1e-10
    path = tmp_path / "push.process.json"
    save_process(path, process)
    loaded = load_process(path)
    assert replay_process(loaded, default_registry()) == result.forms["plate"].form
    final = asyncio.run(replay_process_file(path, form_id="plate"))
    assert final.form == result.forms["plate"].form


def test_truncated_recording_replays_its_prefix(
    run: tuple[Any, Path, list[ActorSystem]], tmp_path: Path
) -> None:
    _result, rec, _ = run
    data = rec.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    report, finals = asyncio.run(replay_file(cut))
    assert report.truncated and "truncated" in report.note
    assert report.applied >= 1
    assert finals["plate"].version >= report.recorded_final["plate"].version


async def test_ctrl_c_stops_cleanly(tmp_path: Path) -> None:
    rec = tmp_path / "int.mcap"
    seen: list[ActorSystem] = []

    def interrupt(system: ActorSystem) -> None:
        seen.append(system)
        os.kill(os.getpid(), signal.SIGINT)

    result = await run_launch(
        load_launch(CONFIG),
        clock=SimClock(),
        record_path=str(rec),
        handle_sigint=True,
        on_started=interrupt,
    )
    assert result.reason == "stopped"
    assert all(a.state is ActorState.STOPPED for a in seen[0].actors())
    _msgs, reader = read_recording(rec)
    assert not reader.truncated


def test_cli_launch_record_replay_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = tmp_path / "cli.mcap"
    assert main(["launch", str(CONFIG.with_suffix("")), "--sim", "--record", str(rec)]) == 0
    assert "form plate: version" in capsys.readouterr().out
    proc = tmp_path / "p.json"
    assert main(["replay", str(rec), "--export-process", str(proc)]) == 0
    out = capsys.readouterr().out
    assert "matches the recording bit for bit" in out
    assert main(["replay", str(proc), "--form", "plate"]) == 0
    assert main(["info", str(rec)]) == 0
    assert "/device/pose" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.read_text().replace("stiffness_n_per_m = 1000.0", "stifness = 1"))
    assert main(["launch", str(bad), "--sim"]) == 2
    err = capsys.readouterr().err
    assert "tools[0].stifness: unknown key" in err and "Traceback" not in err


def test_replay_at_original_speed_follows_recorded_time(
    run: tuple[Any, Path, list[ActorSystem]],
) -> None:
    result, rec, _ = run
    clock = SimClock()
    report, finals = asyncio.run(replay_file(rec, speed=1.0, clock=clock))
    msgs, _ = read_recording(rec)
    span = msgs[-1].log_time_s - msgs[0].log_time_s
    assert clock.now_s() >= span  # paced by the recorded log times, not faster
    assert report.republished > 0  # pose, contact ... went out on the bus again
    assert finals["plate"].form == result.forms["plate"].form
