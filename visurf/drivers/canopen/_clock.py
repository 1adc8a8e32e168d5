"""The cycle clock: a thread that sleeps to absolute deadlines.

asyncio timers resolve to about a millisecond here, too coarse for a 2 ms cycle;
a thread sleeping to absolute deadlines ``t0 + k * period`` does not accumulate
drift. After a stall longer than a period the clock skips the missed cycles
(counting them) instead of bursting through them.
"""

from __future__ import annotations

import logging
import threading
import time
from array import array
from collections.abc import Callable

from ._realtime import make_process_realtime

logger = logging.getLogger(__name__)


class CycleClock:
    """Calls ``cycle(index, start_s)`` once per period on a dedicated thread.

    Args:
        period_s: the cycle period, s.
        cycle: called with the cycle index (skipped cycles advance it) and the
            monotonic time the cycle started. If it raises, the clock stops and
            ``on_error`` gets the exception.
        on_error: called (on the clock thread) with an exception ``cycle`` raised.
        name: the thread's name.
        record_starts: keep every cycle's start time in :attr:`starts_s` (bench).
        spin_s: busy-wait this long before each deadline for a tighter start
            (costs CPU; 0 sleeps all the way).
        realtime_priority: on start, raise the process's threads (this one
            included) to SCHED_FIFO at this priority (1..99) when permitted; None
            leaves normal scheduling. See ``_realtime`` for why the whole process.
    """

    def __init__(
        self,
        period_s: float,
        cycle: Callable[[int, float], None],
        *,
        on_error: Callable[[BaseException], None] | None = None,
        name: str = "visurf-cycle",
        record_starts: bool = False,
        spin_s: float = 0.0,
        realtime_priority: int | None = None,
    ) -> None:
        if period_s <= 0:
            raise ValueError(f"period_s must be > 0 (got {period_s})")
        self.period_s = period_s
        self._cycle = cycle
        self._on_error = on_error
        self._name = name
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.spin_s = spin_s
        self.realtime_priority = realtime_priority
        self.cycles_run = 0
        self.skipped = 0
        self.starts_s: array[float] | None = array("d") if record_starts else None

    @property
    def running(self) -> bool:
        """Whether the clock thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start the thread; the first cycle runs one period from now.

        Raises:
            RuntimeError: already running.
        """
        if self.running:
            raise RuntimeError("the cycle clock is already running")
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop after the current cycle and join the thread (idempotent)."""
        self._stop.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
            if thread.is_alive():
                logger.warning("cycle clock thread did not stop within %.1f s", timeout_s)
        self._thread = None

    def _run(self) -> None:
        if self.realtime_priority is not None:
            make_process_realtime(self.realtime_priority)
        period = self.period_s
        t0 = time.perf_counter() + period
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * period
            now = time.perf_counter()
            wait = deadline - now - self.spin_s
            if wait > 0:
                time.sleep(wait)
            while time.perf_counter() < deadline:
                pass
            now = time.perf_counter()
            late = now - deadline
            if late >= period:
                missed = int(late // period)
                k += missed
                self.skipped += missed
                logger.debug("cycle clock stalled %.1f ms: skipped %d cycles", 1e3 * late, missed)
            if self.starts_s is not None:
                self.starts_s.append(now)
            try:
                self._cycle(k, time.monotonic())
            except BaseException as err:
                logger.exception("cycle %d failed; the cycle clock stops", k)
                if self._on_error is not None:
                    self._on_error(err)
                return
            self.cycles_run += 1
            k += 1
