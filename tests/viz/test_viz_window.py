"""The desktop window, for real: under Xvfb, driven with X input, looked at in screenshots.

``visurf launch PLATE --window`` opens the viewer window on a virtual X
server; its mouse stand-in is the device (the launch file has no pose
source). The test moves the pointer and turns the wheel through XTEST (real
X input), so the tool goes down into the plate and deforms it, and compares
screenshots of the window taken with the tool parked at the same place
before and after: the surface changed where the pointer pushed, and nowhere
far from it; the HUD's lines are drawn. The window then closes on its close
button (WM_DELETE_WINDOW, as a window manager sends it) with exit code 0 and
a complete recording, and in another run on Ctrl-C with 130. Every wait is
bounded.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from xvfb import BUTTON_WHEEL_DOWN, BUTTON_WHEEL_UP, Client, wait_for, xvfb

from visurf.recording import read_recording

pytest.importorskip("glfw", reason="the gui extra (glfw) is not installed")

PLATE_M = 0.2
LAUNCH = f"""
[system]
clock = "wall"
duration_s = 240.0                 # a safety cap: the test closes the window long before
[[forms]]
id = "plate"
shape = {{ kind = "flat_patch", n_u = 24, n_v = 24, size_m = [{PLATE_M}, {PLATE_M}] }}
hardness_n = 2.0
[[tools]]
name = "hand"
tool = {{ kind = "trowel", length_m = 0.04, width_m = 0.04 }}
forms = ["plate"]
stiffness_n_per_m = 1000.0
"""
#: The stand-in starts 50 mm above the plate and moves 1 % of the scene (the
#: plate's diagonal) per wheel notch.
START_HEIGHT_M = 0.05
STEP_M = 0.01 * math.hypot(PLATE_M, PLATE_M)
#: Notches that bring the blade just above the plate, and those that press it in.
DOWN_TO_SURFACE = math.floor(START_HEIGHT_M / STEP_M)  # 17: 1.9 mm above
PRESS = 3  # 6.6 mm in: past the 2 mm at which the 2 N hardness yields
WINDOW_NAME = "ViSurf"
HUD_BOX = (slice(0, 90), slice(0, 240))  # rows, columns of the HUD's text
START_TIMEOUT_S = 180.0  # a cold start compiles the tools (numba) on a loaded machine
STEP_TIMEOUT_S = 30.0
STILL_POLLS = 4  # 1.2 s without a change


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    with xvfb() as name:
        yield name


@contextmanager
def _running(display: str, folder: Path, *extra: str) -> Iterator[tuple[Any, Client]]:
    """``visurf launch PLATE --window`` on ``display`` and an X client; both ended afterwards."""
    config = folder / "plate.toml"
    config.write_text(LAUNCH, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=display, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "visurf", "launch", str(config), "--window", *extra],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    client = Client(display)
    try:
        yield proc, client
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        client.close()


def _window(client: Client, proc: subprocess.Popen[str]) -> Any:
    def found() -> Any:
        if proc.poll() is not None:
            raise AssertionError(f"the launch ended early: {proc.communicate()[1][-2000:]}")
        win = client.find(WINDOW_NAME)
        # drawn: the plate is on screen (not only the background)
        return win if win is not None and client.shot(win).std() > 5.0 else None

    return wait_for(found, START_TIMEOUT_S, "the window showing the plate")


def _settled(client: Client, win: Any, changed_from: np.ndarray | None = None) -> np.ndarray:
    """A screenshot once the picture (but for the HUD, whose loop rate ticks) differs from
    ``changed_from`` and has not changed for :data:`STILL_POLLS` looks in a row.

    The window's process may stall for a moment (the job beside it compiles or
    deforms), so a picture is taken as final only after it changed as asked
    and then held still over a second or more.
    """
    last: list[np.ndarray] = []

    def still() -> np.ndarray | None:
        shot = client.shot(win)
        shot[HUD_BOX] = 0
        if changed_from is not None and np.array_equal(shot, changed_from):
            last.clear()
            return None
        last.append(shot)
        recent = last[-STILL_POLLS:]
        if len(recent) == STILL_POLLS and all(np.array_equal(s, shot) for s in recent):
            return shot
        return None

    return wait_for(still, STEP_TIMEOUT_S, "the picture to settle", poll_s=0.4)


def _wheel(client: Client, button: int, notches: int) -> None:
    for _ in range(notches):
        client.click(button)
        time.sleep(0.03)


def _plate_centre(shot: np.ndarray) -> tuple[int, int]:
    """The middle of the bluish plate's pixels, (x, y)."""
    rgb = shot.astype(int)
    plate = (rgb[..., 2] > rgb[..., 0] + 25) & (rgb[..., 2] > 60)
    ys, xs = np.nonzero(plate)
    assert xs.size > 10_000, "no plate on the screen"
    return int(np.median(xs)), int(np.median(ys))


