"""Lift, drag and thrust coefficients of an airframe from a flight log (issue 13).

The point-mass equations of paper Sec. II-A, written along the air-relative velocity
``x_v`` and the lift direction ``l`` (normal to ``x_v`` in the aircraft's symmetry
plane), with the specific force ``f = x_ddot - g`` measured from the logged velocity and
the body axes from the logged attitude:

    m f . x_v = s T cos(alpha) - q S (CD0 + k C_L^2),
    m f . l   = s T sin(alpha) + q S C_L,          C_L = CL0 + CL_alpha alpha,

with ``q = rho V^2 / 2`` (``rho`` at the height flown), ``T`` the logged thrust demand
through the propulsion's first-order lag of time constant ``tau`` (a propeller takes a
while to follow a step of the demand; the log shows the demand, not the thrust), and
``s`` the thrust scale (the ratio of the thrust produced to the thrust the log says was
asked for: 1 when the thrust mapping is right, the factor to correct it by otherwise).
``CL0, CL_alpha, CD0, k, s, tau`` are found by least squares (scipy); the mass is the
profile's (a log without a known force cannot tell mass from the coefficients).
``CL_alpha`` is the trimmed aircraft's lift slope, the one these equations fly with: the
elevator that trims each angle of attack adds its own lift, which a log without the
deflection cannot separate from the wing's. A coefficient whose standard error exceeds a
tenth of its value was not excited by the flight (no spread of alpha for the lift slope,
of C_L for the induced drag, of thrust for its scale): it is reported as such and the
profile's value kept, never a number invented from noise.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter, savgol_filter

from gcs.core.atmosphere import isa_density_kg_m3
from gcs.core.frames import enu_from_ned, euler_from_quat_wxyz
from gcs.core.units import G_M_S2

from .airframe import Airframe, AirframeError

__all__ = [
    "FitResult",
    "FlightSamples",
    "fit_airframe",
    "isa_density_kg_m3",
    "read_flight_log",
    "read_log",
    "read_tlog",
    "read_ulog",
]

#: Coefficients fitted, in the order of the parameter vector.
COEFFICIENTS = (
    "CL0", "CL_alpha_per_rad", "CD0", "k_induced", "thrust_scale", "thrust_time_constant_s"
)  # fmt: skip
#: Where the search for the propulsion's time constant starts (s): a small electric
#: motor and propeller answer in about 0.1 to 0.5 s, a piston engine more slowly.
_TAU_START_S = 0.1
#: Relative standard error above which a coefficient counts as not excited.
MAX_RELATIVE_ERROR = 0.1
#: Two estimates correlated beyond this cannot be told apart (the later one is held).
MAX_CORRELATION = 0.99
#: Induced drag needs lift coefficients over at least this range (speed or load factor
#: changes); below it, drag at zero lift and induced drag trade off against each other.
MIN_CL_SPREAD = 0.3
_LOG_COLUMNS = (
    "t_s", "vx_m_s", "vy_m_s", "vz_m_s", "roll_rad", "pitch_rad", "yaw_rad",
    "thrust_cmd_n", "airspeed_m_s", "wind_x_m_s", "wind_y_m_s", "wind_z_m_s",
)  # fmt: skip


@dataclass(frozen=True)
class FlightSamples:
    """What the fit needs of a flight, one row per sample (SI units, ENU, FRD Euler)."""

    t_s: np.ndarray
    v_enu_m_s: np.ndarray  # (N, 3) ground velocity
    wind_enu_m_s: np.ndarray  # (N, 3)
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rad: np.ndarray
    thrust_n: np.ndarray
    airspeed_m_s: np.ndarray
    #: Height above the log's origin (m, up), for the air density at each sample; None
    #: when the log has no heights (flown at the origin's density).
    height_m: np.ndarray | None = None
    #: Altitude of the log's origin above mean sea level (m), when the log tells it.
    origin_amsl_m: float | None = None


@dataclass(frozen=True)
class FitResult:
    """The coefficients found, their standard errors, the residuals, what was not excited."""

    values: dict[str, float]
    std_errors: dict[str, float]
    not_excited: dict[str, str]  # coefficient -> why
    rms_residual_n: tuple[float, float]  # along-velocity and lift-direction force residuals
    samples: int
    alpha_range_rad: tuple[float, float]
    thrust_range_n: tuple[float, float]
    airframe: Airframe  # the profile with the excited coefficients replaced

    def report(self) -> dict[str, object]:
        return {
            "samples": self.samples,
            "coefficients": {
                k: {
                    "value": self.values[k],
                    "std_error": self.std_errors[k],
                    "excited": k not in self.not_excited,
                    **({"why_not": self.not_excited[k]} if k in self.not_excited else {}),
                }
                for k in COEFFICIENTS
            },
            "rms_residual_n": {
                "drag_axis": self.rms_residual_n[0],
                "lift_axis": self.rms_residual_n[1],
            },
            "alpha_range_deg": [math.degrees(a) for a in self.alpha_range_rad],
            "thrust_range_n": list(self.thrust_range_n),
        }


def _isa_density_ratio(altitude_amsl_m: np.ndarray, reference_amsl_m: float) -> np.ndarray:
    """ISA density at each altitude over ISA density at the reference altitude."""
    t_k = 288.15 - 0.0065 * altitude_amsl_m
    return np.asarray((t_k / (288.15 - 0.0065 * reference_amsl_m)) ** 4.2559)


def read_flight_log(path: str | Path) -> FlightSamples:
    """This project's flight log (``gcs fly --log``, docs/flight-log.md).

    The height is ``z_m`` (up, from the mission's home) when the log has it, and the
    home's altitude comes from the metadata file beside the log (``OUT.meta.json``)
    when there is one.
    """
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            fields = reader.fieldnames or ()
            missing = [c for c in _LOG_COLUMNS if c not in fields]
            if missing:
                raise AirframeError("log", f"{path}: not a flight log (no {', '.join(missing)})")
            columns = (*_LOG_COLUMNS, "z_m") if "z_m" in fields else _LOG_COLUMNS
            raw = list(reader)
            if raw and _cut_off(path):
                # The row a killed flight was writing when it stopped (docs/flight-log.md):
                # its last figure may be cut short too.
                raw.pop()
            rows = [[float(r[c]) for c in columns] for r in raw]
    except OSError as exc:
        raise AirframeError("log", f"cannot read {path}: {exc.strerror}") from None
    except AirframeError:
        raise  # a ValueError too, already saying what is wrong
    except ValueError as exc:
        raise AirframeError("log", f"{path}: a value is not a number ({exc})") from None
    except TypeError:  # a short row: DictReader fills the cells it lacks with None
        raise AirframeError("log", f"{path}: a row has fewer values than columns") from None
    if len(rows) < 50:
        raise AirframeError("log", f"{path}: {len(rows)} samples, too few to fit")
    a = np.array(rows)
    roll, pitch, yaw = a[:, 4], a[:, 5], a[:, 6]
    if _metadata(path).get("vehicle") == POINT_MASS_VEHICLE:
        roll, pitch, yaw = _point_mass_body_euler(a[:, 1:4] - a[:, 9:12], roll, pitch, yaw)
    return FlightSamples(
        t_s=a[:, 0], v_enu_m_s=a[:, 1:4], roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
        thrust_n=a[:, 7], airspeed_m_s=a[:, 8], wind_enu_m_s=a[:, 9:12],
        height_m=a[:, 12] if a.shape[1] > 12 else None, origin_amsl_m=_home_altitude_m(path),
    )  # fmt: skip


#: The point mass's class name, as a flight log's metadata records its vehicle.
POINT_MASS_VEHICLE = "PointMassVehicle"


def _point_mass_body_euler(
    v_air_enu_m_s: np.ndarray, bank_rad: np.ndarray, pitch_rad: np.ndarray, course_rad: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's Euler angles (FRD to NED, ZYX) of the point mass's logged attitude.

    The point mass logs its velocity frame's angles, as the controller approximates the
    body by it: the bank ``mu`` about the air velocity, the course ``chi``, and as pitch
    ``gamma + alpha``. Its body is that frame turned up by ``alpha`` about its own y
    axis, ``R_ned_frd = Rz(chi) Ry(gamma) Rx(mu) Ry(alpha)``; banked, its Euler pitch is
    lower (2.3 deg at 45 deg of bank and 8 deg of alpha), and the angle of attack read
    from the logged angles as a body's came out ``cos(mu)`` too small: the lift slope of
    a fit of a turning flight in wind 12 % high.
    """
    speed = np.maximum(np.linalg.norm(v_air_enu_m_s, axis=1), 1e-6)
    gamma = np.arcsin(np.clip(v_air_enu_m_s[:, 2] / speed, -1.0, 1.0))
    alpha = pitch_rad - gamma
    cg, sg = np.cos(gamma), np.sin(gamma)
    cm, sm = np.cos(bank_rad), np.sin(bank_rad)
    ca, sa = np.cos(alpha), np.sin(alpha)
    # The last row and first column of Ry(gamma) Rx(mu) Ry(alpha); Rz(chi) only turns
    # the first column about the vertical.
    pitch = np.arcsin(np.clip(sg * ca + cg * cm * sa, -1.0, 1.0))
    roll = np.arctan2(cg * sm, cg * cm * ca - sg * sa)
    yaw = course_rad + np.arctan2(sm * sa, cg * ca - sg * cm * sa)
    return roll, pitch, np.mod(yaw + math.pi, 2.0 * math.pi) - math.pi


def _cut_off(path: str | Path) -> bool:
    """Whether the file's last line has no end: a row cut off as it was written."""
    with open(path, "rb") as fh:
        if fh.seek(0, 2) == 0:
            return False
        fh.seek(-1, 2)
        return fh.read(1) != b"\n"


def _metadata(log_path: str | Path) -> dict[str, Any]:
    """The flight log's metadata (``OUT.meta.json``); empty when there is none (or it is
    not ours)."""
    import json

    path = Path(log_path)
    meta = path.with_name(path.name.removesuffix(".csv") + ".meta.json")
    try:
        data = json.loads(meta.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _home_altitude_m(log_path: str | Path) -> float | None:
    """The home's altitude AMSL from the flight log's metadata."""
    try:
        home = _metadata(log_path)["home"]
        altitude = float(home["altitude_amsl_m"])
    except (ValueError, KeyError, TypeError):
        return None  # not recorded: the origin's altitude is not known
    return altitude if math.isfinite(altitude) else None


def read_tlog(path: str | Path, airframe: Airframe) -> FlightSamples:
    """A MAVLink telemetry log (``.tlog``: QGroundControl's, or this project's).

    Attitude from ATTITUDE, velocity from LOCAL_POSITION_NED, airspeed from VFR_HUD, wind
    from WIND_COV (PX4) when present, else none; the thrust demand from the
    SET_ATTITUDE_TARGET the ground station sent (or the ATTITUDE_TARGET the autopilot
    reports, or VFR_HUD's throttle), in newtons through the airframe's PX4 mapping: the
    fitted thrust scale then corrects that mapping. Everything is resampled onto the
    ATTITUDE stream's times (the log's own timestamps), linearly.
    """
    from pymavlink import mavutil

    wanted = ["ATTITUDE", "LOCAL_POSITION_NED", "VFR_HUD", "WIND_COV",
              "SET_ATTITUDE_TARGET", "ATTITUDE_TARGET", "GLOBAL_POSITION_INT"]  # fmt: skip
    series: dict[str, list[tuple[float, ...]]] = {k: [] for k in wanted}
    try:
        log = mavutil.mavlink_connection(str(path), dialect="common")
    except OSError as exc:
        raise AirframeError("log", f"cannot read {path}: {exc.strerror}") from None
    try:
        while True:
            msg = log.recv_match(type=wanted)
            if msg is None:
                break
            stamp = float(msg._timestamp)
            kind = msg.get_type()
            if kind == "ATTITUDE":
                series[kind].append((stamp, msg.roll, msg.pitch, msg.yaw))
            elif kind == "LOCAL_POSITION_NED":
                series[kind].append((stamp, msg.vx, msg.vy, msg.vz, msg.z))
            elif kind == "GLOBAL_POSITION_INT":
                series[kind].append((stamp, msg.alt / 1000.0))
            elif kind == "VFR_HUD":
                series[kind].append((stamp, msg.airspeed, msg.throttle / 100.0))
            elif kind == "WIND_COV":
                series[kind].append((stamp, msg.wind_x, msg.wind_y, msg.wind_z))
            else:
                series[kind].append((stamp, msg.thrust))
    finally:
        log.close()
    for need in ("ATTITUDE", "LOCAL_POSITION_NED", "VFR_HUD"):
        if len(series[need]) < 50:
            raise AirframeError("log", f"{path}: {len(series[need])} {need} messages, too few")
    att = np.array(series["ATTITUDE"])
    t = att[:, 0]

    def at(kind: str, columns: int) -> np.ndarray:
        a = np.array(series[kind])
        return np.column_stack([np.interp(t, a[:, 0], a[:, 1 + i]) for i in range(columns)])

    local = at("LOCAL_POSITION_NED", 4)
    v_ned, height = local[:, :3], -local[:, 3]
    origin = None
    if len(series["GLOBAL_POSITION_INT"]) >= 2:
        # AMSL altitude less the height above the local origin, at the same times.
        origin = float(np.median(at("GLOBAL_POSITION_INT", 1)[:, 0] - height))
    hud = at("VFR_HUD", 2)
    wind_ned = at("WIND_COV", 3) if len(series["WIND_COV"]) >= 2 else np.zeros((len(t), 3))
    source = next(
        (k for k in ("SET_ATTITUDE_TARGET", "ATTITUDE_TARGET") if len(series[k]) >= 2), None
    )
    throttle = at(source, 1)[:, 0] if source else hud[:, 1]
    thrust = np.array([airframe.thrust_map.thrust_from_throttle(float(x)) for x in throttle])

    def enu(v: np.ndarray) -> np.ndarray:
        return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])

    return FlightSamples(
        t_s=t - t[0], v_enu_m_s=enu(v_ned), wind_enu_m_s=enu(wind_ned),
        roll_rad=att[:, 1], pitch_rad=att[:, 2], yaw_rad=att[:, 3],
        thrust_n=thrust, airspeed_m_s=hud[:, 0], height_m=height, origin_amsl_m=origin,
    )  # fmt: skip


