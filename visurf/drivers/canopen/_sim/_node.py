"""A canopen ``LocalNode`` completed into a CANopen slave that runs PDOs.

canopen's ``LocalNode`` answers SDO and NMT and produces heartbeats, but it does
not consume SYNC, send TPDOs on SYNC, copy RPDO data into its object dictionary,
honour a PDO remap written by the master, or ignore PDOs outside OPERATIONAL.
:class:`SimNode` adds exactly that. Process values live in :attr:`SimNode.values`
(plain ints keyed by ``(index, subindex)``) and are served to SDO reads through
a read callback, so SDO and PDO see the same data.

All methods run on the sim network's Notifier thread unless said otherwise.
"""

from __future__ import annotations

import logging
import struct
import threading

import canopen
from canopen import objectdictionary
from canopen.sdo import SdoAbortedError

from .. import _od
from .._eds import od_variable, struct_format
from .._frames import RateLimitedLog
from ._sdo import SimSdoServer

logger = logging.getLogger(__name__)

ABORT_CANNOT_MAP = 0x06040041
ABORT_PDO_TOO_LONG = 0x06040042
ABORT_DEVICE_STATE = 0x08000022
#: EMCY codes of CiA 301 for an RPDO of the wrong length.
EMCY_PDO_LENGTH_ERROR = 0x8210
EMCY_PDO_LENGTH_EXCEEDED = 0x8220
#: Error register bit 4: communication error (CiA 301, object 0x1001).
ERROR_REGISTER_COMMUNICATION = 0x11

#: NMT state name (as canopen reports it) -> the state byte a heartbeat carries.
_NMT_STATE_CODES = {name: code for code, name in canopen.nmt.NMT_STATES.items()}
_NMT_RESET_NODE = 0x81
_NMT_RESET_COMMUNICATION = 0x82
_NMT_START = 0x01


def _bounds(var: objectdictionary.ODVariable) -> tuple[int, int]:
    """The integer range of a mappable variable's data type."""
    if var.data_type == objectdictionary.BOOLEAN:
        return 0, 1
    bits = len(var)
    if var.data_type in objectdictionary.SIGNED_TYPES:
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return 0, (1 << bits) - 1


class _Pdo:
    """One active PDO of the node: COB-ID, transmission type, objects, codec."""

    __slots__ = ("bounds", "cob_id", "codec", "objects", "sync_count", "transmission_type")

    def __init__(
        self,
        cob_id: int,
        transmission_type: int,
        objects: list[tuple[int, int]],
        fmt: str,
        bounds: list[tuple[int, int]],
    ) -> None:
        self.cob_id = cob_id
        self.transmission_type = transmission_type
        self.objects = objects
        self.codec = struct.Struct(fmt)
        self.bounds = bounds  # (low, high) of each object's data type, for saturation
        self.sync_count = 0


