"""A launch in two processes (device, modeller) on loopback: the plate sculpted as in one
process, only loopback sockets, and the faults across processes ending as stated.

Each run is the real path: ``run_launch`` starts the supervisor, which starts one
``visurf node - --process NAME --supervised`` child per process; the simulated rig
on a virtual bus, the haptic loop at 500 Hz and the device node in one, the plate
and the trowel (or curving tool) in the other, topics over Zenoh on unix sockets.
The test watches from the supervisor's own system, which sees every topic.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import pytest

from visurf import names
from visurf.actors import ActorSystem, QoS
from visurf.launch import LaunchResult, load_launch, run_launch
from visurf.messages import ForceCommand, FormState, ProcessState
from visurf.transport import LEASE_MS, runtime_base

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
MAX_AGE_S = 0.1  # configs/rig.yaml: haptics.contact.max_age_s
FADE_S = 0.1  # and fade_s
HARDNESS_N = 2.0

#: A hand pulling the handle (a 400 N/m spring, at most 6 N) along: down into the
#: plate left of centre and along +y with the trowel (a groove), up, right, down
#: with the curving tool (a dimple), up. Where it stops is set by the spring and
#: the plate's hardness, not by timing: 2 N / 400 N/m = 5 mm short of the
#: targets, 15 mm below the plate: grooves 10 mm deep. Rig time, s.
SCULPT = """kind = "trajectory", stiffness_n_per_m = 400.0, max_force_n = 6.0, waypoints = [
    {{ t_s = 0.0, position_m = [0.0, 0.0, 0.0] }},
    {{ t_s = 0.5, position_m = [-0.05, -0.03, 0.0] }},
    {{ t_s = 1.0, position_m = [-0.05, -0.03, -0.025] }},
    {{ t_s = 1.8, position_m = [-0.05, -0.03, -0.025] }},
    {{ t_s = 2.8, position_m = [-0.05, 0.03, -0.025] }},
    {{ t_s = 3.3, position_m = [-0.05, 0.03, 0.01] }},
    {{ t_s = 4.0, position_m = [0.05, 0.0, 0.01] }},
    {{ t_s = 4.6, position_m = [0.05, 0.0, -0.025] }},
    {{ t_s = 5.4, position_m = [0.05, 0.0, -0.025] }},
    {{ t_s = 5.9, position_m = [0.05, 0.0, 0.01] }} ]"""
#: Press and hold (the faults happen while the tool is in contact).
HOLD = """kind = "force", keyframes = [
    {{ t_s = 0.0, force_n = [0.0, 0.0, 0.0] }}, {{ t_s = 0.3, force_n = [0.0, 0.0, -2.4] }},
    {{ t_s = {end_s}, force_n = [0.0, 0.0, -2.4] }} ]"""


def _launch(
    tmp_path: Path,
    hand: str,
    *,
    processes: tuple[str, str] = ("modeller", "device"),
    strategy: str = "stop",
    events: str = "",
    end_s: float = 0.0,
) -> Path:
    modeller, device = processes
    rig = CONFIGS / "rig.yaml"
    text = f"""