#: PX4 uORB topics a ULog is read from, each with the older name it had (PX4 msg/*.msg).
_ULOG_AIRSPEED = (("airspeed_validated", "true_airspeed_m_s"), ("airspeed", "true_airspeed_m_s"))
_ULOG_WIND = ("wind", "wind_estimate")
_F = TypeVar("_F")
_ULOG_VELOCITY = (("vehicle_local_position", ("vx", "vy", "vz")),
                  ("vehicle_global_position", ("vel_n", "vel_e", "vel_d")))  # fmt: skip
_ULOG_THRUST = (("vehicle_thrust_setpoint", "xyz[0]"), ("actuator_controls_0", "control[3]"))


def read_ulog(path: str | Path, airframe: Airframe) -> FlightSamples:
    """A PX4 ULog (``.ulg``, the autopilot's own log), read with pyulog.

    Attitude from vehicle_attitude (``q``, Hamilton wxyz, FRD body to NED), ground
    velocity from vehicle_local_position (``vx, vy, vz``, NED; on logs from before it had
    them, vehicle_global_position ``vel_n, vel_e, vel_d``), true airspeed from
    airspeed_validated (or, on older logs, airspeed), wind from wind (or wind_estimate:
    ``windspeed_north, windspeed_east``; no vertical wind, none at all when the log has
    neither), the thrust demand from vehicle_thrust_setpoint ``xyz[0]`` (fixed-wing: the
    throttle along body x) or, on older logs, actuator_controls_0 ``control[3]``, in
    newtons through the airframe's PX4 mapping as for a tlog. Topic instance 0 of each;
    everything resampled linearly onto the attitude's timestamps. NaN (PX4's "invalid")
    stays NaN, and the fit leaves those samples out.
    """
    from pyulog import ULog  # type: ignore[import-untyped]
    from pyulog.core import ULogException  # type: ignore[import-untyped]

    names = ["vehicle_attitude", *(n for n, _ in _ULOG_VELOCITY), *(n for n, _ in _ULOG_AIRSPEED),
             *_ULOG_WIND, *(n for n, _ in _ULOG_THRUST)]  # fmt: skip
    try:
        # pyulog prints what it finds wrong with a file; the refusal below says it once.
        with contextlib.redirect_stdout(io.StringIO()):
            ulog = ULog(str(path), names, disable_str_exceptions=True)
    except OSError as exc:
        raise AirframeError("log", f"cannot read {path}: {exc.strerror}") from None
    except (ULogException, struct.error, ValueError, IndexError) as exc:
        raise AirframeError("log", f"{path}: not a PX4 ULog ({exc})") from None
    topics: dict[str, dict[str, np.ndarray]] = {}
    for d in ulog.data_list:
        if d.multi_id == 0:
            topics[d.name] = d.data

    def need(name: str, fields: tuple[str, ...], least: int = 50) -> dict[str, np.ndarray]:
        data = topics.get(name)
        if data is None:
            raise AirframeError("log", f"{path}: the ULog has no {name} topic")
        missing = [f for f in fields if f not in data]
        if missing:
            raise AirframeError("log", f"{path}: {name} has no {', '.join(missing)}")
        if len(data["timestamp"]) < least:
            raise AirframeError("log", f"{path}: {len(data['timestamp'])} {name} samples, too few")
        return data

    def first(options: tuple[tuple[str, _F], ...], what: str) -> tuple[str, _F]:
        for name, field in options:
            if name in topics:
                return name, field
        names = " or ".join(n for n, _ in options)
        raise AirframeError("log", f"{path}: the ULog has no {what} ({names} topic)")

    att = need("vehicle_attitude", ("q[0]", "q[1]", "q[2]", "q[3]"))
    t_us = att["timestamp"].astype(np.int64)
    t = (t_us - t_us[0]) * 1e-6

    def at(data: dict[str, np.ndarray], field: str) -> np.ndarray:
        stamps = (data["timestamp"].astype(np.int64) - t_us[0]) * 1e-6
        return np.interp(t, stamps, data[field].astype(float))

    velocity_topic, velocity_fields = first(_ULOG_VELOCITY, "velocity")
    pos = need(velocity_topic, velocity_fields)
    v_ned = np.column_stack([at(pos, f) for f in velocity_fields])
    # Height above the local origin (z, NED) and the origin's AMSL altitude (ref_alt),
    # for the air density; a log without them is fitted at one density.
    height = -at(pos, "z") if velocity_topic == "vehicle_local_position" and "z" in pos else None
    origin = None
    if height is not None and "ref_alt" in pos:
        ref = pos["ref_alt"].astype(float)
        ref = ref[np.isfinite(ref)]
        origin = float(np.median(ref)) if len(ref) else None
    airspeed_topic, airspeed_field = first(_ULOG_AIRSPEED, "airspeed")
    airspeed = at(need(airspeed_topic, (airspeed_field,)), airspeed_field)
    thrust_topic, thrust_field = first(_ULOG_THRUST, "thrust demand")
    throttle = at(need(thrust_topic, (thrust_field,)), thrust_field)
    thrust = np.array([airframe.thrust_map.thrust_from_throttle(float(x)) for x in throttle])
    wind_topic = next((n for n in _ULOG_WIND if n in topics), None)
    wind_ned = np.zeros((len(t), 3))
    if wind_topic is not None:
        # Interpolated between estimates: PX4 logs its wind at 1 Hz, and a slow wind
        # needs no more (a log without the topic is fitted in still air).
        wind = need(wind_topic, ("windspeed_north", "windspeed_east"), least=2)
        wind_ned[:, 0] = at(wind, "windspeed_north")
        wind_ned[:, 1] = at(wind, "windspeed_east")
    q = np.column_stack([att[f"q[{i}]"].astype(float) for i in range(4)])
    euler = np.array([euler_from_quat_wxyz(row) for row in q])
    return FlightSamples(
        t_s=t, v_enu_m_s=enu_from_ned(v_ned), wind_enu_m_s=enu_from_ned(wind_ned),
        roll_rad=euler[:, 0], pitch_rad=euler[:, 1], yaw_rad=euler[:, 2],
        thrust_n=thrust, airspeed_m_s=airspeed, height_m=height, origin_amsl_m=origin,
    )  # fmt: skip


