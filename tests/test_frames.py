"""NED/FRD <-> ENU conversions pinned by fixed cases (DESIGN 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.core.frames import (
    Q_ENU_NED,
    R_ENU_NED,
    R_enu_frd_from_q_ned_frd,
    enu_from_ned,
    euler_from_quat_wxyz,
    euler_from_rotation,
    ned_from_enu,
    q_ned_frd_from_R_enu_frd,
    q_ned_frd_from_R_world_vel,
    quat_multiply,
    quat_wxyz_from_euler,
    quat_wxyz_from_rotation,
    rotation_from_euler,
    rotation_from_quat_wxyz,
)

S30 = math.sin(math.radians(30.0))
C30 = math.cos(math.radians(30.0))
H = math.sqrt(0.5)

# (ned, enu) pairs: the swap of north and east and the sign of the vertical.
VECTOR_CASES = [
    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),  # north
    ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),  # east
    ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]),  # down
    ([3.0, -4.0, -100.0], [-4.0, 3.0, 100.0]),  # 100 m up, north-west
]


@pytest.mark.parametrize(("ned", "enu"), VECTOR_CASES)
def test_vectors(ned: list[float], enu: list[float]) -> None:
    np.testing.assert_allclose(enu_from_ned(np.array(ned)), enu)
    np.testing.assert_allclose(ned_from_enu(np.array(enu)), ned)


def test_vector_stacks() -> None:
    ned = np.array([case[0] for case in VECTOR_CASES])
    enu = np.array([case[1] for case in VECTOR_CASES])
    np.testing.assert_allclose(enu_from_ned(ned), enu)
    np.testing.assert_allclose(ned_from_enu(enu), ned)


def test_enu_ned_rotation_is_proper_and_its_own_inverse() -> None:
    np.testing.assert_allclose(R_ENU_NED @ R_ENU_NED, np.eye(3))
    assert np.linalg.det(R_ENU_NED) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation_from_quat_wxyz(Q_ENU_NED), R_ENU_NED, atol=1e-12)


# (roll, pitch, yaw) in degrees and q_ned_frd (wxyz), worked out by hand.
EULER_CASES = [
    ((0.0, 0.0, 0.0), [1.0, 0.0, 0.0, 0.0]),  # level, heading north
    ((0.0, 0.0, 90.0), [H, 0.0, 0.0, H]),  # heading east
    ((0.0, 0.0, -90.0), [H, 0.0, 0.0, -H]),  # heading west
    ((0.0, 0.0, 180.0), [0.0, 0.0, 0.0, 1.0]),  # heading south
    ((30.0, 0.0, 0.0), [math.cos(math.radians(15)), math.sin(math.radians(15)), 0.0, 0.0]),
    ((0.0, 10.0, 0.0), [math.cos(math.radians(5)), 0.0, math.sin(math.radians(5)), 0.0]),
    ((0.0, 90.0, 0.0), [H, 0.0, H, 0.0]),  # nose straight up
]


@pytest.mark.parametrize(("euler_deg", "q"), EULER_CASES)
def test_euler_to_quaternion(euler_deg: tuple[float, float, float], q: list[float]) -> None:
    roll, pitch, yaw = (math.radians(a) for a in euler_deg)
    np.testing.assert_allclose(quat_wxyz_from_euler(roll, pitch, yaw), q, atol=1e-12)
    np.testing.assert_allclose(
        rotation_from_quat_wxyz(np.array(q)), rotation_from_euler(roll, pitch, yaw), atol=1e-12
    )


@pytest.mark.parametrize(("euler_deg", "q"), EULER_CASES[:-1])  # not at gimbal lock
def test_quaternion_to_euler(euler_deg: tuple[float, float, float], q: list[float]) -> None:
    angles = euler_from_quat_wxyz(np.array(q))
    expected = [math.radians(a) for a in euler_deg]
    # Heading south is +-180 deg: compare on the circle.
    for got, want in zip(angles, expected, strict=True):
        assert math.remainder(got - want, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_body_axes_in_enu() -> None:
    # Heading east, right wing down 30 deg: nose east, right wing south and down.
    q = quat_wxyz_from_euler(math.radians(30.0), 0.0, math.radians(90.0))
    R_enu_frd = R_enu_frd_from_q_ned_frd(q)
    np.testing.assert_allclose(R_enu_frd[:, 0], [1.0, 0.0, 0.0], atol=1e-12)  # forward
    np.testing.assert_allclose(R_enu_frd[:, 1], [0.0, -C30, -S30], atol=1e-12)  # right
    np.testing.assert_allclose(R_enu_frd[:, 2], [0.0, S30, -C30], atol=1e-12)  # down
    # Nose 10 deg up heading north: forward points north and up.
    q = quat_wxyz_from_euler(0.0, math.radians(10.0), 0.0)
    forward = R_enu_frd_from_q_ned_frd(q)[:, 0]
    np.testing.assert_allclose(
        forward, [0.0, math.cos(math.radians(10)), math.sin(math.radians(10))], atol=1e-12
    )


def test_quaternion_frame_change_matches_matrix() -> None:
    q_ned_frd = quat_wxyz_from_euler(0.3, -0.2, 2.5)
    q_enu_frd = quat_multiply(Q_ENU_NED, q_ned_frd)
    np.testing.assert_allclose(
        rotation_from_quat_wxyz(q_enu_frd), R_enu_frd_from_q_ned_frd(q_ned_frd), atol=1e-12
    )


def _R_world_vel(x_enu: list[float], z_enu: list[float]) -> np.ndarray:
    x = np.array(x_enu, dtype=float)
    z = np.array(z_enu, dtype=float)
    return np.column_stack([x, np.cross(z, x), z])


# Velocity frames in ENU and the attitude they must give (roll, pitch, yaw in degrees).
VELOCITY_FRAME_CASES = [
    (([0, 1, 0], [0, 0, -1]), (0.0, 0.0, 0.0)),  # level, north (the paper's r_z = -e_z)
    (([1, 0, 0], [0, 0, -1]), (0.0, 0.0, 90.0)),  # level, east
    (([-1, 0, 0], [0, 0, -1]), (0.0, 0.0, -90.0)),  # level, west
    (([0, 1, 0], [-S30, 0, -C30]), (30.0, 0.0, 0.0)),  # north, right wing 30 deg down
    (([0, C30, S30], [0, S30, -C30]), (0.0, 30.0, 0.0)),  # climbing 30 deg, heading north
]


@pytest.mark.parametrize(("axes", "euler_deg"), VELOCITY_FRAME_CASES)
def test_velocity_frame_to_attitude(
    axes: tuple[list[float], list[float]], euler_deg: tuple[float, float, float]
) -> None:
    R_world_vel = _R_world_vel(*axes)
    q = q_ned_frd_from_R_world_vel(R_world_vel)
    np.testing.assert_allclose(
        q, quat_wxyz_from_euler(*(math.radians(a) for a in euler_deg)), atol=1e-12
    )


def test_velocity_frame_with_angle_of_attack_pitches_the_nose_up() -> None:
    R_world_vel = _R_world_vel([0, 1, 0], [0, 0, -1])
    q = q_ned_frd_from_R_world_vel(R_world_vel, alpha_rad=math.radians(4.0))
    roll, pitch, yaw = euler_from_quat_wxyz(q)
    assert (roll, yaw) == (pytest.approx(0.0, abs=1e-12), pytest.approx(0.0, abs=1e-12))
    assert pitch == pytest.approx(math.radians(4.0))


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="not a rotation matrix"):
        quat_wxyz_from_rotation(np.ones((3, 3)))
    with pytest.raises(ValueError, match="left-handed"):
        quat_wxyz_from_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="not a rotation quaternion"):
        euler_from_quat_wxyz(np.zeros(4))


angles = st.floats(min_value=-3.1, max_value=3.1)


@given(angles, st.floats(min_value=-1.5, max_value=1.5), angles)
def test_round_trips(roll: float, pitch: float, yaw: float) -> None:
    q = quat_wxyz_from_euler(roll, pitch, yaw)
    np.testing.assert_allclose(euler_from_quat_wxyz(q), (roll, pitch, yaw), atol=1e-9)
    R = rotation_from_euler(roll, pitch, yaw)
    np.testing.assert_allclose(quat_wxyz_from_rotation(R), q, atol=1e-9)
    np.testing.assert_allclose(euler_from_rotation(R), (roll, pitch, yaw), atol=1e-9)
    np.testing.assert_allclose(q_ned_frd_from_R_enu_frd(R_enu_frd_from_q_ned_frd(q)), q, atol=1e-9)
