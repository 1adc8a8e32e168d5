"""Clocks for the actor runtime: wall time for real runs, simulated time for tests.

Every timed wait in the runtime (ask timeouts, scripted trajectories, rate
measurement) goes through a :class:`Clock`, so a test can run a whole launch
deterministically on a :class:`SimClock` without a single real sleep.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import heapq
import itertools
import logging
from collections.abc import Callable, Iterator
from typing import Protocol, TypeVar, runtime_checkable

logger = logging.getLogger(__name__)

T = TypeVar("T")

#: How long :meth:`SimClock.run_auto` sleeps in real time while the clock is held
#: (a worker thread boots a device) or nothing is timed, s: the GIL goes to the thread.
HELD_POLL_S = 0.0005


@runtime_checkable
class Clock(Protocol):
    """What the runtime needs from a clock."""

    def now_s(self) -> float:
        """Return the current time, seconds."""
        ...

    def timer(self, delay_s: float) -> asyncio.Future[None]:
        """Return a future that completes ``delay_s`` seconds from now.

        Cancelling the future cancels the timer.
        """
        ...

    async def sleep(self, delay_s: float) -> None:
        """Suspend the caller for ``delay_s`` seconds of this clock's time."""
        ...


async def wait_with_timeout(clock: Clock, fut: asyncio.Future[T], timeout_s: float) -> T:
    """Wait for ``fut`` for at most ``timeout_s`` seconds of ``clock`` time.

    Unlike :func:`asyncio.wait_for` this creates no task and honours a
    simulated clock. ``fut`` is left untouched when the timeout fires.

    Raises:
        TimeoutError: if ``fut`` did not complete in time.
    """
    if fut.done():
        return fut.result()
    timer = clock.timer(timeout_s)
    try:
        await asyncio.wait((fut, timer), return_when=asyncio.FIRST_COMPLETED)
    finally:
        timer.cancel()
    if fut.done():
        return fut.result()
    raise TimeoutError(f"no result within {timeout_s} s")


