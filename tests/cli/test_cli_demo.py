"""``visurf demo``: the main job end to end, in a child process as ``make demo`` runs it.

The test runs the embedded demo (the simulated rig over virtual CAN, the
haptic loop, the actors) with small images and coarse meshes (shortened
settings), then checks every file it names in its summary: the recording,
the forms, the process (replays to the final form), the pictures (flat
before, sculpted after) and the exports.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import pytest
import rhino3dm
from cli_helpers import assert_one_line_error, even_share, highlight_mask, image, run_cli
from mcap.reader import make_reader
from PIL import Image

from visurf.cli import EXIT_INTERRUPTED, EXIT_USAGE
from visurf.cli._demo import demo_config
from visurf.forms import load_form
from visurf.launch import load_launch
from visurf.recording import recording_info
from visurf.tools import default_registry, load_process, replay_process

REPO = Path(__file__).resolve().parents[2]
EXPECTED = [
    "demo.mcap",
    "plate-initial.json",
    "plate.json",
    "plate.process.json",
    "before.png",
    "after.png",
    "sculpt.gif",
    "session.png",
    "plate.3dm",
    "plate.igs",
    "plate.obj",
    "plate.stl",
    "plate.ply",
]


def _visurf(*argv: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    base = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return subprocess.Popen(
        [sys.executable, "-m", "visurf", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**base, **(env or {})},
        cwd=REPO,
    )


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, str, Path]:
    folder = tmp_path_factory.mktemp("demo")
    out = folder / "out"
    proc = _visurf("demo", "--out", str(out), "--size", "320x240", "--resolution", "9")
    stdout, stderr = proc.communicate(timeout=300)
    return proc.returncode, stdout, stderr, out


def test_demo_finishes_and_summarises(demo_run: tuple[int, str, str, Path]) -> None:
    code, stdout, stderr, out = demo_run
    assert code == 0, stderr
    assert "Traceback" not in stderr
    assert "trowel" in stdout and "curving" in stdout and "twist" in stdout
    assert "CANopen device, simulated rig over virtual CAN, 500 Hz cycle" in stdout
    assert "device     ran to the end" in stdout
    # two processes, each with its figures: the device's cycles, the modeller's versions
    device = re.search(r"processes\s+device: CPU \d+ % of a core; (\d+) cycles at 500 Hz", stdout)
    assert device is not None and int(device.group(1)) > 1000, stdout
    assert re.search(r"\n\s+modeller: CPU \d+ % of a core; plate \d+ versions", stdout), stdout
    poses = int(re.search(r"steps\s+(\d+) poses", stdout).group(1))  # type: ignore[union-attr]
    applied = int(re.search(r"(\d+) deformations applied", stdout).group(1))  # type: ignore[union-attr]
    rate = float(re.search(r"loop rate\s+([0-9.]+) Hz achieved", stdout).group(1))  # type: ignore[union-attr]
    force = float(re.search(r"max force\s+([0-9.]+) N", stdout).group(1))  # type: ignore[union-attr]
    assert poses > 100 and applied > 10
    assert rate > 0
    # the plate yields at its hardness (2 N): the hand never feels more
    assert 0.5 < force <= 2.0 + 1e-6
    assert "replays to the final form bit for bit" in stdout
    # the final net, as the saved form has it
    net = re.search(r"form\s+plate: (\d+)x(\d+) control points, (\d+)x(\d+) knots", stdout)
    assert net is not None
    final = load_form(out / "plate.json")
    assert tuple(int(g) for g in net.groups()) == (*final.shape, *(k.size for k in final.knots))
    for name in EXPECTED:
        assert name in stdout, f"{name} not listed in the summary"
        assert (out / name).is_file(), f"{name} not written"
    assert f"into {out}" in stdout


def test_recording_holds_the_run(demo_run: tuple[int, str, str, Path]) -> None:
    *_, out = demo_run
    info = recording_info(out / "demo.mcap")
    topics = {t.topic: t.count for t in info.topics}
    assert topics["/device/pose"] > 100
    # the device node's streams: the CANopen path, not a script
    assert topics["/device/status"] > 100 and topics["/device/force"] > 100
    assert topics["/forms/plate/state"] > 10
    assert not info.truncated


def test_the_recording_holds_the_scene_in_foxglove_schemas(
    demo_run: tuple[int, str, str, Path],
) -> None:
    """Foxglove's 3D panel draws only its own schemas: demo.mcap carries them, and they decode."""
    pytest.importorskip("foxglove", reason="the foxglove extra is not installed")
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    *_, out = demo_run
    final = load_form(out / "plate.json")

    def decoded(topic: str) -> list[Any]:
        with open(out / "demo.mcap", "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            return [m for *_, m in reader.iter_decoded_messages(topics=[topic])]

    scenes = decoded("/foxglove/forms/plate")
    assert len(scenes) > 2
    last = scenes[-1]
    assert last.DESCRIPTOR.full_name == "foxglove.SceneUpdate"
    (entity,) = last.entities
    assert entity.id == "form/plate" and entity.models[0].media_type == "model/gltf-binary"
    tf = decoded("/foxglove/tf")
    assert len(tf) > 30 and tf[-1].DESCRIPTOR.full_name == "foxglove.FrameTransforms"
    logs = decoded("/foxglove/device")
    assert logs and "device" in logs[0].message
    # the last scene is the final form: the model's deepest point is the plate's (glTF is Y-up)
    import io

    import trimesh

    model = trimesh.load(io.BytesIO(entity.models[0].data), file_type="glb", process=False)
    lowest = min(float(g.vertices[:, 1].min()) for g in model.geometry.values())
    deepest = final.evaluate_grid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))[..., 2].min()
    assert lowest == pytest.approx(deepest, abs=5e-4)


