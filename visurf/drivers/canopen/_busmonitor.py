"""The master's watch on its buses: malformed frames and frames it did not send.

A :class:`BusMonitor` listens on every network of the master (on whichever
thread read the frame: a Notifier thread, or the cycle thread in direct
receive). What it sees and what it does:

* **Malformed frames** (see :mod:`._frames`), counted per service. A malformed
  EMCY of one of the rig's nodes is that node's emergency, as CiA 301 means
  EMCY: the rig is quick-stopped. Malformed heartbeats, SDO answers and NMT
  frames are dropped (a node whose heartbeats are all malformed is lost at
  its consumer time, an SDO whose answer is malformed times out).
* **SYNC frames** on the master's buses: the master never receives its own,
  so each one came from another producer (a second master, a node with SYNC
  production on in 0x1005). They step every drive's cycle; they are counted
  and reported with when they started, their rate and a guess at the source,
  and quick-stop the rig when the rig file says ``foreign_sync: quick_stop``.
* **NMT commands** from another master: one that takes a node of the rig out
  of OPERATIONAL (stop, pre-operational, reset) quick-stops the rig at once.
  A node outside OPERATIONAL takes no RPDO, so the quick stop would not reach
  it: after a stop or pre-operational the master starts those nodes again at
  once (as a CiA 302 NMT master restarts a node found in the wrong state), so
  the quick-stop controlword is taken at the next SYNC. After a reset the node
  boots with its default PDOs and its power-on (disabled) drive state; it is
  not restarted. A start is reported.
* **Frames on the master's RPDO COB-IDs**: somebody else is commanding the
  drives; the rig is quick-stopped.
* **Error frames** from the interface: counted (by the network) and reported.
* **TPDOs of the wrong length** (reported by the cycle engine): counted; the
  engine does not take them as fresh data, so a node sending only those is
  silent to the stale-data check.

Faults go to :meth:`CycleEngine.trip <._cycle.CycleEngine.trip>`, so the
quick-stop controlword is in the next cycle's RPDOs (or in this one's, when the
frame was read on the cycle thread before the RPDOs went out).
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import canopen

from visurf.errors import BusConflictError, DeviceError, EmergencyError

from . import _od
from ._frames import MalformedFrame, RateLimitedLog, Service

logger = logging.getLogger(__name__)

#: NMT command specifiers (CiA 301) and their names.
NMT_COMMANDS = {
    0x01: "start",
    0x02: "stop",
    0x80: "enter pre-operational",
    0x81: "reset node",
    0x82: "reset communication",
}
#: Commands that take a node out of OPERATIONAL.
_NMT_LEAVES_OPERATIONAL = frozenset({0x02, 0x80, 0x81, 0x82})
#: Of those, the ones after which a node keeps its configuration (not the resets).
_NMT_RESTARTABLE = frozenset({0x02, 0x80})
_NMT_START = 0x01
#: SYNC inter-arrival times kept for the rate estimate.
_SYNC_INTERVALS = 32
#: A foreign SYNC rate within this fraction of the master's is "the same rate".
_SAME_RATE = 0.05


@dataclass(frozen=True, slots=True)
class ForeignSync:
    """SYNC frames seen on one bus that the master did not send.

    Attributes:
        bus: the bus's rig-file name.
        count: how many so far.
        first_seen_s: monotonic time of the first one, s.
        first_cycle: the master's cycle count when the first one came.
        rate_hz: their rate from the recent inter-arrival times (0 until two came).
        with_counter: whether they carry a SYNC counter byte.
    """

    bus: str
    count: int
    first_seen_s: float
    first_cycle: int
    rate_hz: float
    with_counter: bool

    def describe(self, master_hz: float) -> str:
        """One line: count, since when, rate, and a guess at the producer."""
        if self.rate_hz and abs(self.rate_hz - master_hz) <= _SAME_RATE * master_hz:
            guess = "at this master's own rate: likely a second master running the same rig"
        elif self.with_counter:
            guess = "with a SYNC counter: a node or master with 0x1019 set"
        else:
            guess = "a node with SYNC production on (0x1005 bit 30) or a second master"
        rate = f"~{self.rate_hz:.0f} Hz" if self.rate_hz else "rate unknown yet"
        return (
            f"bus {self.bus}: {self.count} SYNC frame(s) this master did not send, since cycle "
            f"{self.first_cycle} ({rate}); another SYNC producer, {guess}. They step the drives' "
            "cycles too: find and stop it"
        )


class _SyncWatch:
    __slots__ = ("count", "first_cycle", "first_s", "intervals", "last_s", "with_counter")

    def __init__(self, now_s: float, cycle: int, with_counter: bool) -> None:
        self.count = 0
        self.first_s = now_s
        self.first_cycle = cycle
        self.last_s = now_s
        self.with_counter = with_counter
        self.intervals: collections.deque[float] = collections.deque(maxlen=_SYNC_INTERVALS)


class BusMonitor:
    """See the module docstring.

    Args:
        node_names: the rig's node names by (bus name, node id).
        rpdo_owner: the rig's RPDO COB-IDs by (bus name, cob id) -> node name.
        trip: latches a fault and quick-stops (the engine's ``trip``).
        cycle_count: the master's cycle count now (for "since cycle N").
        cycle_hz: the master's cycle rate, for the source guess.
        foreign_sync: ``"warn"`` or ``"quick_stop"`` (the rig file's setting).
    """

    def __init__(
        self,
        node_names: dict[tuple[str, int], str],
        rpdo_owner: dict[tuple[str, int], str],
        trip: Callable[[DeviceError], None],
        cycle_count: Callable[[], int],
        *,
        cycle_hz: float,
        foreign_sync: str = "warn",
    ) -> None:
        self._names = node_names
        self._rpdo_owner = rpdo_owner
        self._trip = trip
        self._cycle_count = cycle_count
        self.cycle_hz = cycle_hz
        self.foreign_sync_reaction = foreign_sync
        self._lock = threading.Lock()
        self._log = RateLimitedLog(logger)
        self.malformed: collections.Counter[Service] = collections.Counter()
        self.foreign_nmt = 0
        self.foreign_rpdo = 0
        self._syncs: dict[str, _SyncWatch] = {}
        self._notes: dict[str, str] = {}
        self._pending: collections.deque[DeviceError] = collections.deque()
        self._networks: list[canopen.Network] = []
        self._by_bus: dict[str, canopen.Network] = {}
        self._version = 0  # bumped on every change, for the warnings() cache
        self._cached: tuple[tuple[int, int], tuple[str, ...]] = ((0, 0), ())
        self._subscriptions: list[tuple[canopen.Network, int, Callable[..., None]]] = []

    # -- wiring ---------------------------------------------------------------------

    def attach(self, networks: Sequence[canopen.Network]) -> None:
        """Listen on ``networks`` (their malformed frames too, on a GuardedNetwork)."""
        for network in networks:
            bus = getattr(network, "name", "?")
            self._networks.append(network)
            self._by_bus[bus] = network
            listeners = getattr(network, "malformed_listeners", None)
            if listeners is not None:
                listeners.append(self.on_malformed)
            ids = [(_od.SYNC_ID, self.on_sync), (_od.NMT_BROADCAST_ID, self.on_nmt)]
            ids += [(cob, self.on_rpdo) for (b, cob) in self._rpdo_owner if b == bus]
            for can_id, handler in ids:
                callback = self._bus_handler(bus, handler)
                network.subscribe(can_id, callback)
                self._subscriptions.append((network, can_id, callback))

    def detach(self) -> None:
        """Stop listening (the networks are closing)."""
        for network, can_id, callback in self._subscriptions:
            if callback in network.subscribers.get(can_id, ()):
                network.unsubscribe(can_id, callback)
        for network in self._networks:
            listeners = getattr(network, "malformed_listeners", [])
            if self.on_malformed in listeners:
                listeners.remove(self.on_malformed)
        self._subscriptions.clear()
        self._networks.clear()
        self._by_bus.clear()

    @staticmethod
    def _bus_handler(
        bus: str, handler: Callable[[str, int, bytes], None]
    ) -> Callable[[int, bytearray, float], None]:
        def on_frame(can_id: int, data: bytearray, timestamp: float) -> None:
            handler(bus, can_id, bytes(data))

        return on_frame

    # -- what the cycle reads -------------------------------------------------------

    def drain_faults(self) -> list[DeviceError]:
        """Faults of the rig's nodes found on the bus since the last call (EMCY kind)."""
        out = []
        while self._pending:
            out.append(self._pending.popleft())
        return out

    @property
    def malformed_total(self) -> int:
        """Malformed frames seen on every bus."""
        return sum(self.malformed.values())

    def warnings(self) -> tuple[str, ...]:
        """What the monitor has seen that an operator should know, one line each.

        Cheap when nothing changed (the device node asks every cycle).
        """
        errors = sum(getattr(n, "error_frames", 0) for n in self._networks)
        key = (self._version, errors)
        if key == self._cached[0]:
            return self._cached[1]
        lines = [s.describe(self.cycle_hz) for s in self.foreign_syncs()]
        with self._lock:
            lines.extend(self._notes.values())
            malformed = sorted(self.malformed.items(), key=lambda item: item[0].value)
        if malformed:
            kinds = ", ".join(f"{n} {service.value}" for service, n in malformed)
            lines.append(f"malformed frames ignored: {kinds}")
        if errors:
            lines.append(f"{errors} CAN error frame(s) reported by the interface")
        self._cached = (key, tuple(lines))
        return self._cached[1]

    def foreign_syncs(self) -> list[ForeignSync]:
        """Per bus, the SYNC frames this master did not send."""
        with self._lock:
            return [
                ForeignSync(
                    bus, w.count, w.first_s, w.first_cycle, _rate(w.intervals), w.with_counter
                )
                for bus, w in self._syncs.items()
            ]

    # -- frame handlers (any thread) ------------------------------------------------

    def on_malformed(self, frame: MalformedFrame) -> None:
        """A frame broke its rule (see :class:`~._network.GuardedNetwork`)."""
        with self._lock:
            self.malformed[frame.service] += 1
            self._version += 1
        if frame.service is Service.SYNC:
            self.on_sync(frame.bus, frame.can_id, frame.data)
            return
        node = self._names.get((frame.bus, frame.node_id))
        if frame.service is Service.EMCY and node is not None:
            self._pending.append(
                EmergencyError(
                    f"node {node} sent a malformed EMCY ({frame.describe()}); treated as an "
                    "emergency of that node"
                )
            )

    def on_sync(self, bus: str, can_id: int, data: bytes) -> None:
        """A SYNC frame this master did not send."""
        now = time.monotonic()
        with self._lock:
            watch = self._syncs.get(bus)
            first = watch is None
            if watch is None:
                watch = self._syncs[bus] = _SyncWatch(now, self._cycle_count(), len(data) == 1)
            else:
                watch.intervals.append(now - watch.last_s)
            watch.count += 1
            watch.last_s = now
            watch.with_counter = watch.with_counter or len(data) == 1
            self._version += 1
            report = ForeignSync(
                bus,
                watch.count,
                watch.first_s,
                watch.first_cycle,
                _rate(watch.intervals),
                watch.with_counter,
            )
        line = report.describe(self.cycle_hz)
        if first:
            logger.warning("%s", line)
        else:
            self._log.log(logging.WARNING, ("sync", bus), "%s", line)
        if self.foreign_sync_reaction == "quick_stop":
            self._trip(BusConflictError(f"{line} (rig.foreign_sync: quick_stop)"))

    def on_nmt(self, bus: str, can_id: int, data: bytes) -> None:
        """An NMT command this master did not send (it never receives its own)."""
        command, target = data[0], data[1]
        name = NMT_COMMANDS.get(command)
        if name is None:
            with self._lock:
                self.malformed[Service.NMT] += 1
                self._version += 1
            self._log.log(
                logging.WARNING,
                ("nmt", bus, command),
                "bus %s: NMT frame with unknown command 0x%02X (node %d); ignored",
                bus,
                command,
                target,
            )
            return
        ours = [n for (b, i), n in self._names.items() if b == bus and target in (0, i)]
        if not ours:
            return  # a node that is not the rig's
        with self._lock:
            self.foreign_nmt += 1
        who = "every node" if target == 0 else f"node {ours[0]}"
        line = f"bus {bus}: an NMT {name} for {who} that this master did not send"
        if command in _NMT_LEAVES_OPERATIONAL:
            restart = command in _NMT_RESTARTABLE
            self._trip(
                BusConflictError(
                    f"{line}: another master is on the bus"
                    + ("; restarted them to take the quick stop" if restart else "")
                )
            )
            network = self._by_bus.get(bus)
            if restart and network is not None:
                try:
                    network.send_message(_od.NMT_BROADCAST_ID, bytes([_NMT_START, target]))
                except Exception as err:  # the bus failed: the cycle trips on it as well
                    logger.error("bus %s: cannot restart the nodes: %s", bus, err)
        else:
            with self._lock:
                self._notes[f"nmt:{bus}:{target}"] = f"{line} (another master is on the bus)"
                self._version += 1
            self._log.log(logging.WARNING, ("nmt", bus, command, target), "%s", line)

    def on_rpdo(self, bus: str, can_id: int, data: bytes) -> None:
        """A frame on one of the master's RPDO COB-IDs: somebody else commands a drive."""
        node = self._rpdo_owner.get((bus, can_id), "?")
        with self._lock:
            self.foreign_rpdo += 1
        self._trip(
            BusConflictError(
                f"bus {bus}: a frame on RPDO 0x{can_id:03X} of {node} that this master did not "
                f"send ({len(data)} bytes {data.hex()}): another device is commanding the drive"
            )
        )

    def on_bad_pdo(self, bus: str, can_id: int, data: bytes, size: int) -> None:
        """A TPDO whose length is not its mapping's (the engine drops it)."""
        with self._lock:
            self.malformed[Service.PDO] += 1
            self._version += 1
        self._log.log(
            logging.WARNING,
            ("pdo", bus, can_id),
            "bus %s: TPDO 0x%03X with %d data bytes (%s), expected %d as mapped; not used, "
            "the node counts as silent for it",
            bus,
            can_id,
            len(data),
            data.hex() or "none",
            size,
        )


def _rate(intervals: collections.deque[float]) -> float:
    if not intervals:
        return 0.0
    mean = sum(intervals) / len(intervals)
    return 1.0 / mean if mean > 0 else 0.0
