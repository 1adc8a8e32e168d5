"""python-can's ``virtual`` interface, cheaper on the cycle thread.

Two costs of python-can's :class:`~can.interfaces.virtual.VirtualBus` showed up
in profiles of the simulated rig at 500 Hz, where every frame of a cycle is sent
and received on the cycle thread:

* ``send`` hands every receiver a ``copy.deepcopy`` of the frame; for a
  ``bytearray`` payload that goes through ``copyreg``'s reduce protocol and
  costs far more than building the frame anew (about a quarter of the cycle).
* each bus receives into a ``queue.Queue``, whose Python-level lock is shared
  with whichever thread reads that bus. When the reader (say a sniffer drained
  by the event loop) holds it, the sender blocks, gives up the GIL, and gets it
  back only after a whole thread switch interval: a cycle lost to a lock.

:class:`FastVirtualBus` is a ``VirtualBus`` (same channel registry, same
semantics: each receiver gets its own :class:`can.Message` with its own
``bytearray``, stamped with the send time, ``channel`` set and ``is_rx``
true), so it talks to plain ``virtual`` buses on the same channel, sniffers
included. Its copy is built directly and it receives into a
``queue.SimpleQueue`` (C, never blocks the sender). :func:`~._network.open_network`
uses it for every bus configured with ``interface: virtual``.
"""

from __future__ import annotations

import queue
import time
from typing import Any

from can import CanOperationError, Message
from can.interfaces.virtual import VirtualBus, channels_lock
from can.typechecking import Channel


class FastVirtualBus(VirtualBus):
    """A :class:`~can.interfaces.virtual.VirtualBus` with a cheap copy and a lock-free queue.

    Takes VirtualBus's arguments. With ``rx_queue_size`` > 0 the receive queue
    stays python-can's bounded ``queue.Queue`` (a SimpleQueue has no bound).
    """

    def __init__(self, channel: Channel = "channel-0", **kwargs: Any) -> None:
        super().__init__(channel=channel, **kwargs)
        if kwargs.get("rx_queue_size", 0):
            return
        fast: queue.SimpleQueue[Message] = queue.SimpleQueue()
        with channels_lock:
            self.channel[self.channel.index(self.queue)] = fast  # type: ignore[call-overload]
            self.queue = fast  # type: ignore[assignment]

    def send(self, msg: Message, timeout: float | None = None) -> None:
        """Put a copy of ``msg`` on every other bus of the channel (and on this one
        when ``receive_own_messages``).

        Raises:
            CanOperationError: the bus is closed, or a receiver's queue stayed
                full for ``timeout``.
        """
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        own = self.queue
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is own and not self.receive_own_messages:
                continue
            copy = Message(
                timestamp=timestamp,
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame,
                channel=self.channel_id,
                dlc=msg.dlc,
                data=bytearray(msg.data),
                is_fd=msg.is_fd,
                is_rx=bus_queue is not own,
                bitrate_switch=msg.bitrate_switch,
                error_state_indicator=msg.error_state_indicator,
            )
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise CanOperationError("Could not send message to one or more recipients")
