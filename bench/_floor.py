"""The machine's floor for a clocked loop: how late an idle sleeper wakes.

A thread (or process) that does nothing but sleep to absolute deadlines
``t0 + k * period`` shows what the host alone takes away: on a shared VM it
wakes late now and then however little the loop does. The drivers and haptics
suites report it next to their own figures. ``python -m bench._floor PERIOD
SECONDS`` runs the sleeper as its own process (its own GIL) and prints its
figures as JSON, so a run can be measured against the floor of the same
seconds.
"""

from __future__ import annotations

import json
import os
import sys
import time


def sleep_lateness(period: float, seconds: float) -> list[float]:
    """Sleep to ``seconds / period`` absolute deadlines; how late each wake-up was, s."""
    late: list[float] = []
    t0 = time.perf_counter() + period
    for k in range(int(seconds / period)):
        deadline = t0 + k * period
        wait = deadline - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        late.append(time.perf_counter() - deadline)
    return late


def late_fractions(late: list[float], period: float) -> dict[str, float]:
    """Shares of wake-ups late by more than half a period and by a whole period."""
    n = max(1, len(late))
    return {
        "over_half_period": sum(1 for x in late if x > period / 2) / n,
        "over_period": sum(1 for x in late if x >= period) / n,
    }


#: The SCHED_FIFO priority of a real-time floor (``fifo``): a device process's.
FIFO_PRIORITY = 50


if __name__ == "__main__":
    period_s, seconds_s = float(sys.argv[1]), float(sys.argv[2])
    realtime = False
    if sys.argv[3:] == ["fifo"]:  # the floor of a real-time process: sleep under SCHED_FIFO
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
            realtime = True
        except (AttributeError, OSError):
            pass
    figures = late_fractions(sleep_lateness(period_s, seconds_s), period_s)
    print(json.dumps({**figures, "realtime": realtime}))