def _text_lines(hud: np.ndarray) -> int:
    """Rows of bright (text) pixels in the HUD box, counted as separate lines."""
    bright = (hud > 170).all(axis=2).any(axis=1)
    return int(np.count_nonzero(bright[1:] & ~bright[:-1]) + bright[0])


def test_the_mouse_stand_in_deforms_the_plate_where_it_pushes(display: str, tmp_path: Path) -> None:
    rec = tmp_path / "window.mcap"
    with _running(display, tmp_path, "--record", str(rec)) as (proc, client):
        win = _window(client, proc)
        _, _, width, height = client.geometry(win)
        park = (width // 8, height - height // 8)  # off the plate, bottom left
        client.move(win, width // 2, height // 2)
        client.key("d")  # device mode: the mouse moves the tool
        first = _settled(client, win)
        push = _plate_centre(first)
        _wheel(client, BUTTON_WHEEL_UP, DOWN_TO_SURFACE)  # down, over the plate's middle
        lowered = _settled(client, win, changed_from=first)
        client.move(win, *park)
        before = _settled(client, win, changed_from=lowered)
        client.move(win, *push)
        over = _settled(client, win, changed_from=before)
        _wheel(client, BUTTON_WHEEL_UP, PRESS)  # into the plate: it yields and deforms
        pressed = _settled(client, win, changed_from=over)
        _wheel(client, BUTTON_WHEEL_DOWN, PRESS)  # back out, at the same height as before
        lifted = _settled(client, win, changed_from=pressed)
        client.move(win, *park)
        after = _settled(client, win, changed_from=lifted)
        hud = client.shot(win)[HUD_BOX]
        client.close_window(win)  # the close button
        stdout, stderr = proc.communicate(timeout=STEP_TIMEOUT_S)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr and "finished: window closed" in stdout
    # the surface changed where the pointer pushed, and not far from there
    changed = (np.abs(after.astype(int) - before.astype(int)) > 20).any(axis=2)
    ys, xs = np.nonzero(changed)
    assert xs.size > 2_000, "the picture hardly changed"
    centre = np.array([xs.mean(), ys.mean()])
    assert np.linalg.norm(centre - np.array(push)) < 0.1 * width
    far = np.hypot(xs - push[0], ys - push[1]) > 0.35 * width
    assert far.mean() < 0.02
    assert _text_lines(hud) >= 4  # loop, force, tool, hardness
    # the run closed cleanly: a complete recording with the deformation in it
    records, reader = read_recording(rec)
    assert not reader.truncated
    versions = [r.message.version for r in records if r.topic == "/forms/plate/state"]
    assert versions[0] == 0 and versions[-1] >= 1


def test_the_window_closes_cleanly_on_ctrl_c(display: str, tmp_path: Path) -> None:
    with _running(display, tmp_path) as (proc, client):
        _window(client, proc)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=STEP_TIMEOUT_S)
        wait_for(lambda: client.find(WINDOW_NAME) is None, STEP_TIMEOUT_S, "the window to go")
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
