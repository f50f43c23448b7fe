"""The simulated PX4's telemetry: one encoder per message, and when each is due.

Each encoder turns a :class:`Snapshot` (the true state in ENU, simulated time, home, the
battery) into one MAVLink message in PX4's frames and units: NED and body FRD through
:mod:`gcs.core.frames`, degE7 and mm through :mod:`gcs.core.geodesy`, cm/s, cdeg.
:data:`ENCODERS` is the table of every message the simulator can stream;
:class:`TelemetrySchedule` keeps PX4's stream rates as MAV_CMD_SET_MESSAGE_INTERVAL
and MAV_CMD_REQUEST_MESSAGE change them, on the wall clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from gcs.core.frames import ned_from_enu, quat_wxyz_from_euler, wrap_pi
from gcs.core.geodesy import geodetic_from_enu
from gcs.core.vehicle import VehicleState
from gcs.mavlink.endpoint import Message, mavlink
from gcs.mavlink.mission_protocol import NO_MISSION_TOTAL
from gcs.mavlink.px4 import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, Px4Mode
from gcs.mission import Home

from .battery import BatteryReading

__all__ = [
    "DEFAULT_RATES_HZ",
    "ENCODERS",
    "Encoder",
    "Snapshot",
    "TelemetrySchedule",
    "heartbeat_encode",
    "message_name",
    "vfr_hud_throttle",
]

# PX4 caps stream rates by the link's bandwidth; loopback has plenty, but not infinitely.
_MIN_INTERVAL_S = 0.002
_HEARTBEAT_PERIOD_S = 1.0


@dataclass(frozen=True)
class Snapshot:
    """What the encoders read: the aircraft at simulated time ``sim_s``."""

    state: VehicleState
    sim_s: float
    home: Home
    battery: BatteryReading
    mission_seq: int = 0  # the mission's current item
    mission_count: int = 0
    armed: bool = True
    #: The normalised throttle the autopilot commands (PX4's thrust setpoint), 0..1.
    throttle_setpoint: float = 0.0

    @property
    def time_boot_ms(self) -> int:
        return int(self.sim_s * 1000.0) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(self.sim_s * 1e6)

    @property
    def altitude_amsl_m(self) -> float:
        return self.home.altitude_amsl_m + float(self.state.p_enu_m[2])


#: ``encoder(mav, snapshot)``: one message.
Encoder = Callable[[mavlink.MAVLink, Snapshot], Message]


def _rates_frd(s: VehicleState) -> list[float]:
    return [float(c) for c in np.asarray(s.omega_frd_rad_s).reshape(3)]


def _heading_deg(yaw_rad: float) -> float:
    """A yaw (clockwise from north) as a compass heading in [0, 360)."""
    return math.degrees(yaw_rad) % 360.0


def _clip_int16(value: int) -> int:
    return max(-32768, min(32767, value))


def _attitude(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    s = snap.state
    return mav.attitude_encode(
        snap.time_boot_ms, s.roll_rad, s.pitch_rad, wrap_pi(s.yaw_rad), *_rates_frd(s)
    )


def _attitude_quaternion(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    s = snap.state
    q_ned_frd = quat_wxyz_from_euler(s.roll_rad, s.pitch_rad, s.yaw_rad)
    return mav.attitude_quaternion_encode(
        snap.time_boot_ms, *(float(c) for c in q_ned_frd), *_rates_frd(s)
    )


def _local_position_ned(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    p_ned = ned_from_enu(np.asarray(snap.state.p_enu_m))
    v_ned = ned_from_enu(np.asarray(snap.state.v_enu_m_s))
    return mav.local_position_ned_encode(snap.time_boot_ms, *map(float, p_ned), *map(float, v_ned))


def _global_position_int(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    s = snap.state
    lat, lon, alt = geodetic_from_enu(snap.home, *(float(c) for c in s.p_enu_m))
    v_ned = ned_from_enu(np.asarray(s.v_enu_m_s))
    return mav.global_position_int_encode(
        snap.time_boot_ms,
        round(float(lat) * 1e7),
        round(float(lon) * 1e7),
        round(float(alt) * 1000.0),
        round(float(s.p_enu_m[2]) * 1000.0),  # relative to home, mm
        *(_clip_int16(round(float(v) * 100.0)) for v in v_ned),  # cm/s
        round(_heading_deg(s.yaw_rad) * 100.0) % 36000,  # cdeg
    )


def vfr_hud_throttle(throttle_setpoint: float, armed: bool) -> int:
    """VFR_HUD.throttle as PX4 fills it: 100 times its thrust setpoint's magnitude in
    float32, truncated to an integer percent, 0 disarmed (``streams/VFR_HUD.hpp``)."""
    if not armed or not math.isfinite(throttle_setpoint):
        return 0
    magnitude = np.float32(min(1.0, abs(throttle_setpoint)))
    return int(np.float32(100.0) * magnitude)


def _vfr_hud(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    s = snap.state
    v_e, v_n, v_u = (float(c) for c in np.asarray(s.v_enu_m_s).reshape(3))
    return mav.vfr_hud_encode(
        float(s.airspeed_m_s),
        math.hypot(v_e, v_n),  # ground speed
        round(_heading_deg(s.yaw_rad)) % 360,
        # The commanded throttle, not the engine's (which a JSBSim engine, or a
        # thrust map unlike the airframe's, makes something else of).
        vfr_hud_throttle(snap.throttle_setpoint, snap.armed),
        snap.altitude_amsl_m,
        v_u,  # climb rate
    )


def _wind_cov(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    w_ned = ned_from_enu(np.asarray(snap.state.wind_enu_m_s))
    return mav.wind_cov_encode(
        snap.time_usec, *map(float, w_ned), 0.0, 0.0, snap.altitude_amsl_m, 0.0, 0.0
    )


def _home_position(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    h = snap.home
    return mav.home_position_encode(
        round(h.latitude_deg * 1e7),
        round(h.longitude_deg * 1e7),
        round(h.altitude_amsl_m * 1000.0),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, snap.time_usec,
    )  # fmt: skip


#: What a healthy PX4 plane reports present, enabled and healthy in SYS_STATUS (the bits
#: MAVSDK's health check and QGroundControl's sensor panel read).
SENSORS_OK = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)


def _sys_status(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    b = snap.battery
    return mav.sys_status_encode(
        SENSORS_OK, SENSORS_OK, SENSORS_OK, 0,
        b.voltage_mv, b.current_ca, round(100 * b.remaining), 0, 0, 0, 0, 0, 0,
    )  # fmt: skip


def _gps_raw_int(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    s = snap.state
    lat, lon, alt = geodetic_from_enu(snap.home, *(float(c) for c in s.p_enu_m))
    v_e, v_n, _ = (float(c) for c in np.asarray(s.v_enu_m_s).reshape(3))
    return mav.gps_raw_int_encode(
        snap.time_usec,
        mavlink.GPS_FIX_TYPE_3D_FIX,
        round(float(lat) * 1e7),
        round(float(lon) * 1e7),
        round(float(alt) * 1000.0),
        80,  # eph, cm: a good u-blox fix
        120,  # epv
        round(100.0 * math.hypot(v_e, v_n)) & 0xFFFF,  # cm/s
        round(100.0 * (math.degrees(math.atan2(v_e, v_n)) % 360.0)) % 36000,  # cdeg
        14,  # satellites
    )


#: What the simulated PX4 says it can do (AUTOPILOT_VERSION.capabilities).
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
#: PX4 v1.15.0, release (major, minor, patch, FIRMWARE_VERSION_TYPE_OFFICIAL).
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255


def _autopilot_version(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    return mav.autopilot_version_encode(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0,
        [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5349544C,  # uid: "SITL"
    )  # fmt: skip


def _mission_current(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    # PX4: total UINT16_MAX without a mission; a mission uploaded and not flown is
    # MISSION_STATE_NOT_STARTED (PX4 reports UNKNOWN without one).
    total = snap.mission_count if snap.mission_count > 0 else NO_MISSION_TOTAL
    state = mavlink.MISSION_STATE_NOT_STARTED if snap.mission_count > 0 else 0
    return mav.mission_current_encode(snap.mission_seq, total, state)


def _battery_status(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    b = snap.battery
    voltages = [b.voltage_mv] + [0xFFFF] * 9  # one cell group; the rest unused
    return mav.battery_status_encode(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LIPO,
        0x7FFF,  # temperature unknown
        voltages,
        b.current_ca,
        round(b.consumed_mah),
        -1,  # energy consumed unknown
        round(100 * b.remaining),
    )


def _extended_sys_state(mav: mavlink.MAVLink, snap: Snapshot) -> Message:
    return mav.extended_sys_state_encode(
        mavlink.MAV_VTOL_STATE_UNDEFINED, mavlink.MAV_LANDED_STATE_IN_AIR
    )


#: Every message the simulator streams, by PX4's name.
ENCODERS: Mapping[str, Encoder] = MappingProxyType(
    {
        "ATTITUDE": _attitude,
        "ATTITUDE_QUATERNION": _attitude_quaternion,
        "LOCAL_POSITION_NED": _local_position_ned,
        "GLOBAL_POSITION_INT": _global_position_int,
        "VFR_HUD": _vfr_hud,
        "WIND_COV": _wind_cov,
        "HOME_POSITION": _home_position,
        "SYS_STATUS": _sys_status,
        "BATTERY_STATUS": _battery_status,
        "EXTENDED_SYS_STATE": _extended_sys_state,
        "GPS_RAW_INT": _gps_raw_int,
        "MISSION_CURRENT": _mission_current,
        "AUTOPILOT_VERSION": _autopilot_version,  # on request only, as PX4
    }
)

#: Streams PX4 SITL starts on its links (``px4-rc.mavlink``: the GCS and API links run
#: attitude and position at 50 Hz), in Hz.
DEFAULT_RATES_HZ: Mapping[str, float] = MappingProxyType(
    {
        "ATTITUDE": 50.0,
        "ATTITUDE_QUATERNION": 50.0,
        "LOCAL_POSITION_NED": 50.0,
        "GLOBAL_POSITION_INT": 50.0,
        "VFR_HUD": 4.0,
        "WIND_COV": 0.5,
        "HOME_POSITION": 0.5,
        "SYS_STATUS": 1.0,
        "BATTERY_STATUS": 0.5,
        "EXTENDED_SYS_STATE": 1.0,
        "GPS_RAW_INT": 1.0,
        "MISSION_CURRENT": 1.0,
    }
)

_NAMES_BY_ID: Mapping[int, str] = MappingProxyType(
    {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): name for name in ENCODERS}
)


def message_name(msg_id: int) -> str:
    """The name of a message the simulator streams, or ``MSG_ID_<id>`` for any other."""
    return _NAMES_BY_ID.get(msg_id, f"MSG_ID_{msg_id}")


def heartbeat_encode(mav: mavlink.MAVLink, mode: Px4Mode, armed: bool) -> Message:
    """HEARTBEAT: a PX4 fixed-wing in ``mode`` (PX4's custom mode word)."""
    base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= MAV_MODE_FLAG_SAFETY_ARMED
    # PX4 sets these for its autonomous modes (commander's get_mavlink_mode_state).
    base |= (
        mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    )
    status = mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
    return mav.heartbeat_encode(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, base, mode.custom_mode, status
    )


class TelemetrySchedule:
    """Which messages are due when (wall clock). Not thread-safe (the caller locks)."""

    def __init__(self, default_rates_hz: Mapping[str, float] = DEFAULT_RATES_HZ) -> None:
        self._defaults = dict(default_rates_hz)
        # Interval (s) per message name, next due time.
        self._intervals_s: dict[str, float] = {k: 1.0 / v for k, v in self._defaults.items()}
        self._due: dict[str, float] = {}
        self._requested: deque[str] = deque()
        self._next_heartbeat: float | None = None  # None: at the first tick

    def streams(self, name: str) -> bool:
        """Whether ``name`` is a message this simulator can stream."""
        return name in self._defaults or name in ENCODERS

    def can_send(self, name: str) -> bool:
        """Whether ``name`` can be asked for once (MAV_CMD_REQUEST_MESSAGE)."""
        return self.streams(name)

    def set_interval(self, name: str, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: 0 is the default rate, negative stops the stream."""
        if interval_us == 0.0:
            if name not in self._defaults:
                self._intervals_s.pop(name, None)  # no default: not streamed
                self._due.pop(name, None)
                return
            self._intervals_s[name] = 1.0 / self._defaults[name]
        elif interval_us < 0.0:
            self._intervals_s.pop(name, None)
        else:
            self._intervals_s[name] = max(interval_us * 1e-6, _MIN_INTERVAL_S)
        self._due.pop(name, None)

    def request(self, name: str) -> None:
        """MAV_CMD_REQUEST_MESSAGE: once, at the next tick."""
        self._requested.append(name)

    def take_due(self, now_s: float) -> tuple[bool, list[str]]:
        """Whether a HEARTBEAT is due, and the messages due at ``now_s`` (then rescheduled)."""
        due = [name for name, t in self._intervals_s.items() if now_s >= self._due.get(name, 0.0)]
        for name in due:
            previous = self._due.get(name, now_s)
            # Keep the cadence (no drift) but never try to catch up a backlog.
            self._due[name] = max(previous + self._intervals_s[name], now_s)
        due.extend(self._requested)
        self._requested.clear()
        next_heartbeat = self._next_heartbeat
        heartbeat = next_heartbeat is None or now_s >= next_heartbeat
        if heartbeat:
            # As the streams: keep the 1 Hz cadence, never catch up a backlog.
            start = now_s if next_heartbeat is None else next_heartbeat
            self._next_heartbeat = max(start + _HEARTBEAT_PERIOD_S, now_s)
        return heartbeat, due
