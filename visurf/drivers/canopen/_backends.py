"""Device backends chosen by the rig file's ``rig.backend`` key, imported lazily.

Like python-can's interface registry: a name maps to ``(module, class)`` and the
module is imported only when that backend is used, so the hardware path never
imports the simulator and vice versa. A backend owns the device side: ``sim``
starts the simulated rig on the configured buses; ``canopen`` expects real
nodes there and does nothing itself.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import logging
from collections.abc import AsyncIterator
from types import MappingProxyType
from typing import Any, Protocol

from visurf.errors import ConfigError

from ._cycle import CycleHook
from ._master import CanopenMaster
from ._rigfile import RigConfig

logger = logging.getLogger(__name__)

#: Backend name -> (module, class name).
BACKENDS: MappingProxyType[str, tuple[str, str]] = MappingProxyType(
    {
        "sim": ("visurf.drivers.canopen._sim", "SimBackend"),
        "canopen": ("visurf.drivers.canopen._backends", "HardwareBackend"),
    }
)


class Backend(Protocol):
    """The device side of a rig. Constructed with ``(rig, **options)``."""

    name: str

    def __init__(self, rig: RigConfig, **options: Any) -> None: ...

    def start(self) -> None:
        """Bring the device side up (blocking; runs in a worker thread)."""
        ...

    def stop(self) -> None:
        """Take it down again (idempotent)."""
        ...


class HardwareBackend:
    """Backend ``canopen``: the nodes are real hardware on the configured buses."""

    name = "canopen"

    def __init__(self, rig: RigConfig, **options: Any) -> None:
        if options:
            raise ConfigError(
                f"backend canopen takes no options (got {', '.join(sorted(options))})"
            )
        self.rig = rig

    def start(self) -> None:
        """Nothing to start: the device is powered and cabled by its owner."""

    def stop(self) -> None:
        """Nothing to stop."""


def backend_class(name: str) -> type[Backend]:
    """Import and return the backend class registered as ``name``.

    Raises:
        ConfigError: no backend has that name.
    """
    try:
        module_name, class_name = BACKENDS[name]
    except KeyError:
        raise ConfigError(
            f"unknown device backend {name!r}; set rig.backend to one of {', '.join(BACKENDS)}"
        ) from None
    module = importlib.import_module(module_name)
    cls: type[Backend] = getattr(module, class_name)
    return cls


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
    if cls.__name__ == "SimBackend":
        backend_options.setdefault("notifier_cycle_s", notifier_cycle_s)
        backend_options.setdefault("realtime_priority", realtime_priority)
    backend = cls(rig, **backend_options)
    await asyncio.to_thread(backend.start)
    master.backend = backend
    try:
        await master.start(clock=clock)
        yield master
    finally:
        await master.stop()
        await asyncio.to_thread(backend.stop)
