"""The master's handle on one node, and its blocking SDO reads and writes.

SDO calls block (canopen 2.4 has no asyncio): they run in worker threads,
one lock per node (:class:`~._asyncio_bridge.NodeLocks`). Each node has its
own response timeout and number of retransmissions (``sdo_timeout_s``,
``sdo_retries`` in the rig file); an abort is the device's answer and is
never retried.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections.abc import Callable

import canopen
from canopen.objectdictionary import ObjectDictionaryError
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from visurf.errors import CanBusError, ConfigError, NodeTimeoutError

from . import _od
from ._asyncio_bridge import NodeLocks
from ._eds import Eds
from ._mapping import PdoLayout
from ._rigmodel import NodeConfig

logger = logging.getLogger(__name__)


class NodeLink:
    """The master's handle on one node: its remote node, layouts and heartbeat.

    Heartbeat fields are written on the Notifier thread (or the cycle thread in
    direct receive) under :attr:`condition`; :attr:`heartbeat_at` is on
    :attr:`clock` (the monotonic clock unless the master runs in simulated
    time, see ``CanopenMaster.start_stepping``).

    Attributes:
        present: the node answered at boot (an optional node may not).
        bootups: boot-up frames (``0x700 + id [00]``) seen since open.
        bootups_handled: of those, the ones the master has acted on.
        lost: the heartbeat was found overdue (cleared when the node is re-configured).
        needs_config: the node must be configured again (it reset, came back, or
            left OPERATIONAL); set by the master's watch, cleared by recovery.
        config_error: why the last re-configuration failed ("" when it did not).
    """

    def __init__(
        self,
        config: NodeConfig,
        eds: Eds,
        network: canopen.Network,
        rx: tuple[PdoLayout, ...],
        tx: tuple[PdoLayout, ...],
    ) -> None:
        self.config = config
        self.eds = eds
        self.od = eds.od
        self.network = network
        self.rx = rx
        self.tx = tx
        self.remote = canopen.RemoteNode(config.node_id, eds.od)
        self.remote.sdo.RESPONSE_TIMEOUT = config.sdo_timeout_s
        # canopen counts attempts: one attempt plus the configured retransmissions
        self.remote.sdo.MAX_RETRIES = config.sdo_retries + 1
        network.add_node(self.remote)
        self.condition = threading.Condition()
        self.nmt_state: int | None = None
        self.heartbeat_at = 0.0
        self.clock: Callable[[], float] = time.monotonic
        self.bootups = 0
        self.bootups_handled = 0
        self.present = True
        self.lost = False
        self.needs_config = False
        self.config_error = ""
        self.remote.nmt.add_heartbeat_callback(self._on_heartbeat)

    @property
    def name(self) -> str:
        """The node's rig-file name."""
        return self.config.name

    @property
    def mandatory(self) -> bool:
        """Whether the rig cannot run without the node."""
        return self.config.mandatory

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

    def silent_s(self) -> float:
        """Seconds since the node's last heartbeat, on :attr:`clock`."""
        return self.clock() - self.heartbeat_at

    def close(self) -> None:
        """Detach the remote node from the network."""
        try:
            self.network.nodes.pop(self.config.node_id, None)
            self.remote.remove_network()
        except (KeyError, ValueError):  # already unsubscribed
            pass


def variable(link: NodeLink, index: int, subindex: int) -> canopen.objectdictionary.ODVariable:
    """The EDS variable at ``index:subindex``.

    Raises:
        ConfigError: the EDS has no such object.
    """
    var = link.eds.variable(index, subindex)
    if var is None:
        raise ConfigError(
            f"{link.eds.name}: node {link.where()} has no object 0x{index:04X}:{subindex:02X}"
        )
    return var


def sdo_write(
    link: NodeLink,
    locks: NodeLocks,
    index: int,
    subindex: int,
    value: int | float | str,
    *,
    why: str = "",
) -> None:
    """Write ``value`` to a node's object over SDO (blocking).

    Args:
        why: what the write is for, for the message when the node refuses.

    Raises:
        ConfigError: the node refused (SDO abort); the message names the object,
            the value, the abort and what the write was for.
        NodeTimeoutError: no SDO answer within the node's timeout and retries.
    """
    var = variable(link, index, subindex)
    data = var.encode_raw(value)
    shown = f"{value:#x}" if isinstance(value, int) else repr(value)
    what = f"0x{index:04X}:{subindex:02X} ({var.name}) = {shown}"
    try:
        locks.call(link.config.node_id, lambda: link.remote.sdo.download(index, subindex, data))
    except SdoAbortedError as err:
        raise ConfigError(
            f"node {link.where()} refused the SDO write {what}: {err}"
            + (f"; {why}" if why else "; the device cannot take this configuration")
        ) from err
    except SdoCommunicationError as err:
        raise NodeTimeoutError(
            f"node {link.where()} did not answer the SDO write {what}: {err} "
            f"(timeout {link.config.sdo_timeout_s:g} s, {link.config.sdo_retries} retries)"
        ) from err


def sdo_read(link: NodeLink, locks: NodeLocks, index: int, subindex: int) -> int:
    """Read an integer object over SDO (blocking).

    Raises:
        CanBusError: the node aborted the read.
        NodeTimeoutError: no SDO answer in time.
    """
    value = sdo_read_value(link, locks, index, subindex)
    if not isinstance(value, int | float):
        raise CanBusError(
            f"node {link.where()}: 0x{index:04X}:{subindex:02X} is not a number ({value!r})"
        )
    return int(value)


def sdo_read_value(link: NodeLink, locks: NodeLocks, index: int, subindex: int) -> object:
    """Read an object over SDO and decode it by its EDS data type (blocking).

    Raises:
        CanBusError: the node aborted the read (``__cause__`` holds the abort code).
        NodeTimeoutError: no SDO answer in time.
    """
    var = variable(link, index, subindex)
    try:
        data = locks.call(link.config.node_id, lambda: link.remote.sdo.upload(index, subindex))
    except SdoAbortedError as err:
        raise CanBusError(
            f"node {link.where()} aborted the SDO read of 0x{index:04X}:{subindex:02X}: {err}",
            code=err.code,
        ) from err
    except SdoCommunicationError as err:
        raise NodeTimeoutError(
            f"node {link.where()} did not answer the SDO read of 0x{index:04X}:{subindex:02X}: "
            f"{err} (timeout {link.config.sdo_timeout_s:g} s, {link.config.sdo_retries} retries)"
        ) from err
    try:
        return var.decode_raw(data)
    except (ObjectDictionaryError, struct.error, ValueError) as err:
        raise CanBusError(
            f"node {link.where()} answered the SDO read of 0x{index:04X}:{subindex:02X} with "
            f"{len(data)} bytes, not a {var.name!r} value: {err}"
        ) from err
