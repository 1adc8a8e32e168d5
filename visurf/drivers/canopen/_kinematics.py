"""Kinematics of the Cartesian 6-DOF rig (paper section 2.3).

Joint vector ``q = (x, y, z, a, b, c)``: three linear axes along the world x, y, z
(metres) carrying three rotary axes stacked about x, then y, then z (radians),
so the tool orientation is ``R = Rx(a) @ Ry(b) @ Rz(c)`` (intrinsic XYZ, scipy
``Rotation.from_euler("XYZ", (a, b, c))``). The world-frame angular velocity is
``w = J(a, b) @ (a', b', c')`` with::

    J = [[1, 0,      sin b       ],
         [0, cos a, -sin a cos b ],
         [0, sin a,  cos a cos b ]]

whose determinant ``cos b`` vanishes at ``b = ±pi/2`` (gimbal lock); the rig file
keeps ``b`` within ±1.5 rad. Plain ``math`` on floats: it runs in the cycle thread
every cycle and six numbers do not pay numpy's call overhead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from visurf.messages import Quat, Vec3

Joints = tuple[float, float, float, float, float, float]
Matrix3 = tuple[Vec3, Vec3, Vec3]


def _quat_mul(p: Quat, q: Quat) -> Quat:
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    )


def orientation(a: float, b: float, c: float) -> Quat:
    """Unit quaternion (x, y, z, w) of ``Rx(a) @ Ry(b) @ Rz(c)``."""
    qa = (math.sin(a / 2), 0.0, 0.0, math.cos(a / 2))
    qb = (0.0, math.sin(b / 2), 0.0, math.cos(b / 2))
    qc = (0.0, 0.0, math.sin(c / 2), math.cos(c / 2))
    return _quat_mul(_quat_mul(qa, qb), qc)


def rotation_matrix(a: float, b: float, c: float) -> Matrix3:
    """The 3x3 rotation ``Rx(a) @ Ry(b) @ Rz(c)``, rows as tuples."""
    ca, sa, cb, sb, cc, sc = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(c),
        math.sin(c),
    )
    return (
        (cb * cc, -cb * sc, sb),
        (ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb),
        (sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb),
    )


def rotate(matrix: Matrix3, v: Sequence[float]) -> Vec3:
    """``matrix @ v`` for a 3-vector."""
    r0, r1, r2 = matrix
    return (
        r0[0] * v[0] + r0[1] * v[1] + r0[2] * v[2],
        r1[0] * v[0] + r1[1] * v[1] + r1[2] * v[2],
        r2[0] * v[0] + r2[1] * v[1] + r2[2] * v[2],
    )


def rotate_transposed(matrix: Matrix3, v: Sequence[float]) -> Vec3:
    """``matrix.T @ v``: world to tool for a rotation ``matrix``."""
    r0, r1, r2 = matrix
    return (
        r0[0] * v[0] + r1[0] * v[1] + r2[0] * v[2],
        r0[1] * v[0] + r1[1] * v[1] + r2[1] * v[2],
        r0[2] * v[0] + r1[2] * v[1] + r2[2] * v[2],
    )


def angular_velocity(q: Sequence[float], qdot: Sequence[float]) -> Vec3:
    """World-frame angular velocity, rad/s, from rotary joint rates ``qdot[3:6]``."""
    a, b = q[3], q[4]
    da, db, dc = qdot[3], qdot[4], qdot[5]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    return (da + sb * dc, ca * db - sa * cb * dc, sa * db + ca * cb * dc)


def joint_velocity(
    q: Sequence[float], linear_m_per_s: Sequence[float], angular_rad_per_s: Sequence[float]
) -> Joints:
    """Joint rates that produce a Cartesian twist at joint position ``q``.

    Raises:
        ValueError: ``q`` is at the gimbal singularity (``|cos b| < 1e-6``).
    """
    a, b = q[3], q[4]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    if abs(cb) < 1e-6:
        raise ValueError(f"rotary y axis at {b:.6f} rad is at the gimbal singularity (cos b = 0)")
    wx, wy, wz = angular_rad_per_s
    db = ca * wy + sa * wz
    dc = (ca * wz - sa * wy) / cb
    da = wx - sb * dc
    return (
        float(linear_m_per_s[0]),
        float(linear_m_per_s[1]),
        float(linear_m_per_s[2]),
        da,
        db,
        dc,
    )


def joints_from_pose(position_m: Sequence[float], orientation_xyzw: Sequence[float]) -> Joints:
    """Inverse kinematics: joint positions for a tool pose.

    Raises:
        ValueError: the quaternion is not close to unit length.
    """
    x, y, z, w = orientation_xyzw
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"orientation must be a unit quaternion (norm {norm:.6f})")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    r00 = 1 - 2 * (y * y + z * z)
    r01 = 2 * (x * y - z * w)
    r02 = 2 * (x * z + y * w)
    r12 = 2 * (y * z - x * w)
    r22 = 1 - 2 * (x * x + y * y)
    b = math.asin(max(-1.0, min(1.0, r02)))
    a = math.atan2(-r12, r22)
    c = math.atan2(-r01, r00)
    return (float(position_m[0]), float(position_m[1]), float(position_m[2]), a, b, c)
