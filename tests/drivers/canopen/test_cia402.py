"""CiA 402: statusword decoding, the device table, and the async state machine."""

from __future__ import annotations

from collections.abc import Sequence

import pytest

from visurf.drivers.canopen import (
    Command,
    State,
    decode_statusword,
    device_transition,
    next_command,
)
from visurf.drivers.canopen._cia402 import STATUSWORD_OF, drive_to
from visurf.errors import DriveFaultError, NodeTimeoutError


@pytest.mark.parametrize(
    ("statusword", "state"),
    [
        (0x0000, State.NOT_READY_TO_SWITCH_ON),
        (0x0250, State.SWITCH_ON_DISABLED),  # voltage bit 4 set does not matter
        (0x0231, State.READY_TO_SWITCH_ON),
        (0x0233, State.SWITCHED_ON),
        (0x1637, State.OPERATION_ENABLED),  # mode-specific and target-reached bits set
        (0x0217, State.QUICK_STOP_ACTIVE),
        (0x001F, State.FAULT_REACTION_ACTIVE),
        (0x0218, State.FAULT),
    ],
)
def test_statusword_decoding_follows_cia402_table(statusword: int, state: State) -> None:
    assert decode_statusword(statusword) is state


def test_every_reported_statusword_decodes_to_its_state() -> None:
    for state, word in STATUSWORD_OF.items():
        assert decode_statusword(word) is state


def test_enable_sequence_shutdown_switch_on_enable() -> None:
    state, previous = State.SWITCH_ON_DISABLED, 0
    seen = []
    while state is not State.OPERATION_ENABLED:
        command = next_command(state, State.OPERATION_ENABLED, previous)
        assert command is not None
        seen.append(Command(command).name)
        state, previous = device_transition(state, command, previous), command
    assert seen == ["SHUTDOWN", "SWITCH_ON", "ENABLE_OPERATION"]


def test_quick_stop_from_operation_enabled_and_disable_voltage_from_anywhere() -> None:
    assert (
        device_transition(State.OPERATION_ENABLED, Command.QUICK_STOP, 0x0F)
        is State.QUICK_STOP_ACTIVE
    )
    assert (
        device_transition(State.SWITCHED_ON, Command.QUICK_STOP, 0x07) is State.SWITCH_ON_DISABLED
    )
    for state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED):
        assert device_transition(state, Command.DISABLE_VOLTAGE, 0x0F) is State.SWITCH_ON_DISABLED


def test_fault_is_left_only_on_a_rising_edge_of_bit_7() -> None:
    assert device_transition(State.FAULT, Command.FAULT_RESET, Command.FAULT_RESET) is State.FAULT
    assert device_transition(State.FAULT, Command.ENABLE_OPERATION, 0) is State.FAULT
    assert device_transition(State.FAULT, Command.FAULT_RESET, 0) is State.SWITCH_ON_DISABLED
    # the master alternates 0x00 / 0x80 so every other cycle is an edge
    assert next_command(State.FAULT, State.OPERATION_ENABLED, 0) == Command.FAULT_RESET
    assert next_command(State.FAULT, State.OPERATION_ENABLED, 0x80) == Command.DISABLE_VOLTAGE


class FakeDrives:
    """An AxisPort whose drives follow the device table once per cycle."""

    def __init__(self, states: list[State], frozen: Sequence[int] = ()) -> None:
        self._states = states
        self._words = [0] * len(states)
        self._previous = [0] * len(states)
        self._frozen = set(frozen)
        self.cycles = 0

    def axis_names(self) -> list[str]:
        return [f"axis{i}" for i in range(len(self._states))]

    def states(self) -> list[State]:
        return list(self._states)

    def controlwords(self) -> list[int]:
        return list(self._words)

    def set_controlword(self, axis: int, controlword: int) -> None:
        self._words[axis] = controlword

    async def next_cycle(self) -> None:
        self.cycles += 1
        for i, state in enumerate(self._states):
            if i not in self._frozen:
                self._states[i] = device_transition(state, self._words[i], self._previous[i])
            self._previous[i] = self._words[i]


async def test_drive_to_enables_every_drive_in_three_cycles() -> None:
    port = FakeDrives([State.SWITCH_ON_DISABLED] * 6)
    await drive_to(port, State.OPERATION_ENABLED, timeout_s=1.0)
    assert port.states() == [State.OPERATION_ENABLED] * 6
    assert port.cycles == 3
    assert port.controlwords() == [Command.ENABLE_OPERATION] * 6


async def test_drive_to_refuses_a_faulted_drive_unless_asked_to_reset() -> None:
    port = FakeDrives([State.SWITCH_ON_DISABLED, State.FAULT])
    with pytest.raises(DriveFaultError, match="drive axis1 is in FAULT"):
        await drive_to(port, State.OPERATION_ENABLED, timeout_s=1.0)
    await drive_to(port, State.OPERATION_ENABLED, timeout_s=1.0, fault_reset=True)
    assert port.states() == [State.OPERATION_ENABLED] * 2


async def test_drive_to_times_out_naming_the_stuck_drive() -> None:
    port = FakeDrives([State.SWITCH_ON_DISABLED] * 3, frozen=[2])
    with pytest.raises(NodeTimeoutError) as info:
        await drive_to(port, State.OPERATION_ENABLED, timeout_s=0.05)
    assert "drive axis2 stayed in SWITCH_ON_DISABLED" in str(info.value)
    assert "last controlword 0x0006" in str(info.value)
