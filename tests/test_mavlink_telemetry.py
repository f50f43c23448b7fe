"""PX4 telemetry decoded into VehicleState: messages built with pymavlink's encoders and
carried through the codec (as on the wire), decoded without a socket.

Expected values are written by hand in the frames they are in: a PX4 message in NED /
FRD and its units, the state in ENU and SI units.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.aircraft.thrust import LinearThrustMap
from gcs.core.vehicle import AttitudeCommand, LinkHealth
from gcs.mavlink.endpoint import Message, mavlink
from gcs.mavlink.gcs_link import VehicleIdentity
from gcs.mission import Home
from gcs.vehicle.px4.offboard import (
    TYPE_MASK_IGNORE_YAW_RATE,
    attitude_target_encode,
    is_finite_command,
)
from gcs.vehicle.px4.telemetry import (
    Received,
    attitude_from,
    battery_fraction_from,
    home_from,
    kinematics_from,
    state_from,
    wind_enu_from,
)

HOME = Home(latitude_deg=47.397742, longitude_deg=8.545594, altitude_amsl_m=488.0)
MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(msg: Message) -> Message:
    """The message as a ground station receives it: packed, then parsed."""
    return MAV.decode(bytearray(msg.pack(MAV)))


def attitude_quaternion(t_ms: int, q_wxyz: list[float], rates=(0.0, 0.0, 0.0)) -> Message:
    return wire(MAV.attitude_quaternion_encode(t_ms, *q_wxyz, *rates))


def local_position(t_ms: int, p_ned: list[float], v_ned: list[float]) -> Message:
    return wire(MAV.local_position_ned_encode(t_ms, *p_ned, *v_ned))


def global_position(
    t_ms: int, north_deg: float, alt_m: float, v_ned_cm_s: tuple[int, int, int]
) -> Message:
    return wire(
        MAV.global_position_int_encode(
            t_ms,
            round((HOME.latitude_deg + north_deg) * 1e7),
            round(HOME.longitude_deg * 1e7),
            round(alt_m * 1000.0),
            round((alt_m - HOME.altitude_amsl_m) * 1000.0),
            *v_ned_cm_s,
            0,
        )
    )


S = math.sqrt(0.5)
C15, S15 = math.cos(math.radians(15.0)), math.sin(math.radians(15.0))

# q of body FRD w.r.t. NED (wxyz) and the Euler angles (roll, pitch, yaw) it is.
QUATERNIONS = [
    ([1.0, 0.0, 0.0, 0.0], (0.0, 0.0, 0.0)),  # level, nose north
    ([S, 0.0, 0.0, S], (0.0, 0.0, math.pi / 2)),  # nose east: yaw is clockwise from north
    ([S, 0.0, 0.0, -S], (0.0, 0.0, -math.pi / 2)),  # nose west
    ([C15, S15, 0.0, 0.0], (math.radians(30.0), 0.0, 0.0)),  # right wing down
    ([C15, 0.0, S15, 0.0], (0.0, math.radians(30.0), 0.0)),  # nose up
    ([0.0, 0.0, 0.0, 1.0], (0.0, 0.0, math.pi)),  # nose south
]


@pytest.mark.parametrize(("q_wxyz", "euler"), QUATERNIONS)
def test_attitude_quaternion_is_euler_zyx_of_frd_in_ned(
    q_wxyz: list[float], euler: tuple[float, float, float]
) -> None:
    msg = attitude_quaternion(2500, q_wxyz, (0.1, -0.2, 0.3))
    attitude = attitude_from((msg, 10.0), None)
    roll, pitch, yaw = euler
    assert attitude.t_s == pytest.approx(2.5)
    assert attitude.roll_rad == pytest.approx(roll, abs=1e-6)
    assert attitude.pitch_rad == pytest.approx(pitch, abs=1e-6)
    assert math.remainder(attitude.yaw_rad - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(attitude.omega_frd_rad_s, [0.1, -0.2, 0.3], atol=1e-7)


def test_the_fresher_attitude_message_wins() -> None:
    quat = attitude_quaternion(1000, [S, 0.0, 0.0, S])  # yaw 90 deg
    euler = wire(MAV.attitude_encode(1100, 0.1, 0.05, -1.0, 0.0, 0.0, 0.0))
    newer_euler = attitude_from((quat, 5.0), (euler, 5.1))
    assert (newer_euler.roll_rad, newer_euler.yaw_rad, newer_euler.t_s) == pytest.approx(
        (0.1, -1.0, 1.1)
    )
    tie = attitude_from((quat, 5.0), (euler, 5.0))  # the quaternion has no gimbal lock
    assert tie.yaw_rad == pytest.approx(math.pi / 2)
    assert attitude_from(None, None).t_s == 0.0
    zero = attitude_from((attitude_quaternion(1000, [0.0, 0.0, 0.0, 0.0]), 5.0), None)
    assert (zero.roll_rad, zero.pitch_rad, zero.yaw_rad) == (0.0, 0.0, 0.0)


def test_local_position_ned_becomes_enu() -> None:
    # 10 m north, 20 m east, 30 m up; moving 1 m/s north, 2 m/s east, climbing 3 m/s.
    local = local_position(4000, [10.0, 20.0, -30.0], [1.0, 2.0, -3.0])
    kinematics = kinematics_from((local, 1.0), None, home=None)
    np.testing.assert_allclose(kinematics.p_enu_m, [20.0, 10.0, 30.0])
    np.testing.assert_allclose(kinematics.v_enu_m_s, [2.0, 1.0, 3.0])
    assert kinematics.t_s == pytest.approx(4.0)


def test_global_position_is_placed_around_home() -> None:
    # 1e-4 deg of latitude north of home is 11.12 m at 47.4 deg (meridian radius 6370 km).
    glob = global_position(3000, 1e-4, HOME.altitude_amsl_m + 10.0, (500, -200, 100))
    local = local_position(3000, [99.0, 99.0, -99.0], [1.0, 2.0, -3.0])
    kinematics = kinematics_from((local, 1.0), (glob, 1.0), HOME)
    # The position is the global one (the world origin is home, not PX4's EKF origin) ...
    np.testing.assert_allclose(kinematics.p_enu_m, [0.0, 11.12, 10.0], atol=0.02)
    # ... the velocity is LOCAL_POSITION_NED's, in m/s, unless it is clearly older.
    np.testing.assert_allclose(kinematics.v_enu_m_s, [2.0, 1.0, 3.0])
    stale_local = kinematics_from((local, 1.0), (glob, 2.0), HOME)
    np.testing.assert_allclose(stale_local.v_enu_m_s, [-2.0, 5.0, -1.0])  # cm/s NED
    without_home = kinematics_from((local, 1.0), (glob, 1.0), None)
    np.testing.assert_allclose(without_home.p_enu_m, [99.0, 99.0, 99.0])


def test_wind_cov_is_the_air_velocity_in_enu() -> None:
    # WIND_COV is where the air goes, NED: 3 m/s towards the north, 2 towards the west.
    wind = wire(MAV.wind_cov_encode(0, 3.0, -2.0, 0.5, 0.0, 0.0, 500.0, 0.0, 0.0))
    np.testing.assert_allclose(wind_enu_from(wind), [-2.0, 3.0, -0.5])
    unset = wire(MAV.wind_cov_encode(0, math.nan, math.nan, 0.0, 0.0, 0.0, 500.0, 0.0, 0.0))
    np.testing.assert_array_equal(wind_enu_from(unset), np.zeros(3))
    np.testing.assert_array_equal(wind_enu_from(None), np.zeros(3))


def battery_status(remaining: int) -> Message:
    return wire(
        MAV.battery_status_encode(0, 0, 1, 0x7FFF, [12000] + [0xFFFF] * 9, 500, 100, -1, remaining)
    )


def sys_status(remaining: int) -> Message:
    return wire(MAV.sys_status_encode(0, 0, 0, 0, 12000, 500, remaining, 0, 0, 0, 0, 0, 0))


@pytest.mark.parametrize(
    ("battery", "system", "fraction"),
    [
        (80, 50, 0.8),  # BATTERY_STATUS first
        (-1, 50, 0.5),  # unknown there: SYS_STATUS
        (None, 65, 0.65),
        (-1, -1, None),  # unknown everywhere
        (None, None, None),
    ],
)
def test_battery_fraction(battery: int | None, system: int | None, fraction: float | None) -> None:
    got = battery_fraction_from(
        battery_status(battery) if battery is not None else None,
        sys_status(system) if system is not None else None,
    )
    assert got == (pytest.approx(fraction) if fraction is not None else None)


def test_home_position() -> None:
    msg = wire(
        MAV.home_position_encode(
            473977420, 85455940, 488000, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )
    )
    home = home_from(msg)
    assert (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m) == pytest.approx(
        (47.397742, 8.545594, 488.0)
    )


def test_state_from_the_latest_messages() -> None:
    """The whole state: attitude, position carried to the attitude's time, wind, HUD."""
    latest: dict[str, Received] = {
        # Heading east, level, at t = 10.2 s of the autopilot's clock.
        "ATTITUDE_QUATERNION": (attitude_quaternion(10200, [S, 0.0, 0.0, S]), 5.2),
        # 100 m up over home, flying east at 14 m/s, at t = 10.0 s.
        "LOCAL_POSITION_NED": (local_position(10000, [0.0, 0.0, -100.0], [0.0, 14.0, 0.0]), 5.0),
        "WIND_COV": (wire(MAV.wind_cov_encode(0, 0.0, 3.0, 0.0, 0, 0, 588.0, 0, 0)), 5.0),
        "VFR_HUD": (wire(MAV.vfr_hud_encode(11.0, 14.0, 90, 55, 588.0, 0.0)), 5.0),
        "BATTERY_STATUS": (battery_status(90), 5.0),
    }
    health = LinkHealth(connected=True, messages_per_s=120.0)
    state = state_from(latest, None, mode="OFFBOARD", armed=True, link=health)
    assert state.t_s == pytest.approx(10.2)
    # 0.2 s of position age at 14 m/s east: 2.8 m further east.
    np.testing.assert_allclose(state.p_enu_m, [2.8, 0.0, 100.0], atol=1e-5)
    np.testing.assert_allclose(state.v_enu_m_s, [14.0, 0.0, 0.0], atol=1e-6)
    assert state.yaw_rad == pytest.approx(math.pi / 2)
    assert state.roll_rad == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(state.wind_enu_m_s, [3.0, 0.0, 0.0], atol=1e-6)
    assert state.airspeed_m_s == pytest.approx(11.0)  # VFR_HUD's, not |v - wind|
    assert state.throttle == pytest.approx(0.55)
    assert state.battery_fraction == pytest.approx(0.9)
    assert (state.mode, state.armed, state.link) == ("OFFBOARD", True, health)
    # Without VFR_HUD the airspeed is the ground velocity less the wind.
    del latest["VFR_HUD"]
    state = state_from(latest, None, mode="OFFBOARD", armed=True, link=health)
    assert state.airspeed_m_s == pytest.approx(11.0, abs=1e-5)
    assert state.throttle == 0.0
    # A position older than half a second is not carried forward.
    latest["ATTITUDE_QUATERNION"] = (attitude_quaternion(10600, [S, 0.0, 0.0, S]), 5.6)
    state = state_from(latest, None, mode="OFFBOARD", armed=True, link=health)
    np.testing.assert_allclose(state.p_enu_m, [0.0, 0.0, 100.0], atol=1e-5)


