"""Crossing threads into asyncio (latest value wins) and the cycle clock's skipping."""

from __future__ import annotations

import asyncio
import itertools
import threading
import time

import pytest

from visurf.drivers.canopen import CycleClock, LatestValue, NodeLocks


async def test_latest_value_wins_across_threads() -> None:
    channel: LatestValue[int] = LatestValue(asyncio.get_running_loop())

    def produce() -> None:
        for i in range(1000):
            channel.publish(i)

    thread = threading.Thread(target=produce)
    thread.start()
    thread.join()
    assert await channel.get() == 999  # everything older was replaced, never queued
    assert channel.dropped == 999
    channel.publish(1000)
    channel.close()
    assert [v async for v in channel] == [1000]  # the last value survives close


async def test_a_waiting_reader_wakes_on_publish_from_a_thread() -> None:
    channel: LatestValue[str] = LatestValue(asyncio.get_running_loop())
    loop = asyncio.get_running_loop()
    loop.call_later(0.01, lambda: threading.Thread(target=channel.publish, args=("hi",)).start())
    assert await asyncio.wait_for(channel.get(), 5.0) == "hi"


async def test_node_locks_serialise_calls_per_node() -> None:
    locks = NodeLocks()
    inside = []

    def work(tag: int) -> int:
        inside.append(tag)
        assert len(inside) == 1, "two SDO calls to one node overlapped"
        time.sleep(0.005)
        inside.pop()
        return tag

    results = await asyncio.gather(*(locks.run(5, lambda t=t: work(t)) for t in range(4)))
    assert results == [0, 1, 2, 3]


def test_clock_skips_cycles_after_a_stall_instead_of_bursting() -> None:
    seen: list[int] = []
    done = threading.Event()

    def cycle(index: int, start_s: float) -> None:
        seen.append(index)
        if len(seen) == 3:
            time.sleep(0.1)  # a 100 ms stall of a 10 ms clock
        if len(seen) == 8:
            done.set()

    clock = CycleClock(0.01, cycle)
    clock.start()
    assert done.wait(5.0)
    clock.stop()
    assert clock.skipped >= 5
    jumps = [b - a for a, b in itertools.pairwise(seen)]
    assert all(j >= 1 for j in jumps)
    assert sum(j - 1 for j in jumps) == clock.skipped  # every missed index is counted


def test_clock_reports_a_failing_cycle_and_stops() -> None:
    errors: list[BaseException] = []
    stopped = threading.Event()

    def cycle(index: int, start_s: float) -> None:
        raise RuntimeError("boom")

    def on_error(err: BaseException) -> None:
        errors.append(err)
        stopped.set()

    clock = CycleClock(0.005, cycle, on_error=on_error)
    clock.start()
    assert stopped.wait(5.0)
    clock.stop()
    assert isinstance(errors[0], RuntimeError) and clock.cycles_run == 0


def test_realtime_request_is_validated_and_never_fatal() -> None:
    from visurf.drivers.canopen._realtime import make_realtime, process_thread_ids

    with pytest.raises(ValueError, match=r"1\.\.99"):
        make_realtime([], 0)
    outcome: list[bool] = []
    probe = threading.Thread(
        target=lambda: outcome.append(make_realtime([threading.get_native_id()], 1))
    )
    probe.start()
    probe.join()
    assert outcome in ([True], [False])  # raised, or refused and logged: never an exception
    assert threading.get_native_id() in process_thread_ids()


def test_the_backup_thread_runs_the_cycles_a_stalled_primary_misses(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The primary oversleeps 200 ms (its CPU not run, say); the backup, half a
    period behind each deadline, runs those cycles: none is skipped or run twice."""
    from visurf.drivers.canopen import _clock

    period = 0.04  # the backup has 20 ms of slack per cycle: wide for a loaded machine
    ran: list[tuple[int, str]] = []
    done = threading.Event()
    real_sleep = time.sleep
    stall = {"left": 1}

    def sleep(seconds: float) -> None:
        if threading.current_thread().name == "visurf-cycle" and len(ran) >= 3 and stall["left"]:
            stall["left"] = 0
            seconds += 0.2
        real_sleep(seconds)

    def cycle(index: int, start_s: float) -> None:
        ran.append((index, threading.current_thread().name))
        if len(ran) == 15:
            done.set()

    monkeypatch.setattr(_clock.time, "sleep", sleep)
    clock = CycleClock(period, cycle)
    clock.start()
    assert done.wait(10.0)
    clock.stop()
    indices = [i for i, _ in ran]
    assert indices == sorted(set(indices))  # every cycle once, in order
    assert indices[-1] - indices[0] + 1 == len(indices) + clock.skipped
    backup = [i for i, name in ran if name == "visurf-cycle-backup"]
    assert len(backup) >= 3 and clock.backup_cycles == len(backup)
    assert clock.skipped <= 1  # a lone clock would have skipped ~5 cycles here


def test_the_backup_offset_must_lie_inside_the_period() -> None:
    with pytest.raises(ValueError, match="inside the period"):
        CycleClock(0.002, lambda i, t: None, backup_offset_s=0.002)
    assert CycleClock(0.002, lambda i, t: None).backup_offset_s == 0.001
    assert CycleClock(0.002, lambda i, t: None, backup_offset_s=None).backup_offset_s is None


def test_every_missed_index_is_counted_whichever_thread_overran(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A long cycle on the backup while the primary keeps waking to busy cycles:
    the indices the clock moves past are all counted as skipped."""
    from visurf.drivers.canopen import _clock

    period = 0.02
    ran: list[tuple[int, str]] = []
    done = threading.Event()
    real_sleep = time.sleep
    state = {"stall": 1, "long": 1}

    def sleep(seconds: float) -> None:
        if threading.current_thread().name == "visurf-cycle" and len(ran) >= 3 and state["stall"]:
            state["stall"] = 0
            seconds += 0.05  # the primary oversleeps: the backup takes the next cycle
        real_sleep(seconds)

    def cycle(index: int, start_s: float) -> None:
        name = threading.current_thread().name
        ran.append((index, name))
        if name.endswith("-backup") and state["long"]:
            state["long"] = 0
            real_sleep(3.5 * period)  # and overruns it
        if len(ran) == 12:
            done.set()

    class SlowToComeBack:
        """The cycle lock; the backup, done with its long cycle, is slow to loop
        back, so the primary (which found the lock busy meanwhile) is first."""

        def __init__(self) -> None:
            self._lock = threading.Lock()

        def acquire(self, blocking: bool = True) -> bool:
            return self._lock.acquire(blocking)

        def release(self) -> None:
            self._lock.release()
            if threading.current_thread().name.endswith("-backup") and not state["long"]:
                state["long"] = -1
                real_sleep(2 * period)

    monkeypatch.setattr(_clock.time, "sleep", sleep)
    clock = CycleClock(period, cycle)
    clock._running_cycle = SlowToComeBack()  # type: ignore[assignment]
    clock.start()
    assert done.wait(10.0)
    clock.stop()
    indices = [i for i, _ in ran]
    assert indices == sorted(set(indices))
    assert any(name.endswith("-backup") for _, name in ran)
    assert clock.skipped >= 2
    assert indices[-1] - indices[0] + 1 == len(indices) + clock.skipped
