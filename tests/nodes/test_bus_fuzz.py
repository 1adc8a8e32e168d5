"""Bus fuzz: generated frames on the running rig's bus, invariants after each scenario.

A scenario is a few bursts of frames (any COB-ID, any length 0-8, any data;
some remote, 29-bit or error frames; ids of the rig's own services drawn more
often) put on the bus of the closed loop (``haptics_rig``) while the trowel
deforms the plate. After it, whatever the frames were:

* no traceback in any thread (``threading.excepthook`` and a logging handler
  collect them, and the scenario fails on any);
* the cycle keeps running with the drives enabled, or the rig is quick-stopped
  with a reason on the device status;
* quick-stopped: the QUICK_STOP controlword is on the wire in the cycle the
  master first reported the fault, at the latest one cycle after the first
  frame that by itself is a fault (a malformed EMCY of a rig node, or one whose
  code the rig file's ``emcy_reaction`` does not call a warning, a boot-up of a
  rig node, another master's RPDO or NMT stop/pre-operational/reset), and every RPDO
  after it carries it with no motion; no pose is published after the fault and
  the form's control points are finite.

CI runs a bounded corpus: the explicit examples (the cases of issue 11) plus
``VISURF_BUS_FUZZ_EXAMPLES`` generated scenarios (default 8). A long run:
``python -m bench busfuzz`` (or the variable set high).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import can
import numpy as np
from haptics_rig import PUSH, ClosedLoop, closed_loop, published
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from visurf import names
from visurf.drivers.canopen import Command

FUZZ_EXAMPLES = int(os.environ.get("VISURF_BUS_FUZZ_EXAMPLES", "8"))
START_S = 1.0
RIG_NODES = range(1, 8)
DRIVES = range(1, 7)
#: The rig's own COB-IDs (services of nodes 1-7 and a few beyond), drawn often.
RIG_IDS = sorted(
    {0x000, 0x080, 0x100, 0x7E4, 0x7E5}
    | {base + n for base in (0x080, 0x180, 0x280, 0x580, 0x600, 0x700) for n in range(1, 9)}
    | {0x200 + n for n in DRIVES}
)


@dataclass(frozen=True)
class Frame:
    can_id: int
    data: bytes
    kind: str = "data"  # data, remote, extended, error

    def message(self) -> can.Message:
        return can.Message(
            arbitration_id=self.can_id,
            data=b"" if self.kind == "remote" else self.data,
            is_extended_id=self.kind == "extended",
            is_remote_frame=self.kind == "remote",
            is_error_frame=self.kind == "error",
            dlc=len(self.data) if self.kind == "remote" else None,
        )

    def is_a_fault(self) -> bool:
        """Whether this frame alone must quick-stop the rig."""
        if self.kind != "data":
            return False
        node = self.can_id - 0x080
        if node in RIG_NODES:  # an EMCY of a rig node: malformed, or a real error code
            if len(self.data) != 8:
                return True
            code = int.from_bytes(self.data[:2], "little")
            # configs/rig.yaml's emcy_reaction: temperature warnings (0x4xxx) do not stop
            return code & 0xFF00 != 0 and not 0x4000 <= code <= 0x4FFF
        if self.can_id - 0x700 in RIG_NODES and self.data == b"\x00":  # a boot-up: the node reset
            return True
        if self.can_id - 0x200 in DRIVES:  # another device on a rig RPDO
            return True
        if self.can_id == 0x000 and len(self.data) == 2:  # another master's NMT
            command, target = self.data
            return command in (0x02, 0x80, 0x81, 0x82) and (target == 0 or target in RIG_NODES)
        return False


frames = st.builds(
    Frame,
    can_id=st.one_of(st.integers(0, 0x7FF), st.sampled_from(RIG_IDS), st.sampled_from(RIG_IDS)),
    data=st.binary(max_size=8),
    kind=st.sampled_from(["data"] * 12 + ["remote", "extended", "error"]),
)
#: (frames, cycles to wait after them)
bursts = st.lists(
    st.tuples(st.lists(frames, min_size=1, max_size=40), st.integers(0, 6)),
    min_size=1,
    max_size=4,
)


class _Tracebacks(logging.Handler):
    """Collects log records with a traceback, and exceptions that end a thread."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.seen: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info:
            self.seen.append(f"{record.name}: {record.getMessage()}")

    def thread_died(self, args: threading.ExceptHookArgs) -> None:
        self.seen.append(f"thread {args.thread}: {args.exc_type.__name__}: {args.exc_value}")


