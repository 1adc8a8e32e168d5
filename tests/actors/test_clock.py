"""The simulated clock moves time only when nothing else can run."""

from __future__ import annotations

import asyncio

from visurf.actors import ActorSystem, SimClock


async def _relay(hops: int, seen: list[float], clock: SimClock) -> None:
    """A chain of ``hops`` task wake-ups with nothing counted as activity between them."""
    for _ in range(hops):
        fut = asyncio.get_running_loop().create_future()
        asyncio.get_running_loop().call_soon(fut.set_result, None)
        await fut
    seen.append(clock.now_s())


async def test_a_long_chain_of_wake_ups_ends_before_time_moves() -> None:
    # 200 loop turns without a message: counting quiet turns (20) would have let time jump
    clock = SimClock()
    seen: list[float] = []
    async with ActorSystem(clock=clock, auto_advance=True):
        timer = clock.timer(1.0)
        await _relay(200, seen, clock)
        await timer
        assert clock.now_s() == 1.0
    assert seen == [0.0]


async def test_time_waits_while_held_and_for_a_thread_to_finish() -> None:
    clock = SimClock()
    async with ActorSystem(clock=clock, auto_advance=True):
        timer = clock.timer(0.5)
        with clock.held():
            await asyncio.to_thread(lambda: sum(range(200_000)))
            assert clock.now_s() == 0.0
        await timer
        assert clock.now_s() == 0.5
