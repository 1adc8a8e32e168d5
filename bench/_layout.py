"""The haptics suite's layout cases: the device in its own process, the modeller in another.

Cases ``two_process_500hz`` (configs/rig.yaml) and ``two_process_split``
(configs/rig_split.yaml, 800 Hz on two buses) run a launch file the way
``visurf launch`` does: a supervisor and one child per process, "device" (the
simulated rig in lockstep, the CANopen master, the haptic loop and the device
node, SCHED_FIFO where permitted) and "modeller" (a 32x32 bicubic plate and a
trowel tool node), topics over Zenoh on unix sockets. A scripted hand presses
the handle into the plate at spot after spot (the bench's trajectory hand), so
the modeller deforms the plate at its own top rate while the device cycles.

Peer, same run: the same launch file with every node in one process
(``single_process_*``), run through the same code (:func:`~visurf.launch.run_process`);
``ratio_vs_single_process`` is its missed-cycle fraction / the two-process one
(larger is better for the split).

Figures: ``cycles_complete_fraction`` and ``skipped_cycles`` (the device's
master), ``proxy_age_p50_s`` / ``_p99_s`` (how old the contact proxy the
device rendered was, cycle by cycle), ``deformations_per_s`` (the plate's
versions over the seconds the device cycled), ``cpu_fraction_<process>`` (process
CPU time / wall time), ``realtime_priority`` (what the device's process was
granted), and the host's floor in the same seconds
(``idle_process_late_over_period_fraction``: a separate idle process sleeping
to the same deadlines, under SCHED_FIFO beside a real-time device process as
the issue's floor was measured, ``idle_process_realtime`` says whether it got
it; under normal scheduling beside the single process, which runs so). The sensor-frame-to-RPDO latency is measured only by the
in-process cases (``loop_*``): the virtual bus cannot be sniffed from another
process.
"""

from __future__ import annotations

import asyncio
import tempfile
from pathlib import Path
from typing import Any

from bench._drivers import _idle_process
from visurf import names
from visurf.actors import ActorSystem, QoS
from visurf.drivers.canopen import TrajectoryHand, load_rig
from visurf.launch import load_launch, process_endpoints, run_launch, run_process

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
CASES = (("two_process_500hz", "rig.yaml"), ("two_process_split", "rig_split.yaml"))


def _launch(folder: Path, rig: Path, hand: TrajectoryHand, device: str, modeller: str) -> Path:
    waypoints = ", ".join(
        f"{{ t_s = {t!r}, position_m = [{p[0]!r}, {p[1]!r}, {p[2]!r}] }}" for t, p in hand.waypoints
    )
    text = f"""
[system]
clock = "wall"
duration_s = {hand.waypoints[-1][0] + 120.0}
supervision = {{ strategy = "stop" }}
[[forms]]
id = "plate"
process = "{modeller}"
shape = {{ kind = "flat_patch", n_u = 32, n_v = 32, size_m = [0.2, 0.2], center_m = [0.0, 0.0, -0.01] }}
hardness_n = 1.5
[[tools]]
name = "hand"
process = "{modeller}"
tool = {{ kind = "trowel", length_m = 0.03, width_m = 0.03 }}
forms = ["plate"]
stiffness_n_per_m = 2000.0
[device]
process = "{device}"
rig = "{rig}"
settle_s = 0.3
hand = {{ kind = "trajectory", stiffness_n_per_m = {hand.stiffness_n_per_m!r}, max_force_n = {hand.max_force_n!r}, waypoints = [{waypoints}] }}
"""
    path = folder / f"{device}-{modeller}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _figures(processes: dict[str, dict[str, Any]], floor: dict[str, float]) -> dict[str, Any]:
    device = next(f for f in processes.values() if "device.cycles" in f)
    modeller = next(f for f in processes.values() if "plate.deformations" in f)
    out: dict[str, Any] = {
        "cycles_complete_fraction": device["device.cycles_complete_fraction"],
        "skipped_cycles": device["device.skipped_cycles"],
        "idle_process_late_over_period_fraction": floor["over_period"],
        "idle_process_realtime": floor["realtime"],
        "proxy_age_p50_s": device.get("device.proxy_age_p50_s", float("nan")),
        "proxy_age_p99_s": device.get("device.proxy_age_p99_s", float("nan")),
        "deformations_per_s": modeller["plate.deformations"]
        * device["device.cycle_hz"]
        / max(1, device["device.cycles"]),
        "realtime_priority": device["device.realtime_priority"],
    }
    for name, figures in processes.items():
        out[f"cpu_fraction_{name}"] = figures["cpu_fraction"]
    return out


class _Floor:
    """The host's floor, measured from when the device's process says ``running``."""

    def __init__(self, device: str, cycle_s: float, seconds: float, fifo: bool) -> None:
        self.device, self.cycle_s, self.seconds, self.fifo = device, cycle_s, seconds, fifo
        self.task: asyncio.Task[dict[str, float]] | None = None

    def watch(self, system: ActorSystem) -> None:
        system.bus.subscribe(names.PROCESSES, QoS(256), notify=self._states)

    def _states(self, sub: Any) -> None:
        for state in sub.drain():
            if self.task is None and state.process == self.device and state.state == "running":
                self.task = asyncio.ensure_future(
                    _idle_process(self.cycle_s, self.seconds, self.fifo)
                )

    async def figures(self) -> dict[str, float]:
        if self.task is None:
            raise RuntimeError(f"process {self.device} never said it was running")
        return await self.task


async def _two_processes(path: Path, cycle_s: float, seconds: float) -> dict[str, Any]:
    floor = _Floor("device", cycle_s, seconds, fifo=True)  # as the device's process
    result = await run_launch(load_launch(path), on_started=floor.watch)
    if result.problem() is not None:
        raise RuntimeError(f"two-process run failed: {result.problem()}")
    return _figures({n: o.figures for n, o in result.processes.items()}, await floor.figures())


async def _one_process(path: Path, cycle_s: float, seconds: float, folder: Path) -> dict[str, Any]:
    spec = load_launch(path)
    floor = _Floor("main", cycle_s, seconds, fifo=False)  # as the single process

    async def watch(system: ActorSystem) -> None:
        floor.watch(system)

    endpoints = process_endpoints(spec, "main", folder)
    result = await run_process(spec, "main", endpoints, stop_when=watch)
    if result["reason"] != "done":
        raise RuntimeError(f"single-process run ended: {result['reason']}")
    return _figures({"main": result["figures"]}, await floor.figures())


def run_cases(hand: TrajectoryHand, seconds: float) -> dict[str, Any]:
    """The layout cases (see the module docstring), by name."""
    cases: dict[str, Any] = {}
    for name, rig_file in CASES:
        rig = CONFIGS / rig_file
        cycle_s = load_rig(rig).cycle_s
        with tempfile.TemporaryDirectory(prefix="bench-layout-") as tmp:
            folder = Path(tmp)
            two = _launch(folder, rig, hand, "device", "modeller")
            one = _launch(folder, rig, hand, "main", "main")
            case = asyncio.run(_two_processes(two, cycle_s, seconds))
            peer = asyncio.run(_one_process(one, cycle_s, seconds, folder))
        case["cycle_hz"] = 1.0 / cycle_s
        for key, value in peer.items():
            case[f"single_process_{key}"] = value
        missed, peer_missed = (
            1.0 - case["cycles_complete_fraction"],
            1.0 - peer["cycles_complete_fraction"],
        )
        case["ratio_vs_single_process"] = peer_missed / missed if missed > 0 else float("inf")
        cases[name] = case
    return cases
