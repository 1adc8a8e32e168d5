"""Desktop mode: a window, orbit/zoom camera, keyboard tool selection, and a
mouse-driven stand-in for the haptic device (for users without the rig).

Controls (shown in :data:`HELP`):

* camera mode (default): left drag orbits, wheel zooms (vispy's TurntableCamera);
* ``d`` toggles device mode: the tool follows the mouse over the plane at its
  height, the wheel or a left drag pushes it along its axis (down into the form)
  or pulls it back, Up/Down push/pull, Left/Right roll it about its local x
  (the twisting tool's axis), ``[``/``]`` turn it about its handle (local z);
* ``1`` .. ``9`` select a tool from the list given; ``n`` toggles the control
  net; ``f`` frames the forms.

The stand-in publishes :class:`visurf.messages.Pose` and
:class:`visurf.messages.SelectTool` through the callback it is given, exactly as
the driver and a tool menu would; it never touches actors itself. Every vispy
Timer made here is kept on its owner (an unreferenced Timer never fires under Qt).
"""

from __future__ import annotations

import collections
import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation
from vispy import app

from visurf.drawing import ViewModel, rotation_matrix, tool_data
from visurf.messages import Pose, Quat, SelectTool, Vec3
from visurf.typing import ToolSpecLike
from visurf.viz._backend import use_backend
from visurf.viz._scene import FormView

logger = logging.getLogger(__name__)

HELP = (
    "camera: drag orbit, wheel zoom | d: device mode (mouse moves tool, wheel/drag/Up/Down "
    "push, Left/Right roll, [ ] turn) | 1-9: tool | n: control net | f: frame"
)

#: Rotation per key press, radians.
TURN_STEP_RAD = math.radians(5.0)

#: Most messages waiting for the GUI thread; older ones are dropped first
#: (state streams: the latest value wins).
INBOX_LIMIT = 4096

#: How often the glfw event loop polls, hertz (vispy's own glfw loop never sleeps).
POLL_HZ = 250.0


def run_event_loop(canvas: Any, *, poll_hz: float = POLL_HZ) -> None:
    """Run the GUI toolkit's event loop until ``canvas`` closes (its close button, Escape).

    vispy's loop for glfw polls events without ever sleeping: a core at 100 %
    that also takes the GIL from the job running beside the window. For glfw
    this loop polls ``poll_hz`` times a second instead; other toolkits run
    their own loop (``app.run()``).
    """
    application = app.use_app()
    if "glfw" not in str(application.backend_name).lower():
        app.run()
        return
    closed: list[bool] = []
    canvas.events.close.connect(lambda _event: closed.append(True))
    period_s = 1.0 / poll_hz
    try:
        while not closed:
            application.process_events()
            time.sleep(period_s)
    finally:
        application.quit()


