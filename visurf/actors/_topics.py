"""ROS-style named, typed topics with per-subscription QoS.

A topic has one message class; publishing anything else is a ``TypeError``
naming both. Every subscription has its own bounded queue:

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

logger = logging.getLogger(__name__)

M = TypeVar("M")

POSE_TOPIC = "/device/pose"
WRENCH_TOPIC = "/device/wrench"
CONTACT_TOPIC = "/tool/contact"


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


class Topic:
    """A named, typed channel.

    Attributes:
        name: the topic name.
        msg_type: the only message class it carries.
        published: messages published so far.
    """

    _RATE_WINDOW = 64

    def __init__(self, name: str, msg_type: type, clock: Clock) -> None:
        self.name = name
        self.msg_type = msg_type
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
        self._topics: dict[str, Topic] = {}
        self._taps: list[Callable[[str, Any], None]] = []

    def declare(self, name: str, msg_type: type) -> Topic:
        """Create topic ``name`` for ``msg_type`` (or return it if it exists with that type).

        Raises:
            ValueError: if the name is not ``/``-rooted.
            TypeError: if the topic exists with another message class.
        """
        topic = self._topics.get(name)
        if topic is None:
            if not isinstance(name, str) or not name.startswith("/"):
                raise ValueError(f"topic names start with '/', got {name!r}")
            topic = Topic(name, msg_type, self._clock)
            self._topics[name] = topic
        elif topic.msg_type is not msg_type:
            raise TypeError(
                f"topic {name!r} carries {topic.msg_type.__name__}, not {msg_type.__name__}"
            )
        return topic

    def topics(self) -> list[Topic]:
        """Every declared topic, sorted by name."""
        return [self._topics[k] for k in sorted(self._topics)]

    def get(self, name: str) -> Topic | None:
        """The topic called ``name``, if declared."""
        return self._topics.get(name)

    def publish(self, name: str, message: Any) -> None:
        """Deliver ``message`` to every subscription of topic ``name``; never blocks.

        The topic is declared on first publish with the message's class.

        Raises:
            TypeError: if ``message`` is not of the topic's class.
        """
        topic = self._topics.get(name)
        if topic is None:
            topic = self.declare(name, type(message))
        elif type(message) is not topic.msg_type and not isinstance(message, topic.msg_type):
            raise TypeError(
                f"topic {name!r} carries {topic.msg_type.__name__}, got {type(message).__name__}"
            )
        topic.published += 1
        topic.last = message
        topic._stamps.append(self._clock.now_s())
        for tap in self._taps:
            tap(name, message)
        for sub in topic.subscriptions:
            sub._push(message)

    def subscribe(
        self,
        name: str,
        msg_type: type[M],
        qos: QoS | None = None,
        notify: Callable[[Subscription[M]], None] | None = None,
    ) -> Subscription[M]:
        """Subscribe to topic ``name`` (declared here if new).

        Args:
            name: topic name.
            msg_type: its message class (checked against the topic's).
            qos: the subscription's queueing (default keep-last-10).
            notify: called (synchronously, in the publisher's context) after each
                message is queued; actors use it to wake up.

        Raises:
            TypeError: if the topic carries another class.
        """
        topic = self.declare(name, msg_type)
        sub: Subscription[M] = Subscription(name, qos or QoS(), notify)
        topic.subscriptions.append(sub)
        if sub.qos.last_on_subscribe and topic.last is not None:
            sub._push(topic.last)
        return sub

    def unsubscribe(self, sub: Subscription[Any]) -> None:
        """Remove a subscription (no error if already removed)."""
        topic = self._topics.get(sub.topic)
        if topic is not None and sub in topic.subscriptions:
            topic.subscriptions.remove(sub)

    def add_tap(self, tap: Callable[[str, Any], None]) -> Callable[[], None]:
        """Call ``tap(topic, message)`` for every message on every topic (recording).

        Returns:
            a function that removes the tap.
        """
        self._taps.append(tap)

        def remove() -> None:
            if tap in self._taps:
                self._taps.remove(tap)

        return remove
