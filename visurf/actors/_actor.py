"""The actor base class: a bounded mailbox, tell/ask, lifecycle hooks.

An actor processes one thing at a time, in its own task owned by the
:class:`~visurf.actors.ActorSystem`'s TaskGroup: either a mailbox message
(sent with :meth:`Actor.tell` / :meth:`Actor.ask`) or a message from one of
its topic subscriptions. Its state is touched by nobody else, so it needs no
locks. Mailbox messages and subscription messages are taken in turn, so a
busy topic cannot starve the mailbox (or the other way round).
"""

from __future__ import annotations

import asyncio
import enum
import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from visurf.actors._clock import Clock, wait_with_timeout
from visurf.actors._topics import QoS, Subscription
from visurf.errors import ActorError, ActorStoppedError, AskTimeoutError, MailboxFullError
from visurf.names import Topic

if TYPE_CHECKING:
    from visurf.actors._system import ActorSystem

logger = logging.getLogger(__name__)

M = TypeVar("M")


class OverflowPolicy(enum.Enum):
    """What a full mailbox does with one more message.

    Attributes:
        REJECT: refuse it: :meth:`Actor.tell` raises :class:`MailboxFullError`.
        DROP_OLDEST: accept it and discard the oldest queued message (counted
            in ``dropped``); an ask whose request is discarded fails with
            :class:`MailboxFullError`.
        BLOCK: :meth:`Actor.tell` waits for room (backpressure);
            :meth:`Actor.tell_nowait` raises :class:`MailboxFullError`.
    """

    REJECT = "reject"
    DROP_OLDEST = "drop_oldest"
    BLOCK = "block"


class ActorState(enum.Enum):
    """Lifecycle of an actor."""

    NEW = "new"
    RUNNING = "running"
    STOPPING = "stopping"
    STOPPED = "stopped"


@dataclass(slots=True)
class _Envelope:
    message: Any
    reply: asyncio.Future[Any] | None


