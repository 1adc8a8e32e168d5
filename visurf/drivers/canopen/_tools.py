"""What an integrator asks a bus before the rig runs: the ``visurf can`` commands' work.

:class:`BusTool` is a plain canopen network on one bus (any python-can
interface; the guarded network of the master, so malformed frames are counted,
never crash it): which node ids answer (:meth:`~BusTool.scan`), SDO reads and
writes, and a node's PDOs as configured on the device (:meth:`~BusTool.pdos`).
:func:`dump` writes the bus in candump's log format; :func:`eds_report` says
what the master would need of an EDS and what it lacks. Nothing here runs the
rig or changes a node's NMT state.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TextIO

import can
import canopen
from canopen.objectdictionary import ODVariable
from canopen.objectdictionary import datatypes as dt
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from visurf.errors import CanBusError, ConfigError

from . import _od
from ._eds import Eds
from ._mapping import capacity, comm_index, map_index
from ._network import GuardedNetwork, close_network, open_can_bus, open_network
from ._pdo import parse_entry, type_name
from ._rigcheck import mode_problem, required_objects
from ._rigmodel import BusConfig

#: NMT states by the byte of a heartbeat or a node-guarding answer.
NMT_STATE_NAMES = {
    _od.NMT_BOOTUP: "INITIALISING",
    _od.NMT_STOPPED: "STOPPED",
    _od.NMT_OPERATIONAL: "OPERATIONAL",
    _od.NMT_PRE_OPERATIONAL: "PRE-OPERATIONAL",
}
#: ``--type`` names for an SDO value with no EDS at hand.
VALUE_TYPES = {
    "bool": dt.BOOLEAN,
    "i8": dt.INTEGER8,
    "i16": dt.INTEGER16,
    "i32": dt.INTEGER32,
    "i64": dt.INTEGER64,
    "u8": dt.UNSIGNED8,
    "u16": dt.UNSIGNED16,
    "u32": dt.UNSIGNED32,
    "u64": dt.UNSIGNED64,
    "f32": dt.REAL32,
    "f64": dt.REAL64,
    "str": dt.VISIBLE_STRING,
}
_SDO_UPLOAD_REQUEST = 0x40
_SDO_ABORT = 0x80
_TSDO_BASE, _RSDO_BASE = 0x580, 0x600
_IDENTITY_FIELDS = ("vendor", "product", "revision", "serial")


@dataclass(frozen=True, slots=True)
class NodeFound:
    """One node that answered a scan.

    Attributes:
        node_id: its id.
        device_type: its 0x1000, or None when it aborted the read.
        identity: 0x1018:01..04 (vendor, product, revision, serial); None where
            the node aborted the read.
        nmt_state: its NMT state by heartbeat or node guarding, or "" when it
            sent neither.
    """

    node_id: int
    device_type: int | None
    identity: tuple[int | None, int | None, int | None, int | None]
    nmt_state: str


@dataclass(frozen=True, slots=True)
class PdoOnDevice:
    """One PDO as the device holds it.

    Attributes:
        receive: an RPDO (else a TPDO).
        number: 1..512.
        cob_id: sub 1 of its communication parameter, flag bits included.
        transmission_type: sub 2.
        entries: its mapping, ``(index, subindex, bits)`` per entry.
    """

    receive: bool
    number: int
    cob_id: int
    transmission_type: int
    entries: tuple[tuple[int, int, int], ...]

    @property
    def valid(self) -> bool:
        """Bit 31 of the COB-ID clear: the PDO is in use."""
        return not self.cob_id & _od.COB_ID_INVALID


def parse_object(text: str) -> tuple[int, int]:
    """``0x6041`` / ``0x1018:2`` / ``6041:00`` -> ``(index, subindex)`` (hexadecimal).

    Raises:
        ConfigError: not an index with an optional sub-index.
    """
    index_text, _, sub_text = text.partition(":")
    try:
        index = int(index_text, 16)
        sub = int(sub_text, 16) if sub_text else 0
    except ValueError:
        raise ConfigError(
            f"{text!r} is not an object: write INDEX[:SUB] in hexadecimal (0x6041, 0x1018:02)"
        ) from None
    if not (0 <= index <= 0xFFFF and 0 <= sub <= 0xFF):
        raise ConfigError(f"{text!r} is not an object: index 0..0xFFFF, sub-index 0..0xFF")
    return index, sub


def value_variable(
    index: int, subindex: int, eds: Eds | None, type_key: str | None
) -> ODVariable | None:
    """The variable that encodes and decodes an SDO value: ``--type`` first, then the EDS.

    Raises:
        ConfigError: an EDS is given but has no such object.
    """
    if type_key is not None:
        var = ODVariable(f"0x{index:04X}:{subindex:02X}", index, subindex)
        var.data_type = VALUE_TYPES[type_key]
        return var
    if eds is None:
        return None
    known = eds.variable(index, subindex)
    if known is None:
        raise ConfigError(f"{eds.name} has no object 0x{index:04X}:{subindex:02X}")
    return known


def parse_value(text: str, var: ODVariable) -> bytes:
    """The bytes of ``text`` as the variable's data type.

    Raises:
        ConfigError: ``text`` is not a value of that type.
    """
    try:
        if var.data_type in dt.INTEGER_TYPES or var.data_type == dt.BOOLEAN:
            value: object = int(text, 0)
        elif var.data_type in dt.FLOAT_TYPES:
            value = float(text)
        else:
            value = text
        return bytes(var.encode_raw(value))  # type: ignore[arg-type]
    except (ValueError, TypeError, struct.error) as err:
        raise ConfigError(
            f"{text!r} is not a {type_name(var.data_type)} value for "
            f"0x{var.index:04X}:{var.subindex:02X}: {err}"
        ) from None


def show_value(data: bytes, var: ODVariable | None) -> str:
    """An SDO value for people: decoded by the variable's type, else hex and unsigned."""
    raw = data.hex(" ") or "(no data)"
    if var is not None:
        try:
            value = var.decode_raw(data)
        except (ValueError, struct.error, UnicodeDecodeError):
            return f"{raw} (not a {type_name(var.data_type)})"
        if isinstance(value, int) and not isinstance(value, bool):
            width = 2 * len(data)
            return f"{value} (0x{value & ((1 << 8 * len(data)) - 1):0{width}X}, {raw})"
        return f"{value!r} ({type_name(var.data_type)}, {raw})"
    if 0 < len(data) <= 8:
        value = int.from_bytes(data, "little")
        return f"0x{value:0{2 * len(data)}X} ({value} as unsigned; bytes {raw})"
    return raw


