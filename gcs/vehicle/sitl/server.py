"""The simulated PX4 on a UDP port: the loop that ties simulation, commands and telemetry
to one MAVLink endpoint, and ``gcs sitl``'s entry point.

Three threads meet here, under one lock: the simulation loop (steps the aircraft, polls
the mission server, sends telemetry), the endpoint's receive thread (commands,
setpoints, mission messages) and callers reading the state.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from typing import Protocol, runtime_checkable

import numpy as np

from gcs.aircraft.airframe import Airframe
from gcs.aircraft.thrust import LinearThrustMap, ThrustMap
from gcs.core.vehicle import Vehicle, VehicleState
from gcs.core.wind import Wind
from gcs.core.wind import parse_wind as parse_wind_text
from gcs.mavlink.connection import MultiUdpTransport, UdpInTransport
from gcs.mavlink.endpoint import MavlinkEndpoint, Message, mavlink
from gcs.mavlink.mission_protocol import MissionServer
from gcs.mavlink.params import decode_param, encode_param
from gcs.mavlink.px4 import Px4Mode
from gcs.mission import Home, MavMissionItem
from gcs.vehicle.hold import LoiterTarget
from gcs.vehicle.registry import make_vehicle

from .commander import Commander
from .commands import CommandHandlers, setpoint_from
from .params import PX4_DEFAULT_HOME, ParamTable, SitlParams
from .simulation import Simulation
from .telemetry import ENCODERS, Snapshot, TelemetrySchedule, heartbeat_encode

__all__ = ["PX4_SITL_LINKS", "MavlinkSitl", "SitlLink", "default_vehicle", "parse_wind", "run_sitl"]

#: A UDP port the simulated PX4 listens on, and where it sends from boot (or None).
SitlLink = tuple[int, tuple[str, int] | None]

#: PX4 SITL's two links (``px4-rc.mavlink``): the GCS link listens on 18570 and sends to
#: 14550 (QGroundControl), the API link listens on 14580 and sends to 14540 (MAVSDK).
PX4_SITL_LINKS: tuple[SitlLink, ...] = (
    (18570, ("127.0.0.1", 14550)),
    (14580, ("127.0.0.1", 14540)),
)

_log = logging.getLogger(__name__)

# A tick later than this (a loaded machine) is capped instead of jumping the aircraft ahead.
_MAX_TICK_S = 0.1


@runtime_checkable
class _WindSettable(Protocol):
    def set_wind(self, wind_enu_m_s: np.ndarray) -> None: ...


def parse_wind(text: str) -> np.ndarray:
    """``SPEED@FROM_DEG`` (m/s, direction the wind blows from, clockwise from north) to ENU."""
    return parse_wind_text(text).enu_m_s


def default_vehicle(
    home: Home = PX4_DEFAULT_HOME,
    wind_enu_m_s: np.ndarray | None = None,
    airframe: Airframe | None = None,
) -> Vehicle:
    """The JSBSim aircraft when it is available, else the coordinated-flight model.

    Both come from the vehicle registry, so a new kind of vehicle is added there only.
    The wind is the horizontal part of ``wind_enu_m_s``, as an operator gives it.
    """
    wind = None if wind_enu_m_s is None else Wind.from_enu(np.asarray(wind_enu_m_s, dtype=float))
    try:
        return make_vehicle("jsbsim", home, wind, airframe=airframe)
    except ImportError:
        _log.warning("JSBSim vehicle not available: simulating the point-mass model")
        return make_vehicle("pointmass", home, wind, airframe=airframe)


class MavlinkSitl:
    """A simulated PX4 fixed-wing on a UDP port (bound to ``host``, loopback by default).

    Ground stations reach it with ``udpout:127.0.0.1:PORT``; it answers whoever sends to
    it. ``gcs_address`` is also sent to from the start (like PX4 SITL sending to 14550).
    ``vehicle`` is any :class:`~gcs.core.vehicle.Vehicle` whose world origin is
    ``params.home``; the default is :func:`default_vehicle`. ``wind_enu_m_s`` is given
    to the default vehicle, or to an injected one through its ``set_wind``.
    ``port=0`` picks a free port (see :attr:`port`). ``links`` replaces ``port`` and
    ``gcs_address`` with several ports, each sending to its own address from the start
    (:data:`PX4_SITL_LINKS` is PX4 SITL's pair).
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
        links: tuple[SitlLink, ...] | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        if not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed factor must be positive, got {speed}")
        self.params = params or (SitlParams() if airframe is None else SitlParams.of(airframe))
        self.speed = speed
        # The simulated PX4 turns normalised thrust into newtons as the airframe's
        # motor does, so a ground station must send the same airframe's mapping.
        self.thrust_map: ThrustMap = thrust_map or (
            LinearThrustMap() if airframe is None else airframe.thrust_map
        )
        if vehicle is None:
            self.vehicle: Vehicle = default_vehicle(self.params.home, wind_enu_m_s, airframe)
        else:
            self.vehicle = vehicle
        if vehicle is not None and wind_enu_m_s is not None:
            if not isinstance(self.vehicle, _WindSettable):
                raise ValueError(f"{self.vehicle.info.name} has no wind setting")
            self.vehicle.set_wind(np.asarray(wind_enu_m_s, dtype=float))
        if links is None:
            links = ((port, gcs_address),)
        self._transport = MultiUdpTransport(
            [
                UdpInTransport(host, link_port, initial_peers=(push,) if push else ())
                for link_port, push in links
            ]
        )
        p = self.params
        self.endpoint = MavlinkEndpoint(self._transport, p.system_id, p.component_id, name="sitl")
        self.mission = MissionServer(self.endpoint, p.mission_timeouts, statustext=self._statustext)
        self.param_table = ParamTable(p)
        # Guards the simulation, the commander and the telemetry schedule.
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._commander = Commander(p, self.thrust_map, self._statustext, self.param_table)
        self._sim = Simulation(self.vehicle, p, self._commander)
        self._schedule = TelemetrySchedule()
        self._commands = CommandHandlers(
            self._sim, self._schedule, self._statustext, self._set_mission_current_command
        )
        self._last_gcs_heartbeat = -math.inf
        self.endpoint.add_handler(self._on_message)

    # -- lifecycle ---------------------------------------------------------------------

    @property
    def port(self) -> int:
        """The first port listened on."""
        return self._transport.address[1]

    @property
    def ports(self) -> list[int]:
        """Every port listened on."""
        return [t.address[1] for t in self._transport.transports]

    @property
    def connection_string(self) -> str:
        """What a ground station connects with."""
        host, port = self._transport.address
        return f"udpout:{host}:{port}"

    def start(self) -> MavlinkSitl:
        """Reset the aircraft (airborne above home, in Hold) and start serving."""
        with self._lock:
            self._sim.reset()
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
            return self._commander.mode

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._commander.armed

    @property
    def sim_time_s(self) -> float:
        with self._lock:
            return self._sim.sim_s

    @property
    def loiter_target(self) -> LoiterTarget | None:
        with self._lock:
            return self._commander.loiter_target

    @property
    def mode_log(self) -> list[tuple[float, str, str]]:
        """Everything the sim switched modes for, newest last: (sim time, mode, reason)."""
        with self._lock:
            return list(self._commander.mode_log)

    def vehicle_state(self) -> VehicleState:
        """The simulated aircraft's true state (ENU)."""
        with self._lock:
            return self._sim.state

    def set_mission(self, items: list[MavMissionItem]) -> None:
        """Store a mission directly, as if a ground station had uploaded it."""
        self.mission.set_items(items)

    # -- simulation loop ---------------------------------------------------------------

    def _run(self) -> None:
        period = 1.0 / self.params.tick_hz
        last = time.monotonic()
        next_tick = last
        while not self._stop.is_set():
            now = time.monotonic()
            wall_dt = min(now - last, _MAX_TICK_S)
            last = now
            try:
                with self._lock:
                    silent = now - self._last_gcs_heartbeat
                    self._commander.check_datalink_loss(
                        self._sim.state, self._sim.sim_s, silent if math.isfinite(silent) else None
                    )
                    self._sim.advance(wall_dt * self.speed)
                self.mission.poll()
                self._send_telemetry(now)
            except Exception:  # keep serving: a stuck simulator is worse than a glitch
                _log.exception("sitl tick failed")
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay < -0.5:
                next_tick = time.monotonic()
            self._stop.wait(max(0.0, delay))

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
            with self._lock:
                setpoint = setpoint_from(msg, self._sim.state, self._sim.sim_s)
                if setpoint is not None:
                    self._commander.receive_setpoint(setpoint)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_component not in (0, self.params.component_id):
                return  # PX4's commander leaves another component's commands to it
            with self._lock:
                result = self._commands.handle(msg)
            self._ack(msg, result)
        elif kind == "SET_MODE":
            # QGroundControl's mode menu and its RTL and Hold buttons send SET_MODE, not
            # DO_SET_MODE: PX4 runs it as a DO_SET_MODE and acknowledges that command.
            custom = int(msg.custom_mode)
            with self._lock:
                result = self._commands.set_mode(
                    int(msg.base_mode), (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
                )
            self._ack(msg, result, mavlink.MAV_CMD_DO_SET_MODE)
        elif kind.startswith("PARAM_"):
            self._on_param(msg)
        elif kind == "MISSION_SET_CURRENT":
            self._on_set_current(msg)
        else:
            self.mission.handle(msg)

    # -- parameters and the mission's current item -----------------------------------

    def _on_param(self, msg: Message) -> None:
        kind = msg.get_type()
        table = self.param_table
        # PX4's parameter manager answers its own system exactly (not a broadcast), and
        # its own component or all.
        target = (int(getattr(msg, "target_system", -1)), int(getattr(msg, "target_component", -1)))
        if target[0] != self.params.system_id or target[1] not in (0, self.params.component_id):
            return
        with self._lock:
            if kind == "PARAM_REQUEST_LIST":
                names = [d.name for d in table.defs]
            elif kind == "PARAM_REQUEST_READ":
                name = _param_name(msg.param_id)
                index = int(msg.param_index)
                if index >= 0:  # the index decides; the name is not looked at
                    names = [table.defs[index].name] if index < len(table.defs) else []
                else:
                    names = [name] if name in table else []
            elif kind == "PARAM_SET":
                names = self._param_set(
                    _param_name(msg.param_id), float(msg.param_value), int(msg.param_type)
                )
            else:
                return
            values = [(n, table.index(n), table.defs[table.index(n)].param_type) for n in names]
            encoded = [(n, i, t, encode_param(table.value(n), t)) for n, i, t in values]
        mav = self.endpoint.mav
        for name, index, param_type, raw in encoded:
            self.endpoint.send(
                mav.param_value_encode(name.encode(), raw, param_type, len(table.defs), index)
            )

    def _param_set(self, name: str, raw: float, param_type: int) -> list[str]:
        """PARAM_SET as PX4 takes it: the parameters to answer with PARAM_VALUE.

        A name it has not, or a ``param_type`` other than the parameter's (PX4: "param
        types mismatch"; an INT32 sent as REAL32 or the reverse), changes nothing and
        is not answered: PX4's parameter manager logs it on its console and sends
        nothing, so a ground station sees its retries run out.
        """
        table = self.param_table
        if name not in table:
            return []
        wanted = table.defs[table.index(name)].param_type
        if param_type != wanted:
            _log.warning(
                "PARAM_SET %s ignored: sent as %s, it is %s (PX4: param types mismatch)",
                name,
                _param_type_name(param_type),
                _param_type_name(wanted),
            )
            return []
        table.set(name, decode_param(raw, param_type))
        _log.info("parameter %s set to %g", name, table.value(name))
        return [name]

    def _on_set_current(self, msg: Message) -> None:
        """MISSION_SET_CURRENT, to PX4's mission manager: for this system and component
        (or its mission planner, or all) only; answered by MISSION_CURRENT alone."""
        target = (int(msg.target_system), int(msg.target_component))
        if target[0] != self.params.system_id or target[1] not in (
            0,
            self.params.component_id,
            mavlink.MAV_COMP_ID_MISSIONPLANNER,
        ):
            return
        if self.mission.set_current(int(msg.seq)):
            with self._lock:
                self._schedule.request("MISSION_CURRENT")

    def _set_mission_current_command(self, seq: int) -> bool:
        """DO_SET_MISSION_CURRENT (PX4's navigator): False for no such item; told by
        MISSION_CURRENT. Called under the lock."""
        if not self.mission.set_current(seq, from_message=False):
            return False
        self._schedule.request("MISSION_CURRENT")
        return True

    def _ack(self, msg: Message, result: int, command: int | None = None) -> None:
        self.endpoint.send(
            self.endpoint.mav.command_ack_encode(
                msg.command if command is None else command,
                result,
                0,
                0,
                msg.get_srcSystem(),
                msg.get_srcComponent(),
            )
        )

    # -- sending -----------------------------------------------------------------------

    def _statustext(self, severity: int, text: str) -> None:
        self.endpoint.send(self.endpoint.mav.statustext_encode(severity, text[:50].encode()))

    def _send_telemetry(self, now: float) -> None:
        mav = self.endpoint.mav
        with self._lock:
            heartbeat, due = self._schedule.take_due(now)
            messages = (
                [heartbeat_encode(mav, self._commander.mode, self._commander.armed)]
                if heartbeat
                else []
            )
            if due:
                snapshot = Snapshot(
                    self._sim.state,
                    self._sim.sim_s,
                    self.params.home,
                    self._sim.battery_reading(),
                    mission_seq=self.mission.current,
                    mission_count=len(self.mission.items),
                    armed=self._commander.armed,
                    throttle_setpoint=self._commander.throttle_setpoint,
                )
                messages.extend(ENCODERS[name](mav, snapshot) for name in due)
        for msg in messages:
            self.endpoint.send(msg)


def _param_type_name(param_type: int) -> str:
    entry = mavlink.enums["MAV_PARAM_TYPE"].get(param_type)
    return entry.name if entry else f"MAV_PARAM_TYPE({param_type})"


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00")


def run_sitl(
    port: int | None = None,
    speed: float = 1.0,
    wind: str | None = None,
    gcs_address: tuple[str, int] | None = None,
    vehicle: Vehicle | None = None,
    stop: threading.Event | None = None,
    home: Home | None = None,
    system_id: int = 1,
    initial_altitude_m: float = 100.0,
    airframe: Airframe | None = None,
) -> None:
    """Serve a simulated PX4 until ``stop`` is set or Ctrl-C: on PX4 SITL's ports
    (:data:`PX4_SITL_LINKS`), or on 127.0.0.1:``port`` (sending to ``gcs_address``)."""
    wind_enu = parse_wind(wind) if wind else None
    params = SitlParams() if airframe is None else SitlParams.of(airframe)
    params = dataclasses.replace(
        params,
        home=home or PX4_DEFAULT_HOME,
        system_id=system_id,
        initial_altitude_m=initial_altitude_m,
    )
    if port is not None:
        links: tuple[SitlLink, ...] = ((port, gcs_address),)
    elif gcs_address is not None:  # PX4 SITL's ports, the GCS link sending elsewhere
        links = ((PX4_SITL_LINKS[0][0], gcs_address), *PX4_SITL_LINKS[1:])
    else:
        links = PX4_SITL_LINKS
    sitl = MavlinkSitl(
        vehicle,
        speed=speed,
        wind_enu_m_s=wind_enu,
        params=params,
        links=links,
        airframe=airframe,
    )
    stop = stop or threading.Event()
    with sitl:
        _log.info(
            "simulated PX4 (%s) on %s, speed x%g",
            sitl.vehicle.info.name,
            sitl.endpoint.transport.description,
            speed,
        )
        try:
            while not stop.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
