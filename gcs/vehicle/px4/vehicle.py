"""PX4 over MAVLink behind the Vehicle interface (DESIGN 6).

State comes out in the world frame (local ENU around the vehicle's HOME_POSITION, or a
home given by the caller); commands go in as :class:`AttitudeCommand` and leave as
SET_ATTITUDE_TARGET at 50 Hz from this object's own thread. NED and FRD exist only
between this module and the wire (:mod:`gcs.core.frames`).

Safety, in order of what can go wrong:

- OFFBOARD is entered only by :meth:`MavlinkVehicle.start_offboard`, with the setpoint
  stream already running (PX4 refuses OFFBOARD otherwise) and the COMMAND_ACK checked.
- If the caller stops sending commands for ``command_timeout_s`` while in OFFBOARD, the
  aircraft is handed to Hold (AUTO.LOITER) rather than flying the last attitude forever.
- Link loss (no heartbeat for 1.5 s, or a streaming link silent for 1 s) stops the
  stream, so PX4 drops OFFBOARD by itself after COM_OF_LOSS_T and runs its failsafe;
  when the link comes back and the aircraft is still in OFFBOARD, it is put in Hold.
- :meth:`close` and :meth:`abort` put the aircraft in Hold.
- Arming and disarming happen only when asked, arming only with ``confirm=True``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from gcs.aircraft.thrust import LinearThrustMap, ThrustMap
from gcs.core.frames import enu_from_ned, euler_from_quat_wxyz, quat_wxyz_from_euler
from gcs.core.geodesy import enu_from_geodetic
from gcs.core.vehicle import AttitudeCommand, InitialCondition, VehicleInfo, VehicleState
from gcs.mavlink.gcs_link import (
    DEFAULT_TELEMETRY_HZ,
    CommandError,
    GcsLink,
    LinkReport,
    LinkTimeoutError,
    StatusText,
)
from gcs.mavlink.mission_protocol import MissionTimeouts
from gcs.mavlink.px4 import Px4Mode
from gcs.mission import Home, Mission, MissionSettings, from_mav_items, to_mav_items, validate

__all__ = ["MavlinkVehicle", "OffboardError", "VehicleEvent"]

_log = logging.getLogger(__name__)

# SET_ATTITUDE_TARGET: use attitude, roll and pitch rates and thrust; ignore yaw rate
# (a fixed-wing's yaw rate comes from turn coordination).
TYPE_MASK_IGNORE_YAW_RATE = 4


class OffboardError(RuntimeError):
    """OFFBOARD could not be entered (refused, no ack, no link)."""


@dataclass(frozen=True)
class VehicleEvent:
    """Something the operator should know; ``t_s`` is ``time.monotonic()``.

    Kinds: ``link_lost``, ``link_restored``, ``offboard_lost``, ``command_timeout``,
    ``hold``, ``statustext``.
    """

    t_s: float
    kind: str
    detail: str


class MavlinkVehicle:
    """A PX4 aircraft (real, PX4 SITL, or :class:`gcs.vehicle.sitl.MavlinkSitl`).

    ``connection`` is a connection string (``udpin:0.0.0.0:14540``,
    ``udpout:127.0.0.1:14560``, ``/dev/ttyUSB0:57600``...). ``home`` fixes the world
    origin; without it the vehicle's first HOME_POSITION is used and kept (a world
    origin that moved mid-flight would move every planned path with it).
    """

    def __init__(
        self,
        connection: str,
        home: Home | None = None,
        *,
        thrust_map: ThrustMap | None = None,
        setpoint_rate_hz: float = 50.0,
        command_timeout_s: float = 1.0,
        prestream_s: float = 0.5,
        connect_timeout_s: float = 10.0,
        home_timeout_s: float = 5.0,
        trim_thrust_n: float = 2.1,
        telemetry_hz: Mapping[str, float] = DEFAULT_TELEMETRY_HZ,
        mission_settings: MissionSettings | None = None,
        mission_timeouts: MissionTimeouts | None = None,
        heartbeat_timeout_s: float = 1.5,
        message_timeout_s: float = 1.0,
        on_event: Callable[[VehicleEvent], None] | None = None,
    ) -> None:
        self.connection = connection
        self._last_setpoint_sent = -math.inf
        self._given_home = home
        self.thrust_map: ThrustMap = thrust_map or LinearThrustMap()
        self.setpoint_rate_hz = setpoint_rate_hz
        self.command_timeout_s = command_timeout_s
        self.prestream_s = prestream_s
        self.connect_timeout_s = connect_timeout_s
        self.home_timeout_s = home_timeout_s
        self.trim_thrust_n = trim_thrust_n
        self.telemetry_hz = dict(telemetry_hz)
        self.mission_settings = mission_settings
        self._mission_timeouts = mission_timeouts
        self._heartbeat_timeout_s = heartbeat_timeout_s
        self._message_timeout_s = message_timeout_s
        self._on_event = on_event
        self._info = VehicleInfo(
            name="px4", simulated=False, description=f"PX4 over MAVLink ({connection})"
        )
        self._link: GcsLink | None = None
        self._lock = threading.Lock()
        self._home: Home | None = home
        self._command: AttitudeCommand | None = None
        self._command_time = 0.0
        self._streaming = False
        self._offboard_active = False
        self._offboard_since = 0.0
        self._hold_on_reconnect = False
        self._connected = False
        self._events: queue.Queue[VehicleEvent] = queue.Queue(maxsize=1000)
        self._stop = threading.Event()
        self._worker: threading.Thread | None = None
        self._boot = time.monotonic()
        self._holding = threading.Lock()
        #: Why telemetry streams were refused at connect (message name -> reason).
        self.refused_streams: dict[str, str] = {}

    # -- Vehicle protocol ----------------------------------------------------------------

    @property
    def info(self) -> VehicleInfo:
        return self._info

    @property
    def link(self) -> GcsLink:
        if self._link is None:
            raise RuntimeError("not connected: call connect() first")
        return self._link

    @property
    def home(self) -> Home | None:
        """The world origin (given, or the vehicle's first HOME_POSITION)."""
        with self._lock:
            return self._home

    def connect(self) -> None:
        """Open the link, find the vehicle, ask for telemetry, learn home, start the thread."""
        if self._link is not None:
            return
        link = GcsLink(
            self.connection,
            heartbeat_timeout_s=self._heartbeat_timeout_s,
            message_timeout_s=self._message_timeout_s,
            mission_timeouts=self._mission_timeouts,
            on_statustext=self._statustext,
        )
        link.open()
        try:
            vehicle = link.wait_for_vehicle(self.connect_timeout_s)
            if not vehicle.is_px4:
                _log.warning("autopilot %d is not PX4: modes may not map", vehicle.autopilot)
            self.refused_streams = link.request_telemetry(self.telemetry_hz)
            for name, reason in self.refused_streams.items():
                _log.warning("telemetry %s not available: %s", name, reason)
            if self._home is None:
                self._home = self._wait_home(link)
        except BaseException:
            link.close()
            raise
        self._link = link
        self._connected = True
        self._stop.clear()
        self._worker = threading.Thread(target=self._work, name="px4-setpoints", daemon=True)
        self._worker.start()

    def _wait_home(self, link: GcsLink) -> Home | None:
        try:
            link.request_message("HOME_POSITION")
        except CommandError as err:
            _log.warning("HOME_POSITION request refused: %s", err)
        try:
            msg = link.wait_message("HOME_POSITION", self.home_timeout_s)
        except LinkTimeoutError:
            cached = link.latest_message("HOME_POSITION")
            if cached is None:
                _log.warning("no HOME_POSITION yet: positions are local NED until it comes")
                return None
            msg = cached
        return _home_from(msg)

    def close(self) -> None:
        """Hand the aircraft to Hold if we were flying it, then close the link."""
        if self._link is None:
            return
        with self._lock:
            flying = self._offboard_active or self._streaming
        if flying and self.state().link.connected:
            try:
                self.hold()
            except (CommandError, OffboardError) as err:
                _log.error("could not put the aircraft in Hold on close: %s", err)
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=2.0)
        self._link.close()
        self._link = None

    def reset(self, initial: InitialCondition) -> VehicleState:
        """A real aircraft cannot be moved: returns the current state, ignores ``initial``."""
        return self.state()

    def send(self, command: AttitudeCommand) -> None:
        """The attitude, rates and thrust to stream from now on (non-finite: ignored)."""
        values = (
            command.roll_rad,
            command.pitch_rad,
            command.roll_rate_rad_s,
            command.pitch_rate_rad_s,
            command.thrust_n,
        )
        if not all(math.isfinite(v) for v in values) or (
            command.yaw_rad is not None and not math.isfinite(command.yaw_rad)
        ):
            _log.warning("non-finite attitude command ignored: %s", command)
            return
        with self._lock:
            self._command = command
            self._command_time = time.monotonic()
            streaming = self._streaming
        if streaming:
            # Out at once, not at the stream's next tick: the controller's rate and no
            # added latency (the worker only keeps the stream alive between commands).
            self._send_setpoint()

    def step(self, dt_s: float) -> VehicleState:
        """The latest estimate; never blocks (the runner paces real time)."""
        return self.state()

    def state(self) -> VehicleState:
        """The vehicle's latest estimate in the world frame (ENU)."""
        link = self.link
        report = link.report()
        attitude = self._attitude(link)
        t_s, roll, pitch, yaw, omega = attitude
        p_enu, v_enu, t_pos_s = self._position_velocity(link)
        # Position and attitude come in separate messages at their own rates: carry the
        # position forward to the attitude's time (the autopilot's clock, so this also
        # holds behind a simulator running faster than real time). At 14 m/s, 50 ms of
        # staleness is 0.7 m of tracking error.
        if t_pos_s is not None and 0.0 < t_s - t_pos_s < 0.5:
            p_enu = p_enu + v_enu * (t_s - t_pos_s)
        wind = link.latest_message("WIND_COV")
        wind_enu = (
            enu_from_ned(np.array([wind.wind_x, wind.wind_y, wind.wind_z]))
            if wind is not None and all(math.isfinite(v) for v in (wind.wind_x, wind.wind_y))
            else np.zeros(3)
        )
        hud = link.latest_message("VFR_HUD")
        airspeed = (
            float(hud.airspeed) if hud is not None else float(np.linalg.norm(v_enu - wind_enu))
        )
        return VehicleState(
            t_s=t_s,
            p_enu_m=p_enu,
            v_enu_m_s=v_enu,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            omega_frd_rad_s=omega,
            airspeed_m_s=airspeed,
            wind_enu_m_s=wind_enu,
            throttle=float(hud.throttle) / 100.0 if hud is not None else 0.0,
            mode=link.mode,
            armed=link.armed,
            battery_fraction=self._battery(link),
            link=report.health(),
        )

    # -- flying ----------------------------------------------------------------------

    @property
    def offboard_active(self) -> bool:
        """True from an accepted OFFBOARD switch until it is left or lost."""
        with self._lock:
            return self._offboard_active

    @property
    def streaming(self) -> bool:
        with self._lock:
            return self._streaming

    def start_setpoints(self) -> None:
        """Start the 50 Hz SET_ATTITUDE_TARGET stream (without changing mode)."""
        with self._lock:
            self._streaming = True
            self._command_time = time.monotonic()  # the watchdog counts from here

    def stop_setpoints(self) -> None:
        with self._lock:
            self._streaming = False

    def start_offboard(self) -> None:
        """Stream setpoints, then switch to OFFBOARD with the ack checked.

        Raises :class:`OffboardError` (and stops the stream) when PX4 refuses.
        """
        if not self.link.report().connected:
            raise OffboardError("cannot enter OFFBOARD: the link is down")
        self.start_setpoints()
        # PX4 accepts OFFBOARD only once it has seen setpoints for a while.
        time.sleep(self.prestream_s)
        try:
            self.link.set_mode(Px4Mode.OFFBOARD)
        except CommandError as err:
            self.stop_setpoints()
            raise OffboardError(f"PX4 refused OFFBOARD: {err}") from err
        with self._lock:
            self._offboard_active = True
            self._offboard_since = time.monotonic()
            self._hold_on_reconnect = False

    def hold(self) -> None:
        """Hand the aircraft to PX4's Hold (AUTO.LOITER); the stream stops afterwards."""
        with self._holding:
            try:
                self.link.set_mode(Px4Mode.AUTO_LOITER)
            finally:
                # Even when the command failed, stopping the stream makes PX4 leave
                # OFFBOARD by itself after COM_OF_LOSS_T and run its failsafe.
                with self._lock:
                    self._streaming = False
                    self._offboard_active = False
            self._event("hold", "AUTO.LOITER accepted")

    def abort(self) -> None:
        """Stop flying the aircraft from here: Hold."""
        self.hold()

    def return_to_launch(self) -> None:
        """PX4 Return (AUTO.RTL); the stream stops afterwards."""
        try:
            self.link.set_mode(Px4Mode.AUTO_RTL)
        finally:
            with self._lock:
                self._streaming = False
                self._offboard_active = False

    def arm(self, confirm: bool = False) -> None:
        """Arm the motor. Needs ``confirm=True``: a spinning propeller hurts."""
        if not confirm:
            raise ValueError("arm(confirm=True) is required to arm the aircraft")
        self.link.arm()

    def disarm(self, force: bool = False) -> None:
        """Disarm (PX4 refuses in the air unless ``force``, which stops the motor in flight)."""
        self.link.disarm(force=force)

    # -- missions ----------------------------------------------------------------------

    def pull_mission(
        self, settings: MissionSettings | None = None, name: str = "vehicle"
    ) -> Mission:
        """Download the vehicle's mission; :class:`MissionError` names an unflyable item."""
        home = self.home
        if home is None:
            raise RuntimeError("the vehicle has not reported a home position yet")
        items = self.link.mission.download()
        return from_mav_items(items, home, settings or self.mission_settings, name=name)

    def push_mission(self, mission: Mission) -> None:
        """Validate and upload a mission (it replaces the vehicle's mission)."""
        validate(mission)
        home = self.home
        if home is not None:
            east, north, up = enu_from_geodetic(
                home,
                mission.home.latitude_deg,
                mission.home.longitude_deg,
                mission.home.altitude_amsl_m,
            )
            if math.hypot(float(east), float(north)) > 100.0 or abs(float(up)) > 5.0:
                # Relative altitudes are flown above the vehicle's home, not the mission's.
                _log.warning(
                    "mission home is %.0f m away and %.1f m above the vehicle's home",
                    math.hypot(float(east), float(north)),
                    float(up),
                )
        self.link.mission.upload(to_mav_items(mission))

    def clear_mission(self) -> None:
        self.link.mission.clear()

    # -- events ------------------------------------------------------------------------

    def events(self) -> list[VehicleEvent]:
        """Events since the last call, oldest first."""
        out: list[VehicleEvent] = []
        while True:
            try:
                out.append(self._events.get_nowait())
            except queue.Empty:
                return out

    def _event(self, kind: str, detail: str) -> None:
        event = VehicleEvent(time.monotonic(), kind, detail)
        _log.info("%s: %s", kind, detail)
        with contextlib.suppress(queue.Full):  # nobody reads them: drop the newest
            self._events.put_nowait(event)
        if self._on_event is not None:
            self._on_event(event)

    def _statustext(self, text: StatusText) -> None:
        self._event("statustext", f"{text.severity_name}: {text.text}")

    # -- the worker: link watch, watchdog, setpoint stream --------------------------------

    def _work(self) -> None:
        period = 1.0 / self.setpoint_rate_hz
        next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                self._watch(self.link.report())
                if time.monotonic() - self._last_setpoint_sent >= 0.9 * period:
                    self._send_setpoint()
            except Exception:  # the stream must outlive a bad message or a bug in a callback
                _log.exception("setpoint worker")
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay < -0.5:
                next_tick = time.monotonic()
            self._stop.wait(max(0.0, delay))

    def _watch(self, report: LinkReport) -> None:
        now = time.monotonic()
        link = self.link
        hold_reason: str | None = None
        pending: list[tuple[str, str]] = []  # events are raised outside the lock
        with self._lock:
            if self._home is None and (home_msg := link.latest_message("HOME_POSITION")):
                self._home = _home_from(home_msg)
            if self._connected and not report.connected:
                self._connected = False
                lost_offboard = self._offboard_active
                self._streaming = False
                self._offboard_active = False
                self._hold_on_reconnect = lost_offboard
                pending.append(
                    (
                        "link_lost",
                        f"no heartbeat for {report.last_heartbeat_age_s:.1f} s, "
                        f"no message for {report.last_message_age_s:.1f} s",
                    )
                )
                if lost_offboard:
                    pending.append(("offboard_lost", "link lost: setpoint stream stopped"))
            elif not self._connected and report.connected:
                self._connected = True
                pending.append(("link_restored", f"mode {link.mode}"))
                if self._hold_on_reconnect and link.mode == Px4Mode.OFFBOARD.value:
                    hold_reason = "link restored while still in OFFBOARD"
                self._hold_on_reconnect = False
            if self._offboard_active:
                heartbeat = link.latest("HEARTBEAT")
                # Only a heartbeat that came well after the accepted switch tells the truth.
                if (
                    heartbeat is not None
                    and heartbeat[1] - self._offboard_since > 0.3
                    and link.mode != Px4Mode.OFFBOARD.value
                ):
                    self._offboard_active = False
                    self._streaming = False
                    pending.append(("offboard_lost", f"PX4 switched to {link.mode}"))
                elif now - self._command_time > self.command_timeout_s:
                    pending.append(
                        ("command_timeout", f"no command for {self.command_timeout_s:g} s: Hold")
                    )
                    # Stop streaming now: if Hold fails, PX4's own failsafe takes over.
                    self._streaming = False
                    self._offboard_active = False
                    hold_reason = "commands stopped"
        for kind, detail in pending:
            self._event(kind, detail)
        if hold_reason is not None:
            threading.Thread(
                target=self._hold_quietly, args=(hold_reason,), name="px4-hold", daemon=True
            ).start()

    def _hold_quietly(self, reason: str) -> None:
        try:
            self.hold()
        except CommandError as err:
            _log.error("Hold (%s) failed: %s", reason, err)

    def _send_setpoint(self) -> None:
        link = self.link
        vehicle = link.vehicle
        with self._lock:
            if not self._streaming or vehicle is None:
                return
            command = self._command
        if command is None:
            # Until the controller speaks: wings level, trim thrust.
            command = AttitudeCommand(0.0, 0.0, 0.0, 0.0, 0.0, self.trim_thrust_n)
        yaw = command.yaw_rad
        if yaw is None:
            yaw = self._attitude(link)[3]
        q = quat_wxyz_from_euler(command.roll_rad, command.pitch_rad, yaw)
        msg = link.mav.set_attitude_target_encode(
            int((time.monotonic() - self._boot) * 1000.0) & 0xFFFFFFFF,
            vehicle.system_id,
            vehicle.component_id,
            TYPE_MASK_IGNORE_YAW_RATE,
            [float(c) for c in q],
            float(command.roll_rate_rad_s),
            float(command.pitch_rate_rad_s),
            0.0,
            self.thrust_map.throttle_from_thrust(command.thrust_n),
        )
        link.send(msg)
        self._last_setpoint_sent = time.monotonic()

    # -- decoding ----------------------------------------------------------------------

    @staticmethod
    def _attitude(link: GcsLink) -> tuple[float, float, float, float, np.ndarray]:
        """``(t_s, roll, pitch, yaw, omega_frd)`` from the fresher attitude message."""
        quat = link.latest("ATTITUDE_QUATERNION")
        euler = link.latest("ATTITUDE")
        if quat is not None and (euler is None or quat[1] >= euler[1]):
            m = quat[0]
            try:
                roll, pitch, yaw = euler_from_quat_wxyz(np.array([m.q1, m.q2, m.q3, m.q4]))
            except ValueError:
                roll = pitch = yaw = 0.0
        elif euler is not None:
            m = euler[0]
            roll, pitch, yaw = float(m.roll), float(m.pitch), float(m.yaw)
        else:
            return 0.0, 0.0, 0.0, 0.0, np.zeros(3)
        omega = np.array([m.rollspeed, m.pitchspeed, m.yawspeed], dtype=float)
        return m.time_boot_ms / 1000.0, roll, pitch, yaw, omega

    def _position_velocity(self, link: GcsLink) -> tuple[np.ndarray, np.ndarray, float | None]:
        """Position and velocity in ENU, and the autopilot time (s) of the position."""
        home = self.home
        local = link.latest("LOCAL_POSITION_NED")
        glob = link.latest("GLOBAL_POSITION_INT")
        t_pos_s: float | None = None
        if home is not None and glob is not None:
            g = glob[0]
            east, north, up = enu_from_geodetic(home, g.lat / 1e7, g.lon / 1e7, g.alt / 1000.0)
            p_enu = np.array([float(east), float(north), float(up)])
            t_pos_s = g.time_boot_ms / 1000.0
        elif local is not None:
            m = local[0]
            p_enu = enu_from_ned(np.array([m.x, m.y, m.z], dtype=float))
            t_pos_s = m.time_boot_ms / 1000.0
        else:
            p_enu = np.zeros(3)
        # LOCAL_POSITION_NED carries velocity in m/s (GLOBAL_POSITION_INT in cm/s).
        if local is not None and (glob is None or local[1] >= glob[1] - 0.5):
            m = local[0]
            v_enu = enu_from_ned(np.array([m.vx, m.vy, m.vz], dtype=float))
        elif glob is not None:
            g = glob[0]
            v_enu = enu_from_ned(np.array([g.vx, g.vy, g.vz], dtype=float) / 100.0)
        else:
            v_enu = np.zeros(3)
        return p_enu, v_enu, t_pos_s

    @staticmethod
    def _battery(link: GcsLink) -> float | None:
        for name in ("BATTERY_STATUS", "SYS_STATUS"):
            msg = link.latest_message(name)
            if msg is not None and 0 <= msg.battery_remaining <= 100:
                return msg.battery_remaining / 100.0
        return None


def _home_from(msg: object) -> Home:
    return Home(
        latitude_deg=msg.latitude / 1e7,  # type: ignore[attr-defined]
        longitude_deg=msg.longitude / 1e7,  # type: ignore[attr-defined]
        altitude_amsl_m=msg.altitude / 1000.0,  # type: ignore[attr-defined]
    )