class SimNode:
    """A simulated CANopen slave on a sim network.

    Subclasses override :meth:`on_rpdo` (new RPDO values arrived) and
    :meth:`on_reset` (application reset); the rig calls :meth:`send_tpdos` after
    stepping the node on SYNC.

    Args:
        name: the node's rig-file name.
        node_id: CANopen node id.
        od: its object dictionary (imported from its EDS).
        process_objects: objects whose values live in :attr:`values` (mapped data).
    """

    def __init__(
        self,
        name: str,
        node_id: int,
        od: objectdictionary.ObjectDictionary,
        process_objects: list[tuple[int, int]],
    ) -> None:
        self.name = name
        self.node_id = node_id
        self.local = canopen.LocalNode(node_id, od)
        self.local.sdo = SimSdoServer(
            self.local, node_id
        )  # answers malformed requests, never raises
        self.od = od
        self.values: dict[tuple[int, int], int] = {obj: 0 for obj in process_objects}
        self.lock = threading.RLock()
        self.rpdos: list[_Pdo] = []
        self.tpdos: list[_Pdo] = []
        self.network: canopen.Network | None = None
        self.silent = False
        self.drop_tpdo_frames = 0
        #: While True the node's heartbeats go out on SYNCs (:meth:`beat_on_sync`),
        #: not on canopen's wall-clock timer: simulated time (see ``SimRig.start_lockstep``).
        self.beats_on_sync = False
        self._log = RateLimitedLog(logger)
        self.local.add_read_callback(self._on_read)
        self.local.add_write_callback(self._on_write)

    # -- wiring -----------------------------------------------------------------

    def attach(self, network: canopen.Network) -> None:
        """Put the node on ``network`` and power it on (boot-up, PRE-OPERATIONAL)."""
        self.network = network
        network.add_node(self.local)
        network.subscribe(_od.NMT_BROADCAST_ID, self._on_nmt)
        self._boot()

    def detach(self) -> None:
        """Stop heartbeats and leave the network (from any thread)."""
        self.local.nmt.stop_heartbeat()
        if self.network is not None:
            self._unsubscribe_rpdos()
            self.network.unsubscribe(_od.NMT_BROADCAST_ID, self._on_nmt)
            if not self.silent:
                self.local.remove_network()
            self.network = None

    @property
    def operational(self) -> bool:
        """Whether the node is in NMT OPERATIONAL (only then PDOs count)."""
        return self.local.nmt.state == "OPERATIONAL"

    def clock_heartbeats_by_sync(self, on: bool) -> None:
        """Produce heartbeats on SYNCs (``on``) or on canopen's wall-clock timer again."""
        with self.lock:
            self.beats_on_sync = on
            self.local.nmt.stop_heartbeat()
            if not on and not self.silent and self.network is not None:
                self.local.nmt.start_heartbeat(self._read_int(_od.PRODUCER_HEARTBEAT_TIME, 0))

    def beat_on_sync(self, sync_count: int, cycle_s: float) -> None:
        """Send the heartbeat if SYNC number ``sync_count`` completes its producer time.

        The producer time (0x1017) counts in SYNC periods of ``cycle_s``: every
        ``round(time / cycle_s)``-th SYNC (at least every one) carries a beat.
        """
        network = self.network
        if not self.beats_on_sync or self.silent or network is None:
            return
        period_ms = self._read_int(_od.PRODUCER_HEARTBEAT_TIME, 0)
        if period_ms <= 0:
            return
        every = max(1, round(period_ms / 1000.0 / cycle_s))
        if sync_count % every == 0:
            state = _NMT_STATE_CODES[self.local.nmt.state]
            network.send_message(_od.HEARTBEAT_BASE_ID + self.node_id, bytes([state]))

    def go_silent(self) -> None:
        """Fault injection: stop heartbeat, PDOs and SDO answers, as if unpowered."""
        with self.lock:
            self.silent = True
            self.local.nmt.stop_heartbeat()
            if self.network is not None:
                self._unsubscribe_rpdos()
                self.network.unsubscribe(self.local.sdo.rx_cobid, self.local.sdo.on_request)
                self.network.unsubscribe(_od.NMT_BROADCAST_ID, self.local.nmt.on_command)

    # -- NMT --------------------------------------------------------------------

    def _boot(self) -> None:
        if self.network is None:
            return
        self.network.send_message(_od.HEARTBEAT_BASE_ID + self.node_id, b"\x00")
        self.local.nmt.send_command(0x80)  # INITIALISING -> PRE-OPERATIONAL, heartbeat from 0x1017
        if self.beats_on_sync:  # ... but on SYNCs, not on canopen's timer
            self.local.nmt.stop_heartbeat()

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self.silent or len(data) != 2:  # CiA 301: an NMT frame has exactly 2 bytes
            return
        command, target = data[0], data[1]
        if target not in (0, self.node_id):
            return
        if command in (_NMT_RESET_NODE, _NMT_RESET_COMMUNICATION):
            with self.lock:
                self.local.nmt.stop_heartbeat()
                self._unsubscribe_rpdos()
                self.rpdos, self.tpdos = [], []
                self._reset_communication()
                if command == _NMT_RESET_NODE:
                    self.on_reset()
            self._boot()
        elif command == _NMT_START:
            with self.lock:
                self._load_pdos()
        elif self.network is not None:
            with self.lock:
                self._unsubscribe_rpdos()

    def _reset_communication(self) -> None:
        for index in list(self.local.data_store):
            if 0x1000 <= index <= 0x1FFF:
                del self.local.data_store[index]

    def on_reset(self) -> None:
        """Application reset (NMT reset node). Subclasses restore their state."""

    # -- SDO hooks --------------------------------------------------------------

    def _on_read(self, index: int, subindex: int, od: objectdictionary.ODVariable) -> int | None:
        value = self.values.get((index, subindex))
        return None if value is None else value

    def _on_write(
        self, index: int, subindex: int, od: objectdictionary.ODVariable, data: bytes
    ) -> None:
        if (index, subindex) in self.values:
            self.values[(index, subindex)] = int(od.decode_raw(data))  # type: ignore[arg-type]
            return
        is_map = 0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF
        if not is_map:
            return
        comm = index - 0x200
        cob = self._read_int(comm, 1)
        if not cob & _od.COB_ID_INVALID:
            # CiA 301: the mapping may change only while the PDO is invalid.
            raise SdoAbortedError(ABORT_DEVICE_STATE)
        value = int(od.decode_raw(data))  # type: ignore[arg-type]
        if subindex == 0:
            total = sum(self._read_int(index, s) & 0xFF for s in range(1, value + 1))
            if total > 64:
                raise SdoAbortedError(ABORT_PDO_TOO_LONG)
            return
        target = (value >> 16, (value >> 8) & 0xFF)
        var = self._variable(*target)
        if var is None or not var.pdo_mappable or len(var) != (value & 0xFF):
            raise SdoAbortedError(ABORT_CANNOT_MAP)
        receive = index < 0x1A00
        if (receive and not var.writable) or (not receive and not var.readable):
            raise SdoAbortedError(ABORT_CANNOT_MAP)

    def _variable(self, index: int, subindex: int) -> objectdictionary.ODVariable | None:
        return od_variable(self.od, index, subindex)

    def _read_int(self, index: int, subindex: int) -> int:
        var = self._variable(index, subindex)
        if var is None:
            return 0
        return int(var.decode_raw(self.local.get_data(index, subindex)))  # type: ignore[arg-type]

    # -- PDO --------------------------------------------------------------------

    def _load_pdos(self) -> None:
        """Build the active PDOs from the object dictionary (the master's remap)."""
        self._unsubscribe_rpdos()
        self.rpdos = self._pdos_from_od(_od.RPDO_COMM_BASE)
        self.tpdos = self._pdos_from_od(_od.TPDO_COMM_BASE)
        if self.network is not None:
            for pdo in self.rpdos:
                self.network.subscribe(pdo.cob_id, self._on_rpdo_frame)
        logger.debug("%s: %d RPDO, %d TPDO active", self.name, len(self.rpdos), len(self.tpdos))

    def _pdos_from_od(self, comm_base: int) -> list[_Pdo]:
        pdos = []
        for n in range(4):
            comm = comm_base + n
            if comm not in self.od:
                continue
            cob = self._read_int(comm, 1)
            if cob & _od.COB_ID_INVALID:
                continue
            mapping = comm + 0x200
            count = self._read_int(mapping, 0)
            objects = []
            bounds = []
            fmt = "<"
            for s in range(1, count + 1):
                entry = self._read_int(mapping, s)
                obj = (entry >> 16, (entry >> 8) & 0xFF)
                var = self._variable(*obj)
                if var is None:
                    continue
                objects.append(obj)
                bounds.append(_bounds(var))
                fmt += struct_format(var)
                self.values.setdefault(obj, 0)
            pdos.append(_Pdo(cob & 0x7FF, self._read_int(comm, 2), objects, fmt, bounds))
        return pdos

    def _unsubscribe_rpdos(self) -> None:
        if self.network is None:
            return
        for pdo in self.rpdos:
            subscribers = self.network.subscribers.get(pdo.cob_id, [])
            if self._on_rpdo_frame in subscribers:
                self.network.unsubscribe(pdo.cob_id, self._on_rpdo_frame)

    def _on_rpdo_frame(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """An RPDO arrived. CiA 301: one shorter than mapped is not processed and
        raises EMCY 0x8210; from a longer one the mapped bytes are taken and
        EMCY 0x8220 is sent."""
        if self.silent or not self.operational:
            return
        with self.lock:
            for pdo in self.rpdos:
                if pdo.cob_id != can_id:
                    continue
                size = pdo.codec.size
                if len(data) != size:
                    self._log.log(
                        logging.INFO,
                        ("rpdo", can_id),
                        "%s: RPDO 0x%03X with %d bytes, %d mapped: EMCY",
                        self.name,
                        can_id,
                        len(data),
                        size,
                    )
                    short = len(data) < size
                    self.send_emcy(
                        EMCY_PDO_LENGTH_ERROR if short else EMCY_PDO_LENGTH_EXCEEDED,
                        ERROR_REGISTER_COMMUNICATION,
                    )
                    if short:
                        continue
                for obj, value in zip(pdo.objects, pdo.codec.unpack_from(data), strict=True):
                    self.values[obj] = int(value)
                self.on_rpdo()

    def on_rpdo(self) -> None:
        """New RPDO values are in :attr:`values`. Subclasses react (e.g. controlword)."""

    def send_tpdos(self) -> None:
        """Send the TPDOs due at this SYNC (transmission types 1..240: every n-th SYNC)."""
        if self.silent or not self.operational or self.network is None:
            return
        for pdo in self.tpdos:
            if not 1 <= pdo.transmission_type <= 240:
                continue
            pdo.sync_count += 1
            if pdo.sync_count < pdo.transmission_type:
                continue
            pdo.sync_count = 0
            if self.drop_tpdo_frames > 0:
                self.drop_tpdo_frames -= 1
                continue
            values = self.values
            data = pdo.codec.pack(
                *(
                    max(low, min(high, values[obj]))
                    for obj, (low, high) in zip(pdo.objects, pdo.bounds, strict=True)
                )
            )
            self.network.send_message(pdo.cob_id, data)

    def send_emcy(self, code: int, register: int = 0x01, data: bytes = b"") -> None:
        """Send an EMCY frame (from any thread)."""
        if self.network is not None and not self.silent:
            self.local.emcy.send(code, register, data.ljust(5, b"\x00")[:5])
