"""Transport benchmark: ``python -m bench transport [--seconds S] [--json OUT.json]``.

One-way latency and throughput of a topic between two processes on this
machine, through ViSurf's transport (an actor system and its Zenoh bridge in
each process, linked by a unix socket as a default launch is): the sender
publishes on its local bus, the bridge encodes the typed envelope and puts it on
Zenoh; in the receiver a Zenoh thread hands the bytes to the event loop, which
decodes them and publishes them on its bus, where a subscriber's ``notify``
takes the time. Latency is that time minus the message's ``stamp_s`` (set to
``time.monotonic()`` just before publishing; one clock for every process on
Linux).

Cases: a :class:`~visurf.messages.Pose` (a state stream: best effort, latest
wins) and a 40x40 :class:`~visurf.messages.FormState` (about 40 kB: reliable,
latched), each at 500 Hz and flat out (published as fast as the sender's loop
goes; a best-effort stream then drops what the receiver cannot take, so
``messages_per_s`` is what arrived). ``--seconds`` per case (default 5,
``--quick`` 1).

Figures per case: ``latency_p50_s`` / ``latency_p99_s`` / ``latency_max_s``,
``messages_per_s`` (received), ``sent_per_s``, ``bytes`` (the envelope), and
the target (issue 13: Pose p99 at most 2 ms, FormState 5 ms) with
``meets_target``. Peers, same run, same message, same rate:

* ``in_process``: today's in-process path, publish to ``notify`` on one bus
  (no bridge, nothing encoded);
* ``pipe``: a bare ``os.pipe`` between two processes (a multiprocessing
  ``Connection`` without pickling: the same envelope's bytes written, read and
  decoded), the floor of any inter-process path.

``visurf_s`` is ViSurf's p50 latency, ``<peer>_s`` the peer's and
``ratio_vs_<peer>`` peer / ViSurf (below 1: the peer is faster), also for p99.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing
import time
from array import array
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from bench._drivers import _pct
from visurf import names
from visurf.actors import ActorSystem, QoS
from visurf.forms import flat_patch
from visurf.messages import FormState, Pose
from visurf.recording import MessageCodec
from visurf.transport import Bridge, Endpoints, new_runtime_dir, open_session, socket_endpoint

#: (case, message kind, rate in Hz; None: flat out)
CASES: tuple[tuple[str, str, float | None], ...] = (
    ("pose_500hz", "pose", 500.0),
    ("pose_flat_out", "pose", None),
    ("form_state_500hz", "form_state", 500.0),
    ("form_state_flat_out", "form_state", None),
)
TARGET_P99_S = {"pose": 0.002, "form_state": 0.005}
FORM = flat_patch(40, 40, size_m=(0.2, 0.2))
#: The sender keeps publishing until the receiver has heard it for this long, s.
WARM_S = 0.5


def _message(kind: str) -> tuple[names.Topic[Any], Callable[[float], Any]]:
    if kind == "pose":
        return names.POSE, lambda t: Pose(t, (0.01, -0.02, 0.03), (0.0, 0.0, 0.0, 1.0))
    return names.form_state("bench"), lambda t: FormState(t, "bench", 1, FORM)


async def _paced(publish: Callable[[], None], hz: float | None, seconds: float) -> int:
    """Call ``publish`` at ``hz`` (absolute deadlines) or flat out for ``seconds``."""
    start = time.monotonic()
    end, sent = start + seconds, 0
    while (now := time.monotonic()) < end:
        publish()
        sent += 1
        if hz is None:
            await asyncio.sleep(0)
        else:
            await asyncio.sleep(max(0.0, start + sent / hz - now))
    return sent


def _zenoh_sender(
    folder: str, kind: str, hz: float | None, seconds: float, ready: Any, out: Any
) -> None:
    asyncio.run(_zenoh_send(folder, kind, hz, seconds, ready, out))


async def _zenoh_send(
    folder: str, kind: str, hz: float | None, seconds: float, ready: Any, out: Any
) -> None:
    topic, make = _message(kind)
    session = open_session(
        Endpoints(
            listen=(socket_endpoint(Path(folder), "sender"),),
            connect=(socket_endpoint(Path(folder), "receiver"),),
        )
    )
    try:
        async with ActorSystem() as system:
            bridge = Bridge(system, session, "sender")
            bridge.start()
            publish = lambda: system.bus.publish(topic, make(time.monotonic()))  # noqa: E731
            while not ready.is_set():  # until the link is up and the receiver hears us
                await _paced(publish, 100.0, 0.05)
            await _paced(publish, 100.0, WARM_S)
            start = time.monotonic()
            sent = await _paced(publish, hz, seconds)
            out.put((start, time.monotonic(), sent))
            bridge.close()
    finally:
        session.close()


async def _zenoh_case(kind: str, hz: float | None, seconds: float) -> dict[str, Any]:
    topic, _ = _message(kind)
    folder = new_runtime_dir("bench-transport")
    ctx = multiprocessing.get_context("spawn")
    ready, out = ctx.Event(), ctx.Queue()
    stamps, latencies = array("d"), array("d")

    def arrived(sub: Any) -> None:
        now = time.monotonic()
        for message in sub.drain():
            stamps.append(message.stamp_s)
            latencies.append(now - message.stamp_s)
        ready.set()

    session = open_session(Endpoints(listen=(socket_endpoint(folder, "receiver"),)))
    try:
        async with ActorSystem() as system:
            bridge = Bridge(system, session, "receiver")
            bridge.start()
            system.bus.subscribe(topic, QoS(4096), notify=arrived)
            sender = ctx.Process(
                target=_zenoh_sender, args=(str(folder), kind, hz, seconds, ready, out)
            )
            sender.start()
            loop = asyncio.get_running_loop()
            start, end, sent = await loop.run_in_executor(None, out.get, True, seconds + 120.0)
            await asyncio.sleep(0.2)  # the last samples in flight
            bridge.close()
        await loop.run_in_executor(None, sender.join, 30.0)
    finally:
        session.close()
    window = [lat for s, lat in zip(stamps, latencies, strict=True) if start <= s < end]
    return _figures(window, end - start, sent)


def _pipe_sender(conn: Connection, kind: str, hz: float | None, seconds: float) -> None:
    _, make = _message(kind)
    codec = MessageCodec()
    start = time.monotonic()
    end, sent = start + seconds, 0
    while (now := time.monotonic()) < end:
        conn.send_bytes(codec.encode_wire(make(time.monotonic())))
        sent += 1
        if hz is not None:
            time.sleep(max(0.0, start + sent / hz - now))
    conn.send_bytes(b"")
    conn.close()


def _pipe_case(kind: str, hz: float | None, seconds: float) -> dict[str, Any]:
    ctx = multiprocessing.get_context("spawn")
    reader, writer = ctx.Pipe(duplex=False)  # an os.pipe on Linux
    sender = ctx.Process(target=_pipe_sender, args=(writer, kind, hz, seconds))
    sender.start()
    writer.close()
    codec, latencies = MessageCodec(), []
    first = None
    while data := reader.recv_bytes():
        message = codec.decode_wire(data)
        now = time.monotonic()
        first = first or message.stamp_s
        latencies.append(now - message.stamp_s)
    last = time.monotonic()
    sender.join(30.0)
    return _figures(latencies, last - (first or last), len(latencies))


async def _in_process_case(kind: str, hz: float | None, seconds: float) -> dict[str, Any]:
    topic, make = _message(kind)
    latencies: list[float] = []

    def arrived(sub: Any) -> None:
        now = time.monotonic()
        latencies.extend(now - m.stamp_s for m in sub.drain())

    async with ActorSystem() as system:
        system.bus.subscribe(topic, QoS(4096), notify=arrived)
        sent = await _paced(lambda: system.bus.publish(topic, make(time.monotonic())), hz, seconds)
    return _figures(latencies, seconds, sent)


def _figures(latencies: list[float], seconds: float, sent: int) -> dict[str, Any]:
    return {
        "latency_p50_s": _pct(latencies, 0.50),
        "latency_p99_s": _pct(latencies, 0.99),
        "latency_max_s": max(latencies, default=float("nan")),
        "messages_per_s": len(latencies) / seconds if seconds > 0 else float("nan"),
        "sent_per_s": sent / seconds if seconds > 0 else float("nan"),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    seconds = getattr(args, "seconds", None) or (1.0 if getattr(args, "quick", False) else 5.0)
    codec = MessageCodec()
    cases: dict[str, Any] = {}
    for name, kind, hz in CASES:
        visurf = asyncio.run(_zenoh_case(kind, hz, seconds))
        peers = {
            "in_process": asyncio.run(_in_process_case(kind, hz, seconds)),
            "pipe": _pipe_case(kind, hz, seconds),
        }
        _, make = _message(kind)
        case: dict[str, Any] = {
            "bytes": len(codec.encode_wire(make(0.0))),
            **visurf,
            "target_p99_s": TARGET_P99_S[kind],
            "meets_target": visurf["latency_p99_s"] <= TARGET_P99_S[kind],
            "visurf_s": visurf["latency_p50_s"],
        }
        for peer, figures in peers.items():
            case[f"{peer}_s"] = figures["latency_p50_s"]
            case[f"{peer}_latency_p99_s"] = figures["latency_p99_s"]
            case[f"{peer}_messages_per_s"] = figures["messages_per_s"]
            case[f"ratio_vs_{peer}"] = figures["latency_p50_s"] / visurf["latency_p50_s"]
            case[f"ratio_vs_{peer}_p99"] = figures["latency_p99_s"] / visurf["latency_p99_s"]
        cases[name] = case
    return {"suite": "transport", "cases": cases}
