"""Shared test fixtures: a simulated clock and an actor system running on it."""

from __future__ import annotations

from collections.abc import AsyncIterator

import pytest

from visurf.actors import ActorSystem, SimClock


@pytest.fixture
def clock() -> SimClock:
    return SimClock()


@pytest.fixture
async def system(clock: SimClock) -> AsyncIterator[ActorSystem]:
    async with ActorSystem(clock=clock, auto_advance=True) as sys_:
        yield sys_
