"""A real-time thread that runs away is bounded: its process goes back to normal scheduling."""

from __future__ import annotations

import subprocess
import sys

import pytest

#: In a fresh interpreter: raise this thread to SCHED_FIFO inside bounded_realtime and
#: spin without blocking; SIGXCPU at the soft limit must put it back to SCHED_OTHER.
RUNAWAY = """
import os, resource, threading, time
from visurf.drivers.canopen import bounded_realtime, make_realtime
before = resource.getrlimit(resource.RLIMIT_RTTIME)
with bounded_realtime(runaway_s=0.05, kill_s=2.0):
    if not make_realtime([threading.get_native_id()], 1):
        print("not permitted")
        raise SystemExit(0)
    end = time.process_time() + 1.0
    while os.sched_getscheduler(0) == os.SCHED_FIFO and time.process_time() < end:
        pass
    spun = 1.0 - (end - time.process_time())
    print(os.sched_getscheduler(0) == os.SCHED_OTHER, round(spun, 3))
soft, hard = resource.getrlimit(resource.RLIMIT_RTTIME)
print(soft == hard == 2_000_000 if before[0] == resource.RLIM_INFINITY else soft == before[0])
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_RTTIME is Linux's")
def test_a_runaway_real_time_thread_is_put_back_under_normal_scheduling() -> None:
    done = subprocess.run(
        [sys.executable, "-c", RUNAWAY], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    if done.stdout.startswith("not permitted"):
        pytest.skip("SCHED_FIFO is not permitted here")
    demoted, restored = done.stdout.split("\n")[:2]
    normal, spun = demoted.split()
    assert normal == "True" and float(spun) < 1.0, done.stdout  # before the spin's end
    assert restored == "True"  # the soft limit is back; only the kill limit stays
    assert "back under normal scheduling" in done.stderr
