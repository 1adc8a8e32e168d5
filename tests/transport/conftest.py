"""Fixtures of the transport tests: two "processes" (actor systems, each with its own
Zenoh session and bridge) in this one, linked by unix sockets in a fresh folder."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

import pytest

from visurf.actors import ActorSystem
from visurf.transport import Bridge, Endpoints, open_session, socket_endpoint

Peer = tuple[ActorSystem, Bridge]


@pytest.fixture
def peers(tmp_path: Path) -> Callable[..., contextlib.AbstractAsyncContextManager[list[Peer]]]:
    """``async with peers("a", "b") as [(sys_a, bridge_a), (sys_b, bridge_b)]``."""

    @contextlib.asynccontextmanager
    async def make(*processes: str, **options: Any) -> AsyncIterator[list[Peer]]:
        async with contextlib.AsyncExitStack() as stack:
            out = []
            for i, name in enumerate(processes):
                endpoints = Endpoints(
                    listen=(socket_endpoint(tmp_path, name),),
                    connect=tuple(socket_endpoint(tmp_path, p) for p in processes[:i]),
                )
                session = open_session(endpoints)
                stack.callback(session.close)
                system = await stack.enter_async_context(ActorSystem())
                bridge = Bridge(system, session, name, **options.get(name, {}))
                bridge.start()
                stack.callback(bridge.close)
                out.append((system, bridge))
            yield out

    return make
