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

from visurf.actors import Actor, ActorSystem, QoS
from visurf.messages import Pose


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
        self.subscribe("/bench", Pose, self._on, QoS.keep_last(self.depth))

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
            system.bus.publish("/bench", Pose(time.perf_counter(), (0.0, 0.0, 0.0)))
            await sink.done
        latencies = list(sink.latencies)
        sink.target = sink.count + n_burst
        sink.done = loop.create_future()
        t0 = time.perf_counter()
        for _ in range(n_burst):
            system.bus.publish("/bench", Pose(time.perf_counter(), (0.0, 0.0, 0.0)))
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


def run(args: argparse.Namespace) -> dict[str, Any]:
    quick = bool(getattr(args, "quick", False))
    cases: dict[str, Any] = {"pubsub": _pubsub(quick)}
    try:
        from bench._actors_push import push_round_trip
    except ImportError as err:  # visurf.tools not available yet
        cases["push_round_trip"] = {"skipped": f"needs visurf.tools ({err})"}
    else:
        cases["push_round_trip"] = push_round_trip(quick)
    return {"suite": "actors", "cases": cases}
