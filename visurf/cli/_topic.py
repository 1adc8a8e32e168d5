"""``visurf topic list|echo|hz``: the topics of every running ViSurf process, as ``ros2 topic`` does.

* ``visurf topic list``: every topic of every process, with its type, the
  messages published so far and the rate, per process.
* ``visurf topic echo TOPIC [-n N]``: print the messages of TOPIC as JSON
  (decoded from the wire and checked against their type), ``N`` of them or
  until Ctrl-C.
* ``visurf topic hz TOPIC [--seconds S]``: the rate TOPIC arrives at here.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import time
from typing import Any

from visurf.cli._wire import add_connect, observer
from visurf.errors import UsageError


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "topic",
        help="list, echo or time the topics of the running processes",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("verb", choices=("list", "echo", "hz"))
    parser.add_argument("topic", nargs="?", help="the topic (echo, hz), e.g. /device/pose")
    parser.add_argument("-n", type=int, default=0, help="echo: stop after N messages")
    parser.add_argument("--seconds", type=float, default=5.0, help="hz: how long to count")
    add_connect(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.verb == "list":
        return asyncio.run(_list(args.connect))
    if not args.topic:
        raise UsageError(
            f"topic {args.verb} needs a topic, e.g. visurf topic {args.verb} /device/pose"
        )
    from visurf import names

    try:
        topic = names.topic(args.topic)
    except ValueError as err:
        raise UsageError(str(err)) from None
    return asyncio.run(_watch(args, topic))


async def _list(connect: list[str]) -> int:
    from visurf.transport import process_info

    async with observer(connect) as session:
        infos = await process_info(session)
    rows: dict[str, list[str]] = {}
    for info in infos:
        imported = info.get("imported", {})
        for t in info["topics"]:
            own = t["published"] - imported.get(t["name"], 0)  # not what it only relays
            if own > 0:
                rows.setdefault(f"{t['name']} [{t['type_name']}]", []).append(
                    f"{info['process']} {own} msgs {t['rate_hz']:.4g} Hz"
                )
    if not rows:
        print("no topic: no ViSurf process is running (or reachable)")
    for name in sorted(rows):
        print(f"{name:<48} {'; '.join(rows[name])}")
    return 0


async def _watch(args: argparse.Namespace, topic: Any) -> int:
    import msgspec

    from visurf.actors import ActorSystem, QoS
    from visurf.recording import MessageCodec
    from visurf.transport import Bridge

    codec = MessageCodec()
    async with observer(args.connect) as session, ActorSystem() as system:
        bridge = Bridge(system, session, f"cli-{args.verb}")
        bridge.start()
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        loop.add_signal_handler(signal.SIGINT, stop.set)
        count = [0]
        started = time.perf_counter()

        def on_message(sub: Any) -> None:
            for msg in sub.drain():
                count[0] += 1
                if args.verb == "echo":
                    print(msgspec.json.decode(codec.encode(msg)))
                    if args.n and count[0] >= args.n:
                        stop.set()

        system.bus.subscribe(topic, QoS(1024), notify=on_message)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), None if args.verb == "echo" else args.seconds)
        loop.remove_signal_handler(signal.SIGINT)
        bridge.close()
        system.stop()
    if args.verb == "hz":
        seconds = time.perf_counter() - started
        print(f"{topic.name}: {count[0]} messages in {seconds:.2f} s: {count[0] / seconds:.4g} Hz")
    return 0
