"""The blocking boot sequence over NMT and SDO, and the re-configuration of one node.

Boot (run in a worker thread, never on the event loop): NMT reset
communication on every bus; wait for every node's boot-up, each within its own
``boot_timeout_s`` (an optional node that stays silent is left out, with a
warning); configure each node (:func:`~._configure.configure_node`); NMT
start; wait until every node's heartbeat says OPERATIONAL.

:func:`recover` brings one node back while the rest of the rig is stopped: a
node that reset (its boot-up was on the bus) or whose heartbeat was lost and
came back is put in PRE-OPERATIONAL, configured again, and started.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Sequence

from visurf.errors import NodeTimeoutError

from . import _od
from ._asyncio_bridge import NodeLocks
from ._configure import configure_node
from ._link import NodeLink
from ._rigmodel import RigConfig

logger = logging.getLogger(__name__)

_NMT_START = 0x01
_NMT_ENTER_PRE_OPERATIONAL = 0x80
_NMT_RESET_COMMUNICATION = 0x82
#: NMT states by heartbeat byte, for messages.
NMT_STATE_NAMES = {
    _od.NMT_BOOTUP: "boot-up",
    _od.NMT_STOPPED: "STOPPED",
    _od.NMT_OPERATIONAL: "OPERATIONAL",
    _od.NMT_PRE_OPERATIONAL: "PRE-OPERATIONAL",
}


def nmt_state_name(state: int | None) -> str:
    """``OPERATIONAL`` for 0x05, ``no heartbeat yet`` for None."""
    if state is None:
        return "no heartbeat yet"
    return NMT_STATE_NAMES.get(state, f"0x{state:02X}")


def _wait_each(
    links: Sequence[NodeLink],
    predicate: dict[int, Callable[[], bool]],
    what: str,
    extra_s: float = 0.0,
) -> list[NodeLink]:
    """Wait for ``predicate[id(link)]()`` on every link, each within its boot timeout.

    Returns:
        The optional links that did not answer (left out of the rig).

    Raises:
        NodeTimeoutError: a mandatory node did not answer; names every such node.
    """
    start = time.monotonic()
    late = []
    for link in links:
        check = predicate[id(link)]
        remaining = max(0.0, start + link.config.boot_timeout_s + extra_s - time.monotonic())
        if not link.wait_heartbeat(check, remaining):
            late.append(link)
    missing = [link for link in late if link.mandatory]
    if missing:
        named = ", ".join(
            f"{n.where()} within {n.config.boot_timeout_s + extra_s:g} s "
            f"(last seen: {nmt_state_name(n.nmt_state)})"
            for n in missing
        )
        raise NodeTimeoutError(f"no {what} from {named}; check power, node id, bitrate and cabling")
    return [link for link in late if not link.mandatory]


def _booted(link: NodeLink, before: int) -> bool:
    return link.bootups > before


def _operational(link: NodeLink) -> bool:
    return link.nmt_state == _od.NMT_OPERATIONAL


def boot(rig: RigConfig, links: Sequence[NodeLink], locks: NodeLocks) -> list[str]:
    """Run the NMT/SDO boot sequence; on return every present node is OPERATIONAL.

    Returns:
        Warnings for the operator (absent optional nodes, forced modes, ...).

    Raises:
        NodeTimeoutError: a mandatory node did not boot, answer SDO or start in time.
        ConfigError: a node is not the device its EDS describes, or refused the
            configuration.
    """
    warnings: list[str] = []
    networks = {id(link.network): link.network for link in links}
    bootups = {id(link): link.bootups for link in links}
    for network in networks.values():
        network.nmt.send_command(_NMT_RESET_COMMUNICATION)
    absent = _wait_each(
        links,
        {id(n): functools.partial(_booted, n, bootups[id(n)]) for n in links},
        "boot-up after reset",
    )
    for link in absent:
        link.present = False
        warnings.append(
            f"optional node {link.where()} did not boot within {link.config.boot_timeout_s:g} s; "
            "the rig runs without it"
        )
        logger.warning("%s", warnings[-1])
    present = [link for link in links if link.present]
    for link in present:
        link.bootups_handled = link.bootups
        warnings += configure_node(link, locks, rig)
        logger.info("configured node %s", link.where())
    for network in networks.values():
        network.nmt.send_command(_NMT_START)
    for link in _wait_each(
        present,
        {id(n): functools.partial(_operational, n) for n in present},
        "OPERATIONAL heartbeat",
        extra_s=2 * rig.heartbeat_producer_ms / 1000.0,
    ):
        link.present = False
        warnings.append(f"optional node {link.where()} did not start; the rig runs without it")
    return warnings


def _send_nmt(link: NodeLink, command: int) -> None:
    """NMT ``command`` for this node only (not a broadcast).

    Sent as the frame itself: canopen's ``NmtMaster.send_command`` logs the node's
    last heartbeat state by name and raises KeyError when a heartbeat carried a
    byte that is no NMT state (a babbling node, a fuzzer).
    """
    link.network.send_message(_od.NMT_BROADCAST_ID, bytes([command, link.config.node_id]))


def recover(rig: RigConfig, link: NodeLink, locks: NodeLocks) -> list[str]:
    """Configure one node again and start it (blocking; the rig must be stopped).

    The node is put in PRE-OPERATIONAL first (a node found in OPERATIONAL, or
    STOPPED after a communication error, keeps its state otherwise).

    Returns:
        Warnings of its configuration.

    Raises:
        NodeTimeoutError, ConfigError: as for :func:`boot`, for this node.
    """
    handled = link.bootups
    _send_nmt(link, _NMT_ENTER_PRE_OPERATIONAL)
    warnings = configure_node(link, locks, rig)
    _send_nmt(link, _NMT_START)
    _wait_each(
        [link],
        {id(link): functools.partial(_operational, link)},
        "OPERATIONAL heartbeat",
        extra_s=2 * rig.heartbeat_producer_ms / 1000.0,
    )
    link.bootups_handled = max(link.bootups_handled, handled)
    link.present = True
    link.lost = False
    logger.info("node %s re-configured and started", link.where())
    return warnings
