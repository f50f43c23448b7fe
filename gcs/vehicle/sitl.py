"""A MAVLink vehicle that behaves like PX4 (fixed-wing) around any simulated Vehicle.

What it does, as PX4 does it (``docs/sitl.md`` lists every known difference):

- HEARTBEAT at 1 Hz: ``MAV_TYPE_FIXED_WING``, ``MAV_AUTOPILOT_PX4``, PX4 custom modes;
- telemetry in NED / FRD and PX4 units (ATTITUDE, ATTITUDE_QUATERNION,
  LOCAL_POSITION_NED, GLOBAL_POSITION_INT, VFR_HUD, WIND_COV, HOME_POSITION, SYS_STATUS,
  BATTERY_STATUS, EXTENDED_SYS_STATE) at rates set by MAV_CMD_SET_MESSAGE_INTERVAL, and
  any of them on MAV_CMD_REQUEST_MESSAGE;
- the vehicle side of the mission protocol (the mission is stored, not flown);
- COMMAND_ACK for every COMMAND_LONG: DO_SET_MODE, COMPONENT_ARM_DISARM,
  SET_MESSAGE_INTERVAL, REQUEST_MESSAGE; anything else is UNSUPPORTED;
- OFFBOARD accepted only while SET_ATTITUDE_TARGET streams (more than 2 Hz); when the
  stream stops for ``COM_OF_LOSS_T`` the vehicle runs ``COM_OBL_RC_ACT`` (Hold:
  AUTO.LOITER around where it was, flown by :class:`~gcs.vehicle.hold.LoiterController`).

The simulated aircraft runs at real time times ``speed``; protocol timers and telemetry
rates run on the wall clock, flight-control timers (offboard loss) on simulated time,
like PX4 in lockstep simulation.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from gcs.aircraft.thrust import LinearThrustMap, ThrustMap
from gcs.core.frames import euler_from_quat_wxyz, ned_from_enu, quat_wxyz_from_euler, wrap_pi
from gcs.core.geodesy import geodetic_from_enu
from gcs.core.vehicle import AttitudeCommand, InitialCondition, Vehicle, VehicleState
from gcs.core.wind import Wind
from gcs.mavlink.connection import UdpInTransport
from gcs.mavlink.endpoint import MavlinkEndpoint, Message, mavlink
from gcs.mavlink.mission_protocol import MissionServer, MissionTimeouts
from gcs.mavlink.px4 import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, Px4Mode
from gcs.mission import Home, MavMissionItem

from .hold import LoiterController, LoiterGains, LoiterTarget

__all__ = [
    "PX4_DEFAULT_HOME",
    "MavlinkSitl",
    "SitlParams",
    "default_vehicle",
    "parse_wind",
    "run_sitl",
]

_log = logging.getLogger(__name__)

#: PX4 SITL's default home (Zurich, PX4_HOME_LAT/LON/ALT).
PX4_DEFAULT_HOME = Home(latitude_deg=47.397742, longitude_deg=8.545594, altitude_amsl_m=488.0)

FORCE_DISARM_MAGIC = 21196

# Streams PX4 starts in its "normal" MAVLink mode (approximately), in Hz.
_DEFAULT_RATES_HZ: dict[str, float] = {
    "ATTITUDE": 15.0,
    "ATTITUDE_QUATERNION": 10.0,
    "LOCAL_POSITION_NED": 1.0,
    "GLOBAL_POSITION_INT": 5.0,
    "VFR_HUD": 4.0,
    "WIND_COV": 0.5,
    "HOME_POSITION": 0.5,
    "SYS_STATUS": 1.0,
    "BATTERY_STATUS": 0.5,
    "EXTENDED_SYS_STATE": 1.0,
}


@runtime_checkable
class _WindSettable(Protocol):
    def set_wind(self, wind_enu_m_s: np.ndarray) -> None: ...


@dataclass(frozen=True)
class SitlParams:
    """The simulated autopilot's parameters (PX4 names where PX4 has one)."""

    system_id: int = 1
    component_id: int = 1
    home: Home = PX4_DEFAULT_HOME
    # Starts airborne above home, heading north at cruise, in Hold.
    initial_altitude_m: float = 100.0
    cruise_airspeed_m_s: float = 14.0  # FW_AIRSPD_TRIM
    com_of_loss_t_s: float = 1.0  # COM_OF_LOSS_T
    com_obl_rc_act: Px4Mode = Px4Mode.AUTO_LOITER  # COM_OBL_RC_ACT (Hold)
    offboard_min_rate_hz: float = 2.0  # PX4 wants the setpoint stream above 2 Hz
    nav_loiter_rad_m: float = 80.0  # NAV_LOITER_RAD
    rtl_return_alt_m: float = 60.0  # RTL_RETURN_ALT (above home)
    tick_hz: float = 100.0  # wall-clock rate of the simulation loop (a GCS controls at 100 Hz)
    max_step_s: float = 1.0 / 120.0  # largest simulated step handed to the vehicle
    battery_capacity_mah: float = 2200.0
    loiter_gains: LoiterGains = field(default_factory=LoiterGains)
    mission_timeouts: MissionTimeouts = field(default_factory=MissionTimeouts)


