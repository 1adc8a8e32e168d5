"""Configuring one node over SDO: identity, heartbeats, dead master, PDOs, ``sdo`` list, mode.

:func:`configure_node` is what the boot runs for every node in PRE-OPERATIONAL,
and what recovery runs again for a node that reset or came back: the whole
configuration, in this order (blocking; a worker thread):

1. identity: 0x1000 against the EDS, 0x1018 against the rig file (lely
   checks vendor, product, revision and serial the same way);
2. 0x1017 producer heartbeat time;
3. ``dead_master``: 0x1016 consumer of the master's heartbeat, 0x6007 abort
   connection option code, 0x1029:01 communication error behaviour;
4. ``quick_stop_option``: 0x605A;
5. the PDOs (CiA 301 order: invalidate, transmission type, mapping, validate),
   every PDO the rig does not use disabled; a ``use_existing_mapping`` PDO's
   mapping is read back and compared, not written;
6. the node's ``sdo`` list, in order;
7. the mode (drives): 0x6502 read and checked, 0x6060 written, 0x6061 awaited.
"""

from __future__ import annotations

import logging
import time

from visurf.errors import CanBusError, ConfigError, NodeTimeoutError

from . import _od
from ._asyncio_bridge import NodeLocks
from ._link import NodeLink, sdo_read, sdo_write
from ._mapping import PdoLayout, comm_index, map_index
from ._pdo import parse_entry
from ._rigmodel import ABORT_CONNECTION_CODES, COMMUNICATION_ERROR_CODES, RigConfig

logger = logging.getLogger(__name__)

_SYNCHRONOUS_EVERY_SYNC = 1
#: COB-ID bits 29 (29-bit frame) and 30 (no RTR): the device's, kept when the id is written.
_COB_FLAGS = 0x6000_0000
#: Interval between reads of 0x6061 while waiting for a mode, s.
_MODE_POLL_S = 0.005
#: How many PDO numbers the master looks for in an EDS (CiA 301 allows 512 each way).
_PDO_NUMBERS = range(1, 513)


def configure_node(link: NodeLink, locks: NodeLocks, rig: RigConfig) -> list[str]:
    """Write the node's whole configuration (see the module docstring); blocking.

    Returns:
        Warnings worth showing an operator (a forced mode, an unused PDO that
        could not be disabled), one line each.

    Raises:
        ConfigError: the node is not the device the rig expects, or refused a
            write the rig needs (the message names the object and the abort).
        NodeTimeoutError: the node stopped answering SDO, or did not show the mode.
    """
    warnings: list[str] = []
    config = link.config
    check_identity(link, locks)
    sdo_write(
        link,
        locks,
        _od.PRODUCER_HEARTBEAT_TIME,
        0,
        rig.heartbeat_producer_ms,
        why="the master needs every node's heartbeat (rig.heartbeat_producer_ms)",
    )
    for index, sub, value, why in _node_settings(link, rig):
        sdo_write(link, locks, index, sub, value, why=why)
    warnings += configure_pdos(link, locks)
    for entry in config.sdo:
        sdo_write(link, locks, entry.index, entry.subindex, entry.value, why=f"see {entry.path}")
    if config.role == "drive":
        warnings += set_mode(link, locks, rig)
    return warnings


def _node_settings(link: NodeLink, rig: RigConfig) -> list[tuple[int, int, int, str]]:
    """``(index, subindex, value, why)`` of the dead-master and quick-stop settings to write."""
    config = link.config
    out = []
    dead = config.dead_master
    if dead is not None:
        entry = (rig.master_node_id << 16) | dead.consumer_ms
        out.append(
            (
                _od.CONSUMER_HEARTBEAT_TIME,
                1,
                entry,
                "dead_master.consumer_ms: the node watches the master's heartbeat",
            )
        )
        if dead.abort_connection is not None:
            code = ABORT_CONNECTION_CODES[dead.abort_connection]
            out.append((_od.ABORT_CONNECTION_OPTION_CODE, 0, code, "dead_master.abort_connection"))
        if dead.communication_error is not None:
            code = COMMUNICATION_ERROR_CODES[dead.communication_error]
            out.append((_od.ERROR_BEHAVIOUR, 1, code, "dead_master.communication_error"))
    if config.quick_stop_option is not None:
        out.append(
            (
                _od.QUICK_STOP_OPTION_CODE,
                0,
                config.quick_stop_option,
                "quick_stop_option: the device takes other codes only",
            )
        )
    return out