def test_attitude_target_on_the_wire() -> None:
    """SET_ATTITUDE_TARGET from a command: FRD w.r.t. NED, rates, throttle, yaw rate off."""
    command = AttitudeCommand(0.0, roll_rad=0.0, pitch_rad=0.0, roll_rate_rad_s=0.1,
                              pitch_rate_rad_s=-0.02, thrust_n=2.15)  # fmt: skip
    target = VehicleIdentity(system_id=1, component_id=1, autopilot=12, mav_type=1)
    msg = wire(
        attitude_target_encode(MAV, 2**32 + 5, target, command, math.pi / 2, LinearThrustMap())
    )
    assert msg.type_mask == TYPE_MASK_IGNORE_YAW_RATE
    assert msg.time_boot_ms == 5  # wraps like the autopilot's 32-bit clock
    assert (msg.target_system, msg.target_component) == (1, 1)
    np.testing.assert_allclose(msg.q, [S, 0.0, 0.0, S], atol=1e-6)  # level, nose east
    assert (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate) == pytest.approx(
        (0.1, -0.02, 0.0)
    )
    assert msg.thrust == pytest.approx(2.15 / 4.3)


@pytest.mark.parametrize(
    ("command", "finite"),
    [
        (AttitudeCommand(0.0, 0.1, 0.0, 0.0, 0.0, 2.0), True),
        (AttitudeCommand(0.0, 0.1, 0.0, 0.0, 0.0, 2.0, yaw_rad=1.0), True),
        (AttitudeCommand(0.0, math.nan, 0.0, 0.0, 0.0, 2.0), False),
        (AttitudeCommand(0.0, 0.1, 0.0, 0.0, math.inf, 2.0), False),
        (AttitudeCommand(0.0, 0.1, 0.0, 0.0, 0.0, 2.0, yaw_rad=math.nan), False),
    ],
)
def test_non_finite_commands_are_recognised(command: AttitudeCommand, finite: bool) -> None:
    assert is_finite_command(command) is finite
