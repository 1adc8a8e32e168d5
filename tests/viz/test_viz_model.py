"""The view model: latest state per stream, built from messages only (no vispy)."""

from __future__ import annotations

import pytest
from viz_helpers import bumped, patch

from visurf.drawing import ViewModel
from visurf.messages import (
    Contact,
    DeviceStatus,
    ForceCommand,
    FormState,
    Pose,
    SelectTool,
    VelocityCommand,
    Wrench,
)


def test_keeps_the_highest_version_per_form_and_reports_it_once() -> None:
    m = ViewModel()
    m.take_changes()
    new, old = bumped(), patch()
    assert m.consume(FormState(1.0, "s", 2, new))
    assert not m.consume(FormState(0.5, "s", 1, old))  # late and older: ignored
    assert m.forms["s"].form is new
    assert m.take_changes().forms == {"s"}
    assert m.take_changes().forms == frozenset()


def test_rejects_a_form_state_without_a_form_and_stays_unchanged() -> None:
    m = ViewModel()
    with pytest.raises(TypeError, match="BSplineCurve or BSplineSurface"):
        m.consume(FormState(0.0, "s", 1, {"not": "a form"}))
    assert m.forms == {}
    with pytest.raises(TypeError, match="kind"):
        m.consume(SelectTool(0.0, {"radius_m": 0.01}))
    assert m.tool_spec is None


def test_ignores_messages_it_does_not_draw() -> None:
    m = ViewModel()
    m.take_changes()
    assert not m.consume(VelocityCommand(0.0))
    assert not m.take_changes().any


def test_force_is_drawn_at_the_contact_point_while_in_contact_else_at_the_tool() -> None:
    m = ViewModel()
    m.consume(Pose(0.0, (0.1, 0.2, 0.3)))
    assert m.force() is None
    m.consume(ForceCommand(0.0, force_n=(0.0, 0.0, 2.0)))
    assert m.force() == ((0.1, 0.2, 0.3), (0.0, 0.0, 2.0))
    m.consume(Contact(0.0, "t", "s", True, 0.001, point_m=(0.1, 0.2, 0.0)))
    assert m.force() == ((0.1, 0.2, 0.0), (0.0, 0.0, 2.0))
    m.consume(ForceCommand(0.0))  # zero force: no arrow
    assert m.force() is None


def test_contact_force_stands_in_when_no_force_command_came() -> None:
    m = ViewModel()
    m.consume(Contact(0.0, "t", "s", True, 0.002, point_m=(0, 0, 0), resisting_force_n=(0, 0, 3.0)))
    assert m.force() == ((0, 0, 0), (0, 0, 3.0))
    assert m.hud().force_n == pytest.approx(3.0)


def test_loop_rate_comes_from_device_status_else_from_pose_stamps() -> None:
    m = ViewModel()
    assert m.loop_rate_hz() is None
    for k in range(11):
        m.consume(Pose(k * 0.002, (0.0, 0.0, 0.0)))  # 2 ms cycle
    assert m.loop_rate_hz() == pytest.approx(500.0)
    m.consume(DeviceStatus(0.0, "operational", cycle_hz=498.5))
    assert m.loop_rate_hz() == pytest.approx(498.5)


def test_hud_shows_rate_force_tool_and_hardness() -> None:
    m = ViewModel(hardness_n=4.5, tool_spec={"kind": "trowel", "width_m": 0.04})
    m.consume(DeviceStatus(0.0, "operational", cycle_hz=500.0))
    m.consume(Wrench(0.0, force_n=(3.0, 0.0, 4.0)))
    text = m.hud().text()
    assert "loop 500 Hz" in text
    assert "force 5.00 N" in text
    assert "tool trowel" in text
    assert "hardness 4.50 N" in text
    assert "device operational" in text


def test_hardness_must_be_a_non_negative_number() -> None:
    with pytest.raises(ValueError, match="hardness_n"):
        ViewModel(hardness_n=-1.0)
    with pytest.raises(ValueError, match="hardness_n"):
        ViewModel(hardness_n=float("nan"))


def test_reset_forgets_streams_and_reports_dropped_forms() -> None:
    m = ViewModel(hardness_n=2.0)
    m.consume(FormState(0.0, "a", 1, patch()))
    m.consume(Pose(0.0, (0, 0, 0)))
    m.take_changes()
    m.reset()
    assert m.forms == {} and m.pose is None
    assert m.hardness_n == 2.0
    assert m.take_changes().forms == {"a"}
    assert m.consume(FormState(0.0, "a", 1, patch()))  # a replay from the start is taken