class DeviceStandIn:
    """Drives a tool pose with mouse and keyboard on a FormView's canvas.

    Args:
        view: the FormView whose canvas gives the events.
        publish: called with each Pose and SelectTool message (on the GUI thread).
        tools: tool specs that keys 1..9 select (at most nine).
        start_position_m: the tool's initial position, metres.
        step_m: push per wheel notch or Up/Down press, metres; None for 1 % of
            the scene size.
        clock: time source for message stamps, seconds.

    Raises:
        ValueError: for more than nine tools or a spec without a ``kind``.
    """

    def __init__(
        self,
        view: FormView,
        publish: Callable[[object], None],
        *,
        tools: Sequence[ToolSpecLike] = (),
        start_position_m: Vec3 = (0.0, 0.0, 0.05),
        step_m: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if len(tools) > 9:
            raise ValueError(f"keys 1..9 select at most nine tools, got {len(tools)}")
        for k, spec in enumerate(tools):
            if tool_data(spec) is None:
                raise ValueError(f"tools[{k}] must be a tool spec with a 'kind', got {spec!r}")
        self.view = view
        self._publish = publish
        self._tools = list(tools)
        self._step_m = step_m
        self._clock = clock
        self.position_m: Vec3 = tuple(float(c) for c in start_position_m)  # type: ignore[assignment]
        self.orientation_xyzw: Quat = (0.0, 0.0, 0.0, 1.0)
        self._device_mode = False
        self._drag_y: float | None = None
        ev = view.canvas.events
        self._handlers = [
            (ev.key_press, self._on_key),
            (ev.mouse_move, self._on_mouse_move),
            (ev.mouse_press, self._on_mouse_press),
            (ev.mouse_release, self._on_mouse_release),
            (ev.mouse_wheel, self._on_wheel),
        ]
        for emitter, handler in self._handlers:
            emitter.connect(handler)

    # --- state --------------------------------------------------------------------------
    @property
    def device_mode(self) -> bool:
        """Whether the mouse drives the tool (True) or the camera (False)."""
        return self._device_mode

    @device_mode.setter
    def device_mode(self, on: bool) -> None:
        self._device_mode = bool(on)
        self.view.view.camera.interactive = not self._device_mode
        self._drag_y = None

    @property
    def step_m(self) -> float:
        """Push per wheel notch or key press, metres."""
        return self._step_m if self._step_m is not None else 0.01 * self.view.scene_size_m

    def axis(self) -> Vec3:
        """The direction the tool pushes in (its local -z), world frame, unit."""
        d = rotation_matrix(self.orientation_xyzw) @ np.array([0.0, 0.0, -1.0])
        return float(d[0]), float(d[1]), float(d[2])

    def publish_pose(self) -> Pose:
        """Publish the current pose now (also what a periodic timer calls)."""
        pose = Pose(float(self._clock()), self.position_m, self.orientation_xyzw)
        self._publish(pose)
        return pose

    def select(self, index: int) -> SelectTool:
        """Select ``tools[index]`` and publish the SelectTool.

        Raises:
            IndexError: if there is no such tool.
        """
        if not 0 <= index < len(self._tools):
            raise IndexError(f"no tool {index + 1}: {len(self._tools)} tools are configured")
        msg = SelectTool(float(self._clock()), self._tools[index])
        self._publish(msg)
        return msg

    def push(self, distance_m: float) -> None:
        """Move the tool along its axis (positive: into the form) and publish."""
        a = self.axis()
        p = self.position_m
        self.position_m = (
            p[0] + distance_m * a[0],
            p[1] + distance_m * a[1],
            p[2] + distance_m * a[2],
        )
        self.publish_pose()

    def rotate(self, axis: str, angle_rad: float) -> None:
        """Rotate the tool about its own ``"x"`` (twist axis, blade length) or
        ``"z"`` (handle) axis, right-handed, and publish."""
        if axis not in ("x", "z"):
            raise ValueError(f"axis must be 'x' or 'z', got {axis!r}")
        turn = Rotation.from_euler(axis, angle_rad)
        q = (Rotation.from_quat(self.orientation_xyzw) * turn).as_quat()
        self.orientation_xyzw = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        self.publish_pose()

    def move_to_pixel(self, pos: Sequence[float]) -> bool:
        """Move the tool, at its height, under the canvas pixel ``pos``; publish.

        Returns:
            False (and nothing moves) when the view ray is parallel to that plane.
        """
        hit = self._pixel_on_plane(pos, self.position_m[2])
        if hit is None:
            return False
        self.position_m = (float(hit[0]), float(hit[1]), self.position_m[2])
        self.publish_pose()
        return True

    def _pixel_on_plane(self, pos: Sequence[float], z: float) -> np.ndarray[Any, Any] | None:
        tr = self.view.view.scene.node_transform(self.view.canvas.scene)
        ends = np.asarray(
            tr.imap(np.array([[pos[0], pos[1], -1.0, 1.0], [pos[0], pos[1], 1.0, 1.0]]))
        )
        near, far = ends[0, :3] / ends[0, 3], ends[1, :3] / ends[1, 3]
        d = far - near
        if abs(d[2]) < 1e-12:
            return None
        t = (z - near[2]) / d[2]
        return near + t * d

    def close(self) -> None:
        """Disconnect from the canvas events and give the camera back the mouse."""
        for emitter, handler in self._handlers:
            emitter.disconnect(handler)
        self.view.view.camera.interactive = True

    # --- event handlers ---------------------------------------------------------------
    def _on_key(self, event: Any) -> None:
        text = (event.text or "").lower()
        key = event.key
        if text.isdigit() and text != "0":
            index = int(text) - 1
            if index < len(self._tools):
                self.select(index)
        elif text == "d":
            self.device_mode = not self._device_mode
        elif text == "n":
            self.view.control_net = not self.view.control_net
        elif text == "f":
            self.view.frame()
        elif key == "Up":
            self.push(self.step_m)
        elif key == "Down":
            self.push(-self.step_m)
        elif key == "Left":
            self.rotate("x", TURN_STEP_RAD)
        elif key == "Right":
            self.rotate("x", -TURN_STEP_RAD)
        elif text == "[":
            self.rotate("z", TURN_STEP_RAD)
        elif text == "]":
            self.rotate("z", -TURN_STEP_RAD)

    def _on_mouse_press(self, event: Any) -> None:
        if self._device_mode and event.button == 1:
            self._drag_y = float(event.pos[1])

    def _on_mouse_release(self, event: Any) -> None:
        self._drag_y = None

    def _on_mouse_move(self, event: Any) -> None:
        if not self._device_mode:
            return
        if self._drag_y is not None and 1 in (event.buttons or ()):
            # Dragging down pushes: the whole canvas height is one scene size.
            dy = float(event.pos[1]) - self._drag_y
            self._drag_y = float(event.pos[1])
            self.push(dy * self.view.scene_size_m / max(1, self.view.canvas.size[1]))
        else:
            self.move_to_pixel(event.pos)

    def _on_wheel(self, event: Any) -> None:
        if self._device_mode:
            # Wheel toward the user (negative) pulls back, away pushes in.
            self.push(float(event.delta[1]) * self.step_m)


class Viewer:
    """Feeds messages from any thread into a ViewModel and redraws on the GUI thread.

    Args:
        view: the FormView to draw on.
        model: the view model (a new one when None).
        refresh_hz: how often the inbox is drained and the view redrawn.
    """

    def __init__(
        self, view: FormView, model: ViewModel | None = None, *, refresh_hz: float = 60.0
    ) -> None:
        if not refresh_hz > 0:
            raise ValueError(f"refresh_hz must be > 0, got {refresh_hz!r}")
        self.view = view
        self.model = ViewModel() if model is None else model
        self._inbox: collections.deque[object] = collections.deque(maxlen=INBOX_LIMIT)
        # Kept on self on purpose: an unreferenced vispy Timer never fires under Qt.
        self.timer = app.Timer(1.0 / refresh_hz, connect=self._on_tick, start=False)

    def post(self, msg: object) -> None:
        """Queue a message for the GUI thread (safe from any thread)."""
        self._inbox.append(msg)

    def drain(self) -> int:
        """Consume queued messages and update the view; returns how many were taken."""
        n = 0
        while self._inbox:
            self.model.consume(self._inbox.popleft())
            n += 1
        self.view.update(self.model)
        return n

    def _on_tick(self, event: Any) -> None:
        try:
            self.drain()
        except (TypeError, ValueError) as err:  # a bad message must not kill the window
            logger.error("viz dropped a message: %s", err)

    def start(self) -> None:
        """Start the periodic redraw."""
        self.timer.start()

    def stop(self) -> None:
        """Stop the periodic redraw."""
        self.timer.stop()


class WindowSession:
    """Everything a desktop window runs: viewer, device stand-in and their timers.

    The stand-in's messages go to ``publish`` and are also shown locally, so
    the tool moves even before a tool actor echoes its pose. Both vispy Timers
    are attributes of the session: keep the session referenced while the
    event loop runs.

    Args:
        view: the FormView (a shown window, or any canvas).
        publish: receives the stand-in's Pose and SelectTool messages.
        tools: tool specs for keys 1..9; the first is selected on :meth:`start`.
        model: the view model (a new one when None).
        pose_hz: how often the stand-in re-publishes its pose (a device streams).
        clock: time source for message stamps, seconds.
    """

    def __init__(
        self,
        view: FormView,
        publish: Callable[[object], None],
        *,
        tools: Sequence[ToolSpecLike] = (),
        model: ViewModel | None = None,
        pose_hz: float = 60.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not pose_hz > 0:
            raise ValueError(f"pose_hz must be > 0, got {pose_hz!r}")
        self.view = view
        self.viewer = Viewer(view, model)
        self._publish = publish
        self.stand_in = DeviceStandIn(view, self._both, tools=tools, clock=clock)
        self._has_tools = bool(tools)
        self.pose_timer = app.Timer(1.0 / pose_hz, connect=self._on_pose_tick, start=False)

    def _both(self, msg: object) -> None:
        self.viewer.post(msg)
        self._publish(msg)

    def _on_pose_tick(self, event: Any) -> None:
        self.stand_in.publish_pose()

    def start(self) -> None:
        """Select the first tool, publish the pose, and start both timers."""
        if self._has_tools:
            self.stand_in.select(0)
        self.stand_in.publish_pose()
        self.viewer.start()
        self.pose_timer.start()

    def close(self) -> None:
        """Stop the timers and release the canvas events."""
        self.pose_timer.stop()
        self.viewer.stop()
        self.stand_in.close()


def run_window(
    publish: Callable[[object], None],
    *,
    tools: Sequence[ToolSpecLike] = (),
    model: ViewModel | None = None,
    size: tuple[int, int] = (1024, 768),
    app_name: str | None = None,
    pose_hz: float = 60.0,
    on_viewer: Callable[[Viewer], None] | None = None,
) -> None:
    """Open the desktop window and run vispy's event loop until it closes.

    Args:
        publish: receives the stand-in's Pose and SelectTool messages.
        tools: tool specs for keys 1..9 (the first is selected at start).
        model: the view model (a new one when None).
        size: window size, pixels.
        app_name: vispy GUI backend to insist on (``"glfw"``, ``"pyqt6"``...).
        pose_hz: how often the stand-in re-publishes its pose.
        on_viewer: called with the Viewer before the loop starts, so the caller
            can hand ``viewer.post`` to its subscriptions (thread-safe).

    Raises:
        DisplayError: without a display or a GUI toolkit.
    """
    use_backend(headless=False, app=app_name)
    view = FormView(size, show=True)
    view.canvas.title = f"ViSurf — {HELP}"
    session = WindowSession(view, publish, tools=tools, model=model, pose_hz=pose_hz)
    if on_viewer is not None:
        on_viewer(session.viewer)
    session.start()
    logger.info("viz window open: %s", HELP)
    try:
        run_event_loop(view.canvas)
    finally:
        session.close()
