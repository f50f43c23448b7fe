"""The one interface every vehicle offers (DESIGN 6), and the capabilities some add.

The flight runner drives a vehicle only through :class:`Vehicle`; it never knows whether
it talks to the JSBSim aircraft, the fast coordinated-flight model or a real PX4. What
only some vehicles can do is a protocol of its own (:class:`OffboardControl`,
:class:`VehicleEvents`, :class:`SessionRecording`), asked for
with ``isinstance``. All vectors are in the world frame W (local ENU, metres, origin at
the mission home) unless a name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class LinkHealth:
    """Link quality as the ground station sees it; simulators report a perfect link."""

    connected: bool = True
    last_heartbeat_age_s: float = 0.0
    messages_per_s: float = 0.0
    loss_fraction: float = 0.0


@dataclass(frozen=True)
class VehicleState:
    """Estimated vehicle state at time ``t_s`` (vehicle clock, seconds).

    Attitude is the aerospace convention: body FRD relative to local NED, Euler ZYX
    (``yaw_rad`` is heading from north, clockwise). ``omega_frd_rad_s`` holds the body
    rates (p, q, r). ``v_enu_m_s`` is the ground velocity; the air-relative velocity is
    ``v_enu_m_s - wind_enu_m_s``.
    """

    t_s: float
    p_enu_m: np.ndarray
    v_enu_m_s: np.ndarray
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    omega_frd_rad_s: np.ndarray
    airspeed_m_s: float
    wind_enu_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    throttle: float = 0.0
    mode: str = "UNKNOWN"
    armed: bool = True
    battery_fraction: float | None = None
    link: LinkHealth = field(default_factory=LinkHealth)
    height_agl_m: float | None = None
    """Height above the ground under the aircraft; None where the vehicle cannot tell (a
    real aircraft without a range finder). Simulators fly over flat ground at home's
    altitude and report it; under 1 m, a simulated aircraft has crashed."""
    ground_contact: bool = False
    """A simulated aircraft's gear or structure touches the ground (JSBSim's contact
    points push on it): crashed too. A light aircraft's centre of gravity (the height
    above) sits more than 1 m over its wheels, so it could roll along the ground at
    cruise speed never under 1 m (a Piper PA-28, 20 s at 48 m/s, reported completed)."""


@dataclass(frozen=True)
class AttitudeCommand:
    """What the flatness controller hands to the vehicle's inner loop (paper u_c).

    ``u_c = [theta_c, phi_c, omega_vx, omega_vy, a_T]``: pitch and roll (aerospace Euler
    angles, as in :class:`VehicleState`), roll and pitch rate feed-forward in rad/s, and
    the thrust demand in newtons (each vehicle maps it to its own throttle).
    """

    t_s: float
    roll_rad: float
    pitch_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    thrust_n: float
    yaw_rad: float | None = None


@dataclass(frozen=True)
class InitialCondition:
    """Where a simulated vehicle starts: airborne at ``p_enu_m`` flying ``v_enu_m_s``."""

    p_enu_m: np.ndarray
    v_enu_m_s: np.ndarray
    roll_rad: float = 0.0


@dataclass(frozen=True)
class VehicleInfo:
    name: str
    simulated: bool
    description: str = ""


@runtime_checkable
class Vehicle(Protocol):
    """State out, commands in, and a lifecycle.

    ``step(dt_s)`` advances a simulated vehicle by ``dt_s`` of simulated time and returns
    its new state; a real vehicle returns its latest estimate without blocking (the runner
    paces real time itself).
    """

    @property
    def info(self) -> VehicleInfo: ...

    def connect(self) -> None: ...

    def close(self) -> None: ...

    def reset(self, initial: InitialCondition) -> VehicleState: ...

    def send(self, command: AttitudeCommand) -> None: ...

    def step(self, dt_s: float) -> VehicleState: ...

    def state(self) -> VehicleState: ...


@runtime_checkable
class OffboardControl(Protocol):
    """A real autopilot the ground station flies by attitude setpoints (PX4 OFFBOARD).

    The runner takes control with ``start_offboard()`` (stream setpoints, then switch mode;
    raises when the autopilot refuses) and, whatever ends the flight, gives it back with
    ``hold()`` (the autopilot's own loiter). Simulators have no autopilot to hand over to
    and do not offer it.
    """

    def start_offboard(self) -> None: ...

    def hold(self) -> None: ...


@runtime_checkable
class OffboardStatus(Protocol):
    """Whether the autopilot is still flying our setpoints (False once PX4 left OFFBOARD:
    its own failsafe, the pilot's switch, a lost link)."""

    @property
    def offboard_active(self) -> bool: ...


@dataclass(frozen=True)
class VehicleEvent:
    """Something the operator should know about a vehicle; ``t_s`` is ``time.monotonic()``.

    Kinds: ``statustext`` (the autopilot's own words, ``detail`` starts with the
    severity: ``CRITICAL: ...``), ``warning`` (e.g. a failsafe that would not end in
    Hold), ``link_lost``, ``link_restored``, ``offboard_lost``, ``command_timeout``,
    ``hold``.
    """

    t_s: float
    kind: str
    detail: str


@runtime_checkable
class VehicleEvents(Protocol):
    """A vehicle that tells events (a PX4's STATUSTEXT, its link's losses)."""

    def events(self) -> list[VehicleEvent]:
        """Events since the last call, oldest first."""
        ...


@runtime_checkable
class SessionRecording(Protocol):
    """A vehicle over a link whose session is recorded (MAVLink: a ``.tlog``)."""

    def record_tlog(self, path: Path) -> None:
        """Write the session's recording to ``path``, from the session's start."""
        ...
