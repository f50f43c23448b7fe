"""Frames and rotations: the world frame (ENU), PX4's frames (NED, body FRD), Euler
angles and quaternions (DESIGN 2).

The ground station works in local East-North-Up; PX4 speaks North-East-Down and body
Forward-Right-Down. This module is the only place where one becomes the other and where
an Euler or quaternion convention is written down: the controller, the simulators, the
scene and the MAVLink boundary all use it.

Conventions, stated once:

- A rotation matrix ``R_a_b`` maps coordinates in frame ``b`` to frame ``a``:
  ``v_a = R_a_b @ v_b``. Its columns are ``b``'s axes written in ``a``.
- Quaternions are ``wxyz`` (scalar first, as MAVLink's ``q[4]``), unit norm, and
  ``q_a_b`` is the rotation ``R_a_b``.
- Euler angles are aerospace ZYX of body FRD relative to NED:
  ``R_ned_frd = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; yaw is the heading, clockwise from north.
- The velocity frame V of the paper has x along the air-relative velocity, z "down" in
  the symmetry plane and y = z x x; ``R_world_vel`` maps V to the world (ENU).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "Q_ENU_NED",
    "R_ENU_NED",
    "R_enu_frd_from_q_ned_frd",
    "R_world_from_euler",
    "enu_from_ned",
    "enu_from_ned_f",
    "euler_from_R_world",
    "euler_from_axes",
    "euler_from_quat_wxyz",
    "euler_from_rotation",
    "heading_from_enu",
    "ned_from_enu",
    "ned_from_enu_f",
    "q_ned_frd_from_R_enu_frd",
    "q_ned_frd_from_R_world_vel",
    "quat_conjugate",
    "quat_multiply",
    "quat_wxyz_from_euler",
    "quat_wxyz_from_rotation",
    "rotation_from_euler",
    "rotation_from_quat_wxyz",
    "wrap_pi",
]

#: NED -> ENU (and, being its own inverse, ENU -> NED): swap x and y, negate z.
#: It is a proper rotation (det +1): half a turn about the axis (1, 1, 0)/sqrt(2).
R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
R_ENU_NED.setflags(write=False)

#: The same rotation as a quaternion (wxyz).
Q_ENU_NED = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])
Q_ENU_NED.setflags(write=False)


def enu_from_ned(v_ned: np.ndarray) -> np.ndarray:
    """A vector (or an (N, 3) stack) from NED to ENU: ``[n, e, d] -> [e, n, -d]``."""
    v = np.asarray(v_ned, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_from_ned_f(north: float, east: float, down: float) -> tuple[float, float, float]:
    """:func:`enu_from_ned` for one vector of plain floats (the simulators' hot paths)."""
    return east, north, -down


def ned_from_enu_f(east: float, north: float, up: float) -> tuple[float, float, float]:
    """:func:`ned_from_enu` for one vector of plain floats."""
    return north, east, -up


def heading_from_enu(east: float, north: float) -> float:
    """Direction of a horizontal ENU vector as a heading: rad clockwise from north."""
    return math.atan2(east, north)


def ned_from_enu(v_enu: np.ndarray) -> np.ndarray:
    """A vector (or an (N, 3) stack) from ENU to NED: ``[e, n, u] -> [n, e, -u]``."""
    v = np.asarray(v_enu, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def quat_multiply(q1_wxyz: np.ndarray, q2_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product ``q1 * q2``: the rotation ``q2`` followed by ``q1``."""
    w1, x1, y1, z1 = np.asarray(q1_wxyz, dtype=float)
    w2, x2, y2, z2 = np.asarray(q2_wxyz, dtype=float)
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conjugate(q_wxyz: np.ndarray) -> np.ndarray:
    """The inverse rotation of a unit quaternion."""
    w, x, y, z = np.asarray(q_wxyz, dtype=float)
    return np.array([w, -x, -y, -z])


def _normalised(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(q_wxyz, dtype=float)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"not a rotation quaternion: {q.tolist()}")
    q = q / norm
    # q and -q are the same rotation; a canonical sign (w >= 0) makes results comparable.
    return -q if q[0] < 0.0 else q


def quat_wxyz_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """``q_ned_frd`` (wxyz) from aerospace ZYX Euler angles."""
    cr, sr = math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0)
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    q = np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )
    return _normalised(q)


def euler_from_quat_wxyz(q_ned_frd: np.ndarray) -> tuple[float, float, float]:
    """Aerospace ZYX Euler angles ``(roll, pitch, yaw)`` in radians of ``q_ned_frd``.

    Yaw is in (-pi, pi], pitch in [-pi/2, pi/2]. At exactly +-90 deg of pitch roll and
    yaw are not separable (gimbal lock); the split returned there is arbitrary.
    """
    w, x, y, z = _normalised(q_ned_frd)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    # Clip: rounding can push the sine a hair past 1 near +-90 deg of pitch.
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def rotation_from_quat_wxyz(q_a_b: np.ndarray) -> np.ndarray:
    """``R_a_b`` from ``q_a_b``."""
    w, x, y, z = _normalised(q_a_b)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_wxyz_from_rotation(R_a_b: np.ndarray) -> np.ndarray:
    """``q_a_b`` (wxyz, w >= 0) from a rotation matrix ``R_a_b``.

    Shepperd's method: pick the largest of the four squared components so the division
    is well conditioned whatever the rotation.
    """
    R = np.asarray(R_a_b, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
        raise ValueError("not a rotation matrix (R @ R.T != I)")
    if np.linalg.det(R) < 0.0:
        raise ValueError("not a proper rotation (det < 0): a frame is left-handed")
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    candidates = [trace, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [s / 4.0, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, s / 4.0, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, s / 4.0, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4.0]
    return _normalised(np.array(q))


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """``R_ned_frd = Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return Rz @ Ry @ Rx


def euler_from_rotation(R_ned_frd: np.ndarray) -> tuple[float, float, float]:
    """Aerospace ZYX Euler angles ``(roll, pitch, yaw)`` of ``R_ned_frd``."""
    return euler_from_quat_wxyz(quat_wxyz_from_rotation(R_ned_frd))


def R_enu_frd_from_q_ned_frd(q_ned_frd: np.ndarray) -> np.ndarray:
    """Body FRD -> world ENU rotation from PX4's attitude quaternion (FRD w.r.t. NED)."""
    return R_ENU_NED @ rotation_from_quat_wxyz(q_ned_frd)


def q_ned_frd_from_R_enu_frd(R_enu_frd: np.ndarray) -> np.ndarray:
    """PX4's attitude quaternion (FRD w.r.t. NED) from a body FRD -> ENU rotation."""
    # R_ENU_NED is its own inverse, so R_ned_frd = R_ENU_NED @ R_enu_frd.
    return quat_wxyz_from_rotation(R_ENU_NED @ np.asarray(R_enu_frd, dtype=float))


def q_ned_frd_from_R_world_vel(R_world_vel: np.ndarray, alpha_rad: float = 0.0) -> np.ndarray:
    """Attitude quaternion for SET_ATTITUDE_TARGET from the paper's velocity frame.

    ``R_world_vel`` maps the velocity frame V (x along the air velocity, z down in the
    symmetry plane) to ENU. With no sideslip the body x axis lies ``alpha_rad`` (angle of
    attack) above the velocity in the symmetry plane: ``R_vel_frd = Ry(alpha)``, so
    ``R_ned_frd = R_NED_ENU @ R_world_vel @ Ry(alpha)``.
    """
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    R_vel_frd = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
    R_ned_frd = R_ENU_NED @ np.asarray(R_world_vel, dtype=float) @ R_vel_frd
    return quat_wxyz_from_rotation(R_ned_frd)


def euler_from_R_world(R_world_frd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Aerospace Euler angles (roll, pitch, yaw in rad) of an FRD frame given in ENU.

    ``R_world_frd`` maps the frame (FRD-like: the velocity frame or the body) to ENU. The
    angles are ZYX of the same frame relative to local NED, as PX4 and
    :class:`~gcs.core.vehicle.VehicleState` use them: yaw from north, clockwise.
    """
    R = np.asarray(R_world_frd, dtype=float)
    # R_ned = P R: row n of R_ned is row e of R, row d is minus row u.
    roll = np.arctan2(-R[..., 2, 1], -R[..., 2, 2])
    pitch = np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 0, 0], R[..., 1, 0])
    return roll, pitch, yaw


def R_world_from_euler(
    roll_rad: float | np.ndarray, pitch_rad: float | np.ndarray, yaw_rad: float | np.ndarray
) -> np.ndarray:
    """Inverse of :func:`euler_from_R_world`: ``R_enu_frd = P Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    R_ned = np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
            np.stack([-sp, cp * sr, cp * cr], axis=-1),
        ],
        axis=-2,
    )
    return R_ENU_NED @ R_ned


def euler_from_axes(
    r_x: tuple[float, float, float],
    r_y: tuple[float, float, float],
    r_z: tuple[float, float, float],
) -> tuple[float, float, float]:
    """:func:`euler_from_R_world` for one frame given by its axes in ENU (plain floats:
    the controller's hot path)."""
    roll = math.atan2(-r_y[2], -r_z[2])
    s = r_x[2]
    pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    yaw = math.atan2(r_x[0], r_x[1])
    return roll, pitch, yaw


def wrap_pi(angle_rad: float) -> float:
    """An angle wrapped into ``[-pi, pi)``."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
