"""The ``sim`` backend: starts the simulated rig next to the master."""

from __future__ import annotations

import logging
from collections.abc import Callable

from .._rigmodel import RigConfig
from ._hand import Hand
from ._rig import SimRig

logger = logging.getLogger(__name__)


class SimBackend:
    """Backend ``sim``: the device side is a :class:`SimRig` in this process.

    Args:
        rig: the validated rig.
        hand: the scripted hand (see :mod:`._hand`).
        notifier_cycle_s: receive timeout of the rig's Notifier threads, s.
        realtime_priority: SCHED_FIFO priority of the rig's threads, or None.
        heartbeat_clock: the devices' heartbeat-consumer clock (see :class:`SimRig`); tests only.
    """

    name = "sim"

    def __init__(
        self,
        rig: RigConfig,
        *,
        hand: Hand | None = None,
        notifier_cycle_s: float = 0.05,
        realtime_priority: int | None = None,
        heartbeat_clock: Callable[[], float] | None = None,
    ) -> None:
        self.sim = SimRig(
            rig,
            hand=hand,
            notifier_cycle_s=notifier_cycle_s,
            realtime_priority=realtime_priority,
            heartbeat_clock=heartbeat_clock,
        )

    def start(self) -> None:
        """Open the rig's buses and power its nodes on.

        Raises:
            CanBusError: a bus could not be opened.
        """
        self.sim.start()

    def stop(self) -> None:
        """Close the rig (idempotent)."""
        self.sim.stop()

    def start_lockstep(self, *, beats_on_sync: bool = False) -> Callable[[], None]:
        """Lockstep service for the master's clock thread (see :meth:`SimRig.start_lockstep`)."""
        return self.sim.start_lockstep(beats_on_sync=beats_on_sync)

    def stop_lockstep(self) -> None:
        """Back to the rig's own Notifier threads (idempotent)."""
        self.sim.stop_lockstep()
