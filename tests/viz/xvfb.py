"""A virtual X server for window tests: Xvfb on a free display, and a client to drive it.

Xvfb (Debian's ``xvfb``; ``.ci/run`` installs it) picks the first free display
number itself and says which on a pipe (``-displayfd``), so parallel runs
never collide; it listens on no TCP port. The client (python-xlib) finds a
window by name, moves the pointer, clicks and scrolls through the XTEST
extension (real X input events, as xdotool sends them), takes screenshots,
and asks a window to close as a window manager's close button does
(``WM_DELETE_WINDOW``).
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

xlib_display = pytest.importorskip("Xlib.display", reason="python-xlib (the test extra) is missing")
from Xlib import X  # noqa: E402
from Xlib.ext import xtest  # noqa: E402
from Xlib.protocol import event as xevent  # noqa: E402

SCREEN = "1280x1024x24"
START_TIMEOUT_S = 20.0
BUTTON_WHEEL_UP, BUTTON_WHEEL_DOWN = 4, 5


@contextmanager
def xvfb() -> Iterator[str]:
    """Start Xvfb on a free display; yields ``":N"``; stops it afterwards."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb; .ci/run does)")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen(
        [exe, "-displayfd", str(write_fd), "-screen", "0", SCREEN, "-nolisten", "tcp"],
        pass_fds=(write_fd,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_fd)
    try:
        ready, _, _ = select.select([read_fd], [], [], START_TIMEOUT_S)
        assert ready, "Xvfb did not start"
        number = os.read(read_fd, 64).decode().strip()
        assert number.isdigit(), f"Xvfb said {number!r}"
        yield f":{number}"
    finally:
        os.close(read_fd)
        proc.terminate()
        proc.wait(timeout=10)


def wait_for(condition: Callable[[], Any], timeout_s: float, what: str, poll_s: float = 0.1) -> Any:
    """Poll ``condition`` until it returns something other than None or False; fail naming
    ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value is not None and value is not False:
            return value
        assert time.monotonic() < deadline, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(poll_s)


class Client:
    """An X client on ``display``: find, look at, drive and close windows."""

    def __init__(self, display: str) -> None:
        self.d = xlib_display.Display(display)
        self.root = self.d.screen().root

    def close(self) -> None:
        self.d.close()

    def find(self, name_part: str) -> Any:
        """The mapped top-level window whose name contains ``name_part``, or None."""
        for win in self.root.query_tree().children:
            try:
                name = win.get_wm_name() or ""
                mapped = win.get_attributes().map_state == X.IsViewable
            except Exception:  # a window that went away meanwhile
                continue
            if name_part in str(name) and mapped:
                return win
        return None

    def geometry(self, win: Any) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of ``win`` on the screen."""
        g = win.get_geometry()
        at = win.translate_coords(self.root, 0, 0)
        return -at.x, -at.y, g.width, g.height

    def shot(self, win: Any) -> np.ndarray:
        """What ``win`` shows, (height, width, 3) uint8 RGB."""
        g = win.get_geometry()
        img = win.get_image(0, 0, g.width, g.height, X.ZPixmap, 0xFFFFFFFF)
        bgrx = np.frombuffer(img.data, dtype=np.uint8).reshape(g.height, g.width, 4)
        return bgrx[:, :, 2::-1].copy()

    def move(self, win: Any, x: int, y: int) -> None:
        """Move the pointer to window pixel (x, y)."""
        wx, wy, _, _ = self.geometry(win)
        xtest.fake_input(self.d, X.MotionNotify, x=wx + x, y=wy + y)
        self.d.sync()

    def click(self, button: int) -> None:
        xtest.fake_input(self.d, X.ButtonPress, button)
        xtest.fake_input(self.d, X.ButtonRelease, button)
        self.d.sync()

    def key(self, char: str) -> None:
        code = self.d.keysym_to_keycode(ord(char))
        xtest.fake_input(self.d, X.KeyPress, code)
        xtest.fake_input(self.d, X.KeyRelease, code)
        self.d.sync()

    def close_window(self, win: Any) -> None:
        """Ask ``win`` to close, as a window manager's close button does (WM_DELETE_WINDOW)."""
        protocols = self.d.intern_atom("WM_PROTOCOLS")
        delete = self.d.intern_atom("WM_DELETE_WINDOW")
        message = xevent.ClientMessage(
            window=win, client_type=protocols, data=(32, [delete, X.CurrentTime, 0, 0, 0])
        )
        win.send_event(message, event_mask=X.NoEventMask)
        self.d.sync()


__all__ = ["BUTTON_WHEEL_DOWN", "BUTTON_WHEEL_UP", "Client", "wait_for", "xvfb"]
