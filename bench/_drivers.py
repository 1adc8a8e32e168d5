"""CANopen driver benchmark: ``python -m bench drivers [--seconds S]``.

Cases ``cycle_500hz`` and ``cycle_250hz`` run the full cycle (SYNC -> every TPDO
in -> ``on_cycle`` hook -> RPDOs out) of the default rig (configs/rig.yaml)
against the simulated rig, both in this process on a virtual bus, for 30 s each
(``--seconds`` shortens, ``--quick`` runs 5 s), with the drives enabled, a scripted hand dragging the
handle and an admittance law in the hook. Figures:

* ``cycles_complete_fraction``: cycles whose TPDOs all arrived and whose RPDOs
  went out before the next SYNC, over all cycles due (skipped ones included).
* ``period_error_p50_s`` / ``_p99_s`` / ``_max_s``: ``|t[k+1] - t[k] - period|``
  between consecutive cycle starts.
* ``cpu_fraction``: process CPU time / wall time (master and simulator, both
  cores count, so up to 2.0 on this machine).
* ``visurf_s``: median SYNC-to-RPDO duration of a cycle.

Peer, same run: the same cycle driven by an asyncio timer (``asyncio.sleep`` to
absolute deadlines on the event loop) for ``min(seconds, 10)`` s;
``ratio_vs_asyncio_p50`` / ``_p99`` are the peer's period error / ViSurf's
(larger is better for ViSurf).

Floor, same run: an idle thread sleeping to the same absolute deadlines with no
work at all (``idle_clock_*``: lateness p99 / max and the fraction of wake-ups
late by more than half a period), and during the measured seconds a separate
idle process (``idle_process_late_over_period_fraction``: deadlines it woke a
whole period late). On a shared VM that floor alone can exceed the 0.5 %
budget of missed cycles; the clock's backup thread (``backup_clock_cycles``
ran when the primary was late) recovers much of it, not a stall of the whole VM.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import statistics
import sys
import threading
import time
import uuid
from array import array
from pathlib import Path
from typing import Any

from bench._floor import late_fractions, sleep_lateness
from visurf.drivers.canopen import (
    CanopenMaster,
    DeviceSample,
    RigConfig,
    SimBackend,
    TrajectoryHand,
    load_rig,
    make_realtime,
)
from visurf.messages import VelocityCommand

RIG = Path(__file__).resolve().parents[1] / "configs" / "rig.yaml"
DEFAULT_SECONDS = 30.0
#: SCHED_FIFO priority for the process (None: normal scheduling, the default; see
#: visurf/drivers/canopen/_realtime.py for when real-time priority helps and hurts).
REALTIME_PRIORITY: int | None = None


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))] if s else float("nan")


def _hand() -> TrajectoryHand:
    # back and forth along x and y, 4 cm, every 2 s
    points = []
    for i in range(40):
        t = 0.5 * i
        points.append((t, (0.04 * (i % 2), 0.02 * ((i // 2) % 2), 0.0)))
    return TrajectoryHand(tuple(points), max_force_n=8.0)


def _admittance(sample: DeviceSample) -> VelocityCommand:
    gain = 0.02  # m/s per N
    f = sample.force_n
    return VelocityCommand(sample.stamp_s, (gain * f[0], gain * f[1], gain * f[2]))


def _permitted() -> bool:
    """Whether this process may use SCHED_FIFO (probed on a short-lived thread)."""
    result: list[bool] = []
    probe = threading.Thread(
        target=lambda: result.append(make_realtime([threading.get_native_id()], 1))
    )
    probe.start()
    probe.join()
    return bool(result and result[0])


def _period_errors(starts: list[float], period: float) -> list[float]:
    return [abs(b - a - period) for a, b in itertools.pairwise(starts)]


async def _run_case(rig: RigConfig, seconds: float, peer_seconds: float) -> dict[str, Any]:
    backend = SimBackend(
        rig, hand=_hand(), notifier_cycle_s=0.05, realtime_priority=REALTIME_PRIORITY
    )
    master = CanopenMaster(
        rig, on_cycle=_admittance, record_starts=True, realtime_priority=REALTIME_PRIORITY
    )
    await asyncio.to_thread(backend.start)
    realtime = REALTIME_PRIORITY is not None and _permitted()
    try:
        await master.start()
        master.engine.durations_s = durations = array("d")
        await master.enable(timeout_s=2.0)
        engine = master.engine
        done0, total0, skipped0 = engine.cycles_complete, engine.cycles_total, master.clock.skipped
        backup0 = master.clock.backup_cycles
        starts = master.clock.starts_s
        n0 = len(starts) if starts is not None else 0
        del durations[:]
        wall0, cpu0 = time.perf_counter(), time.process_time()
        floor = asyncio.create_task(_idle_process(rig.cycle_s, seconds))
        await asyncio.sleep(seconds)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        master.stop_clock()
        backup = master.clock.backup_cycles - backup0
        idle_process = await floor
        done = engine.cycles_complete - done0
        total = engine.cycles_total - total0 + master.clock.skipped - skipped0
        errors = _period_errors(list(starts[n0:]) if starts is not None else [], rig.cycle_s)
        cycle_durations = list(durations)
        fault = str(master.fault) if master.fault else ""
        peer = await _asyncio_peer(master, peer_seconds)
        idle = await asyncio.to_thread(_idle_clock, rig.cycle_s, peer_seconds)
    finally:
        await master.stop()
        await asyncio.to_thread(backend.stop)
    p50, p99 = _pct(errors, 0.5), _pct(errors, 0.99)
    figures: dict[str, Any] = {
        "cycles_complete_fraction": done / total if total else 0.0,
        "period_error_p50_s": p50,
        "period_error_p99_s": p99,
        "period_error_max_s": max(errors) if errors else float("nan"),
        "cpu_fraction": cpu / wall,
        "visurf_s": statistics.median(cycle_durations) if cycle_durations else float("nan"),
        "cycle_p99_s": _pct(cycle_durations, 0.99),
        "cycles": total,
        "skipped_cycles": master.clock.skipped - skipped0,
        "backup_clock_cycles": backup,
        "seconds": wall,
        "realtime_priority": REALTIME_PRIORITY if realtime else "off",
        "asyncio_period_error_p50_s": peer["p50"],
        "asyncio_period_error_p99_s": peer["p99"],
        "asyncio_cycles_complete_fraction": peer["complete"],
        "ratio_vs_asyncio_p50": peer["p50"] / p50 if p50 > 0 else float("nan"),
        "ratio_vs_asyncio_p99": peer["p99"] / p99 if p99 > 0 else float("nan"),
        "idle_clock_late_p99_s": idle["p99"],
        "idle_clock_late_max_s": idle["max"],
        "idle_clock_late_over_half_period_fraction": idle["over_half_period"],
        "idle_process_late_over_period_fraction": idle_process["over_period"],
    }
    if fault:
        figures["fault"] = fault
    return figures


async def _idle_process(period: float, seconds: float, fifo: bool = False) -> dict[str, float]:
    """The machine's floor measured alongside a run: a separate idle process (its
    own GIL) sleeping to the same deadlines (see ``_floor``). ``over_period`` is
    the share of deadlines it woke a whole period late: cycles even an idle
    process would have missed. ``fifo``: it sleeps under SCHED_FIFO where
    permitted (the floor of a real-time process; ``realtime`` says if it did)."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "bench._floor",
        str(period),
        str(seconds),
        *(["fifo"] if fifo else []),
        stdout=asyncio.subprocess.PIPE,
        cwd=Path(__file__).resolve().parents[1],
    )
    out, _ = await proc.communicate()
    figures: dict[str, float] = json.loads(out)
    return figures


