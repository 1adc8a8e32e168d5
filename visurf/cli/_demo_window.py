"""The demo with a display: the viewer window shows the job live while it runs.

The job runs on a worker thread (:class:`~visurf.cli._window.BackgroundJob`);
every message its bus carries is posted to the :class:`visurf.viz.Viewer`
(thread-safe), which redraws on the GUI thread. The files are written as in
headless mode except the PNG/GIF snapshots (vispy drives the window's toolkit
in this process, not the headless backend). Closing the window stops a run
still going; the window stays open on the final form once the job is done.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from visurf.actors import ActorSystem
from visurf.cli._demo import DemoResult, run_demo
from visurf.cli._window import BackgroundJob, viewer_tap
from visurf.launch import LaunchSpec

logger = logging.getLogger(__name__)

WINDOW_SIZE = (1024, 768)


def run_with_window(spec: LaunchSpec, out: Path, *, resolution: int) -> DemoResult:
    """Run the demo job with the viewer window open; returns when the window is closed.

    Raises:
        DisplayError: without a display or a GUI toolkit (nothing has run then).
        KeyboardInterrupt / ActorError: as :func:`run_demo` raises them.
    """
    from visurf.drawing import ViewModel
    from visurf.viz import FormView, Viewer, run_event_loop, use_backend

    use_backend(headless=False)
    view = FormView(WINDOW_SIZE, show=True)
    view.canvas.title = "ViSurf demo - drag: orbit, wheel: zoom, n: control net, f: frame"
    hardness = spec.forms[0].hardness_n if spec.forms else None
    viewer = Viewer(view, ViewModel(hardness_n=hardness))  # its Timer lives on it

    def work(on_system: Callable[[ActorSystem], None]) -> DemoResult:
        return run_demo(
            spec,
            out,
            resolution=resolution,
            render=False,
            tap=viewer_tap(viewer),
            on_system=on_system,
            handle_sigint=False,
        )

    job: BackgroundJob[DemoResult] = BackgroundJob(work)
    viewer.start()
    job.start()
    try:
        run_event_loop(view.canvas)
    finally:
        viewer.stop()
        if job.alive():
            job.stop()
    return job.join()