class Actor:
    """Base class of every actor. Subclasses override :meth:`receive` and the hooks.

    Args:
        name: unique name of the actor in its system (a node name, e.g. ``"trowel"``).
        mailbox_capacity: how many messages the mailbox holds (>= 1).
        overflow: what happens when the mailbox is full.

    Attributes:
        processed: messages handled so far (mailbox and topics).
        restarts: how many times supervision restarted this actor.
        expected_errors: exception classes :meth:`receive` raises on purpose for
            a bad request (a subclass sets it): they go back to the asker (or are
            logged, for a tell) and do not count as a failure of the actor.
    """

    expected_errors: tuple[type[Exception], ...] = ()

    def __init__(
        self,
        name: str,
        *,
        mailbox_capacity: int = 256,
        overflow: OverflowPolicy = OverflowPolicy.BLOCK,
    ) -> None:
        if not name or not isinstance(name, str):
            raise ValueError(f"actor name must be a non-empty string, got {name!r}")
        if mailbox_capacity < 1:
            raise ValueError(f"mailbox_capacity must be >= 1, got {mailbox_capacity}")
        self.name = name
        self.mailbox_capacity = mailbox_capacity
        self.overflow = OverflowPolicy(overflow)
        self.state = ActorState.NEW
        self.processed = 0
        self.restarts = 0
        self.dropped = 0
        self.rejected = 0
        self._mailbox: deque[_Envelope] = deque()
        self._ready: deque[Subscription[Any]] = deque()
        self._subscriptions: list[Subscription[Any]] = []
        self._waiter: asyncio.Future[None] | None = None
        self._room_waiters: deque[asyncio.Future[None]] = deque()
        self._stop_requested = False
        self._busy = False
        self._system: ActorSystem | None = None

    # ------------------------------------------------------------------ hooks
    async def on_start(self) -> None:
        """Called in the actor's task before the first message, and again after a restart.

        Subscribe to topics here. If it raises, supervision handles the error
        like a failed message: under ``restart`` the hook is retried (counting
        against the restart limit), under ``stop`` the system stops.
        """

    async def on_stop(self) -> None:
        """Called once when the actor stops (the system stopping, or :meth:`stop`).

        Close files here. If it raises, the error is logged and recorded in the
        system's ``failures``; the actor is still marked stopped and the other
        actors still stop.
        """

    async def on_failure(self, error: BaseException, message: Any) -> None:
        """Called after :meth:`receive` (or :meth:`on_start`) raised, before a restart.

        Args:
            error: the exception.
            message: the message being handled (``None`` for ``on_start``).

        If this hook itself raises, supervision gives up on the actor and the
        system stops safely, naming both errors.
        """

    async def receive(self, message: Any) -> Any:
        """Handle one mailbox message; the return value is the reply to an ask.

        Subclasses must override it. An exception raised here goes to the
        asker (for an ask) and to the supervision policy.
        """
        raise ActorError(f"actor {self.name!r} does not handle {type(message).__name__}")

    # ------------------------------------------------------------------ system access
    @property
    def system(self) -> ActorSystem:
        """The system this actor was spawned in.

        Raises:
            ActorError: if the actor has not been spawned.
        """
        if self._system is None:
            raise ActorError(f"actor {self.name!r} is not spawned in a system")
        return self._system

    @property
    def clock(self) -> Clock:
        """The system clock."""
        return self.system.clock

    def publish(self, topic: Topic[M], message: M) -> None:
        """Publish ``message`` on ``topic`` of the system's bus."""
        self.system.bus.publish(topic, message)

    def subscribe(
        self,
        topic: Topic[M],
        handler: Callable[[M], Any],
        qos: QoS | None = None,
    ) -> Subscription[M]:
        """Subscribe to a topic; ``handler`` (sync or async) runs in this actor's task.

        Args:
            topic: the typed topic (see :mod:`visurf.names`).
            handler: called with each message, in this actor's task.
            qos: queueing for this subscription (default keep-last-10;
                ``QoS.latest()`` for state streams).
        """
        sub = self.system.bus.subscribe(topic, qos=qos, notify=self._on_sub_ready)
        sub.handler = handler
        sub.owner = self.name
        self._subscriptions.append(sub)
        return sub

    def _on_sub_ready(self, sub: Subscription[Any]) -> None:
        if not sub.queued:
            sub.queued = True
            self._ready.append(sub)
        self._wake()

    # ------------------------------------------------------------------ mailbox
    @property
    def mailbox_depth(self) -> int:
        """Messages waiting in the mailbox."""
        return len(self._mailbox)

    @property
    def alive(self) -> bool:
        """Whether the actor accepts messages."""
        return self.state in (ActorState.NEW, ActorState.RUNNING) and not self._stop_requested

    def _wake(self) -> None:
        w = self._waiter
        if w is not None and not w.done():
            w.set_result(None)

    def _check_alive(self) -> None:
        if not self.alive:
            raise ActorStoppedError(
                f"actor {self.name!r} is {self.state.value}; it takes no more messages"
            )

    def _put(self, env: _Envelope) -> None:
        if len(self._mailbox) >= self.mailbox_capacity:
            if self.overflow is OverflowPolicy.DROP_OLDEST:
                old = self._mailbox.popleft()
                self.dropped += 1
                if old.reply is not None and not old.reply.done():
                    old.reply.set_exception(
                        MailboxFullError(
                            f"actor {self.name!r}: request {type(old.message).__name__} "
                            "dropped by a full drop_oldest mailbox"
                        )
                    )
                logger.warning("%s: mailbox full, dropped oldest message", self.name)
            else:
                self.rejected += 1
                raise MailboxFullError(
                    f"actor {self.name!r}: mailbox full ({self.mailbox_capacity} messages, "
                    f"policy {self.overflow.value}); retry later or enlarge mailbox_capacity"
                )
        self._mailbox.append(env)
        self._wake()

    def tell_nowait(self, message: Any) -> None:
        """Queue ``message`` without waiting.

        Raises:
            ActorStoppedError: if the actor has stopped.
            MailboxFullError: if the mailbox is full under ``reject`` or ``block``.
        """
        self._check_alive()
        self._put(_Envelope(message, None))

    async def _wait_room(self, deadline_s: float | None = None) -> None:
        """Wait until the mailbox has room (``block`` policy), optionally until a deadline.

        Raises:
            ActorStoppedError: if the actor stops meanwhile.
            TimeoutError: if ``deadline_s`` (system clock) passes first.
        """
        clock = self.system.clock
        while len(self._mailbox) >= self.mailbox_capacity:
            self._check_alive()
            fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
            self._room_waiters.append(fut)
            try:
                if deadline_s is None:
                    await fut
                else:
                    await wait_with_timeout(clock, fut, max(0.0, deadline_s - clock.now_s()))
            finally:
                if fut in self._room_waiters:
                    self._room_waiters.remove(fut)
        self._check_alive()

    async def tell(self, message: Any) -> None:
        """Send ``message`` (fire and forget); under ``block`` waits for mailbox room.

        Raises:
            ActorStoppedError: if the actor has stopped (or stops while we wait).
            MailboxFullError: if the mailbox is full under ``reject``.
        """
        self._check_alive()
        if self.overflow is OverflowPolicy.BLOCK:
            await self._wait_room()
        self._put(_Envelope(message, None))

    async def ask(self, message: Any, timeout_s: float = 1.0) -> Any:
        """Send ``message`` and wait for the reply (the return value of :meth:`receive`).

        Args:
            message: the request.
            timeout_s: how long to wait, seconds of the system clock; the time
                spent waiting for mailbox room under ``block`` counts too. A
                request whose ask timed out is withdrawn: the actor skips it,
                so a caller told "timeout" never sees it applied later.

        Raises:
            ActorStoppedError: at once if the actor has stopped, or when it stops
                before replying.
            AskTimeoutError: if no reply came within ``timeout_s``.
            MailboxFullError: if the mailbox refused the request.
            Exception: whatever :meth:`receive` raised for this message.
        """
        self._check_alive()
        loop = asyncio.get_running_loop()
        reply: asyncio.Future[Any] = loop.create_future()
        clock = self.system.clock
        deadline_s = clock.now_s() + timeout_s
        if self.overflow is OverflowPolicy.BLOCK:
            try:
                await self._wait_room(deadline_s)
            except TimeoutError as err:
                raise AskTimeoutError(
                    f"ask {type(message).__name__} to {self.name!r}: mailbox stayed full "
                    f"for {timeout_s} s"
                ) from err
        self._put(_Envelope(message, reply))
        try:
            return await wait_with_timeout(clock, reply, max(0.0, deadline_s - clock.now_s()))
        except TimeoutError as err:
            if reply.done() and not reply.cancelled() and reply.exception() is not None:
                raise
            reply.cancel()
            raise AskTimeoutError(
                f"ask {type(message).__name__} to {self.name!r} got no reply within "
                f"{timeout_s} s (mailbox depth {len(self._mailbox)}); the actor may be "
                "busy or stuck"
            ) from err

    def stop(self) -> None:
        """Ask the actor to stop after the message in hand; queued messages are refused.

        Pending asks fail with :class:`ActorStoppedError`. Idempotent.
        """
        self._stop_requested = True
        self._wake()
        for fut in self._room_waiters:
            if not fut.done():
                fut.set_result(None)

    # ------------------------------------------------------------------ the loop
    def _has_work(self) -> bool:
        return bool(self._mailbox) or bool(self._ready)

    def _next_item(self, prefer_mailbox: bool) -> tuple[Any, Any]:
        """Return ``(envelope, None)`` or ``(None, (subscription, message))``."""
        if self._mailbox and (prefer_mailbox or not self._ready):
            env = self._mailbox.popleft()
            if self._room_waiters:
                fut = self._room_waiters.popleft()
                if not fut.done():
                    fut.set_result(None)
            return env, None
        sub = self._ready.popleft()
        msg = sub.pop()
        if sub.pending():
            self._ready.append(sub)
        else:
            sub.queued = False
        return None, (sub, msg)

    async def _handle(self, env: _Envelope | None, item: Any) -> None:
        if env is not None:
            if env.reply is not None and env.reply.done():
                return  # the asker gave up (timeout); do not act on a stale request
            try:
                result = await self.receive(env.message)
            except self.expected_errors as err:
                if env.reply is not None and not env.reply.done():
                    env.reply.set_exception(err)
                else:
                    logger.error("%s: refused %s: %s", self.name, type(env.message).__name__, err)
                return
            except Exception as err:
                if env.reply is not None and not env.reply.done():
                    env.reply.set_exception(err)
                raise _HandlerFailedError(err, env.message) from err
            if env.reply is not None and not env.reply.done():
                env.reply.set_result(result)
        else:
            sub, msg = item
            try:
                out = sub.handler(msg)
                if asyncio.iscoroutine(out):
                    await out
            except Exception as err:
                raise _HandlerFailedError(err, msg) from err

    async def _start(self) -> None:
        # a restart subscribes afresh: drop the previous run's subscriptions first
        for sub in self._subscriptions:
            self.system.bus.unsubscribe(sub)
        self._subscriptions.clear()
        self._ready.clear()
        try:
            await self.on_start()
        except Exception as err:
            raise _HandlerFailedError(err, None) from err

    async def _run(self, system: ActorSystem) -> None:
        """The actor's task body; every exception is routed to supervision."""
        self._system = system
        self.state = ActorState.RUNNING
        loop = asyncio.get_running_loop()
        prefer_mailbox = True
        started = False
        try:
            while not self._stop_requested:
                try:
                    if not started:
                        await self._start()
                        started = True
                        continue
                    if not self._has_work():
                        self._waiter = loop.create_future()
                        try:
                            await self._waiter
                        finally:
                            self._waiter = None
                        continue
                    env, item = self._next_item(prefer_mailbox)
                    prefer_mailbox = not prefer_mailbox
                    self._busy = True
                    try:
                        await self._handle(env, item)
                    finally:
                        self._busy = False
                    self.processed += 1
                except _HandlerFailedError as failure:
                    if not await system._supervise(self, failure.error, failure.message):
                        break
                    started = False
        finally:
            self.state = ActorState.STOPPING
            self._stop_requested = True
            self._fail_pending()
            try:
                await self.on_stop()
            except Exception as err:
                logger.exception("%s: on_stop raised", self.name)
                system._record_failure(self.name, "on_stop", err)
            for sub in self._subscriptions:
                system.bus.unsubscribe(sub)
            self._subscriptions.clear()
            self.state = ActorState.STOPPED

    def _fail_pending(self) -> None:
        while self._mailbox:
            env = self._mailbox.popleft()
            if env.reply is not None and not env.reply.done():
                env.reply.set_exception(
                    ActorStoppedError(
                        f"actor {self.name!r} stopped before handling {type(env.message).__name__}"
                    )
                )
        for fut in self._room_waiters:
            if not fut.done():
                fut.set_result(None)

    @property
    def working(self) -> bool:
        """Whether the actor has work of its own in progress (e.g. a trajectory to play).

        Subclasses that produce messages on their own (timers) override this so
        :meth:`ActorSystem.wait_idle` waits for them; the default is ``False``.
        """
        return False

    @property
    def idle(self) -> bool:
        """Whether the actor is waiting with nothing queued."""
        return not self._busy and not self._has_work()


class _HandlerFailedError(Exception):
    def __init__(self, error: Exception, message: Any) -> None:
        super().__init__(str(error))
        self.error = error
        self.message = message