def test_final_form_is_sculpted_and_the_process_replays_to_it(
    demo_run: tuple[int, str, str, Path],
) -> None:
    *_, out = demo_run
    initial, final = load_form(out / "plate-initial.json"), load_form(out / "plate.json")
    assert final != initial
    depth = final.evaluate_grid(np.linspace(0, 1, 41), np.linspace(0, 1, 41))[..., 2]
    assert depth.min() < -0.004  # trowel groove and dimple pressed in by millimetres
    process = load_process(out / "plate.process.json")
    assert process.initial_form == initial
    assert replay_process(process, default_registry()) == final


def test_pictures_show_flat_before_and_sculpted_after(
    demo_run: tuple[int, str, str, Path],
) -> None:
    *_, out = demo_run
    before, after = image(out / "before.png"), image(out / "after.png")
    assert before.shape == after.shape == (240, 320, 3)
    assert even_share(before) > 0.9 and not highlight_mask(before).any()
    assert even_share(after) < 0.7 and highlight_mask(after).mean() > 0.01
    with Image.open(out / "sculpt.gif") as gif:
        assert gif.n_frames > 2


def test_exports_hold_the_final_form(demo_run: tuple[int, str, str, Path]) -> None:
    *_, out = demo_run
    final = load_form(out / "plate.json")
    srf = rhino3dm.File3dm.Read(str(out / "plate.3dm")).Objects[0].Geometry
    n_u, n_v = final.shape
    net = np.array(
        [[[(q := srf.Points[i, j]).X, q.Y, q.Z] for j in range(n_v)] for i in range(n_u)]
    )
    np.testing.assert_allclose(net, final.control_points, rtol=0, atol=1e-9)


def test_ctrl_c_stops_the_demo_cleanly_with_130(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _visurf("demo", "--out", str(out), "--no-gif")
    deadline = time.monotonic() + 120.0
    # the recorder opens demo.mcap once the run (and its Ctrl-C handler) is up
    while not (out / "demo.mcap").exists() and proc.poll() is None:
        assert time.monotonic() < deadline, "the demo never started"
        time.sleep(0.05)
    parent = psutil.Process(proc.pid)
    while len(children := parent.children()) < 2:  # its processes: device, modeller
        assert time.monotonic() < deadline and proc.poll() is None, "no child started"
        time.sleep(0.05)
    children = parent.children(recursive=True)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_INTERRUPTED
    assert "Traceback" not in stderr and "interrupted" in stderr
    assert not (out / "plate.json").exists()  # nothing written after the stop
    assert not [c for c in children if c.is_running() and c.status() != "zombie"]  # no orphan
    with (out / "demo.mcap").open("rb") as fh:  # the recording was closed: it has its summary
        assert make_reader(fh).get_summary() is not None


def test_window_without_a_display_is_one_line_exit_2(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, _, err = run_cli(capsys, "demo", "--window", "--out", str(tmp_path / "o"))
    assert code == EXIT_USAGE
    assert_one_line_error(err, "--window", "display")
    assert not (tmp_path / "o").exists()


def test_out_that_is_a_file_is_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.write_text("x", encoding="utf-8")
    code, _, err = run_cli(capsys, "demo", "--out", str(target))
    assert code == EXIT_USAGE
    assert_one_line_error(err, "taken", "folder")


def test_a_bad_config_is_named(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[system]\nclock = 'fast'\n", encoding="utf-8")
    code, _, err = run_cli(capsys, "demo", "--config", str(bad), "--out", str(tmp_path / "o"))
    assert code == EXIT_USAGE
    assert_one_line_error(err, "bad.toml", "system.clock")


def test_the_users_copy_is_the_embedded_demo() -> None:
    users = REPO / "configs" / "launch" / "demo.toml"
    with demo_config() as path:
        embedded = load_launch(path)
        lines = path.read_text(encoding="utf-8").splitlines()
    copy = users.read_text(encoding="utf-8").splitlines()
    # the same file but for the relative path to the rig, which is the same rig
    assert [a for a, b in zip(lines, copy, strict=True) if a != b] == [
        a for a in lines if a.startswith("rig = ")
    ]
    spec = load_launch(users)
    assert spec.device is not None and embedded.device is not None
    assert Path(spec.device.rig) == REPO / "configs" / "rig.yaml"
    assert spec.process_names() == embedded.process_names() == ("device", "modeller")
    kinds = {spec.tools[0].tool.kind} | {e.tool.kind for e in spec.device.events}
    assert kinds == {"trowel", "curving", "twist"}


def test_the_demo_rig_is_configs_rig() -> None:
    data = REPO / "visurf" / "_data"

    def body(path: Path) -> list[str]:
        lines = path.read_text(encoding="utf-8").splitlines()
        return lines[lines.index("rig:") :]

    assert body(data / "rig.yaml") == body(REPO / "configs" / "rig.yaml")
    for eds in ("drive.eds", "ft_sensor.eds"):
        assert (data / "eds" / eds).read_bytes() == (REPO / "configs" / "eds" / eds).read_bytes()
    from visurf.drivers.canopen import load_rig

    assert load_rig(data / "rig.yaml").cycle_hz == 500