@contextlib.contextmanager
def _watch_tracebacks() -> Iterator[_Tracebacks]:
    handler = _Tracebacks()
    root = logging.getLogger()
    root.addHandler(handler)
    hook, threading.excepthook = threading.excepthook, handler.thread_died
    try:
        yield handler
    finally:
        threading.excepthook = hook
        root.removeHandler(handler)


async def _scenario(plan: list[tuple[list[Frame], int]]) -> None:
    async with closed_loop(PUSH) as rig:
        await rig.until(START_S)
        assert rig.node.master is not None
        cycles_before = rig.node.master.clock.cycles_run
        poses_at_fault: list[int] = []

        async def note_the_fault() -> None:
            while rig.node.error is None:
                await asyncio.sleep(0.005)
            poses_at_fault.append(published(rig, names.POSE))

        watcher = asyncio.create_task(note_the_fault())
        try:
            for burst, gap in plan:
                for frame in burst:
                    rig.inject(frame.message())
                await rig.cycles(gap + 1)
            await rig.cycles(round(0.3 * rig.rig.cycle_hz))
        finally:
            watcher.cancel()
        _check(rig, plan, cycles_before, poses_at_fault)


def _check(
    rig: ClosedLoop, plan: list[tuple[list[Frame], int]], before: int, poses_at_fault: list[int]
) -> None:
    master = rig.node.master
    assert master is not None
    status = rig.node.status
    assert status is not None
    wire = rig.drain_wire()
    causes = [f for burst, _ in plan for f in burst if f.is_a_fault()]
    event("quick-stopped" if rig.node.error is not None else "kept running")
    if rig.node.error is None:
        assert not causes, f"not stopped by {causes[0]}"
        assert master.clock.running and master.clock.cycles_run > before + 50
        assert status.state == "enabled", status
        return
    # quick-stopped, with a reason, and nothing moved after it
    assert status.state == "fault" and status.reason, status
    assert poses_at_fault == [published(rig, names.POSE)]  # no pose after the fault
    assert np.all(np.isfinite(rig.form.form.control_points))
    q = wire.first_quick_stop_cycle()
    assert q is not None, f"no QUICK_STOP on the wire ({status.reason})"
    reported = next((r for r in rig.trace if r.sample.state in ("fault", "quick_stop")), None)
    if reported is not None:
        assert q <= wire.cycle_at(reported.wall_s), (q, status.reason)
    if causes:
        first = causes[0]
        index = wire.first_injected(first.can_id, first.data)
        assert index is not None
        assert q <= wire.cycle_of(index) + 1, (q, wire.cycle_of(index), status.reason)
    for cycle in range(q, wire.syncs() + 1):
        assert all(w == Command.QUICK_STOP and t == 0 for w, t in wire.commands(cycle)), cycle


def _run(plan: list[tuple[list[Frame], int]]) -> None:
    with _watch_tracebacks() as tracebacks:
        asyncio.run(_scenario(plan))
    assert not tracebacks.seen, tracebacks.seen


def _one(can_id: int, data: bytes, times: int = 1) -> list[tuple[list[Frame], int]]:
    return [([Frame(can_id, data)] * times, 2)]


@settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)
@given(plan=bursts)
# the cases of issue 11, every run
@example(plan=_one(0x081, b"\x01\x02"))  # a short EMCY
@example(plan=_one(0x000, b"\x01"))  # a short NMT
@example(plan=_one(0x701, b""))  # an empty heartbeat
@example(plan=_one(0x601, b""))  # an empty SDO request
@example(plan=_one(0x601, b"\xa5" * 8))  # a garbage SDO request
@example(plan=_one(0x182, b"\x00\x01"))  # a TPDO of the wrong length
@example(plan=_one(0x080, b"", times=500))  # SYNCs from another producer
@example(plan=_one(0x203, b"\x0f\x00\x40\x42\x0f\x00"))  # another master's RPDO
@example(plan=_one(0x000, b"\x80\x00"))  # another master: everybody pre-operational
@example(plan=[([Frame(i, bytes(i % 9)) for i in range(0x700, 0x708)], 0)])  # heartbeats 0..7
def test_no_frame_stops_the_cycle_and_every_fault_quick_stops(plan: Any) -> None:
    _run(plan)
