"""The actor system: owns every task in one TaskGroup, and supervises actors.

Usage::

    async with ActorSystem(clock=SimClock(), auto_advance=True) as system:
        system.spawn(MyActor("a"))
        ...
        await system.wait_idle()
    # leaving the block stops every actor (on_stop runs) and ends every task

When an actor's handler raises, the system's :class:`SupervisionPolicy`
decides: ``restart`` calls the actor's ``on_failure`` and ``on_start`` again
and goes on with the next message (the mailbox is kept, so nothing queued is
lost), up to ``max_restarts`` within ``window_s``; past that, or under
``stop``, the whole system stops safely and leaving the ``async with`` block
raises :class:`~visurf.errors.ActorError` naming the actor and the cause. No
failure is silent: every one is logged and kept in :attr:`ActorSystem.failures`.
"""

from __future__ import annotations

import asyncio
import enum
import logging
from collections import deque
from collections.abc import Coroutine
from dataclasses import dataclass
from types import TracebackType
from typing import Any

from visurf.actors._actor import Actor, ActorState
from visurf.actors._clock import Clock, SimClock, WallClock, wait_with_timeout
from visurf.actors._services import Parameters, Services
from visurf.actors._topics import TopicBus
from visurf.errors import ActorError, AskTimeoutError

logger = logging.getLogger(__name__)


class Strategy(enum.Enum):
    """What supervision does with an actor whose handler raised."""

    RESTART = "restart"
    STOP = "stop"


@dataclass(frozen=True, slots=True)
class SupervisionPolicy:
    """How failures are handled.

    Attributes:
        strategy: ``restart`` the actor, or ``stop`` the system.
        max_restarts: restarts allowed within ``window_s`` before the system stops.
        window_s: the window over which restarts are counted, seconds.
    """

    strategy: Strategy = Strategy.RESTART
    max_restarts: int = 3
    window_s: float = 60.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "strategy", Strategy(self.strategy))
        if self.max_restarts < 0:
            raise ValueError(f"max_restarts must be >= 0, got {self.max_restarts}")
        if not self.window_s > 0:
            raise ValueError(f"window_s must be > 0, got {self.window_s}")


@dataclass(frozen=True, slots=True)
class Failure:
    """A recorded failure.

    Attributes:
        actor: the actor's name.
        where: ``"receive"``, ``"on_start"``, ``"on_failure"`` or ``"on_stop"``.
        error: the exception.
        action: what supervision did (``"restarted"``, ``"stopped system"``, ``"logged"``).
    """

    actor: str
    where: str
    error: BaseException
    action: str


