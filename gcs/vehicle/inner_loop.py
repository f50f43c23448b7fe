"""PX4-like fixed-wing attitude and rate control for the simulated aircraft (DESIGN 6).

This is the loop a Pixhawk closes on board; the JSBSim vehicle runs it at the physics
rate so that the flatness controller (paper Sec. III) sees the same kind of inner loop in
simulation as on the real aircraft. It mirrors PX4's ``FixedwingAttitudeControl`` and
``FixedwingRateControl``:

1. Attitude loop: roll and pitch errors over a time constant give Euler-rate setpoints,
   the turn-coordination yaw rate ``psi_dot = g tan(phi) cos(theta) / V`` is added, and the
   Euler rates are mapped to body rates (``p = phi_dot - sin(theta) psi_dot``,
   ``q = cos(phi) theta_dot + sin(phi) cos(theta) psi_dot``,
   ``r = -sin(phi) theta_dot + cos(phi) cos(theta) psi_dot``).
2. Feed-forward: the command's roll and pitch rates (paper ``omega_vx``, ``omega_vy``) are
   added as body-rate feed-forward. A coordinated turn's own body rates are already part of
   step 1, so only the part of the command's rates beyond the steady coordinated turn at
   the commanded attitude is added; otherwise a flatness command in a steady turn
   (``omega_vy = psi_dot sin(phi)``) would be counted twice. A feed-forward of exactly
   zero means "none given" (as a MAVLink ``type_mask`` that ignores body rates): commands
   from attitude-only generators (loiter fallbacks, wings-level holds) then get PX4's
   behaviour, coordination included, instead of a literal zero body rate that would make
   a banked aircraft sag.
3. Rate loop: PI on the body-rate error plus rate feed-forward, with PX4's airspeed scaling
   ``s = V_trim / V``: PI terms scale with ``s^2`` (control power grows with dynamic
   pressure), the feed-forward with ``s`` (a steady roll rate per aileron grows with ``V``).
   Integrators are clamped and frozen while their output saturates in the error's
   direction.
4. Thrust: newtons to throttle through :class:`ThrottleMap`, the inverse of the motor and
   propeller's thrust at the current airspeed.

Outputs are normalised moment demands in [-1, 1] in the body FRD frame, as PX4's
``actuator_controls``: ``aileron > 0`` rolls right, ``elevator > 0`` pitches nose up,
``rudder > 0`` yaws nose right. The vehicle maps them to its surface sign conventions.

The update runs at 120 Hz or more, once per physics step between JSBSim's steps: its
arithmetic is one compiled kernel (:func:`update_step`, :mod:`gcs.core.jit`) on floats and
the gain and throttle-table arrays, to the last bit what the interpreter computed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from gcs.aircraft.airframe import InnerLoopGains
from gcs.core.jit import bisect_left, bisect_right, kernel
from gcs.core.units import G_M_S2


@dataclass(frozen=True)
class InnerLoopParams(InnerLoopGains):
    """Gains and limits (the airframe's :class:`~gcs.aircraft.InnerLoopGains`) and trims.

    Names follow the PX4 parameters they stand for.

    Time constants and rate limits are PX4's fixed-wing defaults. Rate-loop gains were
    tuned on the JSBSim Bixler-3 (45 deg bank steps and reversals, throttle steps):
    the feed-forwards match its steady roll rate per aileron (about 2.2 rad/s at 14 m/s)
    and pitch rate per elevator; P and I are higher than PX4's defaults so that a bank
    reversal does not overshoot while the roll integrator swaps sign. The yaw integrator
    is off: the coordination yaw rate is only approximately the true coordinated-turn
    rate, and integrating the difference drives sideslip that the roll loop then fights.
    """

    # Surface trims added to the outputs (TRIM_ROLL, TRIM_PITCH, TRIM_YAW), same signs as
    # the outputs. The JSBSim vehicle sets them from the aircraft's trim.
    trim_aileron: float = 0.0
    trim_elevator: float = 0.0
    trim_rudder: float = 0.0

    def __post_init__(self) -> None:
        if self.roll_time_constant_s <= 0.0 or self.pitch_time_constant_s <= 0.0:
            raise ValueError("attitude time constants must be positive")
        if not 0.0 < self.airspeed_min_m_s <= self.airspeed_trim_m_s <= self.airspeed_max_m_s:
            raise ValueError("need 0 < airspeed_min_m_s <= airspeed_trim_m_s <= airspeed_max_m_s")
        for name in ("roll_rate_i_max", "pitch_rate_i_max", "yaw_rate_i_max"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must not be negative")


class BodyRateSetpoint(NamedTuple):
    """Body-rate setpoint (p, q, r) in rad/s, FRD. A NamedTuple: built every physics step."""

    p_rad_s: float
    q_rad_s: float
    r_rad_s: float


class SurfaceCommand(NamedTuple):
    """Normalised outputs of one update (PX4 ``actuator_controls`` signs, see module doc).

    A NamedTuple rather than a frozen dataclass: one is built every physics step and a
    tuple costs a fraction of a dataclass's construction.
    """

    aileron: float
    elevator: float
    rudder: float
    throttle: float


# tuple.__new__ skips NamedTuple's Python-level constructor (0.5 us -> 0.1 us per step).
_new_surface_command = functools.partial(tuple.__new__, SurfaceCommand)


# Layout of the gain vector the kernels read (:func:`_gain_vector`): the attitude loop's
# time constants and limits, the airspeed scaling range, then per rate axis (P, I, FF,
# I limit, trim).
_ROLL_TC = 0
_PITCH_TC = 1
_ROLL_RATE_MAX = 2
_PITCH_RATE_MAX_UP = 3
_PITCH_RATE_MAX_DOWN = 4
_YAW_RATE_MAX = 5
_COORDINATION_ROLL_MAX = 6
_AIRSPEED_TRIM = 7
_AIRSPEED_MIN = 8
_AIRSPEED_MAX = 9
_ROLL_AXIS = 10
_PITCH_AXIS = 15
_YAW_AXIS = 20


def _gain_vector(params: InnerLoopParams) -> np.ndarray:
    """The parameters as the read-only float64 vector the kernels index (layout above);
    read-only as the throttle map's arrays, so that the kernels compile for one kind."""
    p = params
    gains = np.array(
        (
            p.roll_time_constant_s,
            p.pitch_time_constant_s,
            p.roll_rate_max_rad_s,
            p.pitch_rate_max_up_rad_s,
            p.pitch_rate_max_down_rad_s,
            p.yaw_rate_max_rad_s,
            p.coordination_roll_max_rad,
            p.airspeed_trim_m_s,
            p.airspeed_min_m_s,
            p.airspeed_max_m_s,
            p.roll_rate_p,
            p.roll_rate_i,
            p.roll_rate_ff,
            p.roll_rate_i_max,
            p.trim_aileron,
            p.pitch_rate_p,
            p.pitch_rate_i,
            p.pitch_rate_ff,
            p.pitch_rate_i_max,
            p.trim_elevator,
            p.yaw_rate_p,
            p.yaw_rate_i,
            p.yaw_rate_ff,
            p.yaw_rate_i_max,
            p.trim_rudder,
        ),
        dtype=np.float64,
    )
    gains.flags.writeable = False
    return gains


@kernel
def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


# Python's math.sin, cos and tan raise on an infinite argument where numba's return NaN:
# the kernels raise as the interpreter did.
@kernel
def _sin(x: float) -> float:
    if math.isinf(x):
        raise ValueError("math domain error")
    return math.sin(x)


@kernel
def _cos(x: float) -> float:
    if math.isinf(x):
        raise ValueError("math domain error")
    return math.cos(x)


@kernel
def _tan(x: float) -> float:
    if math.isinf(x):
        raise ValueError("math domain error")
    return math.tan(x)


def coordinated_turn_body_rates(
    roll_rad: float, pitch_rad: float, airspeed_m_s: float, params: InnerLoopParams
) -> BodyRateSetpoint:
    """Body rates of a steady coordinated turn at this attitude.

    Yaw rate ``psi_dot = g tan(phi) cos(theta) / V`` (PX4's turn coordination, bank
    clamped to ``coordination_roll_max_rad``, airspeed to the scaling range), mapped to
    body axes with zero roll and pitch Euler rates.
    """
    return BodyRateSetpoint(
        *_turn_rates(
            float(roll_rad),
            float(pitch_rad),
            _clip(
                float(airspeed_m_s), float(params.airspeed_min_m_s), float(params.airspeed_max_m_s)
            ),
            float(params.coordination_roll_max_rad),
        )
    )


@kernel
def _turn_rates(
    roll_rad: float, pitch_rad: float, v_m_s: float, roll_max_rad: float
) -> tuple[float, float, float]:
    phi = _clip(roll_rad, -roll_max_rad, roll_max_rad)
    cos_theta = _cos(pitch_rad)
    psi_dot = G_M_S2 * _tan(phi) * cos_theta / v_m_s
    return (
        -_sin(pitch_rad) * psi_dot,
        _sin(phi) * cos_theta * psi_dot,
        _cos(phi) * cos_theta * psi_dot,
    )


def body_rate_setpoint(
    roll_cmd_rad: float,
    pitch_cmd_rad: float,
    roll_rate_ff_rad_s: float,
    pitch_rate_ff_rad_s: float,
    roll_rad: float,
    pitch_rad: float,
    airspeed_m_s: float,
    params: InnerLoopParams,
) -> BodyRateSetpoint:
    """Attitude loop: body-rate setpoint from attitude errors, coordination and feed-forward.

    Each axis is clamped to its rate limit (``FW_R_RMAX``, ``FW_P_RMAX_POS/NEG``,
    ``FW_Y_RMAX``) after the feed-forward is added, so a large feed-forward cannot ask for
    more than the airframe is allowed to do.
    """
    gains = _gain_vector(params)
    return BodyRateSetpoint(
        *_rate_setpoint(
            float(roll_cmd_rad),
            float(pitch_cmd_rad),
            float(roll_rate_ff_rad_s),
            float(pitch_rate_ff_rad_s),
            float(roll_rad),
            float(pitch_rad),
            _clip(float(airspeed_m_s), gains[_AIRSPEED_MIN], gains[_AIRSPEED_MAX]),
            gains,
        )
    )


@kernel
def _rate_setpoint(
    roll_cmd_rad: float,
    pitch_cmd_rad: float,
    roll_rate_ff_rad_s: float,
    pitch_rate_ff_rad_s: float,
    roll_rad: float,
    pitch_rad: float,
    v_m_s: float,
    gains: np.ndarray,
) -> tuple[float, float, float]:
    """:func:`body_rate_setpoint` with the airspeed already clamped (hot path)."""
    roll_max = gains[_COORDINATION_ROLL_MAX]
    phi_dot = (roll_cmd_rad - roll_rad) / gains[_ROLL_TC]
    theta_dot = (pitch_cmd_rad - pitch_rad) / gains[_PITCH_TC]
    tp, tq, tr = _turn_rates(roll_rad, pitch_rad, v_m_s, roll_max)
    p = phi_dot + tp
    q = _cos(roll_rad) * theta_dot + tq
    r = -_sin(roll_rad) * theta_dot + tr
    if roll_rate_ff_rad_s != 0.0 or pitch_rate_ff_rad_s != 0.0:
        # Only the part of the commanded rates beyond the steady turn at the commanded
        # attitude: the turn itself is already in (tp, tq, tr).
        cp, cq, _ = _turn_rates(roll_cmd_rad, pitch_cmd_rad, v_m_s, roll_max)
        if roll_rate_ff_rad_s != 0.0:
            p += roll_rate_ff_rad_s - cp
        if pitch_rate_ff_rad_s != 0.0:
            q += pitch_rate_ff_rad_s - cq
    rr = gains[_ROLL_RATE_MAX]
    yr = gains[_YAW_RATE_MAX]
    return (
        _clip(p, -rr, rr),
        _clip(q, -gains[_PITCH_RATE_MAX_DOWN], gains[_PITCH_RATE_MAX_UP]),
        _clip(r, -yr, yr),
    )


@dataclass(frozen=True)
class ThrottleMap:
    """Inverse of the propulsion's thrust: throttle for a thrust at an airspeed.

    ``thrust_n[i][j]`` is the steady thrust at ``airspeeds_m_s[i]`` and ``throttles[j]``
    (both ascending). The JSBSim vehicle measures the table from the aircraft model with
    the airframe frozen (``jsbsim_vehicle.measure_throttle_map``).

    A windmilling propeller does not give a monotone row: thrust first falls below zero
    as the motor starts to turn the prop against the airflow (most drag at part throttle),
    then rises. The inverse therefore uses each row from its minimum-thrust throttle
    upwards (made non-decreasing); a demand below that minimum gets the minimum's throttle,
    the most braking the propeller can give.
    """

    airspeeds_m_s: tuple[float, ...]
    throttles: tuple[float, ...]
    thrust_n: tuple[tuple[float, ...], ...]
    # The table as read-only float64 arrays for the kernels, and the per-row inverse
    # tables (thrust ascending, throttle), built in __post_init__. An inverse row starts at
    # its minimum-thrust throttle, so rows differ in length: each is padded to the forward
    # row's length with its last entry, which :func:`_interp` never reaches (bisect_left
    # of the last thrust and bisect_right of any smaller one stop before the padding).
    _airspeeds: np.ndarray = field(init=False, repr=False, compare=False)
    _throttles: np.ndarray = field(init=False, repr=False, compare=False)
    _thrust: np.ndarray = field(init=False, repr=False, compare=False)
    _inverse_thrust: np.ndarray = field(init=False, repr=False, compare=False)
    _inverse_throttle: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.airspeeds_m_s) < 2 or len(self.throttles) < 2:
            raise ValueError("need at least two airspeeds and two throttles")
        if any(b <= a for a, b in zip(self.airspeeds_m_s, self.airspeeds_m_s[1:], strict=False)):
            raise ValueError("airspeeds_m_s must be strictly ascending")
        if any(b <= a for a, b in zip(self.throttles, self.throttles[1:], strict=False)):
            raise ValueError("throttles must be strictly ascending")
        if len(self.thrust_n) != len(self.airspeeds_m_s) or any(
            len(row) != len(self.throttles) for row in self.thrust_n
        ):
            raise ValueError("thrust_n must have one row per airspeed, one column per throttle")
        if not all(math.isfinite(t) for row in self.thrust_n for t in row):
            raise ValueError("thrust_n must be finite")
        n = len(self.throttles)
        inverse_thrust = np.empty((len(self.thrust_n), n))
        inverse_throttle = np.empty((len(self.thrust_n), n))
        for i, row in enumerate(self.thrust_n):
            k = min(range(len(row)), key=row.__getitem__)
            thrust: list[float] = []
            throttle: tuple[float, ...]
            for t in row[k:]:
                thrust.append(t if not thrust or t > thrust[-1] else thrust[-1])
            if len(thrust) < 2:
                # Thrust never rises above its value at full throttle: one flat segment.
                thrust = [thrust[0], thrust[0]]
                throttle = (self.throttles[-1], self.throttles[-1])
            else:
                throttle = self.throttles[k:]
            pad = n - len(thrust)
            inverse_thrust[i] = thrust + [thrust[-1]] * pad
            inverse_throttle[i] = list(throttle) + [throttle[-1]] * pad
        # The dataclass is frozen for callers; the arrays are derived from the fields.
        arrays = {
            "_airspeeds": np.array(self.airspeeds_m_s, dtype=np.float64),
            "_throttles": np.array(self.throttles, dtype=np.float64),
            "_thrust": np.array(self.thrust_n, dtype=np.float64),
            "_inverse_thrust": inverse_thrust,
            "_inverse_throttle": inverse_throttle,
        }
        for name, array in arrays.items():
            array.flags.writeable = False
            object.__setattr__(self, name, array)

    @property
    def inverse_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(airspeeds, thrust, throttle)``: the inverse as :func:`_inverse_lookup` takes it
        (read-only arrays, one row of thrust and of throttle per airspeed)."""
        return (self._airspeeds, self._inverse_thrust, self._inverse_throttle)

    def thrust_for(self, throttle: float, airspeed_m_s: float) -> float:
        """Forward map: steady thrust (N) at this throttle and airspeed (clamped to the table)."""
        return _forward_lookup(
            float(throttle), float(airspeed_m_s), self._airspeeds, self._throttles, self._thrust
        )

    def throttle_for(self, thrust_n: float, airspeed_m_s: float) -> float:
        """Throttle (within the table's range) that gives ``thrust_n`` at ``airspeed_m_s``.

        Inverts each neighbouring airspeed row, then interpolates across airspeed; a thrust
        outside a row's range gives that row's end throttle.
        """
        return _inverse_lookup(
            float(thrust_n),
            float(airspeed_m_s),
            self._airspeeds,
            self._inverse_thrust,
            self._inverse_throttle,
        )


@kernel
def _speed_cell(airspeed_m_s: float, airspeeds_m_s: np.ndarray) -> tuple[int, float]:
    """The table's airspeed cell ``i`` and the weight of row ``i + 1`` (clamped to the table;
    a NaN airspeed is the first row's)."""
    v = airspeeds_m_s
    n = v.shape[0]
    x = _clip(airspeed_m_s, v[0], v[n - 1]) if math.isfinite(airspeed_m_s) else v[0]
    i = min(max(bisect_right(v, 0, n, x) - 1, 0), n - 2)
    return i, (x - v[i]) / (v[i + 1] - v[i])


@kernel
def _forward_lookup(
    throttle: float,
    airspeed_m_s: float,
    airspeeds_m_s: np.ndarray,
    throttles: np.ndarray,
    thrust_n: np.ndarray,
) -> float:
    """:meth:`ThrottleMap.thrust_for` on the table's arrays."""
    i, w = _speed_cell(airspeed_m_s, airspeeds_m_s)
    a = _interp(throttle, throttles, thrust_n[i])
    b = _interp(throttle, throttles, thrust_n[i + 1])
    return a + w * (b - a)


@kernel
def _inverse_lookup(
    thrust_n: float,
    airspeed_m_s: float,
    airspeeds_m_s: np.ndarray,
    inverse_thrust_n: np.ndarray,
    inverse_throttle: np.ndarray,
) -> float:
    """:meth:`ThrottleMap.throttle_for` on the arrays of :attr:`ThrottleMap.inverse_tables`."""
    i, w = _speed_cell(airspeed_m_s, airspeeds_m_s)
    a = _interp(thrust_n, inverse_thrust_n[i], inverse_throttle[i])
    b = _interp(thrust_n, inverse_thrust_n[i + 1], inverse_throttle[i + 1])
    return a + w * (b - a)


@kernel
def _interp(x: float, xs: np.ndarray, ys: np.ndarray) -> float:
    """Piecewise-linear ``y(x)`` on non-decreasing ``xs``, clamped at the ends.

    On a flat stretch of ``xs`` (equal neighbours) it returns the stretch's first ``y``.
    """
    last = xs.shape[0] - 1
    if not x > xs[0]:  # also catches NaN
        return ys[0]
    if x >= xs[last]:
        return ys[bisect_left(xs, 0, last + 1, xs[last])]
    j = bisect_right(xs, 0, last + 1, x)
    x0 = xs[j - 1]
    x1 = xs[j]
    return ys[j - 1] + (x - x0) / (x1 - x0) * (ys[j] - ys[j - 1])


# Layout of an inner loop's memory (:attr:`InnerLoop.memory`): the rate integrators, and
# the thrust demand and airspeed of the last throttle lookup with its throttle.
_I_ROLL = 0
_I_PITCH = 1
_I_YAW = 2
_THR_THRUST = 3
_THR_AIRSPEED = 4
_THROTTLE = 5


class InnerLoop:
    """Attitude and rate controller with integrator state (one per vehicle).

    ``update`` takes the command (paper ``u_c``) and the measured attitude, body rates and
    airspeed, and returns normalised surface and throttle demands. A caller that runs it
    in its own loop (the JSBSim vehicle) calls :func:`update_step` with :attr:`memory`,
    :attr:`gains` and the throttle map's :attr:`~ThrottleMap.inverse_tables`.
    """

    def __init__(self, params: InnerLoopParams, throttle_map: ThrottleMap) -> None:
        self.params = params
        self.throttle_map = throttle_map
        self._gains = _gain_vector(params)
        # No throttle looked up yet (NaN keys never match a demand).
        self._memory = np.array((0.0, 0.0, 0.0, math.nan, math.nan, 0.0))

    def reset(self) -> None:
        """Clear the rate integrators (on vehicle reset)."""
        m = self._memory
        m[_I_ROLL] = m[_I_PITCH] = m[_I_YAW] = 0.0
        m[_THR_THRUST] = m[_THR_AIRSPEED] = math.nan

    @property
    def integrators(self) -> tuple[float, float, float]:
        """Roll, pitch and yaw rate integrators (normalised output units, before scaling)."""
        m = self._memory
        return (float(m[_I_ROLL]), float(m[_I_PITCH]), float(m[_I_YAW]))

    @property
    def gains(self) -> np.ndarray:
        """The parameters as the read-only vector :func:`update_step` takes."""
        return self._gains

    @property
    def memory(self) -> np.ndarray:
        """What :func:`update_step` carries from one step to the next, in place: the roll,
        pitch and yaw integrators, and the thrust demand and airspeed of the last throttle
        lookup with its throttle."""
        return self._memory

    def airspeed_scaling(self, airspeed_m_s: float) -> float:
        """PX4's ``V_trim / V`` with ``V`` clamped to the scaling range."""
        p = self.params
        v = _clip(float(airspeed_m_s), float(p.airspeed_min_m_s), float(p.airspeed_max_m_s))
        if not math.isfinite(v):
            v = p.airspeed_trim_m_s
        return p.airspeed_trim_m_s / v

    def update(
        self,
        roll_cmd_rad: float,
        pitch_cmd_rad: float,
        roll_rate_ff_rad_s: float,
        pitch_rate_ff_rad_s: float,
        thrust_cmd_n: float,
        roll_rad: float,
        pitch_rad: float,
        p_rad_s: float,
        q_rad_s: float,
        r_rad_s: float,
        airspeed_m_s: float,
        dt_s: float,
    ) -> SurfaceCommand:
        """One control step of ``dt_s`` seconds; see the module docstring for the law."""
        airspeeds, inverse_thrust, inverse_throttle = self.throttle_map.inverse_tables
        return _new_surface_command(
            update_step(
                float(roll_cmd_rad),
                float(pitch_cmd_rad),
                float(roll_rate_ff_rad_s),
                float(pitch_rate_ff_rad_s),
                float(thrust_cmd_n),
                float(roll_rad),
                float(pitch_rad),
                float(p_rad_s),
                float(q_rad_s),
                float(r_rad_s),
                float(airspeed_m_s),
                float(dt_s),
                self._memory,
                self._gains,
                airspeeds,
                inverse_thrust,
                inverse_throttle,
            )
        )


@kernel
def update_step(
    roll_cmd_rad: float,
    pitch_cmd_rad: float,
    roll_rate_ff_rad_s: float,
    pitch_rate_ff_rad_s: float,
    thrust_cmd_n: float,
    roll_rad: float,
    pitch_rad: float,
    p_rad_s: float,
    q_rad_s: float,
    r_rad_s: float,
    airspeed_m_s: float,
    dt_s: float,
    memory: np.ndarray,
    gains: np.ndarray,
    airspeeds_m_s: np.ndarray,
    inverse_thrust_n: np.ndarray,
    inverse_throttle: np.ndarray,
) -> tuple[float, float, float, float]:
    """One step of :meth:`InnerLoop.update` on floats: the command, the measurement and
    the step, the loop's :attr:`~InnerLoop.memory` (updated in place), its
    :attr:`~InnerLoop.gains` and the throttle map's :attr:`~ThrottleMap.inverse_tables`.

    Returns ``(aileron, elevator, rudder, throttle)``.
    """
    v = _clip(airspeed_m_s, gains[_AIRSPEED_MIN], gains[_AIRSPEED_MAX])
    if not math.isfinite(v):
        v = gains[_AIRSPEED_TRIM]
    p_sp, q_sp, r_sp = _rate_setpoint(
        roll_cmd_rad,
        pitch_cmd_rad,
        roll_rate_ff_rad_s,
        pitch_rate_ff_rad_s,
        roll_rad,
        pitch_rad,
        v,
        gains,
    )
    s = gains[_AIRSPEED_TRIM] / v
    s2 = s * s
    aileron, i_roll = _rate_axis(p_sp, p_rad_s, memory[_I_ROLL], gains, _ROLL_AXIS, s, s2, dt_s)
    elevator, i_pitch = _rate_axis(q_sp, q_rad_s, memory[_I_PITCH], gains, _PITCH_AXIS, s, s2, dt_s)
    rudder, i_yaw = _rate_axis(r_sp, r_rad_s, memory[_I_YAW], gains, _YAW_AXIS, s, s2, dt_s)
    memory[_I_ROLL] = i_roll
    memory[_I_PITCH] = i_pitch
    memory[_I_YAW] = i_yaw
    # Thrust demands change at the controller's rate and airspeed slowly: the last
    # throttle holds while neither has moved (the table's inverse is the costly part).
    if thrust_cmd_n != memory[_THR_THRUST] or abs(airspeed_m_s - memory[_THR_AIRSPEED]) > 0.02:
        memory[_THR_THRUST] = thrust_cmd_n
        memory[_THR_AIRSPEED] = airspeed_m_s
        memory[_THROTTLE] = _clip(
            _inverse_lookup(
                thrust_cmd_n, airspeed_m_s, airspeeds_m_s, inverse_thrust_n, inverse_throttle
            ),
            0.0,
            1.0,
        )
    return (aileron, elevator, rudder, memory[_THROTTLE])


@kernel
def _rate_axis(
    rate_sp: float,
    rate: float,
    integ: float,
    gains: np.ndarray,
    axis: int,
    s: float,
    s2: float,
    dt_s: float,
) -> tuple[float, float]:
    """One rate-loop axis (its gains at ``gains[axis:axis + 5]``: P, I, FF, I limit, trim);
    returns (output in [-1, 1], new integrator).

    The integrator is frozen while the unclamped output is beyond +/-1 in the direction
    the error would push it (PX4 stops integrating on actuator saturation), then clamped
    to +/-``i_max``.
    """
    k_p = gains[axis]
    k_i = gains[axis + 1]
    k_ff = gains[axis + 2]
    i_max = gains[axis + 3]
    trim = gains[axis + 4]
    err = rate_sp - rate
    ff = k_ff * rate_sp * s + trim
    u = s2 * (k_p * err + integ) + ff
    if not ((u >= 1.0 and err > 0.0) or (u <= -1.0 and err < 0.0)):
        integ = _clip(integ + k_i * err * dt_s, -i_max, i_max)
        u = s2 * (k_p * err + integ) + ff
    return _clip(u, -1.0, 1.0), integ
