"""Visualization with vispy: a scene that draws forms, tools and forces from messages.

viz consumes :mod:`visurf.messages` only (live or from a recording) through a
:class:`visurf.drawing.ViewModel` (:mod:`visurf.drawing` also gives the
meshes and colours); :class:`FormView` draws the model on a vispy SceneCanvas;
:class:`OffscreenRenderer` renders PNGs and GIFs headless (EGL, no display);
:class:`DeviceStandIn` lets a desktop user drive the tool with the mouse;
:class:`Viewer` takes messages from any thread (``viewer.post``) for the GUI
thread; :class:`WindowSession` ties viewer, stand-in and their timers together
and :func:`run_window` opens the desktop window with one.

Wiring (the launcher's job; viz never reaches into actors): subscribe
``viewer.post`` (or ``model.consume`` when single-threaded) to the form-state,
pose, contact, force and device-status topics, or feed ``model.consume_all``
the messages of a recording.

Choose the backend first with :func:`use_backend` (``headless=True`` for
offscreen rendering; :class:`OffscreenRenderer` and :func:`run_window` do it).
The names that need vispy are imported lazily, so ``import visurf.viz`` stays
cheap for command-line tools that never draw.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from visurf._plugins import lazy_attributes
from visurf.viz._backend import BackendInfo, display_available, use_backend

if TYPE_CHECKING:
    from visurf.viz._interactive import (
        DeviceStandIn,
        Viewer,
        WindowSession,
        run_event_loop,
        run_window,
    )
    from visurf.viz._render import OffscreenRenderer, render_png, save_gif, save_png
    from visurf.viz._scene import FormView

#: The names that need vispy, imported on first use.
__getattr__ = lazy_attributes(
    __name__,
    {
        "FormView": "visurf.viz._scene:FormView",
        "OffscreenRenderer": "visurf.viz._render:OffscreenRenderer",
        "render_png": "visurf.viz._render:render_png",
        "save_gif": "visurf.viz._render:save_gif",
        "save_png": "visurf.viz._render:save_png",
        "DeviceStandIn": "visurf.viz._interactive:DeviceStandIn",
        "Viewer": "visurf.viz._interactive:Viewer",
        "WindowSession": "visurf.viz._interactive:WindowSession",
        "run_window": "visurf.viz._interactive:run_window",
        "run_event_loop": "visurf.viz._interactive:run_event_loop",
    },
)


__all__ = [
    "BackendInfo",
    "DeviceStandIn",
    "FormView",
    "OffscreenRenderer",
    "Viewer",
    "WindowSession",
    "display_available",
    "render_png",
    "run_event_loop",
    "run_window",
    "save_gif",
    "save_png",
    "use_backend",
]