def check_identity(link: NodeLink, locks: NodeLocks) -> None:
    """The device type against the EDS and 0x1018 against the rig file (blocking).

    Raises:
        ConfigError: a value differs: wrong node id or wrong EDS.
    """
    expected = link.eds.default(_od.DEVICE_TYPE, 0)
    actual = sdo_read(link, locks, _od.DEVICE_TYPE, 0)
    if expected is not None and actual != expected:
        raise ConfigError(
            f"node {link.where()} reports device type 0x{actual:08X} but its EDS "
            f"{link.eds.name} says 0x{expected:08X}; wrong node id or wrong EDS"
        )
    identity = link.config.identity
    for sub, what, want in (
        (1, "vendor", identity.vendor_id),
        (2, "product code", identity.product_code),
        (3, "revision", identity.revision_number),
        (4, "serial number", identity.serial_number),
    ):
        if want is None:
            continue
        got = sdo_read(link, locks, _od.IDENTITY, sub)
        if got != want:
            raise ConfigError(
                f"node {link.where()} reports {what} 0x{got:08X} (0x1018:{sub:02X}) but the rig "
                f"expects 0x{want:08X}; wrong node id, wrong EDS, or another unit than the "
                "rig file's identity says"
            )


def _pdo_numbers(link: NodeLink, receive: bool) -> list[int]:
    return [n for n in _PDO_NUMBERS if comm_index(receive, n) in link.od]


def configure_pdos(link: NodeLink, locks: NodeLocks) -> list[str]:
    """Write the node's whole PDO configuration over SDO, CiA 301 order (blocking).

    Every PDO the EDS offers but the rig does not use is disabled, so the node
    sends and listens to exactly what the bus-load computation counted.

    Returns:
        Warnings: unused PDOs the device would not let the master disable.
    """
    warnings = []
    for receive, layouts in ((True, link.rx), (False, link.tx)):
        used = {layout.number: layout for layout in layouts}
        for n in _pdo_numbers(link, receive):
            comm = comm_index(receive, n)
            current = sdo_read(link, locks, comm, 1)
            layout = used.get(n)
            if layout is None:
                if current & _od.COB_ID_INVALID:
                    continue
                try:
                    sdo_write(link, locks, comm, 1, current | _od.COB_ID_INVALID)
                except ConfigError as err:
                    kind = "RPDO" if receive else "TPDO"
                    warnings.append(
                        f"node {link.where()}: unused {kind}{n} could not be disabled ({err}); "
                        "its frames are not in the bus-load figure"
                    )
                continue
            _configure_pdo(link, locks, receive, layout, current & _COB_FLAGS)
    return warnings


def _configure_pdo(
    link: NodeLink, locks: NodeLocks, receive: bool, layout: PdoLayout, flags: int
) -> None:
    comm, mapping = comm_index(receive, layout.number), map_index(receive, layout.number)
    kind = f"{'RPDO' if receive else 'TPDO'}{layout.number}"
    sdo_write(link, locks, comm, 1, layout.cob_id | flags | _od.COB_ID_INVALID)
    sdo_write(
        link,
        locks,
        comm,
        2,
        _SYNCHRONOUS_EVERY_SYNC,
        why=f"{kind} must be synchronous (transmission type 1) for the cycle",
    )
    if not receive:
        # an inhibit time or event timer would hold back or add frames the cycle does not expect
        for sub in (3, 5):
            var = link.eds.variable(comm, sub)
            if var is not None and var.writable:
                sdo_write(link, locks, comm, sub, 0)
    if layout.existing:
        _check_mapping(link, locks, receive, layout)
    else:
        sdo_write(link, locks, mapping, 0, 0)
        for sub, entry in enumerate(layout.mapping_entries(), start=1):
            sdo_write(link, locks, mapping, sub, entry, why=f"see {kind} in the rig file")
        sdo_write(link, locks, mapping, 0, len(layout.fields), why=f"see {kind} in the rig file")
    sdo_write(link, locks, comm, 1, layout.cob_id | flags)


