"""Re-configuring nodes that reset or came back, on one worker thread of the master.

The cycle must never block on SDO, so when the master's watch finds a node
that reset (its boot-up was on the bus), came back after a lost heartbeat, or
left OPERATIONAL, it marks the node and asks :class:`Recovery`; its thread
runs :func:`~._boot.recover` for that node (PRE-OPERATIONAL, the whole
configuration again, NMT start) while the rest of the rig stays stopped.
:meth:`CanopenMaster.reset_faults` waits for it and then clears the fault, so
the rig comes back without a restart. A recovery that fails keeps its reason
(``link.config_error``); the next ``reset_faults()`` tries once more and
raises that reason if it fails again.

The thread is started by the master after boot and stopped (joined) when the
master closes; nothing else starts threads here.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable

from visurf.errors import DeviceError, VisurfError

from ._asyncio_bridge import NodeLocks
from ._boot import recover
from ._link import NodeLink
from ._rigmodel import RigConfig

logger = logging.getLogger(__name__)


class Recovery:
    """One worker thread re-configuring the nodes it is asked to (see the module).

    Args:
        rig: the validated rig.
        locks: the master's per-node SDO locks.
        on_warnings: called with a node's configuration warnings after it recovered.
    """

    def __init__(
        self,
        rig: RigConfig,
        locks: NodeLocks,
        on_warnings: Callable[[NodeLink, list[str]], None] | None = None,
    ) -> None:
        self.rig = rig
        self.locks = locks
        self.on_warnings = on_warnings
        self._queue: collections.deque[NodeLink] = collections.deque()
        self._busy: NodeLink | None = None
        self._condition = threading.Condition()
        self._stopping = False
        self._thread: threading.Thread | None = None
        self.recovered = 0

    def start(self) -> None:
        """Start the worker thread (idempotent)."""
        if self._thread is not None:
            return
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="visurf-recovery", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the worker after the node it is on, and join it (idempotent)."""
        with self._condition:
            self._stopping = True
            self._queue.clear()
            self._condition.notify_all()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    def request(self, link: NodeLink) -> None:
        """Re-configure ``link`` soon (any thread; a node already queued or running is not added)."""
        with self._condition:
            if self._stopping or link is self._busy or link in self._queue:
                return
            self._queue.append(link)
            self._condition.notify_all()

    def idle(self) -> bool:
        """Whether no node is queued or being re-configured."""
        with self._condition:
            return not self._queue and self._busy is None

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until :meth:`idle` or ``timeout_s``; returns whether idle."""
        with self._condition:
            return self._condition.wait_for(
                lambda: not self._queue and self._busy is None, timeout_s
            )

    def _run(self) -> None:
        while True:
            with self._condition:
                self._condition.wait_for(lambda: self._stopping or bool(self._queue))
                if self._stopping:
                    return
                link = self._busy = self._queue.popleft()
            try:
                self._recover(link)
            finally:
                with self._condition:
                    self._busy = None
                    self._condition.notify_all()

    def _recover(self, link: NodeLink) -> None:
        logger.warning("re-configuring node %s", link.where())
        try:
            warnings = recover(self.rig, link, self.locks)
        except (VisurfError, OSError, RuntimeError) as err:
            link.config_error = f"{type(err).__name__}: {err}"
            logger.error("node %s could not be re-configured: %s", link.where(), err)
            return
        except Exception as err:  # a bug: keep the thread alive, keep the reason
            link.config_error = f"{type(err).__name__}: {err}"
            logger.exception("node %s: re-configuration failed", link.where())
            return
        link.config_error = ""
        link.needs_config = False
        self.recovered += 1
        if self.on_warnings is not None and warnings:
            self.on_warnings(link, warnings)


def recovery_error(links: list[NodeLink]) -> DeviceError | None:
    """The error ``reset_faults`` raises for nodes still not configured, or None."""
    failed = [link for link in links if link.needs_config]
    if not failed:
        return None
    reasons = "; ".join(
        f"{link.where()}: {link.config_error or 'not re-configured yet'}" for link in failed
    )
    return DeviceError(f"the fault stays: node re-configuration failed ({reasons})")
