"""ROS-style named, typed topics with per-subscription QoS.

A topic is a :class:`visurf.names.Topic`: a name and the one message class it
carries. The bus takes only those objects (a bare string is a ``TypeError``),
and publishing a message of another class is a ``TypeError`` naming both.
Every subscription has its own bounded queue:

* ``QoS.keep_last(n)``: the newest ``n`` messages are kept; when a slow
  subscriber falls behind, the oldest are discarded and counted in
  ``Subscription.dropped`` (never silently).
* ``QoS.latest()``: latest value wins, for state streams (pose, wrench, form
  state): a subscriber always handles the newest value and never a backlog.

Publishing is synchronous and never blocks the publisher: the hard real-time
side (the haptic loop) must not wait on a slow viewer.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from visurf.actors._clock import Clock
from visurf.names import Topic, as_topic

logger = logging.getLogger(__name__)

M = TypeVar("M")


@dataclass(frozen=True, slots=True)
class QoS:
    """Queueing policy of one subscription.

    Attributes:
        depth: how many undelivered messages the subscription keeps (>= 1);
            1 means latest value wins.
        last_on_subscribe: a late subscriber gets the topic's newest message at
            once (ROS "transient local"), as a tool that starts after a form
            needs the form's current state.
    """

    depth: int = 10
    last_on_subscribe: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.depth, int) or self.depth < 1:
            raise ValueError(f"QoS depth must be an int >= 1, got {self.depth!r}")

    @classmethod
    def latest(cls, last_on_subscribe: bool = False) -> QoS:
        """Latest value wins (depth 1); optionally start with the topic's newest message."""
        return cls(depth=1, last_on_subscribe=last_on_subscribe)

    @classmethod
    def keep_last(cls, n: int) -> QoS:
        """Keep the newest ``n`` messages."""
        return cls(depth=n)


class Subscription(Generic[M]):
    """One subscriber's queue on a topic.

    Actors get their messages delivered to a handler in their own task; other
    code (tests, the CLI) can pull with :meth:`pop` / :meth:`latest`.

    Attributes:
        topic: the topic name.
        qos: the queueing policy.
        received: messages put into this queue so far.
        dropped: messages discarded because the queue was full.
    """

    def __init__(
        self,
        topic: str,
        qos: QoS,
        notify: Callable[[Subscription[M]], None] | None = None,
    ) -> None:
        self.topic = topic
        self.qos = qos
        self.received = 0
        self.dropped = 0
        self.owner = ""
        self.handler: Callable[[M], Any] = _no_handler
        self.queued = False
        self._queue: deque[M] = deque(maxlen=qos.depth)
        self._last: M | None = None
        self._notify = notify

    def _push(self, message: M) -> None:
        q = self._queue
        if len(q) == q.maxlen:
            self.dropped += 1
        q.append(message)
        self._last = message
        self.received += 1
        if self._notify is not None:
            self._notify(self)

    def pending(self) -> int:
        """Messages waiting in the queue."""
        return len(self._queue)

    def pop(self) -> M:
        """Take the oldest waiting message.

        Raises:
            IndexError: if none is waiting.
        """
        return self._queue.popleft()

    def drain(self) -> list[M]:
        """Take every waiting message, oldest first."""
        items = list(self._queue)
        self._queue.clear()
        return items

    def latest(self) -> M | None:
        """The newest message ever received (``None`` before the first)."""
        return self._last


def _no_handler(message: Any) -> None:
    del message


class Channel:
    """The bus's state of one topic: its subscriptions, last message and traffic.

    Attributes:
        topic: the typed topic.
        name: the topic name.
        msg_type: the only message class it carries.
        published: messages published so far.
        last: the newest message (for late subscribers), None before the first.
    """

    _RATE_WINDOW = 64

    def __init__(self, topic: Topic[Any], clock: Clock) -> None:
        self.topic = topic
        self.name = topic.name
        self.msg_type = topic.msg_type
        self.published = 0
        self.last: Any = None
        self.subscriptions: list[Subscription[Any]] = []
        self._clock = clock
        self._stamps: deque[float] = deque(maxlen=self._RATE_WINDOW)

    def rate_hz(self) -> float:
        """Publish rate over the last few dozen messages, hertz (0 if unknown)."""
        if len(self._stamps) < 2:
            return 0.0
        span = self._stamps[-1] - self._stamps[0]
        return (len(self._stamps) - 1) / span if span > 0 else 0.0


