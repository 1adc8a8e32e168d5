"""The master stepped in simulated time: no wall clock left in the cycle, heartbeats included."""

from __future__ import annotations

import time

import pytest

from visurf.drivers.canopen import CanopenMaster, RigConfig, open_device
from visurf.drivers.canopen._sim import SimRig
from visurf.errors import HeartbeatLostError


def _sim(master: CanopenMaster) -> SimRig:
    return master.backend.sim  # type: ignore[attr-defined, no-any-return]


def _silent_cycles(master: CanopenMaster, lag_s: float) -> int:
    """Step in simulated time, ``lag_s`` of wall time per cycle, until the device faults."""
    cycle_s = master.rig.cycle_s
    for k in range(100):  # 0.2 s simulated, every node heard
        master.step(1.0, start_s=k * cycle_s)
    assert master.fault is None, master.fault
    _sim(master).silence("axis_rz")
    for k in range(100, 1000):
        sample = master.step(0.001, start_s=k * cycle_s)  # axis_rz's TPDO never comes
        if sample.state == "fault":
            return k - 100
        time.sleep(lag_s)  # the stimulus: wall time runs faster than simulated time
    raise AssertionError("a silent node was never found")


@pytest.mark.parametrize("lag_s", [0.0, 0.005])
async def test_a_silent_node_is_found_after_the_consumer_time_in_simulated_time(
    rig: RigConfig, lag_s: float
) -> None:
    # heartbeats every 100 ms, consumer 350 ms, 500 Hz: the fault comes 175 simulated
    # cycles after the last beat, however slowly the wall clock sees the run (lag 0.005
    # s a cycle is 0.9 s of wall time: a consumer on the wall clock trips after ~70)
    rig = rig.replace(heartbeat_consumer_ms=350, pdo_miss_limit=100_000)
    assert (rig.cycle_hz, rig.heartbeat_producer_ms) == (500, 100)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        master.start_stepping(simulated=True)
        try:
            cycles = _silent_cycles(master, lag_s)
        finally:
            master.stop_clock()
        assert isinstance(master.fault, HeartbeatLostError), master.fault
    # the last beat came within one producer period (50 cycles) before the silence
    assert 175 - 50 <= cycles <= 176, cycles


async def test_a_stall_of_the_machine_is_no_dead_master_in_simulated_time(
    rig: RigConfig,
) -> None:
    # the drives watch the master's heartbeat (350 ms): on SYNC time, so a wall-clock
    # pause of the whole run between two cycles passes no simulated time at all
    rig = rig.replace(heartbeat_consumer_ms=350).with_dead_master_ms(350)
    async with open_device(rig, clock=False, notifier_cycle_s=0.02) as master:
        master.start_stepping(simulated=True)
        try:
            cycle_s = master.rig.cycle_s
            for k in range(300):
                master.step(1.0, start_s=k * cycle_s)
                if k == 100:
                    time.sleep(0.6)  # the stimulus: the machine stalls (a GC, a loaded core)
            assert master.fault is None, master.fault
            assert all(n.communication_errors == 0 for n in _sim(master).nodes.values())
        finally:
            master.stop_clock()