[system]
duration_s = 60.0
supervision = {{ strategy = "{strategy}", max_restarts = 1 }}
[[forms]]
id = "plate"
process = "{modeller}"
shape = {{ kind = "flat_patch", n_u = 16, n_v = 16, size_m = [0.2, 0.2], center_m = [0.0, 0.0, -0.01] }}
hardness_n = {HARDNESS_N}
[[tools]]
name = "hand"
process = "{modeller}"
tool = {{ kind = "trowel", length_m = 0.03, width_m = 0.05 }}
forms = ["plate"]
stiffness_n_per_m = 1000.0
[device]
process = "{device}"
rig = "{rig}"
settle_s = 0.3
hand = {{ {hand.format(end_s=end_s)} }}
events = [{events}]
"""
    path = tmp_path / f"{modeller}-{device}.toml"
    path.write_text(text, encoding="utf-8")
    return path


DIMPLE = '{ t_s = 3.6, tool_actor = "hand", tool = { kind = "curving", radius_m = 0.03 } }'


def _grooves(result: LaunchResult) -> tuple[float, float]:
    """(groove depth below the plate, m; dimple radius, m) of the final form."""
    form = result.forms["plate"].form
    u = np.linspace(0.0, 1.0, 161)
    z = form.evaluate_grid(u, u)[..., 2] + 0.01  # height over the flat plate
    left, right = z[:80], z[80:]
    depth = float(-left.min())
    pressed = right < -0.5e-3
    cell = 0.2 / 160
    radius = math.sqrt(pressed.sum() * cell * cell / math.pi)
    return depth, radius


class _Watch:
    """The supervisor's view: the children's states and pids, the device's force."""

    def __init__(self) -> None:
        self.pids: dict[str, int] = {}
        self.running: set[str] = set()
        self.forces: list[ForceCommand] = []
        self.plates: list[tuple[float, FormState]] = []  # (when it arrived, the state)
        self.system: ActorSystem | None = None

    def __call__(self, system: ActorSystem) -> None:
        self.system = system
        system.bus.subscribe(names.PROCESSES, QoS(256), notify=self._states)
        system.bus.subscribe(names.FORCE, QoS(1 << 20), notify=self._forces)
        system.bus.subscribe(names.form_state("plate"), QoS(1 << 12), notify=self._plates)

    def _plates(self, sub: Any) -> None:
        self.plates.extend((time.monotonic(), s) for s in sub.drain())

    def _states(self, sub: Any) -> None:
        for state in sub.drain():
            assert isinstance(state, ProcessState)
            self.pids[state.process] = state.pid
            if state.state == "running":
                self.running.add(state.process)

    def _forces(self, sub: Any) -> None:
        self.forces.extend(sub.drain())

    async def until(self, check: Callable[[], bool], timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not check():
            assert time.monotonic() < deadline, "timed out"
            await asyncio.sleep(0.01)

    def pushing(self) -> bool:
        return bool(self.forces) and self.forces[-1].force_n[2] > 0.8 * HARDNESS_N


def _no_traceback(result: LaunchResult) -> None:
    for name, outcome in result.processes.items():
        assert not any("Traceback" in line for line in outcome.log), (name, outcome.log)


async def test_two_processes_sculpt_the_plate_as_one_does_over_loopback_only(
    tmp_path: Path,
) -> None:
    one = await run_launch(
        load_launch(_launch(tmp_path, SCULPT, processes=("main", "main"), events=DIMPLE))
    )
    assert one.problem() is None, one.problem()
    watch = _Watch()
    sockets: list[tuple[str, Any]] = []

    async def list_sockets() -> None:
        await watch.until(lambda: {"device", "modeller"} <= watch.running)
        for pid in (os.getpid(), *watch.pids.values()):
            proc = psutil.Process(pid)
            sockets.extend(("inet", c) for c in proc.net_connections(kind="inet"))
            sockets.extend(("unix", c) for c in proc.net_connections(kind="unix"))

    spec = load_launch(_launch(tmp_path, SCULPT, events=DIMPLE))
    lister = asyncio.ensure_future(list_sockets())
    two = await run_launch(spec, on_started=watch)
    await lister
    assert two.problem() is None, two.problem()
    assert set(two.processes) == {"device", "modeller"}
    _no_traceback(two)
    # the same sculpting: groove depth within 1.5 mm, dimple radius within 25 %
    (depth_1, radius_1), (depth_2, radius_2) = _grooves(one), _grooves(two)
    assert depth_1 > 0.005 and radius_1 > 0.01, (depth_1, radius_1)
    assert abs(depth_2 - depth_1) <= 0.0015, (depth_1, depth_2)
    assert abs(radius_2 - radius_1) <= 0.25 * radius_1, (radius_1, radius_2)
    # a default launch opens loopback only: no inet socket at all beyond 127.0.0.1,
    # its links are unix sockets in the private runtime folder
    for kind, conn in sockets:
        if kind == "inet":
            for addr in (conn.laddr, conn.raddr):
                assert not addr or addr.ip in ("127.0.0.1", "::1"), conn
        elif conn.laddr:
            assert str(conn.laddr).startswith(str(runtime_base())), conn
    assert any(kind == "unix" and conn.laddr for kind, conn in sockets)
    figures = two.processes["device"].figures
    assert figures["device.cycle_hz"] == 500.0
    assert figures["device.realtime_priority"].startswith("SCHED_FIFO")  # root here


def _faded(forces: list[ForceCommand], t_s: float) -> None:
    """After ``t_s`` the force falls to zero within max_age + fade (+ the link's
    delay), and never faster than a linear fade over fade_s (no jump)."""
    after = [f for f in forces if f.stamp_s >= t_s]
    assert after, "no force after the fault"
    gone = t_s + MAX_AGE_S + FADE_S + 0.1
    assert all(f.force_n[2] == 0.0 for f in after if gone <= f.stamp_s <= gone + 0.5), [
        (round(f.stamp_s - t_s, 3), f.force_n[2]) for f in after[:400:20]
    ]
    for a, b in itertools.pairwise(after):
        bound = HARDNESS_N * (b.stamp_s - a.stamp_s) / FADE_S + 0.05
        assert a.force_n[2] - b.force_n[2] <= bound, (a, b)


async def test_a_modeller_killed_in_contact_fades_the_force_and_the_device_runs_on(
    tmp_path: Path,
) -> None:
    watch = _Watch()
    spec = load_launch(_launch(tmp_path, HOLD, strategy="restart", end_s=6.0))

    async def kill() -> float:
        await watch.until(watch.pushing)
        await asyncio.sleep(0.5)
        os.kill(watch.pids["modeller"], signal.SIGKILL)
        return time.monotonic()

    killer = asyncio.ensure_future(kill())
    result = await run_launch(spec, on_started=watch)
    killed_s = await killer
    # the fade, until the restarted modeller is back in contact
    _faded([f for f in watch.forces if f.stamp_s < killed_s + 1.0], killed_s)
    assert result.reason == "done", result.problem()
    assert result.device is not None and result.device.state == "enabled"  # never a quick stop
    assert [(f.actor, f.action) for f in result.failures] == [("modeller", "restarted")], (
        result.failures,
        {n: (o.exit_code, o.restarts, o.log[-5:]) for n, o in result.processes.items()},
    )
    assert "SIGKILL" in str(result.failures[0].error)
    # the restarted modeller went on from the plate's last state before the kill
    # (its first state repeats the last one the supervisor had: same version, same form)
    before = [s for t, s in watch.plates if t < killed_s][-1]
    after = [s for t, s in watch.plates if t > killed_s]
    assert before.version > 0 and min(s.version for s in after) >= before.version
    seq = [before, *after]
    repeated = [(a, b) for a, b in itertools.pairwise(seq) if a.version == b.version]
    assert repeated and repeated[0][0].form == repeated[0][1].form, [s.version for s in seq]
    _no_traceback(result)


async def test_a_modeller_frozen_in_contact_fades_the_force_and_both_go_on(
    tmp_path: Path,
) -> None:
    watch = _Watch()
    spec = load_launch(_launch(tmp_path, HOLD, end_s=4.0))

    async def freeze() -> float:
        await watch.until(watch.pushing)
        await asyncio.sleep(0.3)
        pid = watch.pids["modeller"]
        os.kill(pid, signal.SIGSTOP)
        stopped = time.monotonic()
        await asyncio.sleep(1.0)
        os.kill(pid, signal.SIGCONT)
        return stopped

    freezer = asyncio.ensure_future(freeze())
    result = await run_launch(spec, on_started=watch)
    stopped_s = await freezer
    _faded([f for f in watch.forces if f.stamp_s < stopped_s + 0.9], stopped_s)
    assert result.problem() is None, result.problem()
    assert result.device is not None and result.device.state == "enabled"
    assert result.failures == []
    # and the force came back once the modeller woke
    assert any(f.force_n[2] > 0.5 * HARDNESS_N for f in watch.forces if f.stamp_s > stopped_s + 1.5)
    _no_traceback(result)


async def test_a_device_killed_ends_the_run_the_modeller_says_so_and_keeps_the_form(
    tmp_path: Path,
) -> None:
    watch = _Watch()
    spec = load_launch(_launch(tmp_path, HOLD, end_s=8.0))

    async def kill() -> None:
        await watch.until(watch.pushing)
        await asyncio.sleep(1.0)
        os.kill(watch.pids["device"], signal.SIGKILL)

    killer = asyncio.ensure_future(kill())
    result = await run_launch(spec, on_started=watch)
    await killer
    problem = result.problem()
    assert problem is not None and "process device: it died of signal SIGKILL" in problem
    assert result.forms["plate"].version > 0  # what was sculpted stays
    notes = result.processes["modeller"].notes
    assert any("device went away before it was done" in n for n in notes), notes
    _no_traceback(result)


def test_a_launch_that_mixes_a_tools_process_with_its_forms_is_refused(tmp_path: Path) -> None:
    from visurf.errors import ConfigError

    text = _launch(tmp_path, HOLD, end_s=1.0).read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace('name = "hand"\nprocess = "modeller"', 'name = "hand"\nprocess = "x"')
    )
    with pytest.raises(
        ConfigError, match=r"\$\.tools\[0\]\.process: a tool node runs in the process"
    ):
        load_launch(bad)


