"""What a frame on each CAN id must look like (CiA 301's predefined connection set).

Every frame a :class:`~._network.GuardedNetwork` receives is checked here before
canopen's handlers see it: canopen unpacks EMCY, heartbeat, NMT and SDO frames
with ``struct`` and raises on any frame shorter than its protocol says, in
whichever thread read the bus (a Notifier thread, or the cycle thread itself).
A frame that breaks its rule never reaches a handler; it is reported as a
:class:`MalformedFrame` instead, and the listener decides what it means (the
master treats a malformed EMCY as an emergency, for instance).

The rules, by COB-ID (11-bit identifiers; 29-bit ones are not CANopen's):

=================  ===========  =============================================
COB-ID             service      data length (bytes)
=================  ===========  =============================================
0x000              NMT          2 (command, node id)
0x080              SYNC         0, or 1 with a SYNC counter (0x1019)
0x081..0x0FF       EMCY         8
0x100              TIME         6
0x181..0x57F       PDO          as mapped; checked by the PDO's consumer
0x581..0x5FF       SDO (tx)     8
0x601..0x67F       SDO (rx)     8
0x701..0x77F       heartbeat    1 (boot-up and NMT state)
0x7E4, 0x7E5       LSS          8
=================  ===========  =============================================

Ids outside these ranges have no rule (nobody subscribes to them).
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from dataclasses import dataclass

from ._od import EMCY_BASE_ID, HEARTBEAT_BASE_ID, NMT_BROADCAST_ID, SYNC_ID

TIME_ID = 0x100
SDO_TX_BASE_ID = 0x580
SDO_RX_BASE_ID = 0x600
LSS_IDS = (0x7E4, 0x7E5)
#: Highest 11-bit identifier.
MAX_STANDARD_ID = 0x7FF


class Service(enum.Enum):
    """The CANopen service a COB-ID belongs to in the predefined connection set."""

    NMT = "NMT"
    SYNC = "SYNC"
    EMCY = "EMCY"
    TIME = "TIME"
    PDO = "PDO"
    SDO_TX = "SDO response"
    SDO_RX = "SDO request"
    HEARTBEAT = "heartbeat"
    LSS = "LSS"


@dataclass(frozen=True, slots=True)
class FrameRule:
    """The data lengths allowed on one COB-ID, and which service and node it is.

    Attributes:
        service: the service.
        node_id: the node the id belongs to (EMCY, SDO, heartbeat), else 0.
        lengths: the allowed data lengths, bytes.
    """

    service: Service
    node_id: int
    lengths: frozenset[int]

    def expected(self) -> str:
        """The allowed lengths as words, for messages (``"8 bytes"``, ``"0 or 1 bytes"``)."""
        lengths = sorted(self.lengths)
        unit = "byte" if lengths == [1] else "bytes"
        return " or ".join(str(n) for n in lengths) + f" {unit}"


def _rule_table() -> tuple[FrameRule | None, ...]:
    table: list[FrameRule | None] = [None] * (MAX_STANDARD_ID + 1)

    def put(can_id: int, service: Service, node_id: int, *lengths: int) -> None:
        table[can_id] = FrameRule(service, node_id, frozenset(lengths))

    put(NMT_BROADCAST_ID, Service.NMT, 0, 2)
    put(SYNC_ID, Service.SYNC, 0, 0, 1)
    put(TIME_ID, Service.TIME, 0, 6)
    for node_id in range(1, 128):
        put(EMCY_BASE_ID + node_id, Service.EMCY, node_id, 8)
        put(SDO_TX_BASE_ID + node_id, Service.SDO_TX, node_id, 8)
        put(SDO_RX_BASE_ID + node_id, Service.SDO_RX, node_id, 8)
        put(HEARTBEAT_BASE_ID + node_id, Service.HEARTBEAT, node_id, 1)
    for can_id in LSS_IDS:
        put(can_id, Service.LSS, 0, 8)
    return tuple(table)


_RULES = _rule_table()


def frame_rule(can_id: int) -> FrameRule | None:
    """The rule for ``can_id``, or None (PDO range, unused ids, 29-bit ids)."""
    if 0 <= can_id <= MAX_STANDARD_ID:
        return _RULES[can_id]
    return None


@dataclass(frozen=True, slots=True)
class MalformedFrame:
    """A received frame that broke its rule and was not handed to canopen.

    Attributes:
        bus: the bus's rig-file name.
        can_id: the frame's COB-ID.
        data: a copy of its data.
        service: the service the id belongs to.
        node_id: the node the id belongs to (0 for NMT, SYNC, TIME, LSS).
        expected: the lengths the rule allows, as words.
    """

    bus: str
    can_id: int
    data: bytes
    service: Service
    node_id: int
    expected: str

    def describe(self) -> str:
        """One line for logs and status: id, service, length, what was expected."""
        node = f" of node {self.node_id}" if self.node_id else ""
        return (
            f"bus {self.bus}: {self.service.value} frame 0x{self.can_id:03X}{node} with "
            f"{len(self.data)} data bytes ({self.data.hex() or 'none'}), expected {self.expected}"
        )


class RateLimitedLog:
    """Logs at most one line per key and interval, counting what it held back.

    Bus trouble comes in bursts (a babbling node, a fuzzer): one line per frame
    would flood the log and cost the thread that reads the bus. Thread-safe.

    Args:
        logger: where the lines go.
        interval_s: the shortest time between two lines of one key, s.
    """

    def __init__(self, logger: logging.Logger, interval_s: float = 1.0) -> None:
        self._logger = logger
        self.interval_s = interval_s
        self._lock = threading.Lock()
        self._last: dict[object, tuple[float, int]] = {}

    def log(
        self, level: int, key: object, message: str, *args: object, exc_info: bool = False
    ) -> None:
        """Log ``message % args`` unless ``key`` was logged less than an interval ago.

        Returns without logging (counting the line) inside the interval.
        """
        now = time.monotonic()
        with self._lock:
            last_s, held = self._last.get(key, (-float("inf"), 0))
            if now - last_s < self.interval_s:
                self._last[key] = (last_s, held + 1)
                return
            self._last[key] = (now, 0)
        if held:
            message += " (and %d more like it in the last %.0f s)"
            args = (*args, held, now - last_s)
        self._logger.log(level, message, *args, exc_info=exc_info)
