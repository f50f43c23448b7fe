"""The simulator's own Hold (AUTO.LOITER) controller: circle around a point.

Used by the MAVLink simulator when it leaves OFFBOARD, the way PX4's fixed-wing position
controller takes over in Hold. It speaks only the Vehicle interface's
:class:`AttitudeCommand`, so it flies any simulated vehicle.

Lateral: a circle-following vector field (Beard & McLain, "Small Unmanned Aircraft",
Sec. 10.3, orbit following). The desired course is the tangent of the circle, turned
towards the centre by ``atan(k (d - r) / r)`` when off the circle; the bank command is
the steady-turn bank ``atan(V^2 / (g r))`` plus a proportional course correction.
Longitudinal: pitch holds altitude (PI plus climb-rate damping), thrust holds airspeed
(PI around the trim thrust). Integrators are clamped so a long disturbance cannot wind up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.core.frames import heading_from_enu, wrap_pi
from gcs.core.units import G_M_S2
from gcs.core.vehicle import AttitudeCommand, VehicleState

__all__ = ["LoiterController", "LoiterGains", "LoiterTarget"]


@dataclass(frozen=True)
class LoiterTarget:
    """A circle: centre (ENU, m), radius (m), direction seen from above, altitude (ENU z)."""

    centre_enu_m: tuple[float, float]
    radius_m: float
    clockwise: bool
    altitude_m: float
    airspeed_m_s: float


@dataclass(frozen=True)
class LoiterGains:
    """Gains and limits; the defaults fly a 1.2 kg, 14 m/s aircraft on an 80 m circle."""

    k_orbit: float = 2.0  # how hard the course turns back onto the circle
    k_course: float = 0.8  # rad of bank per rad of course error (turn time constant ~2 s)
    roll_limit_rad: float = math.radians(35.0)
    k_alt: float = 0.03  # rad of pitch per metre of altitude error
    k_alt_i: float = 0.004  # rad per metre-second
    k_climb: float = 0.08  # rad per m/s of climb rate (damping)
    pitch_trim_rad: float = 0.0
    pitch_limit_rad: float = math.radians(15.0)
    trim_thrust_n: float = 2.1  # DESIGN 6: about 2.1 N at 14 m/s
    k_speed: float = 0.6  # N per m/s of airspeed error
    k_speed_i: float = 0.15  # N per m
    max_thrust_n: float = 4.3


class LoiterController:
    """Stateful (integrators) circle tracker. Call :meth:`reset` when the target changes."""

    def __init__(self, gains: LoiterGains | None = None) -> None:
        self.gains = gains or LoiterGains()
        self._alt_integral = 0.0
        self._speed_integral = 0.0

    def reset(self) -> None:
        self._alt_integral = 0.0
        self._speed_integral = 0.0

    def command(self, state: VehicleState, target: LoiterTarget, dt_s: float) -> AttitudeCommand:
        """The attitude and thrust that keep the aircraft on ``target``."""
        g = self.gains
        east, north, up = (float(c) for c in np.asarray(state.p_enu_m).reshape(3))
        v_e, v_n, v_u = (float(c) for c in np.asarray(state.v_enu_m_s).reshape(3))
        rel_e = east - target.centre_enu_m[0]
        rel_n = north - target.centre_enu_m[1]
        distance = math.hypot(rel_e, rel_n)
        radius = max(target.radius_m, 1.0)
        direction = 1.0 if target.clockwise else -1.0
        bearing = heading_from_enu(rel_e, rel_n)  # from the centre
        course_d = bearing + direction * (
            math.pi / 2.0 + math.atan(g.k_orbit * (distance - radius) / radius)
        )
        ground_speed = math.hypot(v_e, v_n)
        course = heading_from_enu(v_e, v_n) if ground_speed > 1.0 else state.yaw_rad
        # Steady-turn bank, faded out far from the circle where the aircraft flies straight in.
        on_circle = max(0.0, 1.0 - abs(distance - radius) / radius)
        bank_ff = direction * math.atan(ground_speed**2 / (G_M_S2 * radius)) * on_circle
        roll = bank_ff + g.k_course * wrap_pi(course_d - course)
        roll = max(-g.roll_limit_rad, min(g.roll_limit_rad, roll))

        alt_error = target.altitude_m - up
        pitch_unclamped = (
            g.pitch_trim_rad + g.k_alt * alt_error + self._alt_integral - g.k_climb * v_u
        )
        pitch = max(-g.pitch_limit_rad, min(g.pitch_limit_rad, pitch_unclamped))
        if pitch == pitch_unclamped:  # freeze the integrator while saturated
            self._alt_integral += g.k_alt_i * alt_error * dt_s
            self._alt_integral = max(-0.15, min(0.15, self._alt_integral))

        speed_error = target.airspeed_m_s - state.airspeed_m_s
        thrust_unclamped = g.trim_thrust_n + g.k_speed * speed_error + self._speed_integral
        thrust = max(0.0, min(g.max_thrust_n, thrust_unclamped))
        if thrust == thrust_unclamped:
            self._speed_integral += g.k_speed_i * speed_error * dt_s
            self._speed_integral = max(-2.0, min(2.0, self._speed_integral))

        return AttitudeCommand(
            t_s=state.t_s,
            roll_rad=roll,
            pitch_rad=pitch,
            roll_rate_rad_s=0.0,
            pitch_rate_rad_s=0.0,
            thrust_n=thrust,
        )
