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
:func:`bounded_realtime` bounds that: a real-time thread that runs
:data:`RUNAWAY_S` without blocking puts the process back under normal
scheduling (the kernel's ``RLIMIT_RTTIME`` soft limit, SIGXCPU), and one that
goes on to :data:`KILL_S` is killed (its hard limit).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Iterable, Iterator
from typing import Any

logger = logging.getLogger(__name__)

#: A real-time thread that runs this long without blocking is a runaway (a cycle
#: needs a fraction of a millisecond): the process goes back to normal scheduling.
RUNAWAY_S = 0.2
#: One that keeps the CPU this long even so is killed by the kernel.
KILL_S = 5.0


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


@contextlib.contextmanager
def bounded_realtime(runaway_s: float = RUNAWAY_S, kill_s: float = KILL_S) -> Iterator[None]:
    """While inside, bound how long a real-time thread of this process may run unblocked.

    A thread under SCHED_FIFO that runs ``runaway_s`` without a blocking call
    makes the kernel send SIGXCPU; the handler puts every thread of the process
    back under normal scheduling and logs it. One that runs ``kill_s`` is
    killed (SIGKILL), handler or not. The handler needs the main thread: from
    another thread only the kill limit is set. Without ``RLIMIT_RTTIME`` (not
    Linux) nothing is bounded. On exit the previous handler and soft limit
    return; the kill limit stays (lowering a hard limit cannot be undone without
    CAP_SYS_RESOURCE), which bounds nothing but a runaway.
    """
    import resource

    which = getattr(resource, "RLIMIT_RTTIME", None)
    if which is None:
        yield
        return
    main = threading.current_thread() is threading.main_thread()
    previous_soft, previous_hard = resource.getrlimit(which)
    hard = round(kill_s * 1e6)
    if previous_hard != resource.RLIM_INFINITY:
        hard = min(hard, previous_hard)
    soft = min(round(runaway_s * 1e6), hard) if main else hard

    def runaway(_signum: int, _frame: Any) -> None:
        make_process_normal()
        logger.error(
            "a real-time thread ran %.2f s without blocking: the process is back under "
            "normal scheduling",
            runaway_s,
        )

    try:
        resource.setrlimit(which, (soft, hard))
    except (OSError, ValueError) as err:
        logger.warning("cannot bound real-time run time (RLIMIT_RTTIME): %s", err)
        yield
        return
    previous_handler = signal.signal(signal.SIGXCPU, runaway) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGXCPU, previous_handler)
        keep = hard if previous_soft == resource.RLIM_INFINITY else min(previous_soft, hard)
        resource.setrlimit(which, (keep, hard))
