"""The mouse/keyboard stand-in for the device and the threaded viewer, on the shared canvas."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator

import numpy as np
import pytest
from vispy.util import keys
from viz_helpers import patch

from visurf.drawing import ViewModel
from visurf.messages import FormState, Pose, SelectTool
from visurf.viz import DeviceStandIn, Viewer, WindowSession

TOOLS = [
    {"kind": "trowel", "width_m": 0.04, "length_m": 0.01},
    {"kind": "curving", "radius_m": 0.02},
]


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 0.001
        return self.t


@pytest.fixture
def rig(renderer, view) -> Iterator[tuple[DeviceStandIn, list[object]]]:
    m = ViewModel()
    m.consume(FormState(0.0, "s", 1, patch()))
    renderer.render(m)  # frames the camera on the patch
    sent: list[object] = []
    stand_in = DeviceStandIn(
        view, sent.append, tools=TOOLS, start_position_m=(0.0, 0.0, 0.02), clock=FakeClock()
    )
    yield stand_in, sent
    stand_in.close()


def key(view, text: str, name: str | None = None) -> None:
    view.canvas.events.key_press(key=keys.Key(name or text.upper()), text=text, modifiers=())


def poses(sent: list[object]) -> list[Pose]:
    return [m for m in sent if isinstance(m, Pose)]


def test_number_keys_select_tools(rig) -> None:
    stand_in, sent = rig
    key(stand_in.view, "2")
    key(stand_in.view, "7")  # no seventh tool: nothing
    assert len(sent) == 1 and isinstance(sent[0], SelectTool)
    assert sent[0].tool == TOOLS[1]


def test_camera_mode_leaves_the_tool_alone(rig) -> None:
    stand_in, sent = rig
    stand_in.view.canvas.events.mouse_move(pos=(10, 10), buttons=[], modifiers=())
    assert sent == []


def test_in_device_mode_the_tool_follows_the_mouse_over_its_plane(rig) -> None:
    stand_in, sent = rig
    key(stand_in.view, "d")
    assert stand_in.device_mode and not stand_in.view.view.camera.interactive
    target = np.array([0.05, -0.03, 0.02])
    px = stand_in.view.world_to_canvas(target)
    stand_in.view.canvas.events.mouse_move(pos=tuple(px), buttons=[], modifiers=())
    (pose,) = poses(sent)
    assert pose.position_m == pytest.approx(tuple(target), abs=1e-6)
    key(stand_in.view, "d")
    assert stand_in.view.view.camera.interactive


def test_wheel_and_drag_push_the_tool_along_its_axis(rig) -> None:
    stand_in, sent = rig
    stand_in.device_mode = True
    step = stand_in.step_m
    ev = stand_in.view.canvas.events
    ev.mouse_wheel(pos=(100, 100), delta=(0, 1.0), modifiers=())
    assert poses(sent)[-1].position_m[2] == pytest.approx(0.02 - step)
    ev.mouse_press(pos=(100, 100), button=1, modifiers=())
    ev.mouse_move(pos=(100, 124), button=1, buttons=[1], modifiers=())
    ev.mouse_release(pos=(100, 124), button=1, modifiers=())
    dz = 24 * stand_in.view.scene_size_m / stand_in.view.canvas.size[1]
    assert poses(sent)[-1].position_m[2] == pytest.approx(0.02 - step - dz)
    key(stand_in.view, "", "Up")
    assert poses(sent)[-1].position_m[2] == pytest.approx(0.02 - 2 * step - dz)
    stamps = [p.stamp_s for p in poses(sent)]
    assert stamps == sorted(stamps)


def test_arrow_keys_roll_about_the_twist_axis_and_brackets_turn_the_handle(rig) -> None:
    stand_in, sent = rig
    key(stand_in.view, "", "Left")
    key(stand_in.view, "", "Left")
    x, y, z, w = poses(sent)[-1].orientation_xyzw
    assert (y, z) == pytest.approx((0.0, 0.0))
    assert 2 * math.atan2(x, w) == pytest.approx(math.radians(10.0))
    # Rolled 10 degrees about x, the tool now pushes 10 degrees off straight down.
    assert stand_in.axis() == pytest.approx(
        (0.0, math.sin(math.radians(10)), -math.cos(math.radians(10)))
    )
    key(stand_in.view, "", "Right")
    key(stand_in.view, "", "Right")
    key(stand_in.view, "[", "BracketLeft")
    x, y, z, w = poses(sent)[-1].orientation_xyzw
    assert 2 * math.atan2(z, w) == pytest.approx(math.radians(5.0))
    assert stand_in.axis() == pytest.approx((0.0, 0.0, -1.0))


def test_closed_stand_in_no_longer_listens(rig) -> None:
    stand_in, sent = rig
    stand_in.close()
    key(stand_in.view, "1")
    assert sent == []


def test_viewer_takes_messages_from_other_threads_and_draws_them(renderer, view) -> None:
    viewer = Viewer(view)
    viewer.post(FormState(0.0, "s", 1, patch()))

    def feed() -> None:
        viewer.post(SelectTool(0.0, TOOLS[1]))
        viewer.post(Pose(0.0, (0.0, 0.0, 0.03)))

    t = threading.Thread(target=feed)
    t.start()
    t.join()
    assert viewer.drain() == 3
    assert "s" in viewer.model.forms and view.tool.visible


def test_stand_in_refuses_bad_tool_lists(view) -> None:
    with pytest.raises(ValueError, match="nine"):
        DeviceStandIn(view, print, tools=[{"kind": "push"}] * 10)
    with pytest.raises(ValueError, match=r"tools\[0\]"):
        DeviceStandIn(view, print, tools=[{"radius_m": 1.0}])


def test_window_session_selects_the_first_tool_and_streams_poses_from_the_event_loop(
    renderer, view
) -> None:
    from vispy import app

    sent: list[object] = []
    session = WindowSession(view, sent.append, tools=TOOLS, pose_hz=1e6, clock=FakeClock())
    try:
        session.start()
        assert isinstance(sent[0], SelectTool) and sent[0].tool == TOOLS[0]
        n_before = len(poses(sent))
        app.process_events()  # the 1 us pose timer is due by now
        assert len(poses(sent)) > n_before
        # The stand-in's own messages are shown locally too.
        session.viewer.drain()
        assert session.viewer.model.tool_spec == TOOLS[0] and view.tool.visible
    finally:
        session.close()
    n_after = len(sent)
    app.process_events()
    assert len(sent) == n_after  # stopped timers publish nothing