class WallClock:
    """The event loop's monotonic clock (``loop.time()``)."""

    def now_s(self) -> float:
        """Return the loop's monotonic time, seconds."""
        return asyncio.get_running_loop().time()

    def timer(self, delay_s: float) -> asyncio.Future[None]:
        """Return a future completed by ``loop.call_later`` after ``delay_s`` seconds."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()
        handle = loop.call_later(max(0.0, delay_s), _resolve, fut)
        fut.add_done_callback(lambda _f: handle.cancel())
        return fut

    async def sleep(self, delay_s: float) -> None:
        """Sleep ``delay_s`` real seconds."""
        await asyncio.sleep(max(0.0, delay_s))


def _resolve(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)


class SimClock:
    """A simulated clock: time moves only when told to, so tests never really sleep.

    Time advances either explicitly with :meth:`advance` or automatically
    while :meth:`run_auto` is running: whenever every task is waiting on the
    clock (the event loop has nothing else to run), the clock jumps to the
    earliest pending deadline. With no I/O in play this is deterministic: the
    same program produces the same interleaving.

    Args:
        start_s: the initial time, seconds.
        idle_yields: event-loop turns :meth:`advance` gives woken tasks between
            timers (and :meth:`run_auto` waits, on an event loop whose ready
            queue it cannot see, before deciding the system is idle).
    """

    def __init__(self, start_s: float = 0.0, idle_yields: int = 20) -> None:
        if idle_yields < 1:
            raise ValueError(f"idle_yields must be >= 1, got {idle_yields}")
        self._now_s = float(start_s)
        self._idle_yields = idle_yields
        self._heap: list[tuple[float, int, asyncio.Future[None]]] = []
        self._counter = itertools.count()
        self._holds = 0
        self._quiet_waiters: list[asyncio.Future[None]] = []

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Keep :meth:`run_auto` from moving time while the block runs.

        For work that takes real time off the event loop and must not let
        simulated time jump meanwhile: a device booting over its bus in a
        worker thread leaves the loop idle, yet nothing simulated should
        happen before it is up. :meth:`advance` is not held.
        """
        self._holds += 1
        try:
            yield
        finally:
            self._holds -= 1

    def now_s(self) -> float:
        """Return the simulated time, seconds."""
        return self._now_s

    def timer(self, delay_s: float) -> asyncio.Future[None]:
        """Return a future completed when simulated time reaches now + ``delay_s``."""
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        deadline = self._now_s + max(0.0, delay_s)
        heapq.heappush(self._heap, (deadline, next(self._counter), fut))
        return fut

    async def sleep(self, delay_s: float) -> None:
        """Sleep ``delay_s`` simulated seconds (someone must advance the clock)."""
        await self.timer(delay_s)

    def pending(self) -> int:
        """Return how many live timers are waiting."""
        return sum(1 for _, _, fut in self._heap if not fut.done())

    def _fire_due(self) -> int:
        fired = 0
        while self._heap and self._heap[0][0] <= self._now_s:
            _, _, fut = heapq.heappop(self._heap)
            if not fut.done():
                fut.set_result(None)
                fired += 1
        return fired

    def _next_deadline(self) -> float | None:
        while self._heap and self._heap[0][2].done():
            heapq.heappop(self._heap)
        return self._heap[0][0] if self._heap else None

    async def _settle(self) -> None:
        for _ in range(self._idle_yields):
            await asyncio.sleep(0)

    async def advance(self, delta_s: float) -> None:
        """Move time forward by ``delta_s``, firing timers in deadline order.

        Between timers the loop is given turns so woken tasks run (and may set
        new timers inside the window) before time moves on.

        Raises:
            ValueError: if ``delta_s`` is negative.
        """
        if delta_s < 0:
            raise ValueError(f"time cannot go backwards (delta_s={delta_s})")
        end_s = self._now_s + delta_s
        await self._settle()
        while True:
            nxt = self._next_deadline()
            if nxt is None or nxt > end_s:
                break
            self._now_s = max(self._now_s, nxt)
            self._fire_due()
            await self._settle()
        self._now_s = end_s

    async def quiet(self) -> None:
        """Wait until :meth:`run_auto` next finds the loop with nothing to run.

        Resolves before time moves on from that point, once per point: a
        waiter that waits again is told at the next point, after the jump.
        For code that must see the system at rest (``ActorSystem.wait_idle``)
        without spinning beside the clock, which would keep the loop busy.
        Only :meth:`run_auto` resolves it (every waiter, too, when it ends):
        await it only while that runs or is about to.
        """
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._quiet_waiters.append(fut)
        await fut

    def _tell_quiet(self) -> bool:
        waiters, self._quiet_waiters = self._quiet_waiters, []
        told = False
        for fut in waiters:
            if not fut.done():
                fut.set_result(None)
                told = True
        return told

    async def run_auto(self, activity: Callable[[], int] | None = None) -> None:
        """Advance time whenever the program is idle, forever (cancel to stop).

        Idle is exact: the event loop has no callback or task step ready but
        this one, so every chain of messages, futures and task wake-ups has run
        to its end before time moves on, however many loop turns it takes.
        While :meth:`held`, or with no timer pending, it polls in real time
        (:data:`HELD_POLL_S`), leaving the GIL to the threads that hold it.

        Args:
            activity: a counter that grows whenever the program does something
                (messages handled, published); used only on an event loop
                whose ready queue is not visible (not asyncio's own loops):
                time then jumps after ``idle_yields`` loop turns in which the
                counter did not change.

        Run it as a task of the system's TaskGroup (``ActorSystem(clock=SimClock(),
        auto_advance=True)`` does that).
        """
        loop = asyncio.get_running_loop()
        ready = getattr(loop, "_ready", None)  # asyncio.BaseEventLoop's queue of ready handles
        try:
            if not isinstance(ready, collections.deque):
                await self._run_auto_counting(activity)
                return
            told = False
            while True:
                await asyncio.sleep(0)
                if ready:
                    continue  # something else runs this turn or the next: not idle
                if self._holds:
                    await asyncio.sleep(HELD_POLL_S)
                    continue
                if not told and self._tell_quiet():
                    told = True  # the waiters look first; time moves at the next quiet point
                    continue
                nxt = self._next_deadline()
                if nxt is None:
                    await asyncio.sleep(HELD_POLL_S)  # nothing timed: a thread or a stop comes
                    told = False
                    continue
                self._now_s = max(self._now_s, nxt)
                self._fire_due()
                told = False
        finally:
            self._tell_quiet()

    async def _run_auto_counting(self, activity: Callable[[], int] | None) -> None:
        last = activity() if activity is not None else 0
        while True:
            quiet = 0
            while quiet < self._idle_yields:
                await asyncio.sleep(0)
                now = activity() if activity is not None else 0
                quiet = quiet + 1 if now == last else 0
                last = now
            if self._holds:
                continue
            self._tell_quiet()
            nxt = self._next_deadline()
            if nxt is None:
                continue
            self._now_s = max(self._now_s, nxt)
            self._fire_due()
