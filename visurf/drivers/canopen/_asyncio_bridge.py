"""Crossing from the driver's threads into asyncio, and SDO off the loop.

python-can and canopen call back on their Notifier threads and the cycle runs on
its own clock thread; none of them may touch the event loop directly. A
:class:`LatestValue` is filled from any thread with :meth:`LatestValue.publish`
(which schedules at most one wake-up with ``call_soon_threadsafe``) and read in
the loop as an async iterator: state streams are "latest value wins", so a slow
reader skips stale samples instead of queueing them. :class:`NodeLocks` runs
blocking SDO calls in a worker thread, one lock per node.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

logger = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


class LatestValue(Generic[T]):
    """A single-slot, latest-value-wins channel from threads into one event loop.

    Args:
        loop: the loop the reader runs in.

    Iterating yields every value published after the previous one was read; a
    value replaced before it was read counts in :attr:`dropped`. Iteration ends
    after :meth:`close`.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._lock = threading.Lock()
        self._value: T | None = None
        self._has_value = False
        self._wake_scheduled = False
        self._closed = False
        self._event = asyncio.Event()
        self.dropped = 0

    def publish(self, value: T) -> None:
        """Replace the slot's value (any thread). A no-op once closed or the loop is gone."""
        with self._lock:
            if self._closed:
                return
            if self._has_value:
                self.dropped += 1
            self._value = value
            self._has_value = True
            if self._wake_scheduled:
                return
            self._wake_scheduled = True
        try:
            self._loop.call_soon_threadsafe(self._wake)
        except RuntimeError:  # the loop is closed: nobody is reading any more
            with self._lock:
                self._closed = True

    def _wake(self) -> None:
        with self._lock:
            self._wake_scheduled = False
        self._event.set()

    def close(self) -> None:
        """End iteration (any thread)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        with contextlib.suppress(RuntimeError):  # the loop is closed already
            self._loop.call_soon_threadsafe(self._event.set)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    async def get(self) -> T:
        """Wait for the next value.

        Raises:
            StopAsyncIteration: the channel was closed and is empty.
        """
        while True:
            with self._lock:
                if self._has_value:
                    value = self._value
                    self._value = None
                    self._has_value = False
                    self._event.clear()
                    return value  # type: ignore[return-value]
                if self._closed:
                    raise StopAsyncIteration
                self._event.clear()
            await self._event.wait()

    def __aiter__(self) -> LatestValue[T]:
        return self

    async def __anext__(self) -> T:
        return await self.get()


class NodeLocks:
    """One lock per CANopen node, so SDO transfers to a node never interleave."""

    def __init__(self) -> None:
        self._guard = threading.Lock()
        self._locks: dict[int, threading.Lock] = {}

    def lock(self, key: int) -> threading.Lock:
        """The lock of node ``key`` (created on first use)."""
        with self._guard:
            return self._locks.setdefault(key, threading.Lock())

    def call(self, key: int, fn: Callable[[], R]) -> R:
        """Run ``fn`` holding node ``key``'s lock (blocking; any thread)."""
        with self.lock(key):
            return fn()

    async def run(self, key: int, fn: Callable[[], R]) -> R:
        """Run the blocking ``fn`` in a worker thread holding node ``key``'s lock."""
        return await asyncio.to_thread(self.call, key, fn)
