"""Choosing and setting up vispy's application backend.

The choice, and why:

* **Headless** (tests, CI, ``render``, the demo's snapshots): vispy's ``egl``
  backend with ``EGL_PLATFORM=surfaceless``. It renders into EGL pbuffers
  through the Mesa that the system already has (``libegl1``,
  ``libegl-mesa0``, ``libgl1-mesa-dri``: llvmpipe in software when there is
  no GPU), needs no X server, no Xvfb and no extra Python package. ``osmesa``
  works too but needs ``libosmesa6``, which the machines do not carry; Xvfb
  needs an X server process per run. The EGL display is opened when vispy
  imports its backend module, so ``EGL_PLATFORM`` must be set before that:
  :func:`use_backend` does it.
* **Interactive** (a display exists): whatever GUI toolkit vispy finds
  installed (PyQt6/PySide6/PyQt5, glfw, pyglet, tkinter, in vispy's order),
  or the one named. None is a core dependency: a designer at a desktop
  installs one; the ``gui`` extra (``pip install visurf[gui]``) brings glfw,
  the smallest (its wheel carries the GLFW library).

vispy holds one application per process, so the backend can be chosen once;
choosing another one later raises :class:`visurf.errors.DisplayError` rather
than silently keeping the first.

Known limit of the ``egl`` backend: it never forgets a canvas it created (a
module-level list in vispy), so creating and closing canvases repeatedly leaks
memory. Make one canvas and re-use it (:class:`visurf.viz.OffscreenRenderer`
does; the tests share one per session).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass

from visurf.errors import DisplayError

logger = logging.getLogger(__name__)

#: vispy's name of the headless backend ViSurf uses.
HEADLESS_BACKEND = "egl"

#: The EGL platform that needs no window system.
EGL_PLATFORM_SURFACELESS = "surfaceless"


@dataclass(frozen=True, slots=True)
class BackendInfo:
    """The vispy application backend in use.

    Attributes:
        name: vispy's backend name (``"egl"``, ``"glfw"``, ``"pyqt6"``, ...).
        headless: whether it renders without a display (no window, no events
            from a user).
    """

    name: str
    headless: bool


def display_available(environ: Mapping[str, str] | None = None) -> bool:
    """Whether a window system looks reachable (X11 or Wayland).

    Args:
        environ: the environment to look at; ``os.environ`` when None.
    """
    env = os.environ if environ is None else environ
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def _current_backend_name() -> str | None:
    """The name of the backend vispy already uses, or None before any choice."""
    from vispy.app import _default_app

    app = _default_app.default_app
    if app is None:
        return None
    # Qt backends report e.g. "PyQt6 (qt)": the first word is the one vispy.use takes.
    return str(app.backend_name).lower().replace("(", " ").split()[0]


def use_backend(headless: bool | None = None, app: str | None = None) -> BackendInfo:
    """Choose (once per process) and set up vispy's application backend.

    Args:
        headless: True for offscreen rendering through EGL; False for a
            desktop window; None to decide from :func:`display_available`.
        app: for the interactive case, a vispy backend name to insist on
            (``"glfw"``, ``"pyqt6"``, ...); None lets vispy pick the first
            installed one. Ignored when headless.

    Returns:
        The backend now in use.

    Raises:
        DisplayError: if the requested backend cannot start (no EGL/Mesa for
            headless, no GUI toolkit or no display for interactive), or a
            different backend was already chosen in this process.
    """
    if headless is None:
        headless = not display_available()
    wanted = HEADLESS_BACKEND if headless else (app.lower() if app else None)
    current = _current_backend_name()
    if current is not None:
        if wanted is not None and current != wanted:
            raise DisplayError(
                f"vispy already uses the {current!r} backend in this process; cannot switch "
                f"to {wanted!r} (choose the backend once, before any canvas is made)"
            )
        if wanted is None and current == HEADLESS_BACKEND:
            raise DisplayError(
                "vispy already uses the headless 'egl' backend in this process; "
                "an interactive window needs a fresh process"
            )
        return BackendInfo(current, current == HEADLESS_BACKEND)
    if headless:
        # EGL reads this when vispy's egl module opens the display at import.
        os.environ.setdefault("EGL_PLATFORM", EGL_PLATFORM_SURFACELESS)
    elif not display_available():
        raise DisplayError(
            "no display (DISPLAY / WAYLAND_DISPLAY unset): use headless rendering "
            "(visurf render ...) or run on a desktop"
        )
    import vispy

    try:
        from vispy import app as vapp

        if wanted is not None:  # vispy.use() insists on a name; use_app() tries each toolkit
            vispy.use(app=wanted)
        vapp.use_app()
        name = _current_backend_name() or "unknown"
    except Exception as err:  # vispy raises RuntimeError / ImportError variously
        if headless:
            hint = (
                "headless rendering needs EGL through Mesa: install the system packages "
                "libegl1 libegl-mesa0 libgl1-mesa-dri"
            )
        else:
            hint = (
                "install a GUI toolkit vispy supports: `pip install visurf[gui]` (glfw) "
                "or `pip install PyQt6`"
            )
        raise DisplayError(
            f"vispy backend {wanted or 'auto'!r} unavailable: {err}; {hint}"
        ) from err
    logger.info("vispy backend %s (headless=%s)", name, headless)
    return BackendInfo(name, name == HEADLESS_BACKEND)