class ActorSystem:
    """Owns actors, their tasks, the topic bus, services, parameters and the clock.

    Args:
        clock: the clock (default :class:`WallClock`).
        supervision: the default policy for every actor.
        auto_advance: with a :class:`SimClock`, advance simulated time whenever
            the system is idle (a task of the system's TaskGroup).
        shutdown_timeout_s: how long stopping waits for a busy actor before
            cancelling it, seconds of the system clock.
    """

    def __init__(
        self,
        clock: Clock | None = None,
        supervision: SupervisionPolicy | None = None,
        auto_advance: bool = False,
        shutdown_timeout_s: float = 5.0,
    ) -> None:
        self.clock: Clock = clock if clock is not None else WallClock()
        self.supervision = supervision or SupervisionPolicy()
        self.bus = TopicBus(self.clock)
        self.services = Services()
        self.params = Parameters()
        self.failures: list[Failure] = []
        self._auto_advance = auto_advance
        self.shutdown_timeout_s = shutdown_timeout_s
        self._actors: dict[str, Actor] = {}
        self._policies: dict[str, SupervisionPolicy] = {}
        self._restart_times: dict[str, deque[float]] = {}
        self._tg: asyncio.TaskGroup | None = None
        self._aux: list[asyncio.Task[Any]] = []
        self._actor_tasks: list[asyncio.Task[None]] = []
        self._clock_task: asyncio.Task[None] | None = None
        self._fatal: Failure | None = None
        self._stopping = False
        self._stopped_event: asyncio.Event | None = None

    # ------------------------------------------------------------ context
    async def __aenter__(self) -> ActorSystem:
        self._tg = asyncio.TaskGroup()
        await self._tg.__aenter__()
        self._stopped_event = asyncio.Event()
        if self._auto_advance:
            if not isinstance(self.clock, SimClock):
                raise ValueError("auto_advance needs a SimClock")
            self._clock_task = self._tg.create_task(
                self.clock.run_auto(self.activity), name="simclock"
            )
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool | None:
        self.stop()
        tg = self._tg
        if tg is None:
            return None
        await self._drain_actors()
        if self._clock_task is not None:
            self._clock_task.cancel()
        try:
            if exc is not None and not isinstance(exc, asyncio.CancelledError):
                # the body's own error propagates unchanged once every task has ended
                await tg.__aexit__(None, None, None)
                return None
            await tg.__aexit__(exc_type, exc, tb)
        finally:
            self._tg = None
        if exc is None and self._fatal is not None:
            fatal = self._fatal
            raise ActorError(
                f"system stopped: actor {fatal.actor!r} failed in {fatal.where}: "
                f"{type(fatal.error).__name__}: {fatal.error}"
            ) from fatal.error
        return None

    async def _drain_actors(self) -> None:
        """Wait (clock still running) for every actor to stop; cancel stragglers.

        An actor still busy after ``shutdown_timeout_s`` (a handler awaiting
        something that never comes) is cancelled; its ``on_stop`` still runs.
        """
        pending = [t for t in self._actor_tasks if not t.done()]
        if not pending:
            return
        loop = asyncio.get_running_loop()
        all_done: asyncio.Future[None] = loop.create_future()
        left = [len(pending)]

        def one_done(_t: asyncio.Task[None]) -> None:
            left[0] -= 1
            if left[0] == 0 and not all_done.done():
                all_done.set_result(None)

        for t in pending:
            t.add_done_callback(one_done)
        try:
            await wait_with_timeout(self.clock, all_done, self.shutdown_timeout_s)
        except TimeoutError:
            stuck = [t.get_name() for t in pending if not t.done()]
            logger.error(
                "shutdown: %s still busy after %s s; cancelling", stuck, self.shutdown_timeout_s
            )
            for t in pending:
                t.cancel()
        except asyncio.CancelledError:
            for t in pending:
                t.cancel()
            raise

    # ------------------------------------------------------------ actors and tasks
    def spawn(self, actor: Actor, supervision: SupervisionPolicy | None = None) -> Actor:
        """Start ``actor`` in its own task of the system's TaskGroup.

        Raises:
            ActorError: if the system is not running or is stopping.
            ValueError: if the name is taken.
        """
        if self._tg is None or self._stopping:
            raise ActorError(f"cannot spawn {actor.name!r}: the system is not running")
        if actor.name in self._actors:
            raise ValueError(f"an actor named {actor.name!r} already exists")
        if actor.state is not ActorState.NEW:
            raise ActorError(f"actor {actor.name!r} was already run once ({actor.state.value})")
        self._actors[actor.name] = actor
        actor._system = self
        if supervision is not None:
            self._policies[actor.name] = supervision
        self._actor_tasks.append(self._tg.create_task(actor._run(self), name=f"actor:{actor.name}"))
        return actor

    def add_task(
        self, coro: Coroutine[Any, Any, Any], name: str, daemon: bool = False
    ) -> asyncio.Task[Any]:
        """Run a plain coroutine in the system's TaskGroup.

        An exception in it stops the system (it is recorded as a failure).
        ``daemon`` tasks are cancelled when the system stops; others are awaited.
        """
        if self._tg is None:
            raise ActorError(f"cannot add task {name!r}: the system is not running")
        task = self._tg.create_task(self._guard(coro, name), name=name)
        if daemon:
            self._aux.append(task)
        return task

    async def _guard(self, coro: Coroutine[Any, Any, Any], name: str) -> Any:
        try:
            return await coro
        except asyncio.CancelledError:
            raise
        except Exception as err:
            logger.exception("task %s failed; stopping the system", name)
            self._fatal = self._fatal or Failure(name, "task", err, "stopped system")
            self.failures.append(Failure(name, "task", err, "stopped system"))
            self.stop()
            return None

    def actor(self, name: str) -> Actor:
        """The actor called ``name``.

        Raises:
            KeyError: naming the known actors.
        """
        try:
            return self._actors[name]
        except KeyError:
            raise KeyError(
                f"no actor {name!r}; actors: {', '.join(sorted(self._actors)) or 'none'}"
            ) from None

    def actors(self) -> list[Actor]:
        """Every actor spawned, sorted by name."""
        return [self._actors[k] for k in sorted(self._actors)]

    # ------------------------------------------------------------ supervision
    def _record_failure(self, actor: str, where: str, error: BaseException) -> None:
        self.failures.append(Failure(actor, where, error, "logged"))

    async def _supervise(self, actor: Actor, error: Exception, message: Any) -> bool:
        """Decide about a failed actor; return True to keep it running (restarted)."""
        where = "on_start" if message is None else "receive"
        policy = self._policies.get(actor.name, self.supervision)
        logger.error(
            "actor %s failed in %s on %s: %s: %s",
            actor.name,
            where,
            type(message).__name__,
            type(error).__name__,
            error,
        )
        if policy.strategy is Strategy.RESTART and not self._stopping:
            now = self.clock.now_s()
            times = self._restart_times.setdefault(actor.name, deque())
            while times and now - times[0] > policy.window_s:
                times.popleft()
            if len(times) < policy.max_restarts:
                times.append(now)
                try:
                    await actor.on_failure(error, message)
                except Exception as hook_err:
                    logger.exception("actor %s: on_failure raised", actor.name)
                    self._fail_system(actor.name, "on_failure", hook_err)
                    return False
                actor.restarts += 1
                self.failures.append(Failure(actor.name, where, error, "restarted"))
                logger.warning(
                    "actor %s restarted (%d/%d in %.3g s)",
                    actor.name,
                    len(times),
                    policy.max_restarts,
                    policy.window_s,
                )
                return True
            logger.error(
                "actor %s exceeded %d restarts in %.3g s; stopping the system",
                actor.name,
                policy.max_restarts,
                policy.window_s,
            )
        self._fail_system(actor.name, where, error)
        return False

    def _fail_system(self, actor: str, where: str, error: BaseException) -> None:
        failure = Failure(actor, where, error, "stopped system")
        self.failures.append(failure)
        if self._fatal is None:
            self._fatal = failure
        self.stop()

    # ------------------------------------------------------------ stopping and waiting
    @property
    def stopping(self) -> bool:
        """Whether the system has begun to stop."""
        return self._stopping

    @property
    def fatal(self) -> Failure | None:
        """The failure that stopped the system, if any."""
        return self._fatal

    def stop(self) -> None:
        """Stop every actor (each finishes the message in hand, then ``on_stop``). Idempotent."""
        self._stopping = True
        for actor in self._actors.values():
            actor.stop()
        for task in self._aux:
            task.cancel()
        if self._stopped_event is not None:
            self._stopped_event.set()

    async def wait_stopped(self) -> None:
        """Wait until something stops the system (a failure, :meth:`stop`)."""
        if self._stopped_event is None:
            raise ActorError("the system is not running")
        await self._stopped_event.wait()

    def is_idle(self) -> bool:
        """Whether every actor waits with nothing queued and no work of its own left."""
        return all(
            a.state is ActorState.STOPPED or (a.idle and not a.working)
            for a in self._actors.values()
        )

    async def wait_idle(self, timeout_s: float = 10.0, settle_turns: int = 50) -> None:
        """Wait until every actor is idle for ``settle_turns`` loop turns in a row.

        With a :class:`SimClock` and ``auto_advance`` pending timers (e.g. a
        scripted trajectory) keep the system busy until they are done; idle is
        then checked where the clock finds the loop with nothing to run (see
        :meth:`SimClock.quiet`), and ``settle_turns`` is not used.

        Raises:
            AskTimeoutError: if the system is still busy after ``timeout_s``
                seconds of the system clock.
            ActorError: if the system stopped because of a failure meanwhile.
        """
        start_s = self.clock.now_s()
        clock = self.clock
        # exact: looked at only where the loop has nothing to run, never spinning beside
        # the clock (a spinning task would keep the loop busy and time from moving)
        while isinstance(clock, SimClock) and self._clock_task is not None:
            if self._clock_task.done():
                break  # the system is closing: nothing tells the waiters any more
            await clock.quiet()
            if self._check_ended(start_s, timeout_s) or self.is_idle():
                return
        pause_s = 0.0 if isinstance(clock, SimClock) else 0.0005
        quiet = 0
        while quiet < settle_turns:
            await asyncio.sleep(pause_s if quiet == 0 else 0)
            if self._check_ended(start_s, timeout_s):
                return
            quiet = quiet + 1 if self.is_idle() else 0

    def _check_ended(self, start_s: float, timeout_s: float) -> bool:
        """For :meth:`wait_idle`: True if stopped on request; raises its errors."""
        if self._stopping and self._fatal is None:
            return True  # stopped on request (Ctrl-C, stop()): nothing more will happen
        if self._fatal is not None:
            raise ActorError(
                f"system stopped: actor {self._fatal.actor!r} failed: {self._fatal.error}"
            ) from self._fatal.error
        if self.clock.now_s() - start_s > timeout_s:
            raise AskTimeoutError(f"the system was still busy after {timeout_s} s")
        return False

    def activity(self) -> int:
        """A counter that grows with every message handled or published (for SimClock)."""
        return sum(a.processed + a.mailbox_depth for a in self._actors.values()) + sum(
            t.published for t in self.bus.topics()
        )
