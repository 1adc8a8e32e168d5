"""Joining the running ViSurf processes from the command line (``visurf topic``, ``node list``)."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

from visurf.transport import Endpoints, live_sockets, open_session, runtime_base

#: How long a fresh session waits for its links to the running processes, s.
JOIN_S = 0.5


def add_connect(parser: argparse.ArgumentParser) -> None:
    """The ``--connect LOCATOR`` option: a process to reach besides this machine's."""
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="LOCATOR",
        help="a ViSurf process to reach, e.g. tcp/rig:7447 (default: every one on this machine)",
    )


@contextlib.asynccontextmanager
async def observer(connect: list[str]) -> AsyncIterator[Any]:
    """A Zenoh session linked to every live ViSurf process of this machine and ``connect``.

    It listens on nothing: it only joins.
    """
    locators = (*live_sockets(runtime_base()), *connect)
    session = open_session(Endpoints(connect=tuple(locators)))
    try:
        await asyncio.sleep(JOIN_S)
        yield session
    finally:
        session.close()
