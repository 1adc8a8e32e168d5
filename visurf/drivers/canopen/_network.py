"""Opening a python-can bus as a canopen network, with failures wrapped."""

from __future__ import annotations

import logging

import can
import canopen

from visurf.errors import CanBusError

from ._rigfile import BusConfig
from ._vbus import FastVirtualBus

logger = logging.getLogger(__name__)


def open_network(bus: BusConfig, *, notifier_cycle_s: float) -> canopen.Network:
    """Open ``bus`` with python-can and start a canopen Notifier on it.

    Args:
        bus: the bus configuration; ``interface`` is any python-can interface name.
        notifier_cycle_s: the Notifier's receive timeout, s; it bounds how long
            :func:`close_network` waits for the Notifier thread to stop.

    Raises:
        CanBusError: python-can could not open the interface (the cause is chained).
    """
    try:
        if bus.interface == "virtual":
            # python-can's virtual bus, with a cheaper per-receiver copy (see _vbus)
            can_bus: can.BusABC = FastVirtualBus(channel=bus.channel)
        else:
            can_bus = can.Bus(interface=bus.interface, channel=bus.channel, bitrate=bus.bitrate)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as err:
        raise CanBusError(
            f"cannot open bus {bus.name} (interface {bus.interface!r}, channel {bus.channel!r}): "
            f"{err}; check the interface name and that the channel exists "
            "(for SocketCAN: `ip link show`)"
        ) from err
    network = canopen.Network(can_bus)
    # An instance attribute: the class default (1 s) would make every disconnect slow.
    network.NOTIFIER_CYCLE = notifier_cycle_s
    network.NOTIFIER_SHUTDOWN_TIMEOUT = max(1.0, 5 * notifier_cycle_s)
    network.connect()
    logger.info("opened bus %s on %s %s", bus.name, bus.interface, bus.channel)
    return network


def close_network(network: canopen.Network) -> None:
    """Stop the Notifier and shut the bus down; errors on the way out are logged."""
    try:
        network.disconnect()
    except (can.CanError, OSError, RuntimeError) as err:
        logger.warning("error while closing a CAN network: %s", err)