def read_log(path: str | Path, airframe: Airframe) -> FlightSamples:
    """A flight log by its kind: ``.tlog`` (MAVLink), ``.ulg`` (PX4 ULog), else this
    project's CSV log."""
    if str(path).lower().endswith(".tlog"):
        return read_tlog(path, airframe)
    if str(path).lower().endswith(".ulg"):
        return read_ulog(path, airframe)
    return read_flight_log(path)


def _ned(v_enu: np.ndarray) -> np.ndarray:
    return np.column_stack([v_enu[:, 1], v_enu[:, 0], -v_enu[:, 2]])


def _body_axes(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """``R_ned_frd`` per sample, shape (N, 3, 3) (aerospace ZYX Euler angles)."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))  # fmt: skip
    R = np.empty((len(roll), 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R


def fit_airframe(
    samples: FlightSamples,
    base: Airframe,
    *,
    air_density_kg_m3: float | None = None,
    field_altitude_m: float | None = None,
    smoothing_s: float = 0.5,
) -> FitResult:
    """Least squares of the point-mass equations on a flight (module docstring).

    ``base`` gives the mass, wing area and the values kept for what the flight did not
    excite. The air density at the log's origin is ``air_density_kg_m3``, else ISA's at
    ``field_altitude_m`` (AMSL), else at the altitude the log gives its origin, else the
    profile's; at each sample it falls with the height above the origin as ISA's does
    (1.4 % per 150 m: a fit at the field's density would find lift and drag coefficients
    low by as much).
    """
    t = samples.t_s
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        raise AirframeError("log", "sample times do not increase")
    window = max(5, round(smoothing_s / dt) | 1)
    if window >= len(t):
        raise AirframeError("log", f"{len(t)} samples, too few for the {smoothing_s} s smoothing")
    a = base.aero
    origin_m = field_altitude_m if field_altitude_m is not None else samples.origin_amsl_m
    if air_density_kg_m3 is not None:
        rho0 = air_density_kg_m3
    elif origin_m is not None:
        rho0 = isa_density_kg_m3(origin_m)
    else:
        rho0 = a.air_density_kg_m3
    h0 = 0.0 if origin_m is None else origin_m
    height = np.zeros(len(t)) if samples.height_m is None else _hold_nan(samples.height_m)
    rho = rho0 * _isa_density_ratio(h0 + height, h0)
    # Specific force in NED: acceleration (smoothed derivative of the ground velocity; the
    # wind is steady) minus gravity.
    v_ned = _ned(samples.v_enu_m_s)
    acc = savgol_filter(v_ned, window, 3, deriv=1, delta=dt, axis=0)
    f = acc - np.array([0.0, 0.0, G_M_S2])
    v_air = v_ned - _ned(samples.wind_enu_m_s)
    R = _body_axes(samples.roll_rad, samples.pitch_rad, samples.yaw_rad)
    z_b = R[:, :, 2]
    speed = np.linalg.norm(v_air, axis=1)
    x_v = v_air / speed[:, None]
    up = -z_b - np.sum(-z_b * x_v, axis=1)[:, None] * x_v
    lift_dir = up / np.linalg.norm(up, axis=1)[:, None]
    u_b = np.einsum("nij,ni->nj", R, v_air)  # body-frame air velocity (FRD)
    alpha = np.arctan2(u_b[:, 2], u_b[:, 0])
    thrust = samples.thrust_n
    # The propeller does not produce the demand at once: the thrust the airframe feels is
    # the demand through the propulsion's lag (motor and propeller inertia, ESC slew),
    # modelled as first order with a time constant fitted with the rest. A NaN demand
    # (PX4's "invalid") holds the last valid one so that the filter runs on; those samples
    # themselves are left out below.
    demand = _hold_nan(thrust)

    def lagged(tau_s: float) -> np.ndarray:
        tau_s = abs(tau_s)
        if tau_s < 1e-4:
            return demand
        a_tau = math.exp(-dt / tau_s)
        out, _ = lfilter([1.0 - a_tau], [1.0, -a_tau], demand, zi=[a_tau * demand[0]])
        return np.asarray(out)

    # Discard the ends (the filter's edges) and anything not in flight.
    keep = np.zeros(len(t), dtype=bool)
    keep[window : len(t) - window] = True
    # Above the stall (true airspeed: it rises as the air thins).
    keep &= speed > 0.96 * base.stall_speed_m_s * np.sqrt(a.air_density_kg_m3 / rho)
    keep &= np.abs(alpha) < a.alpha_max_rad
    # PX4 logs NaN for an invalid airspeed (airspeed_validated): those samples, and the
    # derivative's window around a gap in the velocity, say nothing and are left out.
    keep &= np.isfinite(samples.airspeed_m_s) & np.isfinite(thrust)
    keep &= np.all(np.isfinite(f), axis=1)
    if keep.sum() < 50:
        raise AirframeError("log", "fewer than 50 samples in steady flight to fit")
    m = a.mass_kg
    qs = 0.5 * rho[keep] * samples.airspeed_m_s[keep] ** 2 * a.wing_area_m2
    fx = m * np.sum(f * x_v, axis=1)[keep]
    fl = m * np.sum(f * lift_dir, axis=1)[keep]
    al = alpha[keep]
    th = thrust[keep]
    ca, sa = np.cos(al), np.sin(al)
    scale = np.array([max(np.std(fx), 1e-6), max(np.std(fl), 1e-6)])

    def residuals(p: np.ndarray) -> np.ndarray:
        cl0, cla, cd0, k, s, tau = p
        th = lagged(tau)[keep]
        cl = cl0 + cla * al
        r_x = fx - (s * th * ca - qs * (cd0 + k * cl * cl))
        r_l = fl - (s * th * sa + qs * cl)
        return np.concatenate([r_x / scale[0], r_l / scale[1]])

    # The held value of the time constant is 0 (the thrust is the demand, as assumed
    # before a log shows otherwise); the search starts from _TAU_START_S, where the
    # derivative with respect to it is not zero.
    prior = np.array([a.CL0, a.CL_alpha_per_rad, a.CD0, a.induced_drag_factor, 1.0, 0.0])
    start = prior.copy()
    start[-1] = _TAU_START_S
    why = {
        "CL0": "lift at zero angle of attack",
        "CL_alpha_per_rad": f"alpha spread {math.degrees(float(np.ptp(al))):.2f} deg",
        "CD0": "drag at zero lift",
        "k_induced": "induced drag",
        "thrust_scale": f"thrust spread {float(np.ptp(th)):.2f} N",
        "thrust_time_constant_s": "no thrust changes to time the propeller's answer by",
    }
    free = list(range(len(COEFFICIENTS)))
    not_excited: dict[str, str] = {}
    cl_spread = float(np.ptp(a.CL0 + a.CL_alpha_per_rad * al))
    if cl_spread < MIN_CL_SPREAD:
        free.remove(COEFFICIENTS.index("k_induced"))
        not_excited["k_induced"] = (
            f"not excited by this flight (C_L spread {cl_spread:.2f}, less than "
            f"{MIN_CL_SPREAD}: fly speed changes or tighter turns)"
        )
    p = prior.copy()
    std = np.full(len(prior), np.nan)
    # Fit the free coefficients; a coefficient the data cannot bound (standard error
    # above a tenth of its value), or cannot tell from another (estimates correlated
    # beyond MAX_CORRELATION), is held at the profile's value and the rest fitted again.
    while free:

        def sub(q: np.ndarray, idx: list[int] = free) -> np.ndarray:
            full = prior.copy()
            full[idx] = q
            return residuals(full)

        sol = least_squares(sub, start[free], method="lm")
        p = prior.copy()
        p[free] = sol.x
        p[-1] = abs(p[-1])
        n = len(sol.fun)
        sigma2 = float(sol.fun @ sol.fun) / max(n - len(free), 1)
        _, sv, vt = np.linalg.svd(sol.jac, full_matrices=False)
        std = np.full(len(prior), np.nan)
        drop: tuple[int, str] | None = None
        if sv.min() <= sv.max() * 1e-10:
            # A direction the data does not bound at all: the coefficient that moves most
            # along it is held (e.g. a time constant with no thrust change to time).
            cov = np.full((len(free), len(free)), np.inf)
            std[free] = np.inf
            i = free[int(np.argmax(np.abs(vt[-1])))]
            drop = (i, f"not excited by this flight ({why[COEFFICIENTS[i]]}; unbounded)")
        else:
            cov = (vt.T / sv**2) @ vt * sigma2
            std[free] = np.sqrt(np.abs(np.diag(cov)))
        for i in free if drop is None else ():
            if not (math.isfinite(std[i]) and std[i] <= MAX_RELATIVE_ERROR * abs(p[i])):
                rel = (
                    "unbounded"
                    if not math.isfinite(std[i])
                    else f"+/- {100 * std[i] / max(abs(p[i]), 1e-12):.0f} %"
                )
                drop = (i, f"not excited by this flight ({why[COEFFICIENTS[i]]}; {rel})")
                break
        if drop is None and np.all(np.isfinite(cov)):
            d = np.sqrt(np.diag(cov))
            corr = cov / np.outer(d, d)
            for j1 in range(len(free)):
                for j2 in range(j1 + 1, len(free)):
                    if abs(corr[j1, j2]) > MAX_CORRELATION:
                        i1, i2 = free[j1], free[j2]
                        drop = (
                            i2,
                            f"not excited by this flight: cannot be told from "
                            f"{COEFFICIENTS[i1]} (correlation {corr[j1, j2]:.2f})",
                        )
                        break
                if drop is not None:
                    break
        if drop is None:
            break
        free.remove(drop[0])
        not_excited[COEFFICIENTS[drop[0]]] = drop[1]
        p[drop[0]] = prior[drop[0]]
        start = p.copy()
        if COEFFICIENTS.index("thrust_time_constant_s") in free:
            start[-1] = max(p[-1], _TAU_START_S)
    values = dict(zip(COEFFICIENTS, (float(v) for v in p), strict=True))
    errors = dict(zip(COEFFICIENTS, (float(v) for v in std), strict=True))
    r = residuals(p)
    rms = (
        float(np.sqrt(np.mean((r[: len(al)] * scale[0]) ** 2))),
        float(np.sqrt(np.mean((r[len(al) :] * scale[1]) ** 2))),
    )
    changes: dict[str, float] = {}
    if "CL0" not in not_excited:
        changes["CL0"] = values["CL0"]
    if "CL_alpha_per_rad" not in not_excited:
        changes["CL_alpha_per_rad"] = values["CL_alpha_per_rad"]
    if "CD0" not in not_excited:
        changes["CD0"] = values["CD0"]
    if "k_induced" not in not_excited and values["k_induced"] > 0.0:
        # k = 1 / (pi e AR): the Oswald efficiency the fitted induced drag implies.
        e = 1.0 / (math.pi * a.aspect_ratio * values["k_induced"])
        if 0.3 <= e <= 1.0:
            changes["oswald_efficiency"] = e
    aero = dataclasses.replace(a, **changes)
    airframe = dataclasses.replace(base, aero=aero, source=None)
    if "thrust_scale" not in not_excited:
        s = values["thrust_scale"]
        aero = dataclasses.replace(aero, thrust_max_n=a.thrust_max_n * s)
        airframe = _scaled_thrust(dataclasses.replace(airframe, aero=aero), s)
    return FitResult(
        values=values,
        std_errors=errors,
        not_excited=not_excited,
        rms_residual_n=rms,
        samples=int(keep.sum()),
        alpha_range_rad=(float(al.min()), float(al.max())),
        thrust_range_n=(float(th.min()), float(th.max())),
        airframe=airframe,
    )


def _hold_nan(x: np.ndarray) -> np.ndarray:
    """``x`` with each NaN replaced by the last finite value before it (the first finite
    value for a leading run); all zeros if none is finite."""
    finite = np.isfinite(x)
    if finite.all():
        return x
    if not finite.any():
        return np.zeros_like(x)
    idx = np.where(finite, np.arange(len(x)), 0)
    np.maximum.accumulate(idx, out=idx)
    out = x[idx]
    out[: int(np.argmax(finite))] = x[int(np.argmax(finite))]
    return out


def _scaled_thrust(airframe: Airframe, s: float) -> Airframe:
    """The airframe with its PX4 mapping scaled: the same throttle gives ``s`` times the
    thrust the log assumed."""
    from .thrust import LinearThrustMap, TableThrustMap

    m = airframe.px4_thrust
    mapping: LinearThrustMap | TableThrustMap
    if isinstance(m, TableThrustMap):
        mapping = TableThrustMap(m.throttle, tuple(s * t for t in m.thrust_n))
    else:
        mapping = LinearThrustMap(s * m.max_thrust_n)
    table = tuple((v, s * t) for v, t in airframe.thrust_table)
    return dataclasses.replace(airframe, px4_thrust=mapping, thrust_table=table)
