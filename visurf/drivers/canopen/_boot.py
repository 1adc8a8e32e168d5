"""The master's view of each node, and the blocking boot sequence over NMT and SDO.

Boot (run in a worker thread, never on the event loop): NMT reset communication
to every node, wait for every boot-up, check device type and vendor against the
EDS, write the heartbeat producer time, the mode of operation and the whole PDO
configuration (disable, transmission type, mapping, enable, per CiA 301), disable
unused PDOs, then NMT start and wait until every heartbeat says OPERATIONAL.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections.abc import Callable, Sequence

import canopen
from canopen import objectdictionary
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from visurf.errors import CanBusError, ConfigError, NodeTimeoutError

from . import _od
from ._asyncio_bridge import NodeLocks
from ._eds import PdoLayout, od_default, od_variable
from ._rigfile import NodeConfig, RigConfig

logger = logging.getLogger(__name__)

_NMT_START = 0x01
_NMT_RESET_COMMUNICATION = 0x82
_SYNCHRONOUS_EVERY_SYNC = 1


class NodeLink:
    """The master's handle on one node: its remote node, layouts and heartbeat.

    Heartbeat fields are written on the Notifier thread under :attr:`condition`;
    :attr:`heartbeat_at` on :attr:`clock` (the monotonic clock unless the
    master runs in simulated time, see ``CanopenMaster.start_stepping``).
    """

    def __init__(
        self,
        config: NodeConfig,
        od: objectdictionary.ObjectDictionary,
        network: canopen.Network,
        rx: tuple[PdoLayout, ...],
        tx: tuple[PdoLayout, ...],
        sdo_timeout_s: float,
    ) -> None:
        self.config = config
        self.od = od
        self.network = network
        self.rx = rx
        self.tx = tx
        self.remote = canopen.RemoteNode(config.node_id, od)
        self.remote.sdo.RESPONSE_TIMEOUT = sdo_timeout_s
        network.add_node(self.remote)
        self.condition = threading.Condition()
        self.nmt_state: int | None = None
        self.heartbeat_at = 0.0
        self.clock: Callable[[], float] = time.monotonic
        self.bootups = 0
        self.remote.nmt.add_heartbeat_callback(self._on_heartbeat)

    @property
    def name(self) -> str:
        """The node's rig-file name."""
        return self.config.name

    def where(self) -> str:
        """``name (id N on bus B)``, for messages."""
        return f"{self.config.name} (id {self.config.node_id} on bus {self.config.bus})"

    def _on_heartbeat(self, state: int) -> None:
        with self.condition:
            self.nmt_state = state
            self.heartbeat_at = self.clock()
            if state == _od.NMT_BOOTUP:
                self.bootups += 1
            self.condition.notify_all()

    def wait_heartbeat(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until ``predicate()`` (called under the condition) holds."""
        with self.condition:
            return self.condition.wait_for(predicate, timeout_s)

    def close(self) -> None:
        """Detach the remote node from the network."""
        try:
            self.network.nodes.pop(self.config.node_id, None)
            self.remote.remove_network()
        except (KeyError, ValueError):  # already unsubscribed
            pass


def sdo_write(link: NodeLink, locks: NodeLocks, index: int, subindex: int, value: int) -> None:
    """Write ``value`` to a node's object over SDO (blocking).

    Raises:
        ConfigError: the node refused (SDO abort); the message names the object.
        NodeTimeoutError: no SDO answer within the rig's SDO timeout.
    """
    var = _variable(link, index, subindex)
    data = var.encode_raw(value)
    what = f"0x{index:04X}:{subindex:02X} ({var.name}) = {value:#x}"
    try:
        locks.call(link.config.node_id, lambda: link.remote.sdo.download(index, subindex, data))
    except SdoAbortedError as err:
        raise ConfigError(
            f"node {link.where()} refused the SDO write {what}: {err}; the device cannot take "
            "this configuration, check the rig file's PDO mapping against the device"
        ) from err
    except SdoCommunicationError as err:
        raise NodeTimeoutError(
            f"node {link.where()} did not answer the SDO write {what}: {err}"
        ) from err


def sdo_read(link: NodeLink, locks: NodeLocks, index: int, subindex: int) -> int:
    """Read an integer object over SDO (blocking).

    Raises:
        CanBusError: the node aborted the read.
        NodeTimeoutError: no SDO answer in time.
    """
    var = _variable(link, index, subindex)
    try:
        data = locks.call(link.config.node_id, lambda: link.remote.sdo.upload(index, subindex))
    except SdoAbortedError as err:
        raise CanBusError(
            f"node {link.where()} aborted the SDO read of 0x{index:04X}:{subindex:02X}: {err}"
        ) from err
    except SdoCommunicationError as err:
        raise NodeTimeoutError(
            f"node {link.where()} did not answer the SDO read of 0x{index:04X}:{subindex:02X}: "
            f"{err}"
        ) from err
    return int(var.decode_raw(data))  # type: ignore[arg-type]


def _variable(link: NodeLink, index: int, subindex: int) -> objectdictionary.ODVariable:
    var = od_variable(link.od, index, subindex)
    if var is None:
        raise ConfigError(
            f"{link.config.eds_path}: node {link.where()} has no object 0x{index:04X}:{subindex:02X}"
        )
    return var


def configure_pdos(link: NodeLink, locks: NodeLocks) -> None:
    """Write the node's whole PDO configuration over SDO, CiA 301 order.

    Every PDO the EDS offers but the rig does not use is disabled, so the node
    sends and listens to exactly what the bus-load computation counted.
    """
    for comm_base, map_base, layouts in (
        (_od.RPDO_COMM_BASE, _od.RPDO_MAP_BASE, link.rx),
        (_od.TPDO_COMM_BASE, _od.TPDO_MAP_BASE, link.tx),
    ):
        used = {layout.number: layout for layout in layouts}
        for n in range(1, 5):
            comm = comm_base + n - 1
            if comm not in link.od:
                continue
            layout = used.get(n)
            cob = layout.cob_id if layout else sdo_read(link, locks, comm, 1) & 0x7FF
            sdo_write(link, locks, comm, 1, cob | _od.COB_ID_INVALID)
            if layout is None:
                continue
            mapping = map_base + n - 1
            sdo_write(link, locks, comm, 2, _SYNCHRONOUS_EVERY_SYNC)
            sdo_write(link, locks, mapping, 0, 0)
            entries = layout.mapping_entries()
            for sub, entry in enumerate(entries, start=1):
                sdo_write(link, locks, mapping, sub, entry)
            sdo_write(link, locks, mapping, 0, len(entries))
            sdo_write(link, locks, comm, 1, layout.cob_id)


def _wait_all(
    links: Sequence[NodeLink],
    predicate: Callable[[NodeLink], bool],
    timeout_s: float,
    what: str,
) -> None:
    deadline = time.monotonic() + timeout_s
    for link in links:
        remaining = max(0.0, deadline - time.monotonic())
        if not link.wait_heartbeat(functools.partial(predicate, link), remaining):
            missing = [n.where() for n in links if not predicate(n)]
            raise NodeTimeoutError(
                f"no {what} from {', '.join(missing)} within {timeout_s:g} s; check power, "
                "node id, bitrate and cabling"
            )


def boot(rig: RigConfig, links: Sequence[NodeLink], locks: NodeLocks) -> None:
    """Run the NMT/SDO boot sequence; on return every node is OPERATIONAL.

    Raises:
        NodeTimeoutError: a node did not boot, answer SDO or start in time.
        ConfigError: a node is not the device its EDS describes, or refused the
            configuration.
    """
    networks = {id(link.network): link.network for link in links}
    bootups = {id(link): link.bootups for link in links}
    for network in networks.values():
        network.nmt.send_command(_NMT_RESET_COMMUNICATION)
    _wait_all(
        links, lambda n: n.bootups > bootups[id(n)], rig.boot_timeout_s, "boot-up after reset"
    )
    for link in links:
        _check_identity(link, locks)
        sdo_write(link, locks, _od.PRODUCER_HEARTBEAT_TIME, 0, rig.heartbeat_producer_ms)
        if link.config.role == "drive":
            mode = _od.MODE_CSV if rig.mode == "csv" else _od.MODE_CSP
            sdo_write(link, locks, _od.MODES_OF_OPERATION, 0, mode)
        configure_pdos(link, locks)
        logger.info("configured node %s", link.where())
    for network in networks.values():
        network.nmt.send_command(_NMT_START)
    _wait_all(
        links,
        lambda n: n.nmt_state == _od.NMT_OPERATIONAL,
        rig.boot_timeout_s + 2 * rig.heartbeat_producer_ms / 1000.0,
        "OPERATIONAL heartbeat",
    )


def _check_identity(link: NodeLink, locks: NodeLocks) -> None:
    expected = od_default(link.od, _od.DEVICE_TYPE, 0)
    actual = sdo_read(link, locks, _od.DEVICE_TYPE, 0)
    if expected is not None and actual != expected:
        raise ConfigError(
            f"node {link.where()} reports device type 0x{actual:08X} but its EDS "
            f"{link.config.eds_path} says 0x{expected:08X}; wrong node id or wrong EDS"
        )
    vendor = od_default(link.od, _od.IDENTITY, 1)
    if vendor is not None:
        got = sdo_read(link, locks, _od.IDENTITY, 1)
        if got != vendor:
            raise ConfigError(
                f"node {link.where()} reports vendor 0x{got:08X} but its EDS says "
                f"0x{vendor:08X}; wrong node id or wrong EDS"
            )
