"""A canopen ``LocalNode`` completed into a CANopen slave that runs PDOs.

canopen's ``LocalNode`` answers SDO and NMT and produces heartbeats, but it does
not consume SYNC, send TPDOs on SYNC, copy RPDO data into its object dictionary,
honour a PDO remap written by the master, or ignore PDOs outside OPERATIONAL.
:class:`SimNode` adds exactly that, and what CiA 301 asks of a slave besides:

* a remap is checked as the device would check it: the PDO must be invalid,
  every entry an object of the EDS that is mappable, of the right access and
  bit length, in whole units of the EDS's ``Granularity``; dummies only where
  ``[DummyUsage]`` allows them; at most 64 bits;
* a heartbeat consumer (0x1016): a producer (the master) silent past its
  consumer time is a communication error: EMCY 0x8130, error register bit 4,
  the NMT reaction of 0x1029:01, and :meth:`on_communication_error` (a drive
  applies 0x6007 there);
* the error register (0x1001) follows the EMCY sent;
* no SDO answer in NMT STOPPED; node guarding answered (RTR on 0x700 + id);
* a TPDO's inhibit time (0x18xx:03) holds it back.

Process values live in :attr:`SimNode.values` (numbers keyed by ``(index,
subindex)``) and are served to SDO reads through a read callback, so SDO and
PDO see the same data. All methods run on the sim network's Notifier thread
(or the master's clock thread in lockstep) unless said otherwise.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections.abc import Callable

import canopen
from canopen import objectdictionary
from canopen.sdo import SdoAbortedError

from .. import _od
from .._eds import Eds
from .._frames import RateLimitedLog
from .._mapping import comm_index, map_index
from .._pdo import (
    BIT_LENGTHS,
    DUMMY_INDICES,
    FRAME_BITS,
    BitCodec,
    Field,
    bit_length,
    make_codec,
    value_range,
)
from ._sdo import SimSdoServer

logger = logging.getLogger(__name__)

ABORT_CANNOT_MAP = 0x06040041
ABORT_PDO_TOO_LONG = 0x06040042
ABORT_DEVICE_STATE = 0x08000022
ABORT_VALUE_RANGE = 0x06090030
#: EMCY codes of CiA 301 for an RPDO of the wrong length, and a heartbeat lost.
EMCY_PDO_LENGTH_ERROR = 0x8210
EMCY_PDO_LENGTH_EXCEEDED = 0x8220
EMCY_HEARTBEAT_ERROR = 0x8130
#: Error register (0x1001) bits by EMCY class (CiA 301): bit 0 is every error.
ERROR_REGISTER_GENERIC = 0x01
ERROR_REGISTER_COMMUNICATION = 0x11
_REGISTER_BITS = {0x2: 0x02, 0x3: 0x04, 0x4: 0x08, 0x8: 0x10, 0xF: 0x80}

_NMT_RESET_NODE = 0x81
_NMT_RESET_COMMUNICATION = 0x82
_NMT_START = 0x01
_NMT_STOP = 0x02
_NMT_ENTER_PRE_OPERATIONAL = 0x80
#: The NMT state byte of heartbeats and node guarding, by canopen's state name.
_NMT_STATE_BYTES = {
    "INITIALISING": _od.NMT_BOOTUP,
    "STOPPED": _od.NMT_STOPPED,
    "OPERATIONAL": _od.NMT_OPERATIONAL,
    "PRE-OPERATIONAL": _od.NMT_PRE_OPERATIONAL,
}
#: 0x1029:01 reactions: 0 pre-operational (from OPERATIONAL), 1 none, 2 stopped.
_COMMUNICATION_ERROR_NMT = {0: _NMT_ENTER_PRE_OPERATIONAL, 2: _NMT_STOP}


def register_bits(code: int) -> int:
    """The error register bits an EMCY code sets (always bit 0, plus its class's)."""
    return ERROR_REGISTER_GENERIC | _REGISTER_BITS.get(code >> 12, 0)


class _Pdo:
    """One active PDO of the node: COB-ID, transmission type, fields, codec."""

    __slots__ = (
        "bounds",
        "cob_id",
        "codec",
        "inhibit_s",
        "last_sent_s",
        "objects",
        "sync_count",
        "transmission_type",
    )

    def __init__(
        self, cob_id: int, transmission_type: int, fields: list[Field], inhibit_s: float
    ) -> None:
        self.cob_id = cob_id
        self.transmission_type = transmission_type
        self.objects = [(f.index, f.subindex) for f in fields]
        self.codec: struct.Struct | BitCodec = make_codec(fields)
        # (low, high) of each field's type, for saturation; a dummy sends 0
        self.bounds = [value_range(f.data_type) or (0, 0) for f in fields]
        self.inhibit_s = inhibit_s
        self.last_sent_s = -float("inf")
        self.sync_count = 0


class SimNode:
    """A simulated CANopen slave on a sim network.

    Subclasses override :meth:`on_rpdo` (new RPDO values arrived),
    :meth:`on_reset` (application reset), :meth:`on_write` (check an SDO
    write) and :meth:`on_communication_error` (the master's heartbeat is
    lost); the rig calls :meth:`send_tpdos` after stepping the node on SYNC.

    Args:
        name: the node's rig-file name.
        node_id: CANopen node id.
        eds: its EDS (the object dictionary, granularity, dummies).
        process_objects: objects whose values live in :attr:`values` (mapped data).
        overrides: object values the device holds instead of its EDS defaults.
        clock: the time its heartbeat consumer measures against, s.
    """

    def __init__(
        self,
        name: str,
        node_id: int,
        eds: Eds,
        process_objects: list[tuple[int, int]],
        *,
        overrides: dict[tuple[int, int], int] | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.name = name
        self.node_id = node_id
        self.eds = eds
        self.od = eds.od
        self.local = canopen.LocalNode(node_id, eds.od)
        self.local.sdo = SimSdoServer(
            self.local, node_id
        )  # answers malformed requests, never raises
        self.values: dict[tuple[int, int], float] = {obj: 0 for obj in process_objects}
        self.values[(_od.ERROR_REGISTER, 0)] = 0
        for obj in process_objects:
            default = eds.default(*obj)
            if default is not None:
                self.values[obj] = default
        self.overrides = dict(overrides or {})
        self.lock = threading.RLock()
        self.rpdos: list[_Pdo] = []
        self.tpdos: list[_Pdo] = []
        self.network: canopen.Network | None = None
        self.silent = False
        self.drop_tpdo_frames = 0
        #: While True the node's heartbeats go out on SYNCs (:meth:`beat_on_sync`),
        #: not on canopen's wall-clock timer: simulated time (see ``SimRig.start_lockstep``).
        self.beats_on_sync = False
        self.clock = clock
        #: Heartbeat consumers: producer node id -> consumer time, s (from 0x1016).
        self.consumers: dict[int, float] = {}
        #: Last heartbeat of each watched producer (clock time), once one came.
        self.heard: dict[int, float] = {}
        self.communication_errors = 0
        self._guard_toggle = 0
        self._log = RateLimitedLog(logger)
        self.local.add_read_callback(self._on_read)
        self.local.add_write_callback(self._on_write)
        self._apply_overrides()

    # -- wiring -----------------------------------------------------------------

    def attach(self, network: canopen.Network) -> None:
        """Put the node on ``network`` and power it on (boot-up, PRE-OPERATIONAL)."""
        self.network = network
        network.add_node(self.local)
        network.subscribe(_od.NMT_BROADCAST_ID, self._on_nmt)
        remote = getattr(network, "remote_handlers", None)
        if remote is not None:
            remote[_od.HEARTBEAT_BASE_ID + self.node_id] = self._on_guard
        self._boot()

    def detach(self) -> None:
        """Stop heartbeats and leave the network (from any thread)."""
        self.local.nmt.stop_heartbeat()
        if self.network is not None:
            self._unsubscribe_rpdos()
            self._unsubscribe_consumers()
            self.network.unsubscribe(_od.NMT_BROADCAST_ID, self._on_nmt)
            getattr(self.network, "remote_handlers", {}).pop(
                _od.HEARTBEAT_BASE_ID + self.node_id, None
            )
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
            state = _NMT_STATE_BYTES.get(self.local.nmt.state, 0)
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

    def come_back(self) -> None:
        """Fault injection: a node that fell silent is heard again (a cable plugged back),
        in the NMT state and with the configuration it had (from any thread)."""
        with self.lock:
            if not self.silent or self.network is None:
                return
            self.silent = False
            self.network.subscribe(self.local.sdo.rx_cobid, self.local.sdo.on_request)
            self.network.subscribe(_od.NMT_BROADCAST_ID, self.local.nmt.on_command)
            if self.operational:
                for pdo in self.rpdos:
                    self.network.subscribe(pdo.cob_id, self._on_rpdo_frame)
            self.local.nmt.update_heartbeat()
            time_ms = self._read_int(_od.PRODUCER_HEARTBEAT_TIME, 0)
            if time_ms:
                self.local.nmt.start_heartbeat(time_ms)

    def reset(self) -> None:
        """Fault injection: the node resets itself (as NMT reset node would; any thread)."""
        self._on_nmt(_od.NMT_BROADCAST_ID, bytearray([_NMT_RESET_NODE, self.node_id]), 0.0)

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
                self._unsubscribe_consumers()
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
        self._apply_overrides()

    def _apply_overrides(self) -> None:
        for (index, sub), value in self.overrides.items():
            var = self.eds.variable(index, sub)
            if var is None:
                continue
            if (index, sub) in self.values:
                self.values[(index, sub)] = value
            else:
                self.local.data_store.setdefault(index, {})[sub] = var.encode_raw(value)

    def on_reset(self) -> None:
        """Application reset (NMT reset node). Subclasses restore their state."""

    def _on_guard(self, can_id: int) -> None:
        """Node guarding: an RTR on 0x700 + id is answered with the NMT state and a toggle bit."""
        if self.silent or self.network is None:
            return
        state = _NMT_STATE_BYTES.get(self.local.nmt.state, 0)
        self.network.send_message(can_id, bytes([(self._guard_toggle << 7) | state]))
        self._guard_toggle ^= 1

    # -- heartbeat consumer -----------------------------------------------------------

    def _now(self) -> float:
        return self.clock() if self.clock is not None else time.monotonic()

    def _set_consumers(self) -> None:
        """Read 0x1016 and watch the producers it names (subscriptions on the bus)."""
        self._unsubscribe_consumers()
        consumers = {}
        for sub in range(1, 128):
            if self.eds.variable(_od.CONSUMER_HEARTBEAT_TIME, sub) is None:
                break
            entry = self._read_int(_od.CONSUMER_HEARTBEAT_TIME, sub)
            producer, time_ms = (entry >> 16) & 0x7F, entry & 0xFFFF
            if producer and time_ms:
                consumers[producer] = time_ms / 1000.0
        self.consumers = consumers
        if self.network is not None:
            for producer in consumers:
                self.network.subscribe(_od.HEARTBEAT_BASE_ID + producer, self._on_heartbeat)

    def _unsubscribe_consumers(self) -> None:
        if self.network is not None:
            for producer in self.consumers:
                can_id = _od.HEARTBEAT_BASE_ID + producer
                if self._on_heartbeat in self.network.subscribers.get(can_id, []):
                    self.network.unsubscribe(can_id, self._on_heartbeat)
        self.consumers = {}
        self.heard = {}

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        producer = can_id - _od.HEARTBEAT_BASE_ID
        if producer in self.consumers and not self.silent:
            self.heard[producer] = self._now()  # watching starts with the first heartbeat

    def check_heartbeats(self, now_s: float | None = None) -> None:
        """Compare every watched producer's last heartbeat with its consumer time (any thread).

        A producer past its time is a communication error, once; watching it
        starts again with its next heartbeat (CiA 301).
        """
        now = self._now() if now_s is None else now_s
        with self.lock:
            for producer, last in list(self.heard.items()):
                if now - last > self.consumers.get(producer, float("inf")):
                    del self.heard[producer]
                    self._communication_error(producer, now - last)

    def _communication_error(self, producer: int, silent_s: float) -> None:
        self.communication_errors += 1
        logger.warning(
            "%s: no heartbeat from node %d for %.0f ms (consumer time %.0f ms): communication "
            "error",
            self.name,
            producer,
            1e3 * silent_s,
            1e3 * self.consumers.get(producer, 0.0),
        )
        self.send_emcy(EMCY_HEARTBEAT_ERROR)
        self.on_communication_error()
        behaviour = 0
        if self.eds.variable(_od.ERROR_BEHAVIOUR, 1) is not None:
            behaviour = self._read_int(_od.ERROR_BEHAVIOUR, 1)
        command = _COMMUNICATION_ERROR_NMT.get(behaviour)
        if command == _NMT_ENTER_PRE_OPERATIONAL and not self.operational:
            command = None  # CiA 301: only from OPERATIONAL
        if command is not None:
            self.local.nmt.send_command(command)
            self._unsubscribe_rpdos()

    def on_communication_error(self) -> None:
        """The master's heartbeat is lost. Subclasses react (a drive: 0x6007)."""

    # -- SDO hooks --------------------------------------------------------------

    def _on_read(self, index: int, subindex: int, od: objectdictionary.ODVariable) -> float | None:
        return self.values.get((index, subindex))

    def on_write(self, index: int, subindex: int, value: float) -> None:
        """An SDO write of ``value`` arrived; raise ``SdoAbortedError`` to refuse it."""

    def _on_write(
        self, index: int, subindex: int, od: objectdictionary.ODVariable, data: bytes
    ) -> None:
        value = od.decode_raw(data)
        if isinstance(value, int | float):
            self.on_write(index, subindex, value)
        if (index, subindex) in self.values and isinstance(value, int | float):
            self.values[(index, subindex)] = value
            return
        if index == _od.CONSUMER_HEARTBEAT_TIME and subindex > 0:
            # applied once stored (after this callback): read it back then
            self.local.data_store.setdefault(index, {})[subindex] = bytes(data)
            self._set_consumers()
            return
        is_map = 0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF
        if is_map:
            self._check_map_write(index, subindex, int(value))  # type: ignore[arg-type]

    def _check_map_write(self, index: int, subindex: int, value: int) -> None:
        comm = index - 0x200
        if not self._read_int(comm, 1) & _od.COB_ID_INVALID:
            # CiA 301: the mapping may change only while the PDO is invalid.
            raise SdoAbortedError(ABORT_DEVICE_STATE)
        receive = index < 0x1A00
        if subindex == 0:
            total = 0
            for s in range(1, value + 1):
                bits = self._entry_bits(self._read_int(index, s), receive)
                if bits is None:
                    raise SdoAbortedError(ABORT_CANNOT_MAP)
                total += bits
            if total > FRAME_BITS:
                raise SdoAbortedError(ABORT_PDO_TOO_LONG)
            return
        if self._entry_bits(value, receive) is None:
            raise SdoAbortedError(ABORT_CANNOT_MAP)

    def _entry_bits(self, entry: int, receive: bool) -> int | None:
        """The bits of a mapping entry this device takes, or None when it refuses it."""
        index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if index in DUMMY_INDICES:
            dummy = self.eds.variable(index, 0) is not None
            return bits if dummy and bits == BIT_LENGTHS[index] else None
        var = self.eds.variable(index, sub)
        if var is None or not var.pdo_mappable or bit_length(var.data_type) != bits:
            return None
        if (receive and not var.writable) or (not receive and not var.readable):
            return None
        if self.eds.granularity and bits % self.eds.granularity:
            return None
        return bits

    def _read_int(self, index: int, subindex: int) -> int:
        var = self.eds.variable(index, subindex)
        if var is None:
            return 0
        try:
            return int(var.decode_raw(self.local.get_data(index, subindex)))  # type: ignore[arg-type]
        except SdoAbortedError:  # no value at all (no default in the EDS)
            return 0

    # -- PDO --------------------------------------------------------------------

    def _load_pdos(self) -> None:
        """Build the active PDOs from the object dictionary (the master's remap)."""
        self._unsubscribe_rpdos()
        self.rpdos = self._pdos_from_od(receive=True)
        self.tpdos = self._pdos_from_od(receive=False)
        if self.network is not None:
            for pdo in self.rpdos:
                self.network.subscribe(pdo.cob_id, self._on_rpdo_frame)
        logger.debug("%s: %d RPDO, %d TPDO active", self.name, len(self.rpdos), len(self.tpdos))

    def _pdos_from_od(self, receive: bool) -> list[_Pdo]:
        pdos = []
        for n in range(1, 513):
            comm = comm_index(receive, n)
            if comm not in self.od:
                continue
            cob = self._read_int(comm, 1)
            if cob & _od.COB_ID_INVALID:
                continue
            mapping = map_index(receive, n)
            fields = []
            for s in range(1, self._read_int(mapping, 0) + 1):
                entry = self._read_int(mapping, s)
                index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
                if index in DUMMY_INDICES:
                    fields.append(Field(index, 0, index, bits))
                    continue
                var = self.eds.variable(index, sub)
                if var is None or var.data_type is None or bit_length(var.data_type) is None:
                    continue
                fields.append(Field(index, sub, var.data_type, bits))
                self.values.setdefault((index, sub), self.eds.default(index, sub) or 0)
            inhibit = 0
            if not receive and self.eds.variable(comm, 3) is not None:
                inhibit = self._read_int(comm, 3)
            pdos.append(_Pdo(cob & 0x7FF, self._read_int(comm, 2), fields, inhibit * 1e-4))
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
                    if obj[0] not in DUMMY_INDICES:
                        self.values[obj] = value
                self.on_rpdo()

    def on_rpdo(self) -> None:
        """New RPDO values are in :attr:`values`. Subclasses react (e.g. controlword)."""

    def send_tpdos(self, t_s: float = 0.0) -> None:
        """Send the TPDOs due at this SYNC (transmission types 1..240: every n-th SYNC).

        Args:
            t_s: the simulated time of the SYNC, s (a TPDO's inhibit time holds it back).
        """
        if self.silent or not self.operational or self.network is None:
            return
        for pdo in self.tpdos:
            if not 1 <= pdo.transmission_type <= 240:
                continue
            pdo.sync_count += 1
            if pdo.sync_count < pdo.transmission_type:
                continue
            if pdo.inhibit_s and t_s - pdo.last_sent_s < pdo.inhibit_s:
                continue
            pdo.sync_count = 0
            pdo.last_sent_s = t_s
            if self.drop_tpdo_frames > 0:
                self.drop_tpdo_frames -= 1
                continue
            values = self.values
            data = pdo.codec.pack(
                *(
                    max(low, min(high, values.get(obj, 0)))
                    for obj, (low, high) in zip(pdo.objects, pdo.bounds, strict=True)
                )
            )
            self.network.send_message(pdo.cob_id, data)

    def send_emcy(self, code: int, register: int | None = None, data: bytes = b"") -> None:
        """Send an EMCY frame; the error register (0x1001) follows (from any thread).

        Args:
            code: the EMCY error code; 0x0000 (error reset) clears the register.
            register: the error register byte to send; by default the node's
                own, with the bits of ``code`` added.
        """
        with self.lock:
            current = int(self.values.get((_od.ERROR_REGISTER, 0), 0))
            current = 0 if code == 0 else current | register_bits(code)
            self.values[(_od.ERROR_REGISTER, 0)] = current
        if self.network is not None and not self.silent:
            byte = current if register is None else register
            self.local.emcy.send(code, byte, data.ljust(5, b"\x00")[:5])
