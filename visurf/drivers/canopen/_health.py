"""The master's watch on its nodes, once per cycle: states, EMCY, heartbeats, resets.

:class:`NodeWatch` runs on the cycle thread inside every cycle (once the rig
is armed) and decides what each thing it sees does:

===============================================  =========================================
seen                                             reaction
===============================================  =========================================
a drive in FAULT / FAULT REACTION ACTIVE         fault (quick stop), with its last EMCY
a drive leaving OPERATION ENABLED while enabled  fault
an EMCY                                          by the node's ``emcy_reaction``: ``quick_stop``
                                                 (fault) or ``warn`` (logged, and a line on
                                                 ``/device/status``; never dropped)
a boot-up (``0x700 + id [00]``) of a node        fault :class:`~visurf.errors.NodeResetError`
                                                 naming the frame, and the node is re-configured
a heartbeat overdue                              fault :class:`~visurf.errors.HeartbeatLostError`;
                                                 when it comes back, the node is re-configured
a node out of OPERATIONAL                        fault; the node is re-configured and started
a TPDO missing ``pdo_miss_limit`` cycles         fault :class:`~visurf.errors.NodeTimeoutError`
===============================================  =========================================

For an optional node (``mandatory: false``) every fault above is a warning
instead. Re-configuring is the master's recovery worker's job (see
:mod:`._recovery`): the watch only marks the node (``needs_config``) and asks.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import canopen

from visurf.errors import (
    DeviceError,
    DriveFaultError,
    EmergencyError,
    HeartbeatLostError,
    NodeResetError,
    NodeTimeoutError,
)

from . import _od
from ._boot import nmt_state_name
from ._cia402 import State
from ._emcy import EmcyRecord
from ._frames import RateLimitedLog
from ._link import NodeLink

logger = logging.getLogger(__name__)


@dataclass(slots=True)
class _Warned:
    record: EmcyRecord
    count: int
    first_cycle: int
    last_cycle: int


class NodeWatch:
    """See the module docstring.

    Args:
        drives: the drive links in kinematic order.
        links: every node's link.
        consumer_ms: a node silent this long is lost, ms.
        pdo_miss_limit: consecutive cycles without a TPDO before a fault.
        trip: latches a fault and quick-stops (the engine's ``trip``).
        cycle_count: the master's cycle count now.
        request_recovery: asks the recovery worker to re-configure a node.
    """

    def __init__(
        self,
        drives: Sequence[NodeLink],
        links: Sequence[NodeLink],
        *,
        consumer_ms: int,
        pdo_miss_limit: int,
        trip: Callable[[DeviceError], None],
        cycle_count: Callable[[], int],
        request_recovery: Callable[[NodeLink], None] | None = None,
    ) -> None:
        self.drives = list(drives)
        self.links = list(links)
        self.consumer_s = consumer_ms / 1000.0
        self.pdo_miss_limit = pdo_miss_limit
        self._trip = trip
        self._cycle_count = cycle_count
        self.request_recovery = request_recovery
        self.misses = {link.name: 0 for link in self.links}
        self.last_emcy: dict[str, EmcyRecord] = {}
        self._emcy: collections.deque[EmcyRecord] = collections.deque()
        self._warned: dict[tuple[str, int], _Warned] = {}
        self._notes: dict[str, str] = {}
        self._lock = threading.Lock()
        self._log = RateLimitedLog(logger, interval_s=5.0)
        self.version = 0  # bumped when warnings() changes
        for link in self.links:
            link.remote.emcy.add_callback(self._emcy_callback(link.name))

    def _emcy_callback(self, name: str) -> Callable[[canopen.emcy.EmcyError], None]:
        def on_emcy(entry: canopen.emcy.EmcyError) -> None:
            self._emcy.append(EmcyRecord(name, entry.code, entry.register, bytes(entry.data)))

        return on_emcy

    # -- what status shows -----------------------------------------------------------

    def note(self, key: str, line: str | None) -> None:
        """Set (or with None clear) a standing warning line, e.g. from boot."""
        with self._lock:
            if line is None:
                self._notes.pop(key, None)
            else:
                self._notes[key] = line
            self.version += 1

    def warnings(self) -> list[str]:
        """Standing warnings, then every EMCY that was only a warning, one line each."""
        with self._lock:
            lines = list(self._notes.values())
            for warned in self._warned.values():
                times = f"{warned.count} times, cycles {warned.first_cycle}..{warned.last_cycle}"
                lines.append(
                    f"{warned.record} (a warning by its emcy_reaction; "
                    f"{times if warned.count > 1 else f'cycle {warned.first_cycle}'})"
                )
        return lines

    def clear(self) -> None:
        """Forget queued EMCY and TPDO misses (the fault was reset)."""
        self._emcy.clear()
        self.misses = dict.fromkeys(self.misses, 0)

    # -- the per-cycle check -----------------------------------------------------------

    def check(self, states: Sequence[State], enabled: bool) -> None:
        """Look at every node once (cycle thread); trips, warns and asks for recovery."""
        emergency = self._drain_emcy()  # first: a drive's FAULT names its last EMCY
        for axis, link in enumerate(self.drives):
            if not link.present or link.needs_config:
                continue
            state = states[axis]
            if state is State.FAULT or state is State.FAULT_REACTION_ACTIVE:
                last = self.last_emcy.get(link.name)
                cause = f"; last EMCY: {last}" if last else ""
                self._trip(
                    DriveFaultError(
                        f"drive {link.where()} is in {state.name}{cause}",
                        code=last.code if last else None,
                    )
                )
            elif enabled and state is not State.OPERATION_ENABLED:
                self._trip(
                    DriveFaultError(
                        f"drive {link.where()} left OPERATION_ENABLED (now {state.name})"
                    )
                )
        if emergency is not None:
            self._trip(
                EmergencyError(
                    str(emergency),
                    code=emergency.code,
                    register=emergency.register,
                    node=emergency.node,
                )
            )
        for link in self.links:
            self._check_link(link)

    def _problem(self, link: NodeLink, error: DeviceError) -> None:
        """A fault for a mandatory node, a warning for an optional one."""
        if link.mandatory:
            self._trip(error)
            return
        self.note(f"node:{link.name}", f"optional node: {error}")
        self._log.log(logging.WARNING, ("optional", link.name), "optional node: %s", error)

    def _ask(self, link: NodeLink) -> None:
        link.needs_config = True
        if self.request_recovery is not None:
            self.request_recovery(link)

    def _check_link(self, link: NodeLink) -> None:
        cycle = self._cycle_count()
        if link.bootups > link.bootups_handled:
            link.bootups_handled = link.bootups
            frame = f"0x{_od.HEARTBEAT_BASE_ID + link.config.node_id:03X} [00]"
            self._problem(
                link,
                NodeResetError(
                    f"node {link.where()} reset: its boot-up ({frame}) was on the bus at cycle "
                    f"{cycle}, so its PDOs, mode and sdo list are gone; the master re-configures "
                    "it, then reset_faults() brings the rig back"
                ),
            )
            self._ask(link)
            return
        if not link.present or link.needs_config:
            return
        silent_s = link.silent_s()
        if silent_s > self.consumer_s:
            if not link.lost:
                link.lost = True
                self._problem(
                    link,
                    HeartbeatLostError(
                        f"node {link.where()} sent no heartbeat for {1e3 * silent_s:.0f} ms "
                        f"(consumer time {1e3 * self.consumer_s:.0f} ms) and no boot-up; "
                        "check its power and cabling"
                    ),
                )
            return
        if link.lost:  # it is back: whatever it went through, configure it again
            logger.warning(
                "node %s is back (heartbeat %s); re-configuring it",
                link.where(),
                nmt_state_name(link.nmt_state),
            )
            self._ask(link)
            return
        if link.nmt_state not in (None, _od.NMT_OPERATIONAL):
            self._problem(
                link,
                DeviceError(
                    f"node {link.where()} left OPERATIONAL (now "
                    f"{nmt_state_name(link.nmt_state)}); the master starts it again"
                ),
            )
            self._ask(link)
            return
        if self.misses[link.name] >= self.pdo_miss_limit:
            self._problem(
                link,
                NodeTimeoutError(
                    f"node {link.where()} sent no TPDO for {self.misses[link.name]} cycles "
                    f"(rig.pdo_miss_limit {self.pdo_miss_limit})"
                ),
            )

    def _drain_emcy(self) -> EmcyRecord | None:
        """Record and classify the EMCY that came; returns the first that stops the rig."""
        first: EmcyRecord | None = None
        by_name = {link.name: link for link in self.links}
        while self._emcy:
            record = self._emcy.popleft()
            if record.code & 0xFF00 == 0:  # error reset / no error
                logger.info("%s (error reset)", record)
                continue
            self.last_emcy[record.node] = record
            link = by_name.get(record.node)
            reaction = link.config.emcy_reaction.reaction(record.code) if link else "quick_stop"
            if reaction == "warn":
                self._warn(record)
            else:
                first = first or record
        return first

    def _warn(self, record: EmcyRecord) -> None:
        cycle = self._cycle_count()
        key = (record.node, record.code)
        with self._lock:
            warned = self._warned.get(key)
            if warned is None:
                self._warned[key] = _Warned(record, 1, cycle, cycle)
            else:
                warned.record, warned.count, warned.last_cycle = record, warned.count + 1, cycle
            self.version += 1
        self._log.log(logging.WARNING, ("emcy", key), "%s (a warning by its emcy_reaction)", record)

    def silent_nodes(self) -> list[str]:
        """Mandatory nodes whose heartbeat is overdue or whose TPDO was missing last cycle."""
        return [
            link.where()
            for link in self.links
            if link.mandatory and (link.silent_s() > self.consumer_s or self.misses[link.name] > 0)
        ]
