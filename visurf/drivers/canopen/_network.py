"""Opening a python-can bus as a canopen network, with failures wrapped.

Every network the driver and the simulator open is a :class:`GuardedNetwork`:
canopen's own dispatch (``Network.notify``) hands each frame to its handlers
unchecked, and a frame shorter than its protocol says raises ``struct.error``
in whichever thread read the bus. When that thread is the cycle thread, one
short EMCY frame used to stop the cycle clock, with the drives left at their
last command. A GuardedNetwork checks each frame against
:func:`~._frames.frame_rule` first, reports the ones that break it, and keeps
one handler's exception from reaching the thread or the other handlers.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import can
import canopen

from visurf.errors import CanBusError, ConfigError

from ._frames import MalformedFrame, RateLimitedLog, frame_rule
from ._rigmodel import BusConfig
from ._vbus import FastVirtualBus

logger = logging.getLogger(__name__)

MalformedListener = Callable[[MalformedFrame], None]


class GuardedNetwork(canopen.Network):
    """A canopen ``Network`` whose dispatch checks each frame and never raises.

    Args:
        bus: the python-can bus.
        name: the bus's rig-file name, for messages.

    Attributes:
        malformed_listeners: called (on the thread that read the frame) with
            every :class:`~._frames.MalformedFrame`; they must be quick and must
            not raise (an exception is logged and dropped).
        malformed_frames: frames that broke their rule, since open.
        error_frames: CAN error frames the interface reported, since open.
        extended_frames: 29-bit frames ignored (CANopen's COB-IDs are 11-bit;
            canopen's own listener would take 29-bit id 0x181 for TPDO 0x181).
        handler_errors: handler exceptions caught, since open (a bug: each is
            logged with its traceback).
        malformed_log_level: the level malformed frames are logged at
            (rate-limited); the simulator's side sets DEBUG, so that a frame is
            reported once, by the master.
        remote_handlers: remote (RTR) frames by COB-ID, called with the id: the
            simulator answers node guarding there; the master registers none.
    """

    def __init__(self, bus: can.BusABC, name: str) -> None:
        super().__init__(bus)
        self.name = name
        self.listeners = [_GuardedListener(self)]  # type: ignore[list-item]
        self.malformed_listeners: list[MalformedListener] = []
        self.malformed_frames = 0
        self.error_frames = 0
        self.extended_frames = 0
        self.handler_errors = 0
        self.malformed_log_level = logging.WARNING
        self.remote_handlers: dict[int, Callable[[int], None]] = {}
        self._log = RateLimitedLog(logger)

    def receive(self, msg: can.Message) -> None:
        """Dispatch one python-can message, as the Notifier's listener does (never raises).

        Error frames are counted, remote frames (node guarding, RTR PDO
        requests) go to :attr:`remote_handlers` (none on the master) and
        29-bit frames are ignored; every other frame goes to :meth:`notify`.
        """
        if msg.is_error_frame:
            self.error_frames += 1
            self._log.log(logging.WARNING, "error-frame", "bus %s: CAN error frame", self.name)
        elif msg.is_extended_id:
            self.extended_frames += 1
            self._log.log(
                logging.INFO,
                "extended",
                "bus %s: 29-bit frame 0x%08X ignored (CANopen uses 11-bit COB-IDs)",
                self.name,
                msg.arbitration_id,
            )
        elif msg.is_remote_frame:
            handler = self.remote_handlers.get(msg.arbitration_id)
            if handler is not None:
                try:
                    handler(msg.arbitration_id)
                except Exception:
                    self.handler_errors += 1
                    logger.exception(
                        "bus %s: the RTR handler of 0x%03X raised", self.name, msg.arbitration_id
                    )
        else:
            self.notify(msg.arbitration_id, msg.data, msg.timestamp)

    def notify(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """Check the frame against its rule, then feed it to the handlers (never raises)."""
        rule = frame_rule(can_id)
        if rule is not None and len(data) not in rule.lengths:
            self._malformed(
                MalformedFrame(
                    self.name, can_id, bytes(data), rule.service, rule.node_id, rule.expected()
                )
            )
            return
        callbacks = self.subscribers.get(can_id)
        if callbacks:
            for callback in tuple(callbacks):
                try:
                    callback(can_id, data, timestamp)
                except Exception:
                    self.handler_errors += 1
                    self._log.log(
                        logging.ERROR,
                        ("handler", can_id, getattr(callback, "__qualname__", "")),
                        "bus %s: the handler %s of frame 0x%03X [%s] raised; the frame is dropped",
                        self.name,
                        getattr(callback, "__qualname__", callback),
                        can_id,
                        bytes(data).hex(),
                        exc_info=True,
                    )
        self.scanner.on_message_received(can_id)

    def _malformed(self, frame: MalformedFrame) -> None:
        self.malformed_frames += 1
        self._log.log(self.malformed_log_level, ("malformed", frame.can_id), "%s", frame.describe())
        for listener in tuple(self.malformed_listeners):
            try:
                listener(frame)
            except Exception:
                logger.exception("bus %s: a malformed-frame listener raised", self.name)


class _GuardedListener(can.Listener):
    """The Notifier's listener of a :class:`GuardedNetwork` (canopen's MessageListener
    passes 29-bit frames on as if they were 11-bit ones)."""

    def __init__(self, network: GuardedNetwork) -> None:
        self.network = network

    def on_message_received(self, msg: can.Message) -> None:
        self.network.receive(msg)

    def stop(self) -> None:
        """Nothing to release."""


def check_interface(interface: str, where: str) -> None:
    """Refuse an interface name python-can does not know (a typo is the user's to fix).

    Raises:
        ConfigError: naming ``where``, the name and the interfaces there are.
    """
    if interface not in can.interfaces.VALID_INTERFACES:
        known = ", ".join(sorted(can.interfaces.VALID_INTERFACES))
        raise ConfigError(
            f"{where}: unknown python-can interface {interface!r}; use one of {known}"
        )


def open_can_bus(bus: BusConfig) -> can.BusABC:
    """Open ``bus`` with python-can (``virtual`` as :class:`FastVirtualBus`).

    Raises:
        ConfigError: python-can has no interface of that name.
        CanBusError: python-can could not open the interface (the cause is chained).
    """
    check_interface(bus.interface, f"bus {bus.name}")
    try:
        if bus.interface == "virtual":
            # python-can's virtual bus, with a cheaper per-receiver copy (see _vbus)
            return FastVirtualBus(channel=bus.channel)
        return can.Bus(interface=bus.interface, channel=bus.channel, bitrate=bus.bitrate)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as err:
        raise CanBusError(
            f"cannot open bus {bus.name} (interface {bus.interface!r}, channel {bus.channel!r}): "
            f"{err}; check the interface name and that the channel exists "
            "(for SocketCAN: `ip link show`)"
        ) from err


def open_network(bus: BusConfig, *, notifier_cycle_s: float) -> GuardedNetwork:
    """Open ``bus`` with python-can and start a canopen Notifier on it.

    Args:
        bus: the bus configuration; ``interface`` is any python-can interface name.
        notifier_cycle_s: the Notifier's receive timeout, s; it bounds how long
            :func:`close_network` waits for the Notifier thread to stop.

    Raises:
        ConfigError: python-can has no interface of that name.
        CanBusError: python-can could not open the interface (the cause is chained).
    """
    network = GuardedNetwork(open_can_bus(bus), bus.name)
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
