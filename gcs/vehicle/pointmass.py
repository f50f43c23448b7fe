"""The fast coordinated-flight vehicle (paper Eq. system_dynamics4-5) behind the Vehicle API.

The translational model is the paper's: ``x_dot = V R e1 + w``, ``x_ddot = g + R a_v``,
``R_dot = R hat(w_v)`` with the coordinated-flight rates ``w_vy = -(a_vz + g_vz)/V``,
``w_vz = g_vy/V``. The attitude of the velocity frame is kept as its aerospace Euler
angles: course ``chi`` (from north, clockwise), flight-path angle ``gamma`` and bank
``mu`` about the air-relative velocity; in these angles the model reads

    V_dot = a_vx - g sin(gamma),  gamma_dot = (-a_vz cos(mu) - g cos(gamma)) / V,
    chi_dot = -a_vz sin(mu) / (V cos(gamma)),

the classical point-mass equations. What the paper treats as inputs comes from an inner
loop and the aerodynamics (Sec. II-A, :mod:`gcs.aircraft.aero`):

- bank ``mu`` follows the roll command to first order (time constant ``tau_roll_s``),
  plus the commanded roll rate as feed-forward, as PX4's attitude loop does;
- the body pitch ``theta`` follows the pitch command the same way; the angle of attack is
  the pitch above the flight path, ``alpha = theta - gamma`` (the short-period motion is
  thus included: lift reacts to a pitch change within ``V / (dL/dalpha)``, about 0.1 s);
- the motor thrust follows its command to first order;
- ``a_vx, a_vz`` are the aerodynamic accelerations of that ``alpha``, thrust and airspeed.

Sideslip is zero (coordinated flight), so the reported body yaw is the air-relative course.
A steady wind moves the aircraft over the ground, which is at home's altitude and follows
the Earth's curve below the world frame's plane (:func:`gcs.core.geodesy.ground_drop_m`:
196 m down 50 km out), as JSBSim's does and as the planner's legs do; the aircraft stops
at zero height and reports its height above it. RK4 with sub-steps of at most
``max_step_s``; commands are held over a step (zero-order hold, like a real data link).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.aircraft.aero import AircraftParams, aero_accelerations, trim
from gcs.aircraft.airframe import Airframe
from gcs.core.frames import heading_from_enu, wrap_pi
from gcs.core.geodesy import ground_drop_m
from gcs.core.units import G_M_S2
from gcs.core.vehicle import AttitudeCommand, InitialCondition, VehicleInfo, VehicleState


@dataclass(frozen=True)
class PointMassParams:
    """Inner-loop response, envelope and integration of :class:`PointMassVehicle`."""

    aircraft: AircraftParams = field(default_factory=AircraftParams)
    tau_roll_s: float = 0.3
    tau_pitch_s: float = 0.3
    tau_thrust_s: float = 0.3
    # Share of the commanded body rates fed forward into the angle response (PX4 adds the
    # rate setpoint of its attitude controller; 0 gives a pure first-order lag).
    rate_feedforward: float = 1.0
    # PX4 defaults FW_R_LIM = 50 deg, FW_P_LIM_MAX = 30 deg, FW_P_LIM_MIN = -30 deg.
    roll_limit_rad: float = math.radians(50.0)
    pitch_max_rad: float = math.radians(30.0)
    pitch_min_rad: float = math.radians(-30.0)
    max_step_s: float = 0.01
    # Guards of the model's own singularities (not flight limits): it is not meant for
    # vertical flight or a tail slide.
    min_airspeed_m_s: float = 1.0
    max_flight_path_rad: float = math.radians(80.0)

    @classmethod
    def of(cls, airframe: Airframe) -> PointMassParams:
        """The point mass of an airframe: its aerodynamic model, other fields default."""
        return cls(aircraft=airframe.aero)


# State layout: east, north, up, V, gamma, chi, mu, theta, thrust.
_State = tuple[float, ...]


#: The ground's drop coefficient (1/m) on a sphere of the Earth's mean radius.
_SPHERE_DROP = 0.5 / 6_371_000.0


class PointMassVehicle:
    """Coordinated-flight aircraft with first-order roll, pitch and thrust response.

    Implements :class:`gcs.core.vehicle.Vehicle`.
    """

    def __init__(
        self,
        params: PointMassParams | None = None,
        wind_enu_m_s: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
        home_latitude_deg: float | None = None,
    ) -> None:
        """``home_latitude_deg`` (the world frame's origin) shapes the ground's curve
        (without it, a sphere of the mean radius: the same to 0.5 %)."""
        self.params = params if params is not None else PointMassParams()
        self._drop_e, self._drop_n = (
            ground_drop_m(home_latitude_deg)
            if home_latitude_deg is not None
            else (_SPHERE_DROP, _SPHERE_DROP)
        )
        self._info = VehicleInfo(
            name="pointmass",
            simulated=True,
            description="coordinated-flight point mass with first-order inner loop",
        )
        self.set_wind(wind_enu_m_s)
        self._t_s = 0.0
        self._x: _State = (0.0, 0.0, 0.0, self.params.aircraft.cruise_airspeed_m_s) + (0.0,) * 5
        self._cmd = (0.0, 0.0, 0.0, 0.0, 0.0)  # roll, pitch, p_ff, q_ff, thrust
        self._ff = False
        self.reset(
            InitialCondition(
                p_enu_m=np.zeros(3),
                v_enu_m_s=np.array([0.0, self.params.aircraft.cruise_airspeed_m_s, 0.0]),
            )
        )

    # -- Vehicle protocol -------------------------------------------------------------

    @property
    def info(self) -> VehicleInfo:
        return self._info

    def connect(self) -> None:
        """Nothing to connect: the model lives in this process."""

    def close(self) -> None:
        """Nothing to release."""

    @property
    def wind_enu_m_s(self) -> np.ndarray:
        """Steady wind: the velocity of the air over the ground, ENU, m/s."""
        return np.array(self._wind)

    def set_wind(self, wind_enu_m_s: np.ndarray | tuple[float, float, float]) -> None:
        """Steady wind (the velocity of the air over the ground), ENU, m/s."""
        w = np.asarray(wind_enu_m_s, dtype=float).reshape(3)
        if not np.all(np.isfinite(w)):
            raise ValueError("wind must be finite")
        self._wind = (float(w[0]), float(w[1]), float(w[2]))

    def reset(self, initial: InitialCondition) -> VehicleState:
        """Start in trimmed coordinated flight at the given ground velocity and bank."""
        par = self.params
        pe, pn, pu = (float(c) for c in np.asarray(initial.p_enu_m, dtype=float).reshape(3))
        ve, vn, vu = (float(c) for c in np.asarray(initial.v_enu_m_s, dtype=float).reshape(3))
        ve, vn, vu = ve - self._wind[0], vn - self._wind[1], vu - self._wind[2]
        speed = max(math.sqrt(ve * ve + vn * vn + vu * vu), par.min_airspeed_m_s)
        gamma = math.asin(max(-1.0, min(1.0, vu / speed)))
        gamma = max(-par.max_flight_path_rad, min(par.max_flight_path_rad, gamma))
        chi = heading_from_enu(ve, vn) if ve * ve + vn * vn > 0.0 else 0.0
        roll0 = float(initial.roll_rad) if math.isfinite(initial.roll_rad) else 0.0
        mu = max(-par.roll_limit_rad, min(par.roll_limit_rad, roll0))
        tr = trim(par.aircraft, speed, gamma, mu)
        theta = gamma + tr.alpha_rad
        self._t_s = 0.0
        self._x = (pe, pn, pu, speed, gamma, chi, mu, theta, tr.thrust_n)
        # Hold the trim, including its body rates: a steady turn pitches about body y
        # (and rolls about body x when it climbs). Rates of the held attitude, no ff:
        self._cmd = (mu, theta, 0.0, 0.0, tr.thrust_n)
        self._ff = False
        p_trim, q_trim, _ = self._rates(self._x)
        self._cmd = (mu, theta, p_trim, q_trim, tr.thrust_n)
        self._ff = True
        return self.state()

    def send(self, command: AttitudeCommand) -> None:
        """Hold a command until the next one; limits as PX4 applies them, NaN ignored."""
        par = self.params
        old = self._cmd

        def pick(value: float, fallback: float) -> float:
            return float(value) if math.isfinite(value) else fallback

        roll = max(-par.roll_limit_rad, min(par.roll_limit_rad, pick(command.roll_rad, old[0])))
        pitch = max(par.pitch_min_rad, min(par.pitch_max_rad, pick(command.pitch_rad, old[1])))
        # Body rates are feed-forward; a command without finite rates gets none.
        self._ff = math.isfinite(command.roll_rate_rad_s) and math.isfinite(
            command.pitch_rate_rad_s
        )
        p_ff = float(command.roll_rate_rad_s) if self._ff else 0.0
        q_ff = float(command.pitch_rate_rad_s) if self._ff else 0.0
        thrust = max(0.0, min(par.aircraft.thrust_max_n, pick(command.thrust_n, old[4])))
        self._cmd = (roll, pitch, p_ff, q_ff, thrust)

    def step(self, dt_s: float) -> VehicleState:
        """Advance ``dt_s`` seconds of simulated time (RK4, sub-stepped)."""
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            return self.state()
        n = max(1, math.ceil(dt_s / self.params.max_step_s - 1e-9))
        h = dt_s / n
        x = self._x
        for _ in range(n):
            x = self._rk4(x, h)
        self._x = x
        self._t_s += dt_s
        return self.state()

    def state(self) -> VehicleState:
        pe, pn, pu, V, gamma, chi, mu, theta, thrust = self._x
        cg = math.cos(gamma)
        ve = V * cg * math.sin(chi)
        vn = V * cg * math.cos(chi)
        vu = V * math.sin(gamma)
        w_x, w_y, w_z = self._rates(self._x)
        wind = self._wind
        return VehicleState(
            t_s=self._t_s,
            p_enu_m=np.array([pe, pn, pu]),
            v_enu_m_s=np.array([ve + wind[0], vn + wind[1], vu + wind[2]]),
            roll_rad=mu,
            pitch_rad=theta,
            yaw_rad=chi,
            omega_frd_rad_s=np.array([w_x, w_y, w_z]),
            airspeed_m_s=V,
            wind_enu_m_s=np.array(wind),
            throttle=thrust / self.params.aircraft.thrust_max_n,
            mode="OFFBOARD",
            armed=True,
            height_agl_m=pu - self._ground_up(pe, pn),
        )

    def _ground_up(self, pe: float, pn: float) -> float:
        """The ground's height (m) in the world frame under ``pe``, ``pn``: home's
        altitude, curving away below the frame's plane."""
        return -(self._drop_e * pe * pe + self._drop_n * pn * pn)

    # -- model ------------------------------------------------------------------------

    @property
    def alpha_rad(self) -> float:
        """Current angle of attack (pitch above the flight path)."""
        return self._x[7] - self._x[4]

    @property
    def thrust_n(self) -> float:
        return self._x[8]

    def _accels(self, x: _State) -> tuple[float, float, float]:
        V = max(x[3], self.params.min_airspeed_m_s)
        a_vx, a_vz = aero_accelerations(self.params.aircraft, V, x[7] - x[4], x[8])
        return a_vx, a_vz, V

    def _rates(self, x: _State) -> tuple[float, float, float]:
        """Velocity-frame rates (~ body p, q, r in coordinated flight)."""
        _, a_vz, V = self._accels(x)
        gamma, mu = x[4], x[6]
        cg, sm, cm = math.cos(gamma), math.sin(mu), math.cos(mu)
        w_y = -(a_vz + G_M_S2 * cm * cg) / V
        w_z = G_M_S2 * sm * cg / V
        mu_dot = self._mu_dot(x, V, w_z)
        return mu_dot - math.tan(gamma) * (sm * w_y + cm * w_z), w_y, w_z

    def _mu_dot(self, x: _State, V: float, r: float) -> float:
        par = self.params
        roll_c, _, p_ff, q_ff, _ = self._cmd
        gamma, mu = x[4], x[6]
        lag = wrap_pi(roll_c - mu) / par.tau_roll_s
        if not self._ff:
            return lag
        # Euler-rate form of the commanded body rates, with the yaw rate of turn coordination.
        ff = p_ff + math.tan(gamma) * (math.sin(mu) * q_ff + math.cos(mu) * r)
        return lag + par.rate_feedforward * ff

    def _deriv(self, x: _State) -> _State:
        par = self.params
        _, pitch_c, _, q_ff, thrust_c = self._cmd
        a_vx, a_vz, V = self._accels(x)
        gamma, chi, mu, theta = x[4], x[5], x[6], x[7]
        cg, sg = math.cos(gamma), math.sin(gamma)
        cm, sm = math.cos(mu), math.sin(mu)
        cc, sc = math.cos(chi), math.sin(chi)
        V_dot = a_vx - G_M_S2 * sg
        gamma_dot = (-a_vz * cm - G_M_S2 * cg) / V
        chi_dot = -a_vz * sm / (V * max(cg, 0.05))
        r = G_M_S2 * sm * cg / V
        mu_dot = self._mu_dot(x, V, r)
        theta_dot = (pitch_c - theta) / par.tau_pitch_s
        if self._ff:
            theta_dot += par.rate_feedforward * (cm * q_ff - sm * r)
        thrust_dot = (thrust_c - x[8]) / par.tau_thrust_s
        w = self._wind
        return (
            x[3] * cg * sc + w[0],
            x[3] * cg * cc + w[1],
            x[3] * sg + w[2],
            V_dot,
            gamma_dot,
            chi_dot,
            mu_dot,
            theta_dot,
            thrust_dot,
        )

    def _rk4(self, x: _State, h: float) -> _State:
        k1 = self._deriv(x)
        k2 = self._deriv(tuple(a + 0.5 * h * b for a, b in zip(x, k1, strict=True)))
        k3 = self._deriv(tuple(a + 0.5 * h * b for a, b in zip(x, k2, strict=True)))
        k4 = self._deriv(tuple(a + h * b for a, b in zip(x, k3, strict=True)))
        y = [
            a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
            for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
        ]
        par = self.params
        # Guards of the model's singularities; in flight they never bind.
        y[3] = max(y[3], par.min_airspeed_m_s)
        y[4] = max(-par.max_flight_path_rad, min(par.max_flight_path_rad, y[4]))
        y[5] = wrap_pi(y[5])
        y[6] = wrap_pi(y[6])
        ground = self._ground_up(y[0], y[1])
        if y[2] < ground:
            # The ground: at home's altitude. The model does not roll or slide on it; it
            # stays at zero height, which the flight runner reports as a crash.
            y[2] = ground
            y[4] = max(y[4], 0.0)
        y[8] = max(0.0, min(par.aircraft.thrust_max_n, y[8]))
        return tuple(y)
