"""What the driver hands out every cycle, and its conversion to shared messages."""

from __future__ import annotations

from dataclasses import dataclass

from visurf.messages import DeviceStatus, Pose, Quat, Twist, Vec3, Wrench

from ._cia402 import State

Joints = tuple[float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class DeviceSample:
    """One cycle of the rig, in SI units, built in the clock thread.

    Attributes:
        cycle: cycle index since the clock started (skipped cycles count too).
        stamp_s: when the cycle's SYNC went out, monotonic seconds.
        complete: every TPDO of the cycle arrived before the deadline; when False
            the missing values are the last ones received.
        joint_position: x, y, z in m then a, b, c in rad (kinematic order).
        joint_velocity: m/s and rad/s, same order.
        position_m: tool position from the kinematics, m.
        orientation_xyzw: tool orientation, unit quaternion.
        linear_m_per_s: tool linear velocity, m/s.
        angular_rad_per_s: tool angular velocity (world frame), rad/s.
        force_n: measured force on the handle, world frame, N.
        torque_nm: measured torque on the handle, world frame, N·m.
        drive_states: CiA 402 state of each drive, kinematic order.
        state: the device state (``offline``, ``operational``, ``enabled``,
            ``quick_stop``, ``fault``).
        reason: why the device is not nominal (empty otherwise).
        skipped_cycles: cycles skipped after stalls since the clock started.
        cycle_hz: the measured cycle rate (moving average of start intervals), Hz.
    """

    cycle: int
    stamp_s: float
    complete: bool
    joint_position: Joints
    joint_velocity: Joints
    position_m: Vec3
    orientation_xyzw: Quat
    linear_m_per_s: Vec3
    angular_rad_per_s: Vec3
    force_n: Vec3
    torque_nm: Vec3
    drive_states: tuple[State, ...]
    state: str
    reason: str = ""
    skipped_cycles: int = 0
    cycle_hz: float = 0.0

    def pose(self) -> Pose:
        """The tool pose as the shared :class:`~visurf.messages.Pose` message."""
        return Pose(self.stamp_s, self.position_m, self.orientation_xyzw)

    def twist(self) -> Twist:
        """The tool velocity as a :class:`~visurf.messages.Twist` message."""
        return Twist(self.stamp_s, self.linear_m_per_s, self.angular_rad_per_s)

    def wrench(self) -> Wrench:
        """The measured wrench as a :class:`~visurf.messages.Wrench` message."""
        return Wrench(self.stamp_s, self.force_n, self.torque_nm)

    def status(self) -> DeviceStatus:
        """The device state as a :class:`~visurf.messages.DeviceStatus` message."""
        return DeviceStatus(
            self.stamp_s, self.state, self.reason, self.cycle_hz, self.skipped_cycles
        )