@dataclass(frozen=True)
class _Setpoint:
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    throttle: float | None
    received_sim_s: float


def parse_wind(text: str) -> np.ndarray:
    """``SPEED@FROM_DEG`` (m/s, direction the wind blows from, clockwise from north) to ENU."""
    from gcs.core.wind import parse_wind as parse

    return parse(text).enu_m_s


def default_vehicle(
    home: Home = PX4_DEFAULT_HOME, wind_enu_m_s: np.ndarray | None = None
) -> Vehicle:
    """The JSBSim aircraft when it is available, else the coordinated-flight model."""
    wind = np.zeros(3) if wind_enu_m_s is None else np.asarray(wind_enu_m_s, dtype=float)
    try:
        from gcs.vehicle.jsbsim_vehicle import JsbsimVehicle
    except ImportError:
        _log.warning("JSBSim vehicle not available: simulating the point-mass model")
        from gcs.vehicle.pointmass import PointMassVehicle

        return PointMassVehicle(wind_enu_m_s=wind)
    # JSBSim takes the meteorological direction: where the wind blows from.
    steady = Wind.from_enu(wind)
    return JsbsimVehicle(
        (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m),
        wind_speed_m_s=steady.speed_m_s,
        wind_from_deg=steady.from_deg,
    )


class MavlinkSitl:
    """A simulated PX4 fixed-wing on a UDP port (bound to ``host``, loopback by default).

    Ground stations reach it with ``udpout:127.0.0.1:PORT``; it answers whoever sends to
    it. ``gcs_address`` is also sent to from the start (like PX4 SITL sending to 14550).
    ``vehicle`` is any :class:`~gcs.core.vehicle.Vehicle` whose world origin is
    ``params.home``; the default is :func:`default_vehicle`. ``wind_enu_m_s`` is given
    to the default vehicle, or to an injected one through its ``set_wind``.
    ``port=0`` picks a free port (see :attr:`port`).
    """

    def __init__(
        self,
        vehicle: Vehicle | None = None,
        *,
        port: int = 14560,
        host: str = "127.0.0.1",
        gcs_address: tuple[str, int] | None = None,
        speed: float = 1.0,
        params: SitlParams | None = None,
        thrust_map: ThrustMap | None = None,
        wind_enu_m_s: np.ndarray | None = None,
    ) -> None:
        if not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed factor must be positive, got {speed}")
        self.params = params or SitlParams()
        self.speed = speed
        self.thrust_map: ThrustMap = thrust_map or LinearThrustMap()
        if vehicle is None:
            self.vehicle: Vehicle = default_vehicle(self.params.home, wind_enu_m_s)
        else:
            self.vehicle = vehicle
        if vehicle is not None and wind_enu_m_s is not None:
            if not isinstance(self.vehicle, _WindSettable):
                raise ValueError(f"{self.vehicle.info.name} has no wind setting")
            self.vehicle.set_wind(np.asarray(wind_enu_m_s, dtype=float))
        self._transport = UdpInTransport(host, port, initial_peer=gcs_address)
        p = self.params
        self.endpoint = MavlinkEndpoint(self._transport, p.system_id, p.component_id, name="sitl")
        self.mission = MissionServer(self.endpoint, p.mission_timeouts)
        self._lock = threading.RLock()
        self._loiter = LoiterController(p.loiter_gains)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._boot_wall = time.monotonic()
        # Simulation state (guarded by _lock).
        self._sim_s = 0.0
        self._state: VehicleState | None = None
        self._mode = Px4Mode.AUTO_LOITER
        self._armed = True
        self._target: LoiterTarget | None = None
        self._setpoint: _Setpoint | None = None
        self._setpoint_times: deque[float] = deque(maxlen=200)
        self._consumed_mah = 0.0
        self._last_gcs_heartbeat = -math.inf
        # Telemetry: interval (s) per message name, next due time (wall clock).
        self._intervals_s: dict[str, float] = {k: 1.0 / v for k, v in _DEFAULT_RATES_HZ.items()}
        self._due: dict[str, float] = {}
        self._requested: deque[str] = deque()
        self._next_heartbeat = 0.0
        #: Everything the sim switched modes for, newest last: (sim time, mode, reason).
        self.mode_log: list[tuple[float, str, str]] = []
        self.endpoint.add_handler(self._on_message)

    # -- lifecycle ---------------------------------------------------------------------

    @property
    def port(self) -> int:
        return self._transport.address[1]

    @property
    def connection_string(self) -> str:
        """What a ground station connects with."""
        host, port = self._transport.address
        return f"udpout:{host}:{port}"

    def start(self) -> MavlinkSitl:
        """Reset the aircraft (airborne above home, in Hold) and start serving."""
        p = self.params
        state = self.vehicle.reset(
            InitialCondition(
                p_enu_m=np.array([0.0, 0.0, p.initial_altitude_m]),
                v_enu_m_s=np.array([0.0, p.cruise_airspeed_m_s, 0.0]),
            )
        )
        with self._lock:
            self._state = state
            self._sim_s = 0.0
            self._enter_hold(Px4Mode.AUTO_LOITER, "start")
        self.endpoint.start()
        self._thread = threading.Thread(target=self._run, name="sitl-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.endpoint.close()

    def __enter__(self) -> MavlinkSitl:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- what tests and the CLI look at -----------------------------------------------

    @property
    def mode(self) -> Px4Mode:
        with self._lock:
            return self._mode

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._armed

    @property
    def sim_time_s(self) -> float:
        with self._lock:
            return self._sim_s

    @property
    def loiter_target(self) -> LoiterTarget | None:
        with self._lock:
            return self._target if self._mode is not Px4Mode.OFFBOARD else None

    def vehicle_state(self) -> VehicleState:
        """The simulated aircraft's true state (ENU)."""
        with self._lock:
            assert self._state is not None, "start() first"
            return self._state

    def set_mission(self, items: list[MavMissionItem]) -> None:
        """Store a mission directly, as if a ground station had uploaded it."""
        self.mission.set_items(items)

    # -- simulation loop ---------------------------------------------------------------

    def _run(self) -> None:
        p = self.params
        period = 1.0 / p.tick_hz
        last = time.monotonic()
        next_tick = last
        while not self._stop.is_set():
            now = time.monotonic()
            # Cap a late tick (a loaded machine) instead of jumping the aircraft far ahead.
            wall_dt = min(now - last, 0.1)
            last = now
            try:
                with self._lock:
                    self._advance(wall_dt * self.speed)
                self.mission.poll()
                self._send_telemetry(now)
            except Exception:  # keep serving: a stuck simulator is worse than a glitch
                _log.exception("sitl tick failed")
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay < -0.5:
                next_tick = time.monotonic()
            self._stop.wait(max(0.0, delay))

    def _advance(self, sim_dt_s: float) -> None:
        if sim_dt_s <= 0.0:
            return
        steps = max(1, math.ceil(sim_dt_s / self.params.max_step_s - 1e-9))
        h = sim_dt_s / steps
        for _ in range(steps):
            self._check_offboard_loss()
            command = self._command(h)
            self.vehicle.send(command)
            self._state = self.vehicle.step(h)
            self._sim_s += h
            self._consumed_mah += self._current_a() * h / 3.6

    def _check_offboard_loss(self) -> None:
        if self._mode is not Px4Mode.OFFBOARD:
            return
        last = self._setpoint.received_sim_s if self._setpoint else -math.inf
        if self._sim_s - last > self.params.com_of_loss_t_s:
            action = self.params.com_obl_rc_act
            self._enter_hold(action, "offboard setpoints lost")
            what = "Return" if action is Px4Mode.AUTO_RTL else "Hold"
            self._statustext(
                mavlink.MAV_SEVERITY_WARNING, f"Failsafe: offboard lost, switching to {what}"
            )

    def _command(self, dt_s: float) -> AttitudeCommand:
        state = self._state
        assert state is not None
        if not self._armed:
            return AttitudeCommand(state.t_s, 0.0, 0.0, 0.0, 0.0, 0.0)
        if self._mode is Px4Mode.OFFBOARD and self._setpoint is not None:
            sp = self._setpoint
            throttle = sp.throttle if sp.throttle is not None else state.throttle
            return AttitudeCommand(
                t_s=state.t_s,
                roll_rad=sp.roll_rad,
                pitch_rad=sp.pitch_rad,
                roll_rate_rad_s=sp.roll_rate_rad_s,
                pitch_rate_rad_s=sp.pitch_rate_rad_s,
                thrust_n=self.thrust_map.thrust_from_throttle(throttle),
                yaw_rad=sp.yaw_rad,
            )
        assert self._target is not None
        return self._loiter.command(state, self._target, dt_s)

    def _enter_hold(self, mode: Px4Mode, reason: str) -> None:
        """Hold (circle where the aircraft is) or Return (circle over home)."""
        assert self._state is not None
        p = self.params
        east, north, up = (float(c) for c in self._state.p_enu_m)
        if mode is Px4Mode.AUTO_RTL:
            centre, altitude = (0.0, 0.0), max(up, p.rtl_return_alt_m)
        else:
            centre, altitude = (east, north), up
        self._target = LoiterTarget(
            centre, p.nav_loiter_rad_m, True, altitude, p.cruise_airspeed_m_s
        )
        self._loiter.reset()
        self._set_mode(mode, reason)

    def _set_mode(self, mode: Px4Mode, reason: str) -> None:
        if mode is not self._mode or not self.mode_log:
            self.mode_log.append((self._sim_s, mode.value, reason))
            _log.info("mode %s (%s)", mode.value, reason)
        self._mode = mode

    def _offboard_signal_ok(self) -> bool:
        """PX4's offboard availability: a setpoint stream faster than the minimum rate."""
        p = self.params
        window = 1.0
        recent = [t for t in self._setpoint_times if self._sim_s - t <= window]
        fresh = bool(recent) and self._sim_s - recent[-1] <= p.com_of_loss_t_s
        return fresh and len(recent) > p.offboard_min_rate_hz * window

    def _current_a(self) -> float:
        throttle = self._state.throttle if self._state is not None else 0.0
        return 0.5 + 12.0 * max(0.0, throttle) ** 1.5 if self._armed else 0.1

    # -- receiving ---------------------------------------------------------------------

    def _on_message(self, msg: Message) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS:
                with self._lock:
                    self._last_gcs_heartbeat = time.monotonic()
            return
        if getattr(msg, "target_system", self.params.system_id) not in (0, self.params.system_id):
            return
        if kind == "SET_ATTITUDE_TARGET":
            self._on_attitude_target(msg)
        elif kind == "COMMAND_LONG":
            self._on_command(msg)
        elif kind == "COMMAND_INT":
            self._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED)
        else:
            self.mission.handle(msg)

    def _on_attitude_target(self, msg: Message) -> None:
        mask = int(msg.type_mask)
        with self._lock:
            state = self._state
            assert state is not None
            if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
                roll, pitch, yaw = state.roll_rad, state.pitch_rad, state.yaw_rad
            else:
                try:
                    roll, pitch, yaw = euler_from_quat_wxyz(np.array(msg.q, dtype=float))
                except ValueError:
                    return  # a zero quaternion is no setpoint; PX4 drops it as well
            p_ff = (
                0.0
                if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                else msg.body_roll_rate
            )
            q_ff = (
                0.0
                if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                else msg.body_pitch_rate
            )
            throttle = (
                None if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE else msg.thrust
            )
            values = (roll, pitch, p_ff, q_ff) + ((throttle,) if throttle is not None else ())
            if not all(math.isfinite(v) for v in values):
                return
            self._setpoint = _Setpoint(
                roll, pitch, yaw, float(p_ff), float(q_ff),
                None if throttle is None else float(throttle), self._sim_s,
            )  # fmt: skip
            self._setpoint_times.append(self._sim_s)

    def _ack(self, msg: Message, result: int) -> None:
        self.endpoint.send(
            self.endpoint.mav.command_ack_encode(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _on_command(self, msg: Message) -> None:
        command = int(msg.command)
        handlers: dict[int, Callable[[Message], int]] = {
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
        }
        handler = handlers.get(command)
        result = handler(msg) if handler else mavlink.MAV_RESULT_UNSUPPORTED
        self._ack(msg, result)

    def _cmd_set_mode(self, msg: Message) -> int:
        if not int(msg.param1) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_UNSUPPORTED  # only PX4 custom modes are simulated
        main, sub = int(msg.param2), int(msg.param3)
        mode = next((m for m in Px4Mode if (m.main_mode, m.sub_mode) == (main, sub)), None)
        if mode is None and main != 4:
            mode = next((m for m in Px4Mode if m.main_mode == main), None)
        with self._lock:
            if mode is Px4Mode.OFFBOARD:
                if not self._offboard_signal_ok():
                    self._statustext(
                        mavlink.MAV_SEVERITY_CRITICAL,
                        "Switching to Offboard is currently not available",
                    )
                    return mavlink.MAV_RESULT_DENIED
                self._set_mode(Px4Mode.OFFBOARD, "commanded")
                return mavlink.MAV_RESULT_ACCEPTED
            if mode in (Px4Mode.AUTO_LOITER, Px4Mode.AUTO_RTL):
                if mode is not self._mode:
                    self._enter_hold(mode, "commanded")
                return mavlink.MAV_RESULT_ACCEPTED
            if mode in (
                Px4Mode.MANUAL, Px4Mode.STABILIZED, Px4Mode.ALTCTL, Px4Mode.POSCTL, Px4Mode.ACRO,
            ):  # fmt: skip
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "No manual control input")
                return mavlink.MAV_RESULT_DENIED
            name = mode.value if mode else f"main {main} sub {sub}"
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, f"{name} is not simulated")
            return mavlink.MAV_RESULT_DENIED

    def _cmd_arm(self, msg: Message) -> int:
        arm = msg.param1 >= 0.5
        forced = round(msg.param2) == FORCE_DISARM_MAGIC
        with self._lock:
            if arm:
                self._armed = True
                return mavlink.MAV_RESULT_ACCEPTED
            if not forced:
                # The aircraft is always airborne here; PX4 refuses to disarm in the air.
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
                return mavlink.MAV_RESULT_DENIED
            self._armed = False
            return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_message_interval(self, msg: Message) -> int:
        name = _message_name(int(msg.param1))
        if name not in _DEFAULT_RATES_HZ:
            return mavlink.MAV_RESULT_DENIED
        interval_us = float(msg.param2)
        with self._lock:
            if interval_us == 0.0:
                self._intervals_s[name] = 1.0 / _DEFAULT_RATES_HZ[name]
            elif interval_us < 0.0:
                self._intervals_s.pop(name, None)
            else:
                # PX4 caps stream rates by the link's bandwidth; loopback has plenty.
                self._intervals_s[name] = max(interval_us * 1e-6, 0.002)
            self._due.pop(name, None)
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_request_message(self, msg: Message) -> int:
        name = _message_name(int(msg.param1))
        if name not in _DEFAULT_RATES_HZ:
            return mavlink.MAV_RESULT_DENIED
        with self._lock:
            self._requested.append(name)
        return mavlink.MAV_RESULT_ACCEPTED

    # -- sending -----------------------------------------------------------------------

    def _statustext(self, severity: int, text: str) -> None:
        self.endpoint.send(self.endpoint.mav.statustext_encode(severity, text[:50].encode()))

    def _send_telemetry(self, now: float) -> None:
        with self._lock:
            due = [name for name, t in self._intervals_s.items() if now >= self._due.get(name, 0.0)]
            for name in due:
                previous = self._due.get(name, now)
                # Keep the cadence (no drift) but never try to catch up a backlog.
                self._due[name] = max(previous + self._intervals_s[name], now)
            due.extend(self._requested)
            self._requested.clear()
            heartbeat = now >= self._next_heartbeat
            if heartbeat:
                self._next_heartbeat = max(self._next_heartbeat + 1.0, now)
            messages = [self._heartbeat()] if heartbeat else []
            messages.extend(self._build(name) for name in due)
        for msg in messages:
            self.endpoint.send(msg)

    def _heartbeat(self) -> Message:
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self._armed:
            base |= MAV_MODE_FLAG_SAFETY_ARMED
        # PX4 sets these for its autonomous modes (commander's get_mavlink_mode_state).
        base |= (
            mavlink.MAV_MODE_FLAG_AUTO_ENABLED
            | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        status = mavlink.MAV_STATE_ACTIVE if self._armed else mavlink.MAV_STATE_STANDBY
        return self.endpoint.mav.heartbeat_encode(
            mavlink.MAV_TYPE_FIXED_WING,
            mavlink.MAV_AUTOPILOT_PX4,
            base,
            self._mode.custom_mode,
            status,
        )

    def _build(self, name: str) -> Message:
        s = self._state
        assert s is not None
        mav = self.endpoint.mav
        p = self.params
        boot_ms = int(self._sim_s * 1000.0) & 0xFFFFFFFF
        usec = int(self._sim_s * 1e6)
        p_ned = ned_from_enu(np.asarray(s.p_enu_m))
        v_ned = ned_from_enu(np.asarray(s.v_enu_m_s))
        rates = [float(c) for c in np.asarray(s.omega_frd_rad_s).reshape(3)]
        if name == "ATTITUDE":
            return mav.attitude_encode(boot_ms, s.roll_rad, s.pitch_rad, wrap_pi(s.yaw_rad), *rates)
        if name == "ATTITUDE_QUATERNION":
            q = quat_wxyz_from_euler(s.roll_rad, s.pitch_rad, s.yaw_rad)
            return mav.attitude_quaternion_encode(boot_ms, *(float(c) for c in q), *rates)
        if name == "LOCAL_POSITION_NED":
            return mav.local_position_ned_encode(boot_ms, *map(float, p_ned), *map(float, v_ned))
        alt_amsl = p.home.altitude_amsl_m + float(s.p_enu_m[2])
        if name == "GLOBAL_POSITION_INT":
            lat, lon, alt = geodetic_from_enu(p.home, *(float(c) for c in s.p_enu_m))
            return mav.global_position_int_encode(
                boot_ms,
                round(float(lat) * 1e7),
                round(float(lon) * 1e7),
                round(float(alt) * 1000.0),
                round(float(s.p_enu_m[2]) * 1000.0),
                *(_clip_int16(round(float(v) * 100.0)) for v in v_ned),
                round(math.degrees(s.yaw_rad) % 360.0 * 100.0) % 36000,
            )
        if name == "VFR_HUD":
            return mav.vfr_hud_encode(
                float(s.airspeed_m_s),
                float(math.hypot(v_ned[0], v_ned[1])),
                round(math.degrees(s.yaw_rad)) % 360,
                round(100.0 * min(1.0, max(0.0, s.throttle))),
                alt_amsl,
                float(-v_ned[2]),
            )
        if name == "WIND_COV":
            w = ned_from_enu(np.asarray(s.wind_enu_m_s))
            return mav.wind_cov_encode(usec, *map(float, w), 0.0, 0.0, alt_amsl, 0.0, 0.0)
        if name == "HOME_POSITION":
            h = p.home
            return mav.home_position_encode(
                round(h.latitude_deg * 1e7),
                round(h.longitude_deg * 1e7),
                round(h.altitude_amsl_m * 1000.0),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, usec,
            )  # fmt: skip
        remaining = max(0.0, 1.0 - self._consumed_mah / p.battery_capacity_mah)
        voltage_mv = round(1000.0 * (10.5 + 2.1 * remaining))  # 3S LiPo, 12.6 V full
        current_ca = round(100.0 * self._current_a())
        if name == "SYS_STATUS":
            return mav.sys_status_encode(
                0, 0, 0, 0, voltage_mv, current_ca, round(100 * remaining), 0, 0, 0, 0, 0, 0
            )
        if name == "BATTERY_STATUS":
            voltages = [voltage_mv] + [0xFFFF] * 9
            return mav.battery_status_encode(
                0,
                mavlink.MAV_BATTERY_FUNCTION_ALL,
                mavlink.MAV_BATTERY_TYPE_LIPO,
                0x7FFF,  # temperature unknown
                voltages,
                current_ca,
                round(self._consumed_mah),
                -1,
                round(100 * remaining),
            )
        if name == "EXTENDED_SYS_STATE":
            return mav.extended_sys_state_encode(
                mavlink.MAV_VTOL_STATE_UNDEFINED, mavlink.MAV_LANDED_STATE_IN_AIR
            )
        raise ValueError(f"no builder for {name}")


def _message_name(msg_id: int) -> str:
    for name in _DEFAULT_RATES_HZ:
        if getattr(mavlink, f"MAVLINK_MSG_ID_{name}") == msg_id:
            return name
    return f"MSG_ID_{msg_id}"


def _clip_int16(value: int) -> int:
    return max(-32768, min(32767, value))


def run_sitl(
    port: int = 14560,
    speed: float = 1.0,
    wind: str | None = None,
    gcs_address: tuple[str, int] | None = None,
    vehicle: Vehicle | None = None,
    stop: threading.Event | None = None,
    home: Home | None = None,
) -> None:
    """Serve a simulated PX4 on 127.0.0.1:``port`` until ``stop`` is set or Ctrl-C."""
    wind_enu = parse_wind(wind) if wind else None
    params = SitlParams(home=home) if home is not None else None
    sitl = MavlinkSitl(
        vehicle,
        port=port,
        speed=speed,
        wind_enu_m_s=wind_enu,
        gcs_address=gcs_address,
        params=params,
    )
    stop = stop or threading.Event()
    with sitl:
        _log.info(
            "simulated PX4 (%s) on %s, speed x%g",
            sitl.vehicle.info.name,
            sitl.connection_string,
            speed,
        )
        try:
            while not stop.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
