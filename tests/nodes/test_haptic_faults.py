"""Every injected fault ends in quick stop within one cycle, with a clear reason.

The scripted hand pushes the trowel into the plate harder than its hardness,
so the form is being deformed when the fault strikes. "Within one cycle" is
checked on the wire (see ``haptics_rig``): the RPDOs that carry QUICK_STOP
go out in the cycle in which the fault's evidence reached the master (EMCY
frame, FAULT statusword, heartbeat deadline), or - for the faults the control
law detects (stuck sensor, NaN wrench, overrun) - in the very cycle whose
hook saw it. Afterwards the device reports ``fault`` with the reason, the
node raises it as a SafetyStopError, the pose stream stops and the form
keeps its last good state.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from haptics_rig import CONFIGS, PUSH, ClosedLoop, closed_loop, published, with_safety

from visurf import names
from visurf.drivers.canopen import State
from visurf.drivers.haptics import load_haptics
from visurf.errors import SafetyStopError

INJECT_AT_S = 1.0
STUCK_CYCLES = 20
EMCY_BASE = 0x080
HEARTBEAT_BASE = 0x700
TPDO1_BASE = 0x180


def _node_id(rig: ClosedLoop, name: str) -> int:
    return next(n.node_id for n in rig.rig.nodes if n.name == name)


def _hook_cycle(rig: ClosedLoop) -> int:
    """The wire cycle in which the control law saw the fault."""
    row = next(r for r in rig.trace if r.quick_stop)
    return rig.wire.cycle_at(row.wall_s)


def _check_heartbeat(rig: ClosedLoop, q: int) -> None:
    hb = HEARTBEAT_BASE + _node_id(rig, "axis_z")
    beats = [m for m in rig.wire.frames if m.arbitration_id == hb]
    deadline = beats[-1].timestamp + rig.rig.heartbeat_consumer_ms / 1000.0
    first_late = rig.wire.cycle_at(deadline) + 1  # the first cycle past the consumer time
    assert first_late - 1 <= q <= first_late + 1


def _check_frame(rig: ClosedLoop, q: int, can_id: int) -> None:
    index = rig.wire.first(lambda m: m.arbitration_id == can_id)
    assert index is not None, f"no frame 0x{can_id:03X} on the wire"
    evidence = rig.wire.cycle_of(index)
    # same cycle when it arrived before the cycle's TPDO wait ended, else the next one
    assert evidence <= q <= evidence + 1, (evidence, q)


def _check_stuck(rig: ClosedLoop, q: int) -> None:
    assert q == _hook_cycle(rig)
    sensor = TPDO1_BASE + _node_id(rig, "ft_sensor")
    frames = [
        (i, bytes(m.data)) for i, m in enumerate(rig.wire.frames) if m.arbitration_id == sensor
    ]
    # the run of identical force frames that ends in the fault (noise repeats a frame now and then)
    run_start = frames[0][0]
    for (_, a), (i, b) in itertools.pairwise(frames):
        if rig.wire.cycle_of(i) > q:
            break
        if a != b:
            run_start = i
    assert STUCK_CYCLES - 1 <= q - rig.wire.cycle_of(run_start) <= STUCK_CYCLES + 1


def _inject_nan(rig: ClosedLoop) -> None:
    started: list[float] = []

    def tamper(sample: Any) -> Any:
        if not started:
            started.append(time.time())
        return dataclasses.replace(sample, force_n=(math.nan, 0.0, 0.0))

    rig.tamper = tamper
    rig.nan_started = started  # type: ignore[attr-defined]


def _check_nan(rig: ClosedLoop, q: int) -> None:
    assert q == _hook_cycle(rig)
    assert rig.wire.cycle_at(rig.nan_started[0]) == q  # type: ignore[attr-defined]


def _check_overrun(rig: ClosedLoop, q: int) -> None:
    assert q == _hook_cycle(rig)
    # a stalled cycle is seen as overrun by the next one, whose index jumped
    assert rig.stalled <= rig.node.params.safety.overrun_limit + 1


FAULTS: dict[str, tuple[Callable[[ClosedLoop], None], str, Callable[[ClosedLoop, int], None]]] = {
    "heartbeat_lost": (
        lambda rig: rig.sim.silence("axis_z"),
        r"node axis_z .* sent no heartbeat for \d+ ms",
        _check_heartbeat,
    ),
    "emcy": (
        lambda rig: rig.sim.emcy("axis_y", 0x5530),
        r"axis_y sent EMCY 0x5530",
        lambda rig, q: _check_frame(rig, q, EMCY_BASE + _node_id(rig, "axis_y")),
    ),
    "drive_fault": (
        lambda rig: rig.sim.drive_fault("axis_x", 0x2310),
        r"drive .*axis_x.* is in FAULT",
        lambda rig, q: _check_frame(rig, q, EMCY_BASE + _node_id(rig, "axis_x")),
    ),
    "stuck_sensor": (lambda rig: rig.sim.stick_sensor(True), r"force sensor stuck", _check_stuck),
    "nan_wrench": (_inject_nan, r"non-finite input: hand_force_n", _check_nan),
    "overrun": (
        lambda rig: setattr(rig, "stall_s", 3.0 * rig.rig.cycle_s),  # the clock skips cycles
        r"control loop overrun: 5 cycles in a row",
        _check_overrun,
    ),
}


@pytest.mark.parametrize("fault", list(FAULTS))
async def test_fault_quick_stops_within_one_cycle_and_keeps_the_form(fault: str) -> None:
    inject, reason, check_wire = FAULTS[fault]
    # only the overrun case may trip on overruns: a loaded machine's hiccup must not
    # pre-empt the fault under test
    overruns = 5 if fault == "overrun" else 10_000
    params = with_safety(
        load_haptics(CONFIGS / "rig.yaml"), stuck_cycles=STUCK_CYCLES, overrun_limit=overruns
    )
    async with closed_loop(PUSH, params=params) as rig:
        await rig.until(INJECT_AT_S)
        assert rig.node.status is not None and rig.node.status.state == "enabled"
        assert rig.form.version > 0  # the push is deforming the plate
        inject(rig)
        await rig.until_true(lambda: rig.node.error is not None, timeout_s=5.0)
        # the reason names the cause, in the status and in the error
        status = rig.node.status
        assert status is not None and status.state == "fault"
        assert status.reason and re.search(reason, status.reason), status.reason
        with pytest.raises(SafetyStopError, match=reason):
            rig.node.check()
        version_at_fault = rig.form.version
        poses = published(rig, names.POSE)
        q_at = rig.sim_time()
        await rig.until(q_at + 0.4)
        # the drives stopped and the handle stands still
        drives = [d for d in rig.sim.drives if not d.silent]
        assert all(d.state is not State.OPERATION_ENABLED for d in drives)
        before = rig.sim.joint_positions()
        await rig.until(rig.sim_time() + 0.1)
        assert np.allclose(rig.sim.joint_positions(), before, atol=1e-9)
        # no pose after the fault, so no deformation from it: the last good state stays
        assert published(rig, names.POSE) == poses
        assert rig.form.version <= version_at_fault + 1  # one request may have been in flight
        assert np.all(np.isfinite(rig.form.form.control_points))
        # and the quick stop went out within one cycle
        wire = rig.drain_wire()
        q = wire.first_quick_stop_cycle()
        assert q is not None, "no QUICK_STOP controlword on the wire"
        check_wire(rig, q)
