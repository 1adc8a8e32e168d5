"""Device backends chosen by the rig file's ``rig.backend`` key, imported lazily.

Like python-can's interface registry: a name maps to ``"module:Class"`` on
ViSurf's one plugin registry (:class:`visurf._plugins.Registry`, entry-point
group ``visurf.can_backends``) and the module is imported only when that
backend is used, so the hardware path never imports the simulator and vice
versa. A backend owns the device side: ``sim`` starts the simulated rig on the
configured buses; ``canopen`` expects real nodes there and does nothing itself.
Every backend takes the driver's thread settings (``notifier_cycle_s``,
``realtime_priority``) and uses them or not; other options are its own.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from typing import Any, Protocol

from visurf._plugins import Registry
from visurf.errors import ConfigError

from ._cycle import CycleHook
from ._master import CanopenMaster
from ._rigmodel import RigConfig

logger = logging.getLogger(__name__)

#: Entry-point group of third-party backends.
BACKEND_ENTRY_POINT_GROUP = "visurf.can_backends"

#: Built-in backends, by lazy import path.
BUILTIN_BACKENDS = {
    "sim": "visurf.drivers.canopen._sim:SimBackend",
    "canopen": "visurf.drivers.canopen._backends:HardwareBackend",
}


class Backend(Protocol):
    """The device side of a rig.

    Constructed with ``(rig, *, notifier_cycle_s, realtime_priority, **options)``:
    the driver's thread settings, which a backend that runs threads of its own
    (the simulator) follows, and the backend's own options (``sim``: ``hand``).
    """

    name: str

    def __init__(
        self,
        rig: RigConfig,
        *,
        notifier_cycle_s: float,
        realtime_priority: int | None,
        **options: Any,
    ) -> None: ...

    def start(self) -> None:
        """Bring the device side up (blocking; runs in a worker thread)."""
        ...

    def stop(self) -> None:
        """Take it down again (idempotent)."""
        ...


class HardwareBackend:
    """Backend ``canopen``: the nodes are real hardware on the configured buses."""

    name = "canopen"

    def __init__(
        self,
        rig: RigConfig,
        *,
        notifier_cycle_s: float = 0.05,
        realtime_priority: int | None = None,
        **options: Any,
    ) -> None:
        del notifier_cycle_s, realtime_priority  # the hardware runs no threads of ours
        if options:
            raise ConfigError(
                f"backend canopen takes no options (got {', '.join(sorted(options))})"
            )
        self.rig = rig

    def start(self) -> None:
        """Nothing to start: the device is powered and cabled by its owner."""

    def stop(self) -> None:
        """Nothing to stop."""


def default_backends(*, entry_points: bool = True) -> Registry[type[Backend]]:
    """A new registry of the built-in backends and (by default) the installed entry points."""
    registry: Registry[type[Backend]] = Registry(
        "device backend",
        ConfigError,
        group=BACKEND_ENTRY_POINT_GROUP,
        builtins=BUILTIN_BACKENDS,
        hint="set rig.backend to one of",
    )
    if entry_points:
        registry.add_entry_points()
    return registry


def backend_class(name: str, backends: Registry[type[Backend]] | None = None) -> type[Backend]:
    """Import and return the backend class registered as ``name``.

    Raises:
        ConfigError: no backend has that name, or it cannot be imported.
    """
    return (backends or default_backends()).load(name)


@contextlib.asynccontextmanager
async def open_device(
    rig: RigConfig,
    *,
    on_cycle: CycleHook | None = None,
    clock: bool = True,
    notifier_cycle_s: float = 0.05,
    realtime_priority: int | None = None,
    **backend_options: Any,
) -> AsyncIterator[CanopenMaster]:
    """Start the rig's backend and a booted master; stop both on exit.

    Args:
        rig: the validated rig (its ``backend`` key picks the backend).
        on_cycle: the in-cycle hook (see :class:`CanopenMaster`).
        clock: start the cycle clock thread (False: drive cycles with ``step()``).
        notifier_cycle_s: receive timeout of every Notifier thread, s.
        realtime_priority: SCHED_FIFO priority for the driver's threads (and the
            simulator's), when permitted; None: normal scheduling.
        **backend_options: passed to the backend (``sim``: ``hand``).

    Yields:
        The master, OPERATIONAL and cycling, drives not yet enabled. The backend
        is ``master.backend``.

    Raises:
        ConfigError, BusLoadError: the rig is refused before anything opens.
        CanBusError, NodeTimeoutError: the bus or a node failed at start-up.
    """
    master = CanopenMaster(
        rig,
        on_cycle=on_cycle,
        notifier_cycle_s=notifier_cycle_s,
        realtime_priority=realtime_priority,
    )
    cls = backend_class(rig.backend)
    backend = cls(
        rig,
        notifier_cycle_s=notifier_cycle_s,
        realtime_priority=realtime_priority,
        **backend_options,
    )
    await asyncio.to_thread(backend.start)
    master.backend = backend
    try:
        await master.start(clock=clock)
        yield master
    finally:
        await master.stop()
        await asyncio.to_thread(backend.stop)
