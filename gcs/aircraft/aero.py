"""Lift, drag and thrust of a Bixler-3-class aircraft (paper Sec. II-A, DESIGN 5).

The paper writes the aerodynamic and propulsive accelerations as

    a_L = sigma V^2 S C_L / (2 m) + a_L0,   a_D = sigma V^2 S C_D / (2 m),   a_T = T / m + a_D,
    a_vx = a_T cos(alpha) - a_D,            a_vz = -a_T sin(alpha) - a_L.

Here ``T`` is the thrust in excess of drag, so ``a_T`` is the specific force of the whole
motor thrust along the body x axis, which sits ``alpha`` above the air-relative velocity.
Everything in this module works with the motor thrust ``thrust_n = m a_T`` (what a
vehicle's throttle produces); :func:`excess_thrust_n` gives the paper's ``T``.
With ``thrust_n`` the model reads as the textbook point-mass balance: thrust along the
body axis, drag against the velocity, lift normal to it.

Plain-float functions: the controller calls them every step and numpy scalars would cost
more than the arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from gcs.core.units import G_M_S2

"""Standard gravity (the world frame's gravity is ``[0, 0, -G_M_S2]``, DESIGN 2)."""


@dataclass(frozen=True)
class AircraftParams:
    """Mass, geometry and aerodynamic coefficients of the aircraft.

    Defaults describe a Bixler-3-class electric pusher glider flown at 14 m/s. The derived
    figures (aspect ratio, induced drag factor, alpha range, stall speed) are computed
    once per value: the controller reads them every step.
    """

    # DESIGN 6, trial JSBSim model (1.2 kg); the Bixler 2 wind-tunnel airframe weighed 1.385 kg.
    mass_kg: float = 1.2
    # DESIGN 6: 0.26 m^2 wing, both for the trial model and the Bixler 2 wind-tunnel data.
    wing_area_m2: float = 0.26
    # DESIGN 6: 1.5 m span (Bixler 3 class).
    span_m: float = 1.5
    # DESIGN 6, Bixler 2 wind-tunnel data: CL0 about 0.42.
    CL0: float = 0.42
    # DESIGN 6: 4.5 /rad in the trial model (wind tunnel: about 4.4 /rad).
    CL_alpha_per_rad: float = 4.5
    # Assumed: a typical maximum lift coefficient of a low-Reynolds-number wing; it puts the
    # 1 g stall at about 8.2 m/s, well below the 14 m/s cruise. Beyond it lift is flat.
    CL_max: float = 1.1
    # Assumed: the most negative lift coefficient the controller may ask for (fast descents).
    CL_min: float = -0.3
    # DESIGN 6, trial model: CD0 = 0.06 (the wind tunnel's CD about 0.085 at alpha = 0 includes
    # induced drag at CL0 and a fuselage without the trial model's cleaner layout).
    CD0: float = 0.06
    # Assumed Oswald efficiency of a straight high-aspect-ratio wing (Beard & McLain use 0.9
    # for the Aerosonde; 0.8 is more conservative for a foam airframe). With CD0 = 0.06 it
    # gives L/D of about 5.7 at 14 m/s, as the trial JSBSim model (DESIGN 6).
    oswald_efficiency: float = 0.8
    # Paper's initial lift acceleration a_L0; zero because CL0 already holds the lift at
    # alpha = 0.
    lift_offset_m_s2: float = 0.0
    # DESIGN 6: the trial model needed about 2.1 N at throttle 0.70 at 14 m/s. Propeller thrust
    # grows roughly with the square of the speed of the prop, hence of throttle: full throttle
    # gives about 2.1 / 0.7^2 = 4.3 N at cruise.
    thrust_max_n: float = 4.3
    # ISA sea level; the paper's sigma(x_z). Field altitudes of a few hundred metres change it
    # by a few per cent, which the feedback absorbs.
    air_density_kg_m3: float = 1.225
    # Paper Sec. V: V = 14 m/s.
    cruise_airspeed_m_s: float = 14.0

    @cached_property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.wing_area_m2

    @cached_property
    def induced_drag_factor(self) -> float:
        """``k`` in ``C_D = CD0 + k C_L^2``, ``k = 1 / (pi e AR)``."""
        return 1.0 / (math.pi * self.oswald_efficiency * self.aspect_ratio)

    @cached_property
    def alpha_max_rad(self) -> float:
        """Largest angle of attack of the linear lift range (stall)."""
        return (self.CL_max - self.CL0) / self.CL_alpha_per_rad

    @cached_property
    def alpha_min_rad(self) -> float:
        return (self.CL_min - self.CL0) / self.CL_alpha_per_rad

    @cached_property
    def stall_speed_m_s(self) -> float:
        """1 g stall speed at ``CL_max``."""
        return math.sqrt(
            2.0 * self.mass_kg * G_M_S2 / (self.air_density_kg_m3 * self.wing_area_m2 * self.CL_max)
        )

    def q_accel_m_s2(self, airspeed_m_s: float) -> float:
        """``rho V^2 S / (2 m)``: aerodynamic force per unit coefficient, per unit mass."""
        return (
            self.air_density_kg_m3
            * airspeed_m_s
            * airspeed_m_s
            * self.wing_area_m2
            / (2.0 * self.mass_kg)
        )


@dataclass(frozen=True)
class AeroSolution:
    """Thrust and angle of attack that realise (as far as the limits allow) a demand.

    ``a_vx_m_s2`` and ``a_vz_m_s2`` are what these saturated values really produce
    (the controller feeds them back as anti-windup).
    """

    thrust_n: float
    alpha_rad: float
    a_vx_m_s2: float
    a_vz_m_s2: float
    thrust_saturated: bool
    alpha_saturated: bool


def lift_coefficient(params: AircraftParams, alpha_rad: float) -> float:
    """Linear lift with a flat post-stall plateau (``CL_min <= C_L <= CL_max``)."""
    cl = params.CL0 + params.CL_alpha_per_rad * alpha_rad
    return min(max(cl, params.CL_min), params.CL_max)


def drag_coefficient(params: AircraftParams, cl: float) -> float:
    """Parabolic polar ``C_D = CD0 + C_L^2 / (pi e AR)``."""
    return params.CD0 + params.induced_drag_factor * cl * cl


def aero_accelerations(
    params: AircraftParams, airspeed_m_s: float, alpha_rad: float, thrust_n: float
) -> tuple[float, float]:
    """Forward model: ``(a_vx, a_vz)`` in m/s^2 for a motor thrust and angle of attack.

    Paper Sec. II-A with ``a_T = thrust_n / m`` (see the module docstring).
    """
    q = params.q_accel_m_s2(airspeed_m_s)
    cl = lift_coefficient(params, alpha_rad)
    a_l = q * cl + params.lift_offset_m_s2
    a_d = q * drag_coefficient(params, cl)
    a_t = thrust_n / params.mass_kg
    return a_t * math.cos(alpha_rad) - a_d, -a_t * math.sin(alpha_rad) - a_l


def axial_acceleration_range(
    params: AircraftParams, airspeed_m_s: float, alpha_rad: float
) -> tuple[float, float]:
    """``a_vx`` at zero and at full thrust (:func:`aero_accelerations`' first value for
    ``thrust_n = 0`` and ``thrust_max_n``), the drag computed once."""
    return axial_acceleration_range_core(
        params.q_accel_m_s2(airspeed_m_s),
        params.CL0,
        params.CL_alpha_per_rad,
        params.CL_min,
        params.CL_max,
        params.CD0,
        params.induced_drag_factor,
        params.thrust_max_n,
        params.mass_kg,
        alpha_rad,
    )


def axial_acceleration_range_core(
    q_m_s2: float,
    cl0: float,
    cl_alpha_per_rad: float,
    cl_min: float,
    cl_max: float,
    cd0: float,
    induced_drag_factor: float,
    thrust_max_n: float,
    mass_kg: float,
    alpha_rad: float,
) -> tuple[float, float]:
    """:func:`axial_acceleration_range` on the model's figures as floats (``q_m_s2``:
    :meth:`AircraftParams.q_accel_m_s2` at the airspeed), for compiled kernels."""
    cl = min(max(cl0 + cl_alpha_per_rad * alpha_rad, cl_min), cl_max)
    a_d = q_m_s2 * (cd0 + induced_drag_factor * cl * cl)
    a_t = thrust_max_n / mass_kg
    return 0.0 * math.cos(alpha_rad) - a_d, a_t * math.cos(alpha_rad) - a_d


def excess_thrust_n(
    params: AircraftParams, airspeed_m_s: float, alpha_rad: float, thrust_n: float
) -> float:
    """The paper's ``T`` (thrust minus drag): ``a_T = T / m + a_D``."""
    q = params.q_accel_m_s2(airspeed_m_s)
    a_d = q * drag_coefficient(params, lift_coefficient(params, alpha_rad))
    return thrust_n - params.mass_kg * a_d


def thrust_and_alpha(
    params: AircraftParams,
    a_vx_m_s2: float,
    a_vz_m_s2: float,
    airspeed_m_s: float,
    *,
    min_airspeed_m_s: float = 3.0,
    max_airspeed_m_s: float = 100.0,
    iterations: int = 3,
) -> AeroSolution:
    """Invert Sec. II-A: the thrust (N) and angle of attack (rad) for a desired ``a_v``.

    The lift equation ``-a_vz = a_T sin(alpha) + a_L(alpha)`` is solved for alpha by a
    Newton step per iteration, the axial one for ``a_T = (a_vx + a_D) / cos(alpha)``;
    ``a_T sin(alpha)`` is small, so three passes agree with the exact solution to well
    under 1e-6 rad in the flight envelope. Alpha is held in the linear-lift range and the
    thrust in ``[0, thrust_max_n]``. The airspeed is clamped to
    ``[min_airspeed_m_s, max_airspeed_m_s]`` so the result is finite for any input (NaN
    inputs give ``alpha = 0, T = 0``).
    """
    return AeroSolution(
        *thrust_and_alpha_f(
            params,
            a_vx_m_s2,
            a_vz_m_s2,
            airspeed_m_s,
            min_airspeed_m_s=min_airspeed_m_s,
            max_airspeed_m_s=max_airspeed_m_s,
            iterations=iterations,
        )
    )


def thrust_and_alpha_f(
    params: AircraftParams,
    a_vx_m_s2: float,
    a_vz_m_s2: float,
    airspeed_m_s: float,
    *,
    min_airspeed_m_s: float = 3.0,
    max_airspeed_m_s: float = 100.0,
    iterations: int = 3,
) -> tuple[float, float, float, float, bool, bool]:
    """:func:`thrust_and_alpha` as a plain tuple in :class:`AeroSolution`'s field order
    (the controller's step: a value object every step costs more than the solve)."""
    v = min(max(airspeed_m_s, min_airspeed_m_s), max_airspeed_m_s)
    if not (math.isfinite(a_vx_m_s2) and math.isfinite(a_vz_m_s2) and math.isfinite(v)):
        return 0.0, 0.0, 0.0, 0.0, True, True
    return thrust_and_alpha_core(
        params.q_accel_m_s2(v),
        params.CL0,
        params.CL_alpha_per_rad,
        params.CL_min,
        params.CL_max,
        params.CD0,
        params.induced_drag_factor,
        params.lift_offset_m_s2,
        params.mass_kg,
        params.thrust_max_n,
        params.alpha_min_rad,
        params.alpha_max_rad,
        a_vx_m_s2,
        a_vz_m_s2,
        iterations,
    )


def thrust_and_alpha_core(
    q_m_s2: float,
    cl0: float,
    cla: float,
    cl_min: float,
    cl_max: float,
    cd0: float,
    k: float,
    lift_offset_m_s2: float,
    mass_kg: float,
    thrust_max_n: float,
    a_min: float,
    a_max: float,
    a_vx_m_s2: float,
    a_vz_m_s2: float,
    iterations: int,
) -> tuple[float, float, float, float, bool, bool]:
    """:func:`thrust_and_alpha_f` on the model's figures as floats, the inputs finite and
    ``q_m_s2`` (:meth:`AircraftParams.q_accel_m_s2`) at the clamped airspeed: the solve
    itself, for compiled kernels."""
    q = q_m_s2
    a_t_max = thrust_max_n / mass_kg
    alpha = 0.0
    a_t = 0.0
    for _ in range(iterations):
        sa = math.sin(alpha)
        ca = math.cos(alpha)
        f = a_t * sa + q * (cl0 + cla * alpha) + lift_offset_m_s2 + a_vz_m_s2
        alpha -= f / (a_t * ca + q * cla)
        alpha = min(max(alpha, a_min), a_max)
        cl = cl0 + cla * alpha
        a_d = q * (cd0 + k * cl * cl)
        a_t = (a_vx_m_s2 + a_d) / math.cos(alpha)
        a_t = min(max(a_t, 0.0), a_t_max)
    alpha_sat = alpha <= a_min or alpha >= a_max
    thrust_sat = a_t <= 0.0 or a_t >= a_t_max
    thrust_n = a_t * mass_kg
    # aero_accelerations at the solution, with the same q.
    cl = min(max(cl0 + cla * alpha, cl_min), cl_max)
    a_l = q * cl + lift_offset_m_s2
    a_d = q * (cd0 + k * cl * cl)
    a_t = thrust_n / mass_kg
    return (
        thrust_n,
        alpha,
        a_t * math.cos(alpha) - a_d,
        -a_t * math.sin(alpha) - a_l,
        thrust_sat,
        alpha_sat,
    )


def trim(
    params: AircraftParams,
    airspeed_m_s: float,
    flight_path_rad: float = 0.0,
    bank_rad: float = 0.0,
    g_m_s2: float = G_M_S2,
) -> AeroSolution:
    """Steady coordinated flight: constant airspeed, flight-path angle and bank.

    Then ``a_vx = -g_vx = g sin(gamma)`` and ``a_vz = -g cos(gamma) / cos(phi)``
    (lift carries the weight's normal component and the turn). Iterated to machine
    precision: a simulator started from it must not drift.
    """
    cb = max(math.cos(bank_rad), 0.1)
    return thrust_and_alpha(
        params,
        g_m_s2 * math.sin(flight_path_rad),
        -g_m_s2 * math.cos(flight_path_rad) / cb,
        airspeed_m_s,
        iterations=8,
    )
