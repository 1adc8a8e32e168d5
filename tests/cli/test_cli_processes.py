"""``visurf node CONFIG --process NAME`` for each process of a launch file, by hand, and
``visurf topic list|echo|hz`` and ``visurf node list`` seeing every process.

Two processes of one launch file, started as separate ``visurf node`` commands
(as on two terminals): "script" (a scripted pose source) and "modeller" (the
plate and the trowel). They find each other through the runtime folder they
share; the commands find them there too. ``XDG_RUNTIME_DIR`` points into the
test's folder, so no other run on this machine is seen.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import run_cli

LAUNCH = """
[system]
clock = "wall"
duration_s = 120.0
[[forms]]
id = "plate"
process = "modeller"
shape = { kind = "flat_patch", n_u = 8, n_v = 8, size_m = [0.2, 0.2] }
[[tools]]
name = "hand"
process = "modeller"
tool = { kind = "trowel", length_m = 0.03, width_m = 0.05 }
forms = ["plate"]
[[scripted]]
name = "script"
process = "script"
rate_hz = 50.0
waypoints = [
    { t_s = 0.0, position_m = [0.0, 0.0, 0.05] },
    { t_s = 30.0, position_m = [0.0, 0.0, 0.06] },
]
"""


def test_processes_run_by_hand_are_seen_by_topic_and_node_commands(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    runtime = tmp_path / "run"
    runtime.mkdir(mode=0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(runtime))
    launch = tmp_path / "pair.toml"
    launch.write_text(LAUNCH, encoding="utf-8")
    env = {**os.environ, "XDG_RUNTIME_DIR": str(runtime)}
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "visurf", "node", str(launch), "--process", name],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("modeller", "script")
    ]
    try:
        deadline = time.monotonic() + 120.0
        while True:  # until the script runs (it waits for the modeller to be warm)
            code, out, _ = run_cli(capsys, "topic", "list")
            if re.search(r"/device/pose \[Pose\].*script \d+ msgs", out):
                break
            assert time.monotonic() < deadline, out
            assert all(p.poll() is None for p in procs), [p.communicate() for p in procs]
            time.sleep(0.5)
        assert code == 0
        assert re.search(r"/forms/plate/state \[FormState\]\s+modeller", out), out
        # each topic under the process that publishes it, not those that receive it
        (pose,) = [line for line in out.splitlines() if line.startswith("/device/pose ")]
        assert "modeller" not in pose, out

        code, out, _ = run_cli(capsys, "topic", "echo", "/device/pose", "-n", "3")
        lines = out.strip().splitlines()
        assert code == 0 and len(lines) == 3, out
        assert all(len(json.loads(line.replace("'", '"'))["position_m"]) == 3 for line in lines)

        code, out, _ = run_cli(capsys, "topic", "hz", "/device/pose", "--seconds", "2")
        rate = float(re.search(r"([0-9.]+) Hz", out).group(1))  # type: ignore[union-attr]
        assert code == 0 and 20.0 < rate < 80.0, out  # 50 Hz, loosely: no timing asserted

        code, out, _ = run_cli(capsys, "node", "list")
        assert code == 0
        assert "process modeller:" in out and "process script:" in out, out
        assert "hand" in out and "form:plate" in out and "script" in out, out
    finally:
        for p in procs:
            p.terminate()  # SIGTERM: each stops in order
        outputs = [p.communicate(timeout=60) for p in procs]
    for p, (out, err), name in zip(procs, outputs, ("modeller", "script"), strict=True):
        assert p.returncode == 130 and f"process {name}: stopped" in out, (out, err)
        assert "Traceback" not in err, err