def _idle_clock(period: float, seconds: float) -> dict[str, float]:
    """Lateness of a thread that only sleeps to absolute deadlines: the machine's floor."""
    late: list[float] = []

    def loop() -> None:
        late.extend(sleep_lateness(period, seconds))

    thread = threading.Thread(target=loop, name="idle-clock")
    thread.start()
    thread.join()
    return {
        "p99": _pct(late, 0.99),
        "max": max(late) if late else float("nan"),
        "over_half_period": late_fractions(late, period)["over_half_period"],
    }


async def _asyncio_peer(master: CanopenMaster, seconds: float) -> dict[str, float]:
    """The same cycles, clocked by ``asyncio.sleep`` to absolute deadlines."""
    loop = asyncio.get_running_loop()
    engine = master.engine
    period = master.rig.cycle_s
    done0, total0 = engine.cycles_complete, engine.cycles_total
    starts: list[float] = []
    t0 = loop.time() + period
    k = 0
    skipped = 0
    end = t0 + seconds
    while loop.time() < end:
        deadline = t0 + k * period
        delay = deadline - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)
        late = loop.time() - deadline
        if late >= period:
            missed = int(late // period)
            k += missed
            skipped += missed
        starts.append(time.perf_counter())
        master._publish(engine.run_cycle(k, time.monotonic()))
        k += 1
    done = engine.cycles_complete - done0
    total = engine.cycles_total - total0 + skipped
    errors = _period_errors(starts, period)
    return {
        "p50": _pct(errors, 0.5),
        "p99": _pct(errors, 0.99),
        "complete": done / total if total else 0.0,
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    seconds = getattr(args, "seconds", None) or (
        5.0 if getattr(args, "quick", False) else DEFAULT_SECONDS
    )
    peer_seconds = min(seconds, 10.0)
    base = load_rig(RIG)
    cases: dict[str, Any] = {}
    for name, hz in (("cycle_500hz", 500.0), ("cycle_250hz", 250.0)):
        rig = base.replace(cycle_hz=hz).with_bus(
            "can0", interface="virtual", channel=f"bench-{uuid.uuid4().hex[:8]}"
        )
        cases[name] = asyncio.run(_run_case(rig, seconds, peer_seconds))
    return {"suite": "drivers", "cases": cases}
