"""The cycle clock: a thread that sleeps to absolute deadlines, and its backup.

asyncio timers resolve to about a millisecond here, too coarse for a 2 ms cycle;
a thread sleeping to absolute deadlines ``t0 + k * period`` does not accumulate
drift. After a stall longer than a period the clock skips the missed cycles
(counting them) instead of bursting through them.

On a virtual machine most of the cycles a lone clock thread misses are the
host's: the vCPU it sleeps on is not run when its timer fires. A *backup*
thread, pinned to another CPU, sleeps to each deadline plus half a period and
runs the cycle when the primary has not started it by then; whichever thread
comes first runs it, a lock keeps cycles from overlapping and each index runs
once. Measured here with two idle threads pinned to the two vCPUs (20 s at
500 Hz, several runs): the primary alone woke a whole period late on
0.14-0.86 % of deadlines, both together on 0.02-0.63 %; the gain is large
unless the host stalls the whole VM, which no thread can help.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from array import array
from collections.abc import Callable
from typing import Literal

from ._realtime import make_process_realtime

logger = logging.getLogger(__name__)


class CycleClock:
    """Calls ``cycle(index, start_s)`` once per period on dedicated threads.

    Args:
        period_s: the cycle period, s.
        cycle: called with the cycle index (skipped cycles advance it) and the
            monotonic time the cycle started, on the primary thread or, when the
            primary is late, on the backup (never both at once). If it raises,
            the clock stops and ``on_error`` gets the exception.
        on_error: called (on the clock thread) with an exception ``cycle`` raised.
        name: the primary thread's name (the backup's gets ``-backup``).
        record_starts: keep every cycle's start time in :attr:`starts_s` (bench).
        spin_s: the primary busy-waits this long before each deadline for a
            tighter start (costs CPU; 0 sleeps all the way).
        realtime_priority: on start, raise the process's threads (the clock's
            included) to SCHED_FIFO at this priority (1..99) when permitted; None
            leaves normal scheduling. See ``_realtime`` for why the whole process.
        backup_offset_s: the backup thread wakes this long after each deadline
            (``0 < offset < period_s``); None: no backup thread. Default: half
            a period. With two or more CPUs allowed, the primary and the backup
            are pinned to two different ones (chosen by process id, so several
            processes' clocks spread out), so one stalled CPU does not stop both.

    Raises:
        ValueError: ``period_s`` is not positive, or ``backup_offset_s`` is not
            inside the period.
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
        backup_offset_s: float | Literal["half"] | None = "half",
    ) -> None:
        if period_s <= 0:
            raise ValueError(f"period_s must be > 0 (got {period_s})")
        if backup_offset_s == "half":
            backup_offset_s = period_s / 2
        if backup_offset_s is not None and not 0 < backup_offset_s < period_s:
            raise ValueError(
                f"backup_offset_s must be inside the period, 0 < offset < {period_s} "
                f"(got {backup_offset_s}); None runs no backup"
            )
        self.period_s = period_s
        self.backup_offset_s: float | None = backup_offset_s
        self._cycle = cycle
        self._on_error = on_error
        self._name = name
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._running_cycle = threading.Lock()
        self._next = 0
        self._t0 = 0.0
        self.spin_s = spin_s
        self.realtime_priority = realtime_priority
        self.cycles_run = 0
        #: Cycles the backup thread ran (the primary was late).
        self.backup_cycles = 0
        self.skipped = 0
        self.starts_s: array[float] | None = array("d") if record_starts else None

    @property
    def running(self) -> bool:
        """Whether the clock thread is alive."""
        return any(t.is_alive() for t in self._threads)

    def start(self) -> None:
        """Start the threads; the first cycle runs one period from now.

        Raises:
            RuntimeError: already running.
        """
        if self.running:
            raise RuntimeError("the cycle clock is already running")
        self._stop.clear()
        self._next = 0
        self._t0 = time.perf_counter() + self.period_s
        cpus = _two_cpus()
        roles = [(self._name, 0.0, cpus[0] if cpus else None)]
        if self.backup_offset_s is not None:
            roles.append((f"{self._name}-backup", self.backup_offset_s, cpus[1] if cpus else None))
        self._threads = [
            threading.Thread(target=self._run, args=role, name=role[0], daemon=True)
            for role in roles
        ]
        for thread in self._threads:
            thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop after the current cycle and join the threads (idempotent)."""
        self._stop.set()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout_s)
                if thread.is_alive():
                    logger.warning("cycle clock thread did not stop within %.1f s", timeout_s)
        self._threads = []

    def _run(self, name: str, offset_s: float, cpu: int | None) -> None:
        if cpu is not None:
            try:
                os.sched_setaffinity(0, {cpu})  # this thread only
            except OSError as err:
                logger.info("%s: cannot pin to CPU %d (%s); running unpinned", name, cpu, err)
        if self.realtime_priority is not None:
            make_process_realtime(self.realtime_priority)
        period, t0 = self.period_s, self._t0
        primary = offset_s == 0.0
        spin = self.spin_s if primary else 0.0
        k = 0
        while not self._stop.is_set():
            k = max(k, self._next)
            deadline = t0 + k * period
            wait = deadline + offset_s - time.perf_counter() - spin
            if wait > 0:
                time.sleep(wait)
            while time.perf_counter() < deadline + offset_s:
                pass
            if self._stop.is_set() or not self._running_cycle.acquire(blocking=False):
                k += 1  # the other thread is running cycle k (or a later one)
                continue
            try:
                due = self._next
                if due > k:
                    continue  # the other thread ran it already
                # due < k after this thread found the lock busy for a long cycle:
                # the cycles since are counted as skipped from due's deadline
                if not self._run_one(due, t0 + due * period, primary):
                    return
                k = self._next
            finally:
                self._running_cycle.release()

    def _run_one(self, k: int, deadline: float, primary: bool) -> bool:
        """Run cycle ``k`` (or the one due now, after a stall); False: stop."""
        period = self.period_s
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
            self._stop.set()
            if self._on_error is not None:
                self._on_error(err)
            return False
        self.cycles_run += 1
        if not primary:
            self.backup_cycles += 1
        self._next = k + 1
        return True


def _two_cpus() -> tuple[int, int] | None:
    """Two neighbouring CPUs of those this process may run on, picked by process id
    so that clocks of several processes do not all pile onto the first CPU; None
    with one CPU or no affinity API."""
    getter = getattr(os, "sched_getaffinity", None)
    if getter is None:
        return None
    cpus = sorted(getter(0))
    if len(cpus) < 2:
        return None
    first = os.getpid() % len(cpus)
    return cpus[first], cpus[(first + 1) % len(cpus)]