class TopicBus:
    """The registry of topics of one system.

    Args:
        clock: the system clock (for rates).
    """

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._channels: dict[str, Channel] = {}
        self._taps: list[Callable[[Topic[Any], Any], None]] = []
        self._subscribe_hooks: list[Callable[[Topic[Any]], None]] = []

    def declare(self, topic: Topic[Any]) -> Channel:
        """Create ``topic``'s channel (or return it if it exists with that type).

        Raises:
            TypeError: if ``topic`` is not a :class:`~visurf.names.Topic`, or
                a topic of that name carries another message class.
        """
        channel = self._channels.get(as_topic(topic).name)
        if channel is None:
            channel = Channel(topic, self._clock)
            self._channels[topic.name] = channel
        elif channel.msg_type is not topic.msg_type:
            raise TypeError(
                f"topic {topic.name!r} carries {channel.msg_type.__name__}, "
                f"not {topic.msg_type.__name__}"
            )
        return channel

    def topics(self) -> list[Channel]:
        """Every declared topic's channel, sorted by name."""
        return [self._channels[k] for k in sorted(self._channels)]

    def get(self, topic: Topic[Any] | str) -> Channel | None:
        """The channel of ``topic`` (or of the topic so named), if declared."""
        return self._channels.get(topic if isinstance(topic, str) else topic.name)

    def publish(self, topic: Topic[M], message: M) -> None:
        """Deliver ``message`` to every subscription of ``topic``; never blocks.

        The topic is declared on first publish.

        Raises:
            TypeError: if ``message`` is not of the topic's class, or ``topic``
                is not a :class:`~visurf.names.Topic`.
        """
        try:
            channel = self._channels.get(topic.name)
        except AttributeError:
            channel = self.declare(topic)  # raises: not a Topic
        if channel is None:
            channel = self.declare(topic)
        msg_type = channel.msg_type
        if topic.msg_type is not msg_type:
            self.declare(topic)  # raises, naming both classes
        if type(message) is not msg_type:
            topic.check(message)  # a subclass passes; anything else raises
        channel.published += 1
        channel.last = message
        channel._stamps.append(self._clock.now_s())
        for tap in self._taps:
            tap(topic, message)
        for sub in channel.subscriptions:
            sub._push(message)

    def subscribe(
        self,
        topic: Topic[M],
        qos: QoS | None = None,
        notify: Callable[[Subscription[M]], None] | None = None,
    ) -> Subscription[M]:
        """Subscribe to ``topic`` (declared here if new).

        Args:
            topic: the typed topic.
            qos: the subscription's queueing (default keep-last-10).
            notify: called (synchronously, in the publisher's context) after each
                message is queued; actors use it to wake up.

        Raises:
            TypeError: if a topic of that name carries another class.
        """
        channel = self.declare(topic)
        sub: Subscription[M] = Subscription(topic.name, qos or QoS(), notify)
        channel.subscriptions.append(sub)
        for hook in self._subscribe_hooks:
            hook(channel.topic)
        if sub.qos.last_on_subscribe and channel.last is not None:
            sub._push(channel.last)
        return sub

    def add_subscribe_hook(self, hook: Callable[[Topic[Any]], None]) -> Callable[[], None]:
        """Call ``hook(topic)`` whenever something subscribes to a topic (a transport
        bridge brings the topic in from other processes then); at once for every
        topic that has subscribers already.

        Returns:
            a function that removes the hook.
        """
        self._subscribe_hooks.append(hook)
        for channel in self.topics():
            if channel.subscriptions:
                hook(channel.topic)

        def remove() -> None:
            if hook in self._subscribe_hooks:
                self._subscribe_hooks.remove(hook)

        return remove

    def unsubscribe(self, sub: Subscription[Any]) -> None:
        """Remove a subscription (no error if already removed)."""
        channel = self._channels.get(sub.topic)
        if channel is not None and sub in channel.subscriptions:
            channel.subscriptions.remove(sub)

    def add_tap(self, tap: Callable[[Topic[Any], Any], None]) -> Callable[[], None]:
        """Call ``tap(topic, message)`` for every message on every topic (recording).

        Returns:
            a function that removes the tap.
        """
        self._taps.append(tap)

        def remove() -> None:
            if tap in self._taps:
                self._taps.remove(tap)

        return remove
