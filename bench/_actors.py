"""Actor runtime benchmarks: ``python -m bench actors``.

Cases:

* ``pubsub``: publish-to-callback latency (median, p99) of a small message
  (a ``Pose``) through a topic into an actor's handler, and burst throughput
  (messages/s); the peer is a plain ``asyncio.Queue`` hand-off to a consumer
  task, measured the same way in the same run. ``ratio_vs_queue`` is queue
  latency / ViSurf latency (larger is better for ViSurf).
* ``push_round_trip``: pose -> tool actor (collide) -> form actor (deform) ->
  new form state on a 32x32 surface, wall clock, median of many pushes.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time
from typing import Any

from visurf import names
from visurf.actors import Actor, ActorSystem, QoS
from visurf.messages import Pose

BENCH_TOPIC = names.Topic("/bench", Pose)


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))]


class _Sink(Actor):
    def __init__(self, depth: int) -> None:
        super().__init__("sink")
        self.depth = depth
        self.latencies: list[float] = []
        self.count = 0
        self.target = 0
        self.done: asyncio.Future[None] | None = None

    async def on_start(self) -> None:
        self.subscribe(BENCH_TOPIC, self._on, QoS.keep_last(self.depth))

    def _on(self, msg: Pose) -> None:
        self.latencies.append(time.perf_counter() - msg.stamp_s)
        self.count += 1
        if self.count >= self.target and self.done is not None and not self.done.done():
            self.done.set_result(None)


async def _visurf_pubsub(n_ping: int, n_burst: int) -> tuple[list[float], float]:
    loop = asyncio.get_running_loop()
    async with ActorSystem() as system:
        sink = _Sink(depth=n_burst)
        system.spawn(sink)
        await system.wait_idle()
        for _ in range(n_ping):
            sink.target = sink.count + 1
            sink.done = loop.create_future()
            system.bus.publish(BENCH_TOPIC, Pose(time.perf_counter(), (0.0, 0.0, 0.0)))
            await sink.done
        latencies = list(sink.latencies)
        sink.target = sink.count + n_burst
        sink.done = loop.create_future()
        t0 = time.perf_counter()
        for _ in range(n_burst):
            system.bus.publish(BENCH_TOPIC, Pose(time.perf_counter(), (0.0, 0.0, 0.0)))
        await sink.done
        burst_s = time.perf_counter() - t0
    return latencies, n_burst / burst_s


async def _queue_pubsub(n_ping: int, n_burst: int) -> tuple[list[float], float]:
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue[Pose] = asyncio.Queue(maxsize=n_burst)
    latencies: list[float] = []
    state: dict[str, Any] = {"count": 0, "target": 0, "done": None}

    async def consumer() -> None:
        while True:
            msg = await queue.get()
            latencies.append(time.perf_counter() - msg.stamp_s)
            state["count"] += 1
            done = state["done"]
            if state["count"] >= state["target"] and done is not None and not done.done():
                done.set_result(None)

    async with asyncio.TaskGroup() as tg:
        task = tg.create_task(consumer())
        for _ in range(n_ping):
            state["target"] = state["count"] + 1
            state["done"] = loop.create_future()
            queue.put_nowait(Pose(time.perf_counter(), (0.0, 0.0, 0.0)))
            await state["done"]
        ping = list(latencies)
        state["target"] = state["count"] + n_burst
        state["done"] = loop.create_future()
        t0 = time.perf_counter()
        for _ in range(n_burst):
            queue.put_nowait(Pose(time.perf_counter(), (0.0, 0.0, 0.0)))
        await state["done"]
        burst_s = time.perf_counter() - t0
        task.cancel()
    return ping, n_burst / burst_s


def _pubsub(quick: bool) -> dict[str, float]:
    n_ping, n_burst, reps = (2000, 20000, 1) if quick else (20000, 100000, 3)
    v_lat: list[float] = []
    q_lat: list[float] = []
    v_rate: list[float] = []
    q_rate: list[float] = []
    for _ in range(reps):  # interleave so both see the same machine load
        lat, rate = asyncio.run(_visurf_pubsub(n_ping, n_burst))
        v_lat += lat
        v_rate.append(rate)
        lat, rate = asyncio.run(_queue_pubsub(n_ping, n_burst))
        q_lat += lat
        q_rate.append(rate)
    v50, q50 = statistics.median(v_lat), statistics.median(q_lat)
    return {
        "visurf_s": v50,
        "latency_p50_s": v50,
        "latency_p99_s": _pct(v_lat, 0.99),
        "messages_per_s": statistics.median(v_rate),
        "queue_s": q50,
        "queue_latency_p99_s": _pct(q_lat, 0.99),
        "queue_messages_per_s": statistics.median(q_rate),
        "ratio_vs_queue": q50 / v50,
        "throughput_ratio_vs_queue": statistics.median(v_rate) / statistics.median(q_rate),
    }


WARMUP = 10  # the first pushes compile numba kernels


def _push_loci(n: int) -> list[tuple[float, float, float]]:
    """Fresh spots on a 10 x 10 grid (15 mm apart), 0.5 mm deeper on every pass."""
    out = []
    for i in range(n):
        cell, depth = i % 100, i // 100
        x = -0.0675 + 0.015 * (cell % 10)
        y = -0.0675 + 0.015 * (cell // 10)
        out.append((x, y, 0.002 - 0.0005 * depth))
    return out


async def _visurf_push(n: int) -> list[float]:
    from visurf.forms import flat_patch
    from visurf.messages import FormState
    from visurf.nodes import FormActor, ToolActor

    loop = asyncio.get_running_loop()
    times: list[float] = []
    async with ActorSystem() as system:
        system.params.preset(names.hardness("plate"), 0.1)  # every contact yields
        form = FormActor("plate", flat_patch(32, 32, size_m=(0.2, 0.2)))
        hand = ToolActor("hand", {"kind": "push", "size_m": 0.02}, ["plate"])
        system.spawn(form)
        system.spawn(hand)
        state: dict[str, Any] = {"fut": None}

        def on_state(msg: FormState) -> None:
            fut = state["fut"]
            if fut is not None and not fut.done():
                fut.set_result(msg.version)

        sub = system.bus.subscribe(names.form_state("plate"), qos=QoS.latest())
        sub._notify = lambda s: on_state(s.pop())
        await system.wait_idle()
        for i, pos in enumerate(_push_loci(n + WARMUP)):
            state["fut"] = loop.create_future()
            t0 = time.perf_counter()
            system.bus.publish(names.POSE, Pose(t0, pos))
            await state["fut"]
            if i >= WARMUP:
                times.append(time.perf_counter() - t0)
            for _ in range(3):  # let the tool take in the new state; no real-time pause,
                await asyncio.sleep(0)  # which would let the CPU go cold between pushes
    return times


def _direct_push(n: int) -> list[float]:
    from visurf.forms import flat_patch
    from visurf.tools import Locus, default_registry

    tool = default_registry().make({"kind": "push", "size_m": 0.02})
    form: Any = flat_patch(32, 32, size_m=(0.2, 0.2))
    times = []
    for i, pos in enumerate(_push_loci(n + WARMUP)):
        t0 = time.perf_counter()
        locus = Locus(pos)
        if tool.collide(form, locus).in_contact:
            form = tool.deform(form, locus).form
        if i >= WARMUP:
            times.append(time.perf_counter() - t0)
    return times


def _push_round_trip(quick: bool) -> dict[str, float]:
    n = 40 if quick else 300
    visurf = asyncio.run(_visurf_push(n))
    direct = _direct_push(n)
    v50, d50 = statistics.median(visurf), statistics.median(direct)
    return {
        "visurf_s": v50,
        "p99_s": _pct(visurf, 0.99),
        "direct_s": d50,
        "ratio_vs_direct": d50 / v50,
        "pushes": float(n),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    quick = bool(getattr(args, "quick", False))
    cases: dict[str, Any] = {"pubsub": _pubsub(quick), "push_round_trip": _push_round_trip(quick)}
    return {"suite": "actors", "cases": cases}