def describe_sdo_error(err: Exception, node_id: int, index: int, subindex: int) -> str:
    """One line for a failed SDO transfer."""
    what = f"node {node_id}, 0x{index:04X}:{subindex:02X}"
    if isinstance(err, SdoAbortedError):
        return f"{what}: the device aborted the transfer: {err}"
    return f"{what}: no answer ({err}); is the node on the bus and the bitrate right?"


class BusTool:
    """One bus opened for the ``visurf can`` commands (a context manager).

    Args:
        bus: the bus to open (any python-can interface).
        sdo_timeout_s: how long an SDO request waits for its answer, s.
    """

    def __init__(self, bus: BusConfig, *, sdo_timeout_s: float = 0.3) -> None:
        self.bus = bus
        self.sdo_timeout_s = sdo_timeout_s
        self.network: GuardedNetwork = open_network(bus, notifier_cycle_s=0.05)
        self._nodes: dict[int, canopen.RemoteNode] = {}

    def __enter__(self) -> BusTool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the bus."""
        close_network(self.network)

    def _node(self, node_id: int) -> canopen.RemoteNode:
        node = self._nodes.get(node_id)
        if node is None:
            node = canopen.RemoteNode(node_id, canopen.ObjectDictionary())
            node.sdo.RESPONSE_TIMEOUT = self.sdo_timeout_s
            node.sdo.MAX_RETRIES = 1
            self.network.add_node(node)
            self._nodes[node_id] = node
        return node

    def upload(self, node_id: int, index: int, subindex: int) -> bytes:
        """The raw value of ``index:subindex`` on the node.

        Raises:
            SdoAbortedError: the device refused.
            SdoCommunicationError: no (valid) answer.
        """
        return bytes(self._node(node_id).sdo.upload(index, subindex))

    def download(self, node_id: int, index: int, subindex: int, data: bytes) -> None:
        """Write ``data`` to ``index:subindex`` on the node (errors as :meth:`upload`)."""
        self._node(node_id).sdo.download(index, subindex, data)

    def _read_int(self, node_id: int, index: int, subindex: int) -> int | None:
        try:
            data = self.upload(node_id, index, subindex)
        except (SdoAbortedError, SdoCommunicationError):
            return None
        return int.from_bytes(data[:4], "little") if data else None

    def scan(self, node_ids: Iterable[int] = range(1, 128), wait_s: float = 0.3) -> list[NodeFound]:
        """Every node of ``node_ids`` that answers an SDO read of 0x1000, with identity
        and NMT state.

        All requests go out at once and the answers are collected for ``wait_s``;
        heartbeats heard meanwhile give the NMT state, node guarding (an RTR on
        0x700 + id) asks the others.
        """
        ids = sorted(set(node_ids))
        answered: dict[int, int | None] = {}
        states: dict[int, int] = {}
        lock = threading.Lock()

        def on_sdo(can_id: int, data: bytearray, timestamp: float) -> None:
            if len(data) == 8:
                with lock:
                    aborted = data[0] == _SDO_ABORT
                    answered[can_id - _TSDO_BASE] = (
                        None if aborted else int.from_bytes(data[4:8], "little")
                    )

        def on_heartbeat(can_id: int, data: bytearray, timestamp: float) -> None:
            if len(data) == 1:
                with lock:
                    states[can_id - _od.HEARTBEAT_BASE_ID] = data[0] & 0x7F

        request = bytes([_SDO_UPLOAD_REQUEST, _od.DEVICE_TYPE & 0xFF, _od.DEVICE_TYPE >> 8, 0])
        for node_id in ids:
            self.network.subscribe(_TSDO_BASE + node_id, on_sdo)
            self.network.subscribe(_od.HEARTBEAT_BASE_ID + node_id, on_heartbeat)
        try:
            for node_id in ids:
                self._send(_RSDO_BASE + node_id, request + bytes(4))
            time.sleep(wait_s)
            with lock:
                found = sorted(answered)
            for node_id in found:
                if node_id not in states:
                    self._send(_od.HEARTBEAT_BASE_ID + node_id, b"", remote=True)
            if any(node_id not in states for node_id in found):
                time.sleep(min(wait_s, 0.1))
            with lock:
                heard = dict(states)
        finally:
            for node_id in ids:
                self.network.unsubscribe(_TSDO_BASE + node_id, on_sdo)
                self.network.unsubscribe(_od.HEARTBEAT_BASE_ID + node_id, on_heartbeat)
        out = []
        for node_id in found:
            identity = tuple(self._read_int(node_id, _od.IDENTITY, sub) for sub in range(1, 5))
            state = heard.get(node_id)
            out.append(
                NodeFound(
                    node_id,
                    answered[node_id],
                    identity,  # type: ignore[arg-type]
                    "" if state is None else NMT_STATE_NAMES.get(state, f"0x{state:02X}"),
                )
            )
        return out

    def _send(self, can_id: int, data: bytes, remote: bool = False) -> None:
        try:
            self.network.send_message(can_id, data, remote=remote)
        except can.CanError as err:
            raise CanBusError(f"cannot send on bus {self.bus.name}: {err}") from err

    def pdos(self, node_id: int, eds: Eds | None = None) -> list[PdoOnDevice]:
        """The node's RPDOs and TPDOs as the device holds them.

        With an EDS, the PDO numbers it defines are read; without, every number
        1..512 is asked and those the device aborts are skipped.

        Raises:
            SdoCommunicationError: the node does not answer.
        """
        out = []
        for receive in (True, False):
            for number in range(1, 513):
                if eds is not None and capacity(eds, receive, number) == 0:
                    continue
                pdo = self._pdo(node_id, receive, number)
                if pdo is not None:
                    out.append(pdo)
        return out

    def _pdo(self, node_id: int, receive: bool, number: int) -> PdoOnDevice | None:
        comm, mapping = comm_index(receive, number), map_index(receive, number)
        try:
            cob_id = int.from_bytes(self.upload(node_id, comm, 1)[:4], "little")
        except SdoAbortedError:
            return None
        transmission = self._read_int(node_id, comm, 2)
        count = self._read_int(node_id, mapping, 0) or 0
        entries = []
        for sub in range(1, min(count, 64) + 1):
            entries.append(parse_entry(self._read_int(node_id, mapping, sub) or 0))
        return PdoOnDevice(receive, number, cob_id, transmission or 0, tuple(entries))


def describe_pdo(pdo: PdoOnDevice) -> list[str]:
    """The lines ``visurf can pdo`` prints for one PDO."""
    kind = "RPDO" if pdo.receive else "TPDO"
    cob_id = pdo.cob_id & 0x1FFF_FFFF if pdo.cob_id & 0x2000_0000 else pdo.cob_id & 0x7FF
    state = "valid" if pdo.valid else "not valid (bit 31 set)"
    lines = [
        f"{kind}{pdo.number}: COB-ID 0x{cob_id:03X} {state}, "
        f"transmission type {pdo.transmission_type}, {len(pdo.entries)} entries"
    ]
    for position, (index, sub, bits) in enumerate(pdo.entries, 1):
        lines.append(f"  {position}: {_od.describe_object(index, sub)}, {bits} bits")
    return lines


def dump(
    bus: BusConfig, out: TextIO, *, count: int | None = None, duration_s: float | None = None
) -> int:
    """Write every frame on ``bus`` to ``out`` in candump's log format, by python-can's
    writer (``(1700000000.123456) can0 181#0102 R``: the interface's channel, R for a
    received frame) until ``count`` frames or ``duration_s`` (or Ctrl-C); returns the
    frames written.

    Raises:
        CanBusError: the bus cannot be opened.
    """
    can_bus = open_can_bus(bus)
    writer = can.CanutilsLogWriter(out, channel=bus.name)
    written = 0
    end = None if duration_s is None else time.monotonic() + duration_s
    try:
        while count is None or written < count:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                break
            msg = can_bus.recv(0.1 if left is None else min(0.1, left))
            if msg is None:
                continue
            writer.on_message_received(msg)
            written += 1
        out.flush()
    finally:
        can_bus.shutdown()
    return written


def eds_report(eds: Eds, mode: str) -> tuple[list[str], bool]:
    """What the master would need of a drive with this EDS in ``mode``, and what it lacks.

    Returns:
        The report's lines and whether the rig could drive it (every needed object
        present and the mode listed in 0x6502).
    """
    lines = [f"{eds.name} as a CiA 402 drive in mode {mode}:"]
    usable = True
    for index, sub, why in required_objects("drive", mode):
        present = eds.variable(index, sub) is not None
        usable &= present
        mark = "ok     " if present else "MISSING"
        lines.append(f"  {mark} {_od.describe_object(index, sub)}: {why}")
    problem = mode_problem(eds, mode)
    if problem:
        usable = False
        lines.append(f"  REFUSED {problem} (rig.force_mode: true tries it anyway)")
    elif eds.default(_od.SUPPORTED_DRIVE_MODES, 0) is None:
        lines.append("  note    no 0x6502 (supported drive modes): the mode is tried at boot")
    else:
        lines.append(f"  ok      0x6502 lists {mode.upper()}")
    optional = (
        (_od.CONSUMER_HEARTBEAT_TIME, 1, "dead_master.consumer_ms (watch the master)"),
        (_od.ABORT_CONNECTION_OPTION_CODE, 0, "dead_master.abort_connection"),
        (_od.ERROR_BEHAVIOUR, 1, "dead_master.communication_error"),
        (_od.QUICK_STOP_OPTION_CODE, 0, "quick_stop_option"),
    )
    for index, sub, key in optional:
        if eds.variable(index, sub) is None:
            lines.append(f"  absent  {_od.describe_object(index, sub)}: leave {key} out")
        else:
            lines.append(f"  ok      {_od.describe_object(index, sub)}: {key} may be set")
    identity = [eds.default(_od.IDENTITY, sub) for sub in range(1, 3)]
    shown = ", ".join(
        f"{name} " + ("not given" if value is None else f"0x{value:08X}")
        for name, value in zip(_IDENTITY_FIELDS, identity, strict=False)
    )
    lines.append(f"  identity {shown}")
    for receive, kind in ((True, "RPDO"), (False, "TPDO")):
        sizes = [
            f"{kind}{n} ({capacity(eds, receive, n)})"
            for n in range(1, 513)
            if capacity(eds, receive, n)
        ]
        lines.append(f"  {kind}s (entries): {', '.join(sizes) or 'none'}")
    lines.extend(f"  warning {line}" for line in eds.warnings)
    lines.append(
        f"{eds.name}: {'usable' if usable else 'NOT usable'} as the rig's drive in mode {mode}"
    )
    return lines, usable