async def test_a_modeller_lost_past_the_lease_and_back_is_seen_gone_and_back(
    tmp_path: Path,
) -> None:
    watch = _Watch()
    spec = load_launch(_launch(tmp_path, HOLD, end_s=9.0))
    nodes: list[Any] = []

    async def freeze() -> float:
        await watch.until(watch.pushing)
        assert watch.system is not None
        watch.system.bus.subscribe(names.NODES, QoS(256), notify=lambda s: nodes.extend(s.drain()))
        pid = watch.pids["modeller"]
        os.kill(pid, signal.SIGSTOP)
        stopped = time.monotonic()
        await asyncio.sleep(LEASE_MS / 1000 + 1.5)  # past the lease: the link is lost
        os.kill(pid, signal.SIGCONT)
        return stopped

    freezer = asyncio.ensure_future(freeze())
    result = await run_launch(spec, on_started=watch)
    stopped_s = await freezer
    _faded([f for f in watch.forces if f.stamp_s < stopped_s + LEASE_MS / 1000], stopped_s)
    woke_s = stopped_s + LEASE_MS / 1000 + 1.5
    assert any(f.force_n[2] > 0.5 * HARDNESS_N for f in watch.forces if f.stamp_s > woke_s), [
        (round(f.stamp_s - woke_s, 2), round(f.force_n[2], 2)) for f in watch.forces[::250]
    ]
    # the supervisor saw the modeller's nodes go at the lease's end and come back
    seen = [(n.node, n.alive) for n in nodes if n.process == "modeller"]
    assert ("hand", False) in seen and ("hand", True) in seen[seen.index(("hand", False)) :], seen
    assert result.problem() is None, result.problem()
    assert result.device is not None and result.device.state == "enabled"
    notes = result.processes["device"].notes
    assert "process modeller: node hand was lost and came back" in notes, notes
    _no_traceback(result)
