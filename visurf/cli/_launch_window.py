"""``visurf launch CONFIG --window``: a launch file run beside the desktop viewer window.

The window shows every form, the tool at its pose, the force and the HUD. A
launch file without a pose source (no ``[device]``, no ``[[scripted]]``) is
driven from the window: its mouse stand-in (see :mod:`visurf.viz`) is the
device, publishing ``/device/pose`` into the running system, and keys 1..9
select the tools of the file's tool nodes for the first one. Such a run lasts
until the window is closed (or Ctrl-C); any other ends when its nodes are
done, and the window stays on the final state until closed.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from visurf import names
from visurf.actors import ActorSystem
from visurf.cli._window import BackgroundJob, attach, viewer_tap
from visurf.launch import LaunchResult, LaunchSpec, run_launch
from visurf.messages import Pose, SelectTool

WINDOW_SIZE = (1024, 768)
TITLE = "ViSurf - d: drive the tool with the mouse (wheel pushes), 1-9: tool, n: net, f: frame"


def window_tools(spec: LaunchSpec) -> list[Any]:
    """The tools keys 1..9 select: each tool node's, then those of timed switches (at most nine)."""
    tools: list[Any] = []
    events = [e for s in spec.scripted for e in s.events]
    if spec.device is not None:
        events.extend(spec.device.events)
    for tool in [t.tool for t in spec.tools] + [e.tool for e in events]:
        if tool not in tools:
            tools.append(tool)
    return tools[:9]


def run_launch_window(
    spec: LaunchSpec,
    *,
    record_path: str | None = None,
    foxglove: str | None = None,
    on_started: Callable[[ActorSystem], None] | None = None,
) -> tuple[LaunchResult, bool]:
    """Run ``spec`` with the window open; returns the result and whether the window was closed.

    Raises:
        DisplayError: without a display or a GUI toolkit (nothing has run then).
        KeyboardInterrupt: on Ctrl-C, once the run has stopped and its files are closed.
        ConfigError, ActorError: as :func:`visurf.launch.run_launch` raises them.
    """
    from visurf.drawing import ViewModel
    from visurf.viz import FormView, WindowSession, run_event_loop, use_backend

    use_backend(headless=False)
    driving = spec.device is None and not spec.scripted
    tools = window_tools(spec)
    view = FormView(WINDOW_SIZE, show=True)
    view.canvas.title = TITLE
    model = ViewModel(hardness_n=spec.forms[0].hardness_n, tool_spec=tools[0] if tools else None)
    job: BackgroundJob[LaunchResult]

    def publish(msg: object) -> None:  # the stand-in's messages, on the GUI thread
        if not driving:
            return
        if isinstance(msg, Pose):
            job.call(lambda system: system.bus.publish(names.POSE, msg))
        elif isinstance(msg, SelectTool) and spec.tools:
            first = spec.tools[0].name
            job.call(lambda system: system.actor(first).tell_nowait(msg))

    session = WindowSession(view, publish, tools=tools if driving else (), model=model)
    show = viewer_tap(session.viewer)

    def work(on_system: Callable[[ActorSystem], None]) -> LaunchResult:
        def started(system: ActorSystem) -> None:
            attach(system, show)
            on_system(system)
            if on_started is not None:
                on_started(system)

        return asyncio.run(
            run_launch(
                spec,
                record_path=record_path,
                foxglove=foxglove,
                on_started=started,
                until_stopped=driving,
            )
        )

    job = BackgroundJob(work)
    job.start()
    session.start()
    closed = False
    try:
        run_event_loop(view.canvas)
        closed = True
    finally:
        session.close()
        if job.alive():
            job.stop()
    return job.join(), closed
