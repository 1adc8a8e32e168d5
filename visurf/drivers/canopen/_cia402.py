"""CiA 402 drive state machine: enums, statusword decoding, and an async driver.

canopen's ``BaseNode402`` blocks on SDO and times out with statuswords that come
only by TPDO, so ViSurf drives the state machine itself: every cycle the master
reads each drive's statusword from its TPDO and writes the controlword into its
RPDO; :func:`drive_to` is an ``async`` loop over those cycles with a timeout.
The device side of the same table (:func:`device_transition`) is what the
simulated drive runs.
"""

from __future__ import annotations

import asyncio
import enum
import logging
import time
from collections.abc import Sequence
from typing import Protocol

from visurf.errors import DriveFaultError, NodeTimeoutError

logger = logging.getLogger(__name__)


class State(enum.Enum):
    """CiA 402 power states, as decoded from the statusword (0x6041)."""

    NOT_READY_TO_SWITCH_ON = "not_ready_to_switch_on"
    SWITCH_ON_DISABLED = "switch_on_disabled"
    READY_TO_SWITCH_ON = "ready_to_switch_on"
    SWITCHED_ON = "switched_on"
    OPERATION_ENABLED = "operation_enabled"
    QUICK_STOP_ACTIVE = "quick_stop_active"
    FAULT_REACTION_ACTIVE = "fault_reaction_active"
    FAULT = "fault"
    UNKNOWN = "unknown"


class Command(enum.IntEnum):
    """CiA 402 controlword (0x6040) commands."""

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007
    DISABLE_OPERATION = 0x0007
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080


#: (mask, value, state): statusword bits 0-3, 5, 6 per CiA 402 table 30.
_STATUSWORD_TABLE: tuple[tuple[int, int, State], ...] = (
    (0x4F, 0x00, State.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, State.SWITCH_ON_DISABLED),
    (0x6F, 0x21, State.READY_TO_SWITCH_ON),
    (0x6F, 0x23, State.SWITCHED_ON),
    (0x6F, 0x27, State.OPERATION_ENABLED),
    (0x6F, 0x07, State.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, State.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, State.FAULT),
)

#: The statusword a device reports in each state (bit 4 voltage enabled, bit 9 remote).
STATUSWORD_OF: dict[State, int] = {
    State.NOT_READY_TO_SWITCH_ON: 0x0200,
    State.SWITCH_ON_DISABLED: 0x0240,
    State.READY_TO_SWITCH_ON: 0x0231,
    State.SWITCHED_ON: 0x0233,
    State.OPERATION_ENABLED: 0x0237,
    State.QUICK_STOP_ACTIVE: 0x0217,
    State.FAULT_REACTION_ACTIVE: 0x021F,
    State.FAULT: 0x0218,
}

STATUSWORD_WARNING = 0x0080
STATUSWORD_TARGET_REACHED = 0x0400
CONTROLWORD_FAULT_RESET_BIT = 0x0080


def decode_statusword(statusword: int) -> State:
    """The CiA 402 state a statusword reports."""
    for mask, value, state in _STATUSWORD_TABLE:
        if statusword & mask == value:
            return state
    return State.UNKNOWN


def device_transition(
    state: State, controlword: int, previous_controlword: int, *, quick_stop_option: int = 2
) -> State:
    """The device side: the state a drive moves to on receiving ``controlword``.

    Quick stop goes up to QUICK_STOP_ACTIVE; leaving it after the ramp is the
    device's own business (by its quick stop option code). With option codes
    5..8 the drive stays there, and ENABLE OPERATION takes it back to
    OPERATION_ENABLED (CiA 402 transition 16). FAULT is left only on a rising
    edge of bit 7.
    """
    rising_reset = bool(
        controlword & CONTROLWORD_FAULT_RESET_BIT
        and not previous_controlword & CONTROLWORD_FAULT_RESET_BIT
    )
    if state in (State.FAULT, State.FAULT_REACTION_ACTIVE, State.NOT_READY_TO_SWITCH_ON):
        return State.SWITCH_ON_DISABLED if state is State.FAULT and rising_reset else state
    if controlword & 0x02 == 0:  # disable voltage: xxxx xx0x
        return State.SWITCH_ON_DISABLED
    if controlword & 0x06 == 0x02:  # quick stop: xxxx x01x
        return (
            State.QUICK_STOP_ACTIVE
            if state is State.OPERATION_ENABLED
            else (state if state is State.QUICK_STOP_ACTIVE else State.SWITCH_ON_DISABLED)
        )
    if state is State.QUICK_STOP_ACTIVE:
        stays = 5 <= quick_stop_option <= 8
        return State.OPERATION_ENABLED if stays and controlword & 0x8F == 0x0F else state
    command = controlword & 0x8F
    if command & 0x87 == 0x06:  # shutdown
        return State.READY_TO_SWITCH_ON
    if command == 0x07:  # switch on / disable operation
        return State.SWITCHED_ON if state is not State.SWITCH_ON_DISABLED else state
    if command == 0x0F:  # enable operation (switch on + enable from READY is 3+4)
        if state is State.SWITCHED_ON or state is State.OPERATION_ENABLED:
            return State.OPERATION_ENABLED
        if state is State.READY_TO_SWITCH_ON:
            return State.SWITCHED_ON
    return state


