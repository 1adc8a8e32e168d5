"""Giving the cycle thread the GIL first: a switch interval that follows the cycle.

CPython's thread switch interval (``sys.setswitchinterval``) is how long a
thread that wants the GIL waits before it asks the holder to let go; a thread
reads it when it starts to wait. With one fixed value the cycle thread loses
either way against a busy event loop: a short interval gets it the GIL soon
after it wakes, but lets the event loop preempt every cycle half-way; a long
one lets a cycle run through, but the cycle thread may wake a whole interval
late and the clock skips cycles.

:class:`CyclePriority` changes the value with the cycle: short while the cycle
thread sleeps or waits for frames (when it wakes it has the GIL within
``waiting_s``), long while a cycle runs (a thread that starts waiting then
lets the cycle finish; the cycle thread gives the GIL up itself when it goes
back to sleep). Every cycle thread's wait (the clock's sleep, a blocking read
of the bus, the wait for the Notifier's TPDOs) switches to ``waiting_s``
first, so the cycle thread never waits ``running_s`` for the GIL itself.

Measured on the simulated rig at 500 Hz with a tool actor colliding on the
event loop (issue 6, same host minutes): a fixed 1 ms gave 99.2-99.5 %
complete cycles, this policy 99.5-99.7 %; most of what remains was host
stalls that an idle process saw too.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

#: Default while the cycle thread waits, s.
WAITING_S = 0.0002
#: Default while a cycle runs, s.
RUNNING_S = 0.005


@dataclass(frozen=True, slots=True)
class CyclePriority:
    """The two switch intervals (see the module docstring).

    Args:
        waiting_s: while the cycle thread sleeps or waits for frames, s.
        running_s: while a cycle runs, s; larger than ``waiting_s``.

    Raises:
        ValueError: an interval is not positive, or ``running_s <= waiting_s``.
    """

    waiting_s: float = WAITING_S
    running_s: float = RUNNING_S

    def __post_init__(self) -> None:
        if not (self.waiting_s > 0 and self.running_s > 0):
            raise ValueError(
                f"switch intervals must be > 0 s (got waiting_s={self.waiting_s}, "
                f"running_s={self.running_s})"
            )
        if self.running_s <= self.waiting_s:
            raise ValueError(
                f"running_s ({self.running_s} s) must be longer than waiting_s "
                f"({self.waiting_s} s), or the cycle gets no priority"
            )

    def waiting(self) -> None:
        """The cycle thread is about to wait (sleep, blocking read)."""
        sys.setswitchinterval(self.waiting_s)

    def running(self) -> None:
        """The cycle thread holds the GIL and runs a cycle."""
        sys.setswitchinterval(self.running_s)
