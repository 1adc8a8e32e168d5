"""Backend choice: headless EGL once per process, clear errors for anything else."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from visurf.errors import DisplayError
from visurf.viz import display_available, run_window, use_backend


def test_display_is_seen_from_x11_or_wayland_variables() -> None:
    assert not display_available({})
    assert display_available({"DISPLAY": ":0"})
    assert display_available({"WAYLAND_DISPLAY": "wayland-0"})
    assert not display_available({"DISPLAY": ""})


def test_headless_backend_is_egl_and_can_be_asked_for_again(renderer) -> None:
    info = use_backend(headless=True)
    assert (info.name, info.headless) == ("egl", True)


def test_a_window_cannot_be_opened_once_the_process_renders_headless(renderer) -> None:
    with pytest.raises(DisplayError, match="fresh process"):
        use_backend(headless=False)
    with pytest.raises(DisplayError, match="cannot switch"):
        use_backend(headless=False, app="glfw")
    with pytest.raises(DisplayError):
        run_window(print)


def test_a_fresh_process_without_display_renders_a_png_through_egl(tmp_path: Path) -> None:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "EGL_PLATFORM")
    }
    out = tmp_path / "snap.png"
    code = (
        "import sys\n"
        "from visurf.forms import flat_patch\n"
        "from visurf.messages import FormState\n"
        "from visurf.viz import render_png, use_backend\n"
        "info = use_backend()\n"
        "render_png([FormState(0.0, 's', 1, flat_patch(6, 6))], sys.argv[1], size=(64, 48))\n"
        "print(info.name)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(out)], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "egl"
    with Image.open(out) as im:
        assert im.size == (64, 48)
