"""Optional real-time scheduling (Linux SCHED_FIFO) for the driver's threads.

On a loaded machine an ordinary thread can wait a whole scheduler time slice
(several ms) before it runs, longer than a 2 ms cycle. Raising only the cycle
clock and the Notifier threads is not enough in CPython: any other thread of the
process (heartbeat timers, the event loop) may hold the GIL when the scheduler
preempts it, and the real-time threads then wait for it (priority inversion).
Measured here (2 vCPUs shared with other work): under heavy load (load
average 3) 86 % of 500 Hz cycles completed with only those threads raised and
99.3 % with the whole process raised, so :func:`make_process_realtime` raises
every thread of the process (threads started later inherit the policy). On a
lightly loaded machine it is worse than normal scheduling (95-97 % against
98 %): equal-priority SCHED_FIFO threads do not preempt each other on wake-up,
so the hand-offs of a cycle wait longer (median cycle 1.2 ms against 0.7 ms).
It is therefore off by default; turn it on for a host that runs other load.

It needs the privilege (root, CAP_SYS_NICE or an rtprio limit); without it the
request is logged and ignored, and the driver runs with more jitter. The
threads block between cycles, and Linux keeps 5 % of each second for normal
tasks (``sched_rt_runtime_us``), so a raised process cannot lock the machine;
but a coroutine that busy-loops would now starve normal processes on its core.
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Iterable

logger = logging.getLogger(__name__)


def make_realtime(thread_ids: Iterable[int], priority: int) -> bool:
    """Put native threads ``thread_ids`` under SCHED_FIFO at ``priority`` (1..99).

    Returns:
        True when every thread was raised; False (logged) when not permitted or
        not supported here.

    Raises:
        ValueError: ``priority`` is outside 1..99.
    """
    if not 1 <= priority <= 99:
        raise ValueError(f"realtime priority must be 1..99 (got {priority})")
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None:
        logger.warning("real-time scheduling is not supported on this platform; ignored")
        return False
    try:
        for tid in thread_ids:
            setter(tid, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as err:
        logger.warning(
            "cannot raise driver threads to SCHED_FIFO %d (%s); running without real-time "
            "priority (grant CAP_SYS_NICE or an rtprio limit)",
            priority,
            err.strerror,
        )
        return False
    return True


def process_thread_ids() -> list[int]:
    """Native ids of every thread of this process (Linux ``/proc``), else this thread's."""
    try:
        return [int(tid) for tid in os.listdir("/proc/self/task")]
    except OSError:
        return [threading.get_native_id()]


def make_process_realtime(priority: int) -> bool:
    """Raise every thread of the process to SCHED_FIFO ``priority`` (see module doc)."""
    return make_realtime(process_thread_ids(), priority)


def make_process_normal() -> None:
    """Put every thread of the process back under normal scheduling (SCHED_OTHER)."""
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None:
        return
    for tid in process_thread_ids():
        try:
            setter(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError as err:
            logger.debug("cannot set thread %d back to normal scheduling: %s", tid, err)
