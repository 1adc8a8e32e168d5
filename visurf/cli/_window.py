"""A launch running beside a desktop window: the job on a worker thread, the GUI on the main one.

vispy's GUI toolkits want the main thread, so the actor system runs on a
worker thread with its own asyncio loop; every message its bus carries is
posted to the :class:`visurf.viz.Viewer` (thread-safe), which redraws on the
GUI thread. Closing the window stops a run still going; Ctrl-C (a
``KeyboardInterrupt`` in the main thread, where the window's loop runs)
stops it too, and is raised again once the job has ended cleanly.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from visurf import names
from visurf.actors import ActorSystem
from visurf.drawing import ToolSelections

logger = logging.getLogger(__name__)

T = TypeVar("T")


class BackgroundJob(Generic[T]):
    """Runs ``work(on_system)`` on a worker thread; the main thread keeps the window.

    ``work`` must call ``on_system(system)`` from inside its running event
    loop (``run_launch``'s ``on_started`` does), so :meth:`stop` and
    :meth:`call` reach the system from the GUI thread.
    """

    def __init__(self, work: Callable[[Callable[[ActorSystem], None]], T]) -> None:
        self._work = work
        self._outcome: dict[str, Any] = {}
        self._system: tuple[ActorSystem, asyncio.AbstractEventLoop] | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="visurf-job", daemon=True)

    def _keep(self, system: ActorSystem) -> None:
        self._system = (system, asyncio.get_running_loop())
        self._ready.set()

    def _run(self) -> None:
        try:
            self._outcome["result"] = self._work(self._keep)
        except BaseException as err:  # handed to the main thread, raised there
            self._outcome["error"] = err
        finally:
            self._ready.set()

    def start(self) -> None:
        """Start the worker thread."""
        self._thread.start()

    def call(self, fn: Callable[[ActorSystem], None]) -> None:
        """Run ``fn(system)`` on the job's loop (from any thread); dropped before it starts or after it ends."""
        held = self._system
        if held is None:
            return
        system, loop = held
        if not loop.is_closed():
            loop.call_soon_threadsafe(fn, system)

    def stop(self) -> None:
        """Ask the system to stop (from any thread)."""
        self.call(lambda system: system.stop())

    def alive(self) -> bool:
        """Whether the job still runs."""
        return self._thread.is_alive()

    def join(self) -> T:
        """Wait for the job; its result, or its error raised here."""
        self._thread.join()
        if "error" in self._outcome:
            raise self._outcome["error"]
        result: T = self._outcome["result"]
        return result


def viewer_tap(viewer: Any) -> Callable[[names.Topic[Any], Any], None]:
    """A bus tap that posts every message to ``viewer`` (a :class:`visurf.viz.Viewer`),
    with the tool switches the deform requests reveal; called on the job's thread."""
    selections = ToolSelections()

    def show(_topic: names.Topic[Any], msg: Any) -> None:
        select = selections.before(msg)
        if select is not None:
            viewer.post(select)
        viewer.post(msg)

    return show


def attach(system: ActorSystem, show: Callable[[names.Topic[Any], Any], None]) -> None:
    """Tap ``system``'s bus into ``show``, starting with the latest message of every topic
    (the nodes published their first states before anyone could tap)."""
    system.bus.add_tap(show)
    for channel in system.bus.topics():
        if channel.last is not None:
            show(channel.topic, channel.last)