def read_mapping(link: NodeLink, locks: NodeLocks, receive: bool, number: int) -> list[int]:
    """The mapping entries PDO ``number`` holds on the device now (blocking)."""
    mapping = map_index(receive, number)
    count = sdo_read(link, locks, mapping, 0)
    return [sdo_read(link, locks, mapping, sub) for sub in range(1, count + 1)]


def _check_mapping(link: NodeLink, locks: NodeLocks, receive: bool, layout: PdoLayout) -> None:
    kind = f"{'RPDO' if receive else 'TPDO'}{layout.number}"
    device = read_mapping(link, locks, receive, layout.number)
    expected = list(layout.mapping_entries())
    if [parse_entry(e)[:2] for e in device] != [parse_entry(e)[:2] for e in expected]:
        shown = ", ".join(f"0x{e:08X}" for e in device) or "nothing"
        wanted = ", ".join(f"0x{e:08X}" for e in expected)
        raise ConfigError(
            f"node {link.where()}: {kind} maps {shown} on the device but its EDS "
            f"{link.eds.name} says {wanted}; use_existing_mapping uses the EDS's mapping, so "
            "map the objects explicitly in the rig file for this device"
        )


def set_mode(link: NodeLink, locks: NodeLocks, rig: RigConfig) -> list[str]:
    """Read 0x6502, write 0x6060, wait for 0x6061 to show the mode (blocking).

    Returns:
        A warning when the drive does not list the mode and ``rig.force_mode`` is set.

    Raises:
        ConfigError: the drive does not list the mode (without ``force_mode``),
            or refused it (an abort on 0x6060).
        NodeTimeoutError: 0x6061 did not show the mode within ``rig.mode_timeout_s``.
    """
    warnings = []
    mode = _od.MODES[rig.mode]
    name = _od.MODE_NAMES[mode]
    if link.eds.variable(_od.SUPPORTED_DRIVE_MODES, 0) is not None:
        try:
            supported: int | None = sdo_read(link, locks, _od.SUPPORTED_DRIVE_MODES, 0)
        except CanBusError:  # listed in the EDS but not readable: the display decides
            supported = None
        if supported is not None and not _od.supports_mode(supported, mode):
            listed = f"its 0x6502 = 0x{supported:08X} lists {_od.describe_modes(supported)}"
            if not rig.force_mode:
                raise ConfigError(
                    f"drive {link.where()} does not support {name}: {listed}; use a mode it "
                    "lists (rig.mode), or rig.force_mode: true if it does anyway"
                )
            warnings.append(f"drive {link.where()}: {name} forced (rig.force_mode): {listed}")
            logger.warning("%s", warnings[-1])
    sdo_write(
        link,
        locks,
        _od.MODES_OF_OPERATION,
        0,
        mode,
        why=f"the drive refuses {name} (rig.mode {rig.mode})",
    )
    deadline = time.monotonic() + rig.mode_timeout_s
    shown = None
    while True:
        shown = sdo_read(link, locks, _od.MODES_OF_OPERATION_DISPLAY, 0)
        if shown == mode:
            return warnings
        if time.monotonic() > deadline:
            break
        time.sleep(_MODE_POLL_S)
    raise NodeTimeoutError(
        f"drive {link.where()} took 0x6060 = {mode} ({name}) but 0x6061 still shows {shown} "
        f"({_od.MODE_NAMES.get(shown, 'no mode')}) after {rig.mode_timeout_s:g} s "
        "(rig.mode_timeout_s); the drive does not run the mode"
    )
