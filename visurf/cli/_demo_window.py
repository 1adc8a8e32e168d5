"""The demo with a display: the viewer window shows the job live while it runs.

The job runs on a worker thread (its own asyncio loop); every message its
bus carries is posted to the :class:`visurf.viz.Viewer` (thread-safe), which
redraws on the GUI thread. The files are written as in headless mode except
the PNG/GIF snapshots (vispy drives the window's toolkit in this process,
not the headless backend). Closing the window stops a run still going; the
window stays open on the final form once the job is done.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Any

from visurf.actors import ActorSystem
from visurf.cli._demo import DemoResult, run_demo
from visurf.drawing import ToolSelections
from visurf.launch import LaunchSpec

logger = logging.getLogger(__name__)

WINDOW_SIZE = (1024, 768)


def run_with_window(spec: LaunchSpec, out: Path, *, resolution: int) -> DemoResult:
    """Run the demo job with the viewer window open; returns when the window is closed.

    Raises:
        DisplayError: without a display or a GUI toolkit (nothing has run then).
        KeyboardInterrupt / ActorError: as :func:`run_demo` raises them.
    """
    from vispy import app

    from visurf.drawing import ViewModel
    from visurf.viz import FormView, Viewer, use_backend

    use_backend(headless=False)
    view = FormView(WINDOW_SIZE, show=True)
    view.canvas.title = "ViSurf demo - drag: orbit, wheel: zoom, n: control net, f: frame"
    hardness = spec.forms[0].hardness_n if spec.forms else None
    viewer = Viewer(view, ViewModel(hardness_n=hardness))  # its Timer lives on it
    systems: list[tuple[ActorSystem, Any]] = []
    selections = ToolSelections()

    def show(_topic: object, msg: object) -> None:  # on the job's thread; post is thread-safe
        select = selections.before(msg)
        if select is not None:
            viewer.post(select)
        viewer.post(msg)

    outcome: dict[str, Any] = {}

    def keep_system(system: ActorSystem) -> None:
        import asyncio

        systems.append((system, asyncio.get_running_loop()))

    def work() -> None:
        try:
            outcome["result"] = run_demo(
                spec,
                out,
                resolution=resolution,
                render=False,
                tap=show,
                on_system=keep_system,
                handle_sigint=False,
            )
        except BaseException as err:  # handed to the main thread, raised there
            outcome["error"] = err

    worker = threading.Thread(target=work, name="visurf-demo", daemon=True)
    viewer.start()
    worker.start()
    try:
        app.run()
    finally:
        viewer.stop()
        if worker.is_alive() and systems:
            system, loop = systems[-1]
            loop.call_soon_threadsafe(system.stop)
        worker.join()
    if "error" in outcome:
        raise outcome["error"]
    result: DemoResult = outcome["result"]
    return result