def next_command(state: State, target: State, previous_controlword: int) -> int | None:
    """The controlword that moves a drive one step from ``state`` toward ``target``.

    Args:
        state: the drive's current state.
        target: ``OPERATION_ENABLED`` (enable) or ``SWITCH_ON_DISABLED`` (disable).
        previous_controlword: what was sent last cycle; fault reset needs a rising edge.

    Returns:
        The controlword, or None while the drive is in a state only it can leave
        (NOT_READY_TO_SWITCH_ON, FAULT_REACTION_ACTIVE).
    """
    if state is State.FAULT:
        if previous_controlword & CONTROLWORD_FAULT_RESET_BIT:
            return int(Command.DISABLE_VOLTAGE)
        return int(Command.FAULT_RESET)
    if state in (State.NOT_READY_TO_SWITCH_ON, State.FAULT_REACTION_ACTIVE, State.UNKNOWN):
        return None
    if target is State.SWITCH_ON_DISABLED:
        return int(Command.DISABLE_VOLTAGE)
    if target is not State.OPERATION_ENABLED:
        raise ValueError(f"target must be OPERATION_ENABLED or SWITCH_ON_DISABLED (got {target})")
    return int(
        {
            State.SWITCH_ON_DISABLED: Command.SHUTDOWN,
            State.READY_TO_SWITCH_ON: Command.SWITCH_ON,
            State.SWITCHED_ON: Command.ENABLE_OPERATION,
            State.OPERATION_ENABLED: Command.ENABLE_OPERATION,
            State.QUICK_STOP_ACTIVE: Command.DISABLE_VOLTAGE,
        }[state]
    )


class AxisPort(Protocol):
    """What :func:`drive_to` needs from the master: states in, controlwords out."""

    def axis_names(self) -> Sequence[str]:
        """Names of the drives, in axis order."""
        ...

    def states(self) -> Sequence[State]:
        """The latest decoded state of every drive."""
        ...

    def controlwords(self) -> Sequence[int]:
        """The controlwords the next RPDOs carry."""
        ...

    def set_controlword(self, axis: int, controlword: int) -> None:
        """Set the controlword the next RPDO of ``axis`` carries."""
        ...

    async def next_cycle(self) -> None:
        """Wait until a new cycle's statuswords have arrived."""
        ...


async def drive_to(
    port: AxisPort,
    target: State,
    *,
    timeout_s: float,
    fault_reset: bool = False,
    axes: Sequence[int] | None = None,
) -> None:
    """Move drives through the CiA 402 state machine to ``target``, cycle by cycle.

    Args:
        port: the master's axis port.
        target: ``State.OPERATION_ENABLED`` or ``State.SWITCH_ON_DISABLED``.
        timeout_s: give up after this long (monotonic seconds).
        fault_reset: reset faulted drives (rising edge of controlword bit 7) rather
            than fail.
        axes: which drives (indices); all by default.

    Raises:
        DriveFaultError: a drive is in FAULT and ``fault_reset`` is False.
        NodeTimeoutError: a drive did not reach ``target`` within ``timeout_s``;
            the message names the drive, where it got stuck and the last command.
        asyncio.CancelledError: the wait was cancelled; controlwords stay as last set.
    """
    names = port.axis_names()
    chosen = list(range(len(names))) if axes is None else list(axes)
    deadline = time.monotonic() + timeout_s
    while True:
        states = port.states()
        pending = [i for i in chosen if states[i] is not target]
        if not pending:
            return
        words = port.controlwords()
        for i in pending:
            if states[i] is State.FAULT and not fault_reset:
                raise DriveFaultError(
                    f"drive {names[i]} is in FAULT; reset it (fault_reset=True) after "
                    "removing the cause"
                )
            command = next_command(states[i], target, words[i])
            if command is not None:
                port.set_controlword(i, command)
        if time.monotonic() > deadline:
            i = pending[0]
            raise NodeTimeoutError(
                f"drive {names[i]} stayed in {states[i].name} for {timeout_s:g} s on the way to "
                f"{target.name} (last controlword 0x{port.controlwords()[i]:04X}); check that the "
                "drive is powered and its RPDO is mapped"
            )
        try:
            await asyncio.wait_for(port.next_cycle(), max(0.0, deadline - time.monotonic()))
        except TimeoutError:
            continue
