"""Cartesian rig kinematics against scipy's rotations and numeric derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from visurf.drivers.canopen import _kinematics as kin

angle = st.floats(-1.0, 1.0)
rate = st.floats(-3.0, 3.0)


@settings(max_examples=60, deadline=None)
@given(angle, angle, angle)
def test_orientation_is_intrinsic_xyz(a: float, b: float, c: float) -> None:
    expected = Rotation.from_euler("XYZ", [a, b, c])
    got = Rotation.from_quat(kin.orientation(a, b, c))
    assert (expected.inv() * got).magnitude() < 1e-9
    np.testing.assert_allclose(kin.rotation_matrix(a, b, c), expected.as_matrix(), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(angle, angle, angle)
def test_inverse_kinematics_recovers_the_joints(a: float, b: float, c: float) -> None:
    q = kin.joints_from_pose((0.1, -0.2, 0.05), kin.orientation(a, b, c))
    np.testing.assert_allclose(q, (0.1, -0.2, 0.05, a, b, c), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(angle, angle, angle, rate, rate, rate)
def test_angular_velocity_matches_the_derivative_of_the_rotation(
    a: float, b: float, c: float, da: float, db: float, dc: float
) -> None:
    # [w]x = dR/dt R^T, by central differences
    h = 1e-6
    r_plus = Rotation.from_euler("XYZ", [a + da * h, b + db * h, c + dc * h]).as_matrix()
    r_minus = Rotation.from_euler("XYZ", [a - da * h, b - db * h, c - dc * h]).as_matrix()
    r = Rotation.from_euler("XYZ", [a, b, c]).as_matrix()
    skew = (r_plus - r_minus) / (2 * h) @ r.T
    expected = (skew[2, 1], skew[0, 2], skew[1, 0])
    got = kin.angular_velocity((0, 0, 0, a, b, c), (0, 0, 0, da, db, dc))
    np.testing.assert_allclose(got, expected, atol=1e-6)
    back = kin.joint_velocity((0, 0, 0, a, b, c), (0.0, 0.0, 0.0), got)
    np.testing.assert_allclose(back[3:], (da, db, dc), atol=1e-9)


def test_gimbal_singularity_and_bad_quaternions_are_refused() -> None:
    with pytest.raises(ValueError, match="gimbal singularity"):
        kin.joint_velocity((0, 0, 0, 0.0, np.pi / 2, 0.0), (0, 0, 0), (0, 0, 1))
    with pytest.raises(ValueError, match="unit quaternion"):
        kin.joints_from_pose((0, 0, 0), (0.0, 0.0, 0.0, 2.0))
