"""Safety on the bus: no frame stops the cycle; every failure quick-stops on the wire.

Each case puts frames on the rig's bus from another device while the closed
loop runs and the trowel is deforming the plate (see ``haptics_rig``), then
checks what a user of the rig cares about:

* a frame that means a fault (a malformed EMCY of a rig node, another master's
  NMT stop or RPDO, a foreign SYNC where the rig file says ``quick_stop``)
  quick-stops the drives: the QUICK_STOP controlword is on the wire in the cycle
  the frame was read or the next one, no motion command follows, the device
  reports ``fault`` with the reason, and the form keeps its last good state;
* a frame that does not (a short NMT or heartbeat, a garbage SDO request, a
  TPDO of the wrong length, SYNCs from another producer by default, 29-bit,
  remote and error frames) is counted and reported, and the cycle keeps
  running with the drives enabled;
* a cycle that fails inside, or a cycle clock that stops, quick-stops too.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from haptics_rig import PUSH, ClosedLoop, closed_loop, make_rig, published

from visurf import names
from visurf.drivers.canopen import Command, State
from visurf.errors import SafetyStopError

INJECT_AT_S = 1.0
NMT, SYNC, EMCY, RPDO1, TPDO1, SDO_RX, SDO_TX, HEARTBEAT = (
    0x000, 0x080, 0x080, 0x200, 0x180, 0x600, 0x580, 0x700,
)  # fmt: skip


def _id(rig: ClosedLoop, name: str) -> int:
    return next(n.node_id for n in rig.rig.nodes if n.name == name)


def _first_frame_cycle(rig: ClosedLoop, can_id: int, data: bytes) -> int:
    """The wire cycle of the first injected frame ``can_id`` [``data``]."""
    wire = rig.drain_wire()
    index = wire.first_injected(can_id, data)
    assert index is not None, f"frame 0x{can_id:03X} [{data.hex()}] not on the wire"
    return wire.cycle_of(index)


async def _fault_case(
    rig: ClosedLoop, inject: Callable[[ClosedLoop], tuple[int, bytes]], reason: str
) -> None:
    await rig.until(INJECT_AT_S)
    assert rig.node.status is not None and rig.node.status.state == "enabled"
    assert rig.form.version > 0  # the push is deforming the plate
    can_id, data = inject(rig)
    await rig.until_true(lambda: rig.node.error is not None, timeout_s=5.0)
    status = rig.node.status
    assert status is not None and status.state == "fault"
    assert re.search(reason, status.reason), status.reason
    with pytest.raises(SafetyStopError, match=reason):
        rig.node.check()
    version_at_fault = rig.form.version
    poses = published(rig, names.POSE)
    await rig.until(rig.sim_time() + 0.4)
    # the drives stopped, no pose after the fault, the form's last good state kept
    assert all(d.state is not State.OPERATION_ENABLED for d in rig.sim.drives)
    assert published(rig, names.POSE) == poses
    assert rig.form.version <= version_at_fault + 1  # one request may have been in flight
    assert np.all(np.isfinite(rig.form.form.control_points))
    # QUICK_STOP on the wire in the cycle the frame was read or the next one, and
    # every RPDO from then on carries it, with no motion commanded
    evidence = _first_frame_cycle(rig, can_id, data)
    wire = rig.drain_wire()
    q = wire.first_quick_stop_cycle()
    assert q is not None, "no QUICK_STOP controlword on the wire"
    assert evidence <= q <= evidence + 1, (evidence, q)
    for cycle in range(q, wire.syncs() + 1):
        assert all(
            word == Command.QUICK_STOP and target == 0 for word, target in wire.commands(cycle)
        ), (cycle, wire.commands(cycle))


def _short_emcy(rig: ClosedLoop) -> tuple[int, bytes]:
    frame = (EMCY + _id(rig, "axis_y"), b"\x10\x42")
    rig.send(*frame)
    return frame


def _empty_emcy(rig: ClosedLoop) -> tuple[int, bytes]:
    frame = (EMCY + _id(rig, "ft_sensor"), b"")
    rig.send(*frame)
    return frame


def _foreign_rpdo(rig: ClosedLoop) -> tuple[int, bytes]:
    frame = (RPDO1 + _id(rig, "axis_z"), bytes([0x0F, 0, 0x40, 0x42, 0x0F, 0]))  # 1 m/s
    rig.send(*frame)
    return frame


def _foreign_nmt_stop(rig: ClosedLoop) -> tuple[int, bytes]:
    frame = (NMT, bytes([0x02, 0]))
    rig.send(*frame)
    return frame


def _foreign_sync(rig: ClosedLoop) -> tuple[int, bytes]:
    frame = (SYNC, b"")
    rig.send(*frame)
    return frame


BUS_FAULTS: dict[str, tuple[Callable[[ClosedLoop], tuple[int, bytes]], str, dict[str, Any]]] = {
    "short_emcy": (_short_emcy, r"node axis_y sent a malformed EMCY .*2 data bytes", {}),
    "empty_emcy": (_empty_emcy, r"node ft_sensor sent a malformed EMCY .*0 data bytes", {}),
    "foreign_rpdo": (_foreign_rpdo, r"RPDO 0x203 of axis_z that this master did not send", {}),
    "foreign_nmt_stop": (
        _foreign_nmt_stop,
        r"NMT stop for every node .*did not send.*restarted them to take the quick stop",
        {},
    ),
    "foreign_sync_quick_stop": (
        _foreign_sync,
        r"SYNC frame\(s\) this master did not send.*rig\.foreign_sync: quick_stop",
        {"foreign_sync": "quick_stop"},
    ),
}


@pytest.mark.parametrize("case", list(BUS_FAULTS))
async def test_a_fault_frame_quick_stops_within_one_cycle_and_keeps_the_form(case: str) -> None:
    inject, reason, rig_changes = BUS_FAULTS[case]
    async with closed_loop(PUSH, rig=make_rig(**rig_changes)) as rig:
        await _fault_case(rig, inject, reason)


# -- frames that must not stop the rig ----------------------------------------------------


def _sdo_answers(rig: ClosedLoop, node_id: int) -> list[bytes]:
    wire = rig.drain_wire()
    return [bytes(m.data) for m in wire.frames if m.arbitration_id == SDO_TX + node_id]


def _abort(index: int, subindex: int, code: int) -> bytes:
    return bytes([0x80, index & 0xFF, index >> 8, subindex]) + code.to_bytes(4, "little")


async def _keeps_running(rig: ClosedLoop, cycles_before: int) -> None:
    """The cycle keeps running, the drives stay enabled and nothing was tripped."""
    await rig.until(rig.sim_time() + 0.3)
    master = rig.node.master
    assert master is not None and master.clock.running
    assert master.clock.cycles_run > cycles_before + 50
    status = rig.node.status
    assert status is not None and status.state == "enabled", status
    assert rig.node.error is None
    assert all(d.state is State.OPERATION_ENABLED for d in rig.sim.drives)


async def test_malformed_nmt_heartbeat_and_tpdo_frames_are_counted_and_ignored() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        assert rig.node.master is not None
        before = rig.node.master.clock.cycles_run
        frames = [
            (NMT, b""),
            (NMT, b"\x01"),  # canopen's NMT handler raised on this one in the cycle thread
            (NMT, b"\x02\x00\x00"),  # a "stop all" of the wrong length: every node ignores it
            (HEARTBEAT + _id(rig, "axis_x"), b""),
            (HEARTBEAT + _id(rig, "axis_x"), b"\x05\x00"),
            (TPDO1 + _id(rig, "axis_x"), b"\x00"),  # the drive's statusword TPDO, 1 byte
            (EMCY + 0x7F, b"\x01"),  # a malformed EMCY of a node that is not the rig's
            (0x100, b"\x00"),  # TIME of the wrong length
        ]
        for can_id, data in frames:
            rig.send(can_id, data)
        rig.send(TPDO1 + _id(rig, "axis_x"), b"\x00" * 6, is_extended_id=True)  # 29-bit id
        rig.send(HEARTBEAT + _id(rig, "axis_x"), is_remote_frame=True)  # node guarding RTR
        await _keeps_running(rig, before)
        status = rig.node.status
        assert status is not None and status.malformed_frames >= 7, status
        line = next(w for w in status.warnings if w.startswith("malformed frames ignored"))
        assert "NMT" in line and "heartbeat" in line and "PDO" in line and "EMCY" in line, line
        # every NMT of the wrong length was ignored by the drives too: all still OPERATIONAL
        assert all(d.operational for d in rig.sim.drives)


async def test_a_garbage_sdo_request_gets_the_abort_a_drive_sends() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        assert rig.node.master is not None
        before = rig.node.master.clock.cycles_run
        node = _id(rig, "axis_x")
        booted = len(_sdo_answers(rig, node))  # the boot's SDO answers
        rig.send(SDO_RX + node, b"")  # no command specifier at all
        await rig.until(rig.sim_time() + 0.05)
        rig.send(SDO_RX + node, b"\x40\x41\x60")  # an upload request cut to 3 bytes
        await rig.until(rig.sim_time() + 0.05)
        rig.send(SDO_RX + node, b"\xff" * 8)  # command specifier 7
        await rig.until(rig.sim_time() + 0.05)
        rig.send(SDO_RX + node, b"\x60" + b"\x00" * 7)  # a segment with no transfer open
        await rig.until(rig.sim_time() + 0.05)
        rig.send(SDO_RX + node, b"\x40\x41\x60\x00" + b"\x00" * 4)  # a good one: statusword
        await _keeps_running(rig, before)
        answers = _sdo_answers(rig, node)[booted:]
        assert answers[:4] == [
            _abort(0, 0, 0x05040001),
            _abort(0x6041, 0, 0x06070010),
            _abort(0xFFFF, 0xFF, 0x05040001),
            _abort(0xFFFF, 0xFF, 0x05040001),  # names the last request's object
        ], [a.hex() for a in answers]
        assert answers[4][:4] == bytes([0x4B, 0x41, 0x60, 0x00])  # expedited 2-byte upload


async def test_foreign_syncs_are_reported_with_count_rate_and_a_guess() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        assert rig.node.master is not None
        before = rig.node.master.clock.cycles_run
        for _ in range(50):  # a second producer at about this rig's own rate, for 0.2 s
            for _ in range(10):
                rig.send(SYNC)
            await rig.until(rig.sim_time() + 0.004)
        await _keeps_running(rig, before)
        status = rig.node.status
        assert status is not None
        line = next(w for w in status.warnings if "SYNC" in w)
        assert re.search(
            r"bus can0: 500 SYNC frame\(s\) this master did not send, since cycle", line
        )
        assert re.search(r"~\d+ Hz", line) and "another SYNC producer" in line, line


async def test_an_nmt_start_from_another_master_is_reported_not_stopped() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        assert rig.node.master is not None
        before = rig.node.master.clock.cycles_run
        rig.send(NMT, bytes([0x01, _id(rig, "axis_rx")]))
        await _keeps_running(rig, before)
        status = rig.node.status
        assert status is not None
        assert any(
            "NMT start for node axis_rx that this master did not send" in w for w in status.warnings
        ), status.warnings


async def test_a_warning_class_emcy_is_published_on_the_status_and_the_push_goes_on() -> None:
    # configs/rig.yaml's emcy_reaction: 0x4000-0x4FFF (temperature) is a warning
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        assert rig.node.master is not None
        before = rig.node.master.clock.cycles_run
        rig.send(EMCY + _id(rig, "axis_z"), bytes([0x10, 0x42, 0x09, 0, 0, 0, 0, 0]))
        await _keeps_running(rig, before)  # no stop, the drives still enabled
        status = rig.node.status  # as published on /device/status
        assert status is not None
        line = next(w for w in status.warnings if "EMCY 0x4210" in w)
        assert line.startswith("node axis_z sent EMCY 0x4210 (Temperature)"), line
        assert "a warning by its emcy_reaction" in line, line


# -- failures inside the cycle ----------------------------------------------------------------


def _fail_once(owner: Any, method: str, error: Exception) -> list[float]:
    """Make ``owner.method`` raise ``error`` once (fault injection on the cycle thread);
    returns the list that gets the wall time it raised at."""
    original = getattr(owner, method)
    raised_at: list[float] = []

    def failing(*args: Any) -> Any:
        if not raised_at:
            raised_at.append(time.time())
            raise error
        return original(*args)

    setattr(owner, method, failing)
    return raised_at


async def test_a_cycle_that_raises_still_sends_quick_stop_in_that_cycle() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        master = rig.node.master
        assert master is not None
        raised_at = _fail_once(master.engine, "_build_sample", RuntimeError("decoder bug"))
        await rig.until_true(lambda: rig.node.error is not None, timeout_s=5.0)
        status = rig.node.status
        assert status is not None and status.state == "fault"
        assert re.search(r"cycle \d+ failed: RuntimeError: decoder bug", status.reason)
        await rig.until(rig.sim_time() + 0.2)
        assert master.clock.running  # the cycle goes on, carrying the quick stop
        wire = rig.drain_wire()
        assert wire.first_quick_stop_cycle() == wire.cycle_at(raised_at[0])
        assert all(d.state is not State.OPERATION_ENABLED for d in rig.sim.drives)


async def test_a_cycle_clock_that_dies_sends_quick_stop_and_the_node_reports_it() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        master = rig.node.master
        assert master is not None
        died_at = _fail_once(master, "_publish", SystemError("clock thread lost"))
        await rig.until_true(lambda: rig.node.error is not None, timeout_s=5.0)
        assert not master.clock.running
        status = rig.node.status
        assert status is not None and status.state == "fault"
        assert "the cycle clock stopped: SystemError: clock thread lost" in status.reason
        wire = rig.drain_wire()
        last = wire.syncs()
        assert wire.cycle_at(died_at[0]) == last  # no SYNC after it died
        # the quick stop went out right after, outside any cycle
        assert wire.first_quick_stop_cycle() == last
        assert Command.QUICK_STOP in [w for w, _ in wire.commands(last)]


async def test_a_stalled_clock_is_seen_by_the_node_watchdog() -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(INJECT_AT_S)
        master = rig.node.master
        assert master is not None
        master.clock.stop()  # as if its threads were gone: no cycle, no error callback
        await rig.until_true(lambda: rig.node.error is not None, timeout_s=5.0)
        status = rig.node.status
        assert status is not None and status.state == "fault"
        assert re.search(
            r"no control cycle for 0\.\d+ s \(the cycle clock stopped\)", status.reason
        )
        wire = rig.drain_wire()
        assert Command.QUICK_STOP in [w for w, _ in wire.commands(wire.syncs())]
