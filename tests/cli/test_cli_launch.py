"""``visurf launch`` / ``visurf record``: the run's outcome is in the exit code.

0 when the run ended as it should, 1 with one line saying why when it did not
(the device stopped on a fault or quick stop, the recorder failed, the run hit
its ``duration_s`` safety cap), 2 for a bad launch file.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from cli_helpers import run_cli

from visurf.recording import recording_info

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

SCRIPTED = """
[system]
clock = "sim"
{system}
[[forms]]
id = "plate"
shape = {{ kind = "flat_patch", n_u = 8, n_v = 8, size_m = [0.2, 0.2] }}
[[tools]]
name = "hand"
tool = {{ kind = "push", size_m = 0.04 }}
forms = ["plate"]
[[scripted]]
name = "script"
rate_hz = {rate_hz}
waypoints = [
    {{ t_s = 0.0, position_m = [0.0, 0.0, 0.02] }},
    {{ t_s = 2.0, position_m = [0.0, 0.0, -0.004] }},
]
{record}
"""


def _scripted(tmp_path: Path, system: str = "", record: str = "", rate_hz: float = 50.0) -> Path:
    path = tmp_path / "run.toml"
    text = SCRIPTED.format(system=system, record=record, rate_hz=rate_hz)
    path.write_text(text, encoding="utf-8")
    return path


def _failed_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines, "nothing on stderr"
    return lines[-1]


def test_a_run_that_plays_its_script_exits_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run_cli(capsys, "launch", str(_scripted(tmp_path, "duration_s = 60.0")))
    assert code == 0, err
    assert "finished: done" in out


def test_hitting_the_duration_cap_is_a_failure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run_cli(capsys, "launch", str(_scripted(tmp_path, "duration_s = 0.5")))
    assert code == 1
    assert "finished: failed" in out
    line = _failed_line(err)
    assert line.startswith("visurf launch: failed: the run did not finish within")
    assert "system.duration_s = 0.5 s" in line and 'system.end = "duration"' in line


def test_a_duration_that_is_the_run_s_normal_end_exits_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _scripted(tmp_path, 'duration_s = 0.5\nend = "duration"')
    code, out, err = run_cli(capsys, "launch", str(config))
    assert code == 0, err
    assert "finished: duration" in out


def test_end_duration_needs_a_duration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "launch", str(_scripted(tmp_path, 'end = "duration"')))
    assert code == 2
    assert "system.end" in _failed_line(err) and "system.duration_s" in err


@pytest.mark.parametrize("how", ["launch file", "record -o"])
def test_a_recording_that_cannot_be_written_is_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], how: str
) -> None:
    where = tmp_path / "no-such-folder" / "rec.mcap"
    if how == "launch file":
        config = _scripted(tmp_path, "duration_s = 60.0", f'[record]\npath = "{where}"')
        code, out, err = run_cli(capsys, "launch", str(config))
    else:
        config = _scripted(tmp_path, "duration_s = 60.0")
        code, out, err = run_cli(capsys, "record", str(config), "-o", str(where))
    assert code == 2
    line = _failed_line(err)
    assert str(where) in line and "does not exist" in line
    assert "finished" not in out  # nothing ran


def test_a_recorder_whose_disk_fills_up_fails_the_run_and_keeps_a_readable_file(
    small_disk: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    where = small_disk / "rec.mcap"
    config = _scripted(tmp_path, "duration_s = 60.0", rate_hz=2000.0)  # ~4000 poses
    code, _, err = run_cli(capsys, "record", str(config), "-o", str(where))
    assert code == 1
    line = _failed_line(err)
    assert "recorder" in line and str(where) in line and "No space left on device" in line
    assert "complete chunks" in line
    info = recording_info(where)  # what was written before the disk filled up reads back
    assert info.truncated and info.messages > 0


def test_a_device_that_quick_stops_fails_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rel = os.path.relpath(CONFIGS / "rig.yaml", tmp_path)
    text = f"""
[system]
duration_s = 20.0
[[forms]]
id = "plate"
shape = {{ kind = "flat_patch", n_u = 8, n_v = 8, size_m = [0.2, 0.2], center_m = [0.0, 0.0, -0.01] }}
[[tools]]
name = "hand"
tool = {{ kind = "push", size_m = 0.04 }}
forms = ["plate"]
[device]
rig = "{rel}"
settle_s = 0.3
# the sensor's range is cut to 2 N, and the hand pushes with 4 N
haptics = {{ safety = {{ wrench_max_n = 2.0 }} }}
hand = {{ kind = "force", keyframes = [
    {{ t_s = 0.0, force_n = [0.0, 0.0, 0.0] }}, {{ t_s = 0.3, force_n = [0.0, 0.0, 0.0] }},
    {{ t_s = 0.4, force_n = [0.0, 0.0, -4.0] }}, {{ t_s = 1.0, force_n = [0.0, 0.0, -4.0] }} ] }}
"""
    config = tmp_path / "push.toml"
    config.write_text(text, encoding="utf-8")
    code, out, err = run_cli(capsys, "launch", str(config))
    assert code == 1
    assert "finished: failed" in out
    line = _failed_line(err)
    assert line.startswith("visurf launch: failed: the device stopped: ")
    assert "force sensor out of range" in line
