"""Flatness-based trajectory tracking for coordinated flight (paper Sec. III, DESIGN 5).

Each step the controller

1. integrates its own states: the commanded acceleration ``a_c`` (``a_c_dot`` = the
   commanded jerk of the previous step, a dynamic extension as in Hauser et al.) and, in
   path mode, the path parameter ``s, s_dot, s_ddot`` (``s'''`` from Eq.
   time_param_differential_flatness);
2. samples the reference: ``x_r(t)`` in time mode, ``x_r(s(t))`` in path mode with the
   chain rule ``v_r = x_s s_dot``, ``a_r = x_ss s_dot^2 + x_s s_ddot``,
   ``x_r''' = x_sss s_dot^3 + 3 x_ss s_dot s_ddot + x_s s'''``;
3. forms the jerk feedback ``x_c''' = x_r''' + k2 e'' + k1 e' + k0 e``, ``e = x_r - x``;
4. turns ``a_c`` into the commanded attitude ``R_c`` and ``a_vx, a_vz`` with the flat map
   (air-relative: ``r_x`` from ``v - wind``), saturates the flight path to what the
   thrust sustains (airspeed before height), bank, load factor, thrust and angle of
   attack, and writes the saturated values back into ``a_c`` (anti-windup);
5. inverts Eq. differential_flatness with ``R_c`` and ``x_c'''`` for the roll rate
   ``w_vx`` (the pitch rate ``w_vy`` is the coordinated-flight rate), and the aero model
   for thrust and angle of attack: ``u_c = [theta_c, phi_c, w_vx, w_vy, a_T]``.

The acceleration in ``e''``: the aircraft's acceleration is not measured, and
differentiating velocity is noisy and lags. The controller uses the model acceleration of
its own flat state, ``a_c = g + R_c a_v``, corrected by a slow velocity observer that
estimates the difference between what was commanded and what the aircraft really does
(``accel_feedback="observer"``). The correction gives the loop integral action against
model errors (wrong lift or thrust, the inner loop's lag in a steady turn) without
feeding velocity noise into the jerk. ``accel_feedback="command"`` drops the correction.

In path mode the axial acceleration is not free: ``a_vx`` holds the airspeed at cruise,
``a_vx = -g_vx + k_V (V_c - V)`` (so ``V_dot = k_V (V_c - V)``), and ``s'''`` takes over
the along-track error instead of thrust (the paper's decoupling matrix M). That keeps the
airspeed near cruise when the aircraft is ahead of or behind its reference point, or
flies a constant-ground-speed reference in wind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np

from gcs.aircraft.aero import (
    AircraftParams,
    axial_acceleration_range,
    thrust_and_alpha_f,
    trim,
)
from gcs.core.frames import euler_from_axes, wrap_pi
from gcs.core.reference import Reference
from gcs.core.units import G_M_S2
from gcs.core.vehicle import AttitudeCommand, VehicleState

from .envelope import EnvelopeGuard, EnvelopeLimits, EnvelopeMode
from .flatness import flat_state_f

Mode = Literal["path", "time"]
AccelFeedback = Literal["observer", "command"]

#: r_x . x_s at and below which the path parameter follows the wait law alone.
S_DECOUPLE_FLOOR = 0.2
#: The wait law: s'' tends to S_WAIT_ACCEL_GAIN (s_dot target - s_dot) at S_WAIT_JERK_GAIN,
#: a second-order lag of about 1 s (critically damped enough, and slower than the
#: tracking loop, so the point does not chase the aircraft's velocity noise).
S_WAIT_ACCEL_GAIN_PER_S = 1.0
S_WAIT_JERK_GAIN_PER_S = 3.0


@dataclass(frozen=True)
class ControllerParams:
    """Gains and limits of :class:`FlatnessController`.

    The jerk gains place the error dynamics ``e''' + k2 e'' + k1 e' + k0 e = 0`` at
    ``(s + lam)^3`` (see :meth:`from_pole`); the default ``lam = 1 rad/s`` gives
    ``k2 = 3, k1 = 3, k0 = 1``. The inner attitude loop answers in 0.3-0.4 s (2.5-3
    rad/s), so the outer loop stays about 3x slower and the inner lag costs it little
    phase. On the point-mass model (:func:`gcs.bench.controller.gain_sweep`, 45 m circle
    in 3 m/s wind) faster poles track better and stay stable up to 2 rad/s, but with
    GPS-like noise (0.3 m, 0.1 m/s) the roll-command jitter grows from 0.06 deg per step
    at 1 rad/s to 0.14 at 1.5 and 0.30 at 2; at 0.8 rad/s model errors leave 50 % more
    path error (1.2 m instead of 0.8 m).
    """

    mode: Mode = "path"
    k0: float = 1.0
    k1: float = 3.0
    k2: float = 3.0
    accel_feedback: AccelFeedback = "observer"
    # Velocity observer for the acceleration correction: a double pole at -observer_rad_s,
    # as fast as the tracking loop (0.5 rad/s did a little worse with model errors, and up
    # to 1.6x worse behind a slow inner loop without rate feed-forward). Its output is an
    # integral of the innovation, so velocity noise is filtered.
    observer_rad_s: float = 1.0
    accel_bias_max_m_s2: float = 3.0
    # Path mode: airspeed loop V_dot = k_V (V_c - V); None cruises at the reference speed.
    speed_gain_per_s: float = 0.6
    cruise_airspeed_m_s: float | None = None
    # Flight-path limit from the energy available (see update): gamma approaches its
    # thrust-limited range at this rate. Time mode only protects the airspeed outside
    # [protect_stall_ratio x stall speed, protect_max_airspeed_m_s].
    flight_path_gain_rad_s: float = 1.0
    protect_stall_ratio: float = 1.3
    protect_max_airspeed_m_s: float = 22.0
    # Saturations. Bank and pitch as PX4's defaults allow with a margin (FW_R_LIM 50 deg,
    # FW_P_LIM 30 deg); load factor 2.5 g (a foam airframe).
    bank_limit_rad: float = math.radians(45.0)
    pitch_max_rad: float = math.radians(25.0)
    pitch_min_rad: float = math.radians(-25.0)
    load_factor_max: float = 2.5
    # |a_vz| >= this: the zero-load-factor singularity of the flat map (DESIGN 5).
    a_vz_min_m_s2: float = 0.2 * G_M_S2
    roll_rate_limit_rad_s: float = math.radians(90.0)
    pitch_rate_limit_rad_s: float = math.radians(45.0)
    jerk_limit_m_s3: float = 30.0
    # Errors are clipped before the gains, so a huge offset (a new plan far away, a bad
    # fix) asks for a bounded manoeuvre instead of a saturated one.
    error_limit_m: float = 40.0
    error_rate_limit_m_s: float = 10.0
    error_accel_limit_m_s2: float = 10.0
    # Path parameter: s_dot within [min, max] x the reference speed. The floor lets the
    # reference point wait for an aircraft a headwind gust slows to a walk (moderate
    # turbulence gave 8-12 m/s of wind against 14 m/s of airspeed for 30 s, ground speed
    # 2-5 m/s): at 0.5 the point ran on at 7 m/s and left it 35 m behind, an error of the
    # reference's, not the aircraft's. Above zero, a wind stronger than the airspeed
    # still shows as a growing error (diverged).
    s_dot_min_ratio: float = 0.2
    # The ceiling, the acceleration and jerk of s: in a loiter in gusty wind the ground
    # speed along the circle swings between V - W and V + W each turn (8-14 m/s of gust:
    # 2 to 27 m/s within 5 s). At 3 m/s^2 the point could not slow with the aircraft
    # and ran 30-40 m ahead of it after each downwind turn (the robustness grid's tail,
    # docs/controller.md section 17); at 10 m/s^2 it keeps with it. A ceiling of 1.5 V
    # (was 1.6) keeps the point from racing an aircraft the bank limit carries wide.
    s_dot_max_ratio: float = 1.5
    s_ddot_limit_m_s2: float = 10.0
    s_dddot_limit_m_s3: float = 30.0
    # Below this r_x . x_s (the aircraft's heading against the path's tangent) the path
    # parameter's jerk blends from the paper's decoupling into "wait for the aircraft"
    # (see update), wholly so at S_DECOUPLE_FLOOR; the wait law's s_dot is the aircraft's
    # ground speed along the tangent plus this gain times the along-track error.
    s_decouple_min: float = 0.5
    s_wait_gain_per_s: float = 0.3
    # The point may not lead the aircraft's own progress along the path by more than
    # this share (plus the wait law's gain times the along-track error): its closest-
    # point speed v . x_s / (1 - kappa y) (Serret-Frenet), which on the outside of a
    # turn is less than v . x_s. None: no such cap (the paper's law alone).
    s_lead_margin: float | None = 0.2
    # Speeds below this are clamped in the rates' divisions (None: the stall speed).
    min_airspeed_m_s: float | None = None
    # Longer gaps between updates are integrated as this (a stalled loop must not jump).
    dt_max_s: float = 0.1
    aircraft: AircraftParams = field(default_factory=AircraftParams)
    # Envelope protection (gcs.control.envelope): None builds the envelope of `aircraft`
    # at sea level; the flight runner gives the field's. Off, the controller is the
    # paper's with the saturations above only.
    envelope: EnvelopeLimits | None = None
    protect_envelope: bool = True

    def __post_init__(self) -> None:
        if self.mode not in ("path", "time"):
            raise ValueError(f"mode must be 'path' or 'time', not {self.mode!r}")
        if self.accel_feedback not in ("observer", "command"):
            raise ValueError(
                f"accel_feedback must be 'observer' or 'command', not {self.accel_feedback!r}"
            )
        # Routh-Hurwitz for s^3 + k2 s^2 + k1 s + k0.
        if not (self.k0 > 0 and self.k1 > 0 and self.k2 > 0 and self.k2 * self.k1 > self.k0):
            raise ValueError("s^3 + k2 s^2 + k1 s + k0 is not Hurwitz")

    @classmethod
    def from_pole(cls, lam_rad_s: float, **kwargs: Any) -> ControllerParams:
        """Gains of ``(s + lam)^3``: ``k2 = 3 lam``, ``k1 = 3 lam^2``, ``k0 = lam^3``.

        ``kwargs`` are the other fields, passed on to the constructor.
        """
        lam = float(lam_rad_s)
        return cls(k0=lam**3, k1=3 * lam**2, k2=3 * lam, **kwargs)


@dataclass(frozen=True)
class ControllerDiagnostics:
    """What the last :meth:`FlatnessController.update` saw and decided (for logging).

    Errors are reference minus aircraft, ENU (the position error as measured; velocity and
    acceleration errors as used, after clipping). ``t_ref_s`` is the reference time that was
    sampled (``s / speed`` in path mode). ``a_vx_m_s2``, ``a_vz_m_s2`` are the commanded
    (saturated) velocity-frame accelerations.
    """

    t_s: float
    mode: Mode
    t_ref_s: float
    s_m: float
    s_dot_m_s: float
    s_ddot_m_s2: float
    # Tuples, not arrays: one is made every control step, and numpy arrays of three
    # cost more to build than the step's arithmetic (np.asarray gives one).
    e_enu_m: tuple[float, float, float]
    e_dot_enu_m_s: tuple[float, float, float]
    e_ddot_enu_m_s2: tuple[float, float, float]
    accel_bias_enu_m_s2: tuple[float, float, float]
    a_vx_m_s2: float
    a_vz_m_s2: float
    airspeed_m_s: float
    alpha_rad: float
    thrust_n: float
    bank_rad: float
    saturated: bool
    envelope: EnvelopeMode = EnvelopeMode.NORMAL
    """The envelope mode of this step (``recovery``: the path was not tracked)."""


class LastStep(NamedTuple):
    """The three figures of a step the flight loop reads every tick."""

    t_ref_s: float
    s_dot_m_s: float
    envelope: EnvelopeMode


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def _clip_norm(x: float, y: float, z: float, limit: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        k = limit / n
        return x * k, y * k, z * k
    return x, y, z


def _clip_hv(x: float, y: float, z: float, limit: float) -> tuple[float, float, float]:
    """Clip the horizontal part's norm and the vertical part separately: a height error
    the motor cannot make up (a climb too steep) must not shrink the lateral feedback."""
    n = math.sqrt(x * x + y * y)
    if n > limit:
        x, y = x * limit / n, y * limit / n
    return x, y, _clip(z, -limit, limit)


def _finite3(v: tuple[float, float, float]) -> bool:
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])


class FlatnessController:
    """Differential-flatness tracking controller (paper Sec. III-B/C).

    ``reset`` once, then ``update`` every control step with the vehicle's latest state;
    the same reference object (or its replacement after a replan) each time.
    """

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = params if params is not None else ControllerParams()
        ac = self.params.aircraft
        self._v_min = (
            self.params.min_airspeed_m_s
            if self.params.min_airspeed_m_s is not None
            else ac.stall_speed_m_s
        )
        self.envelope = (
            self.params.envelope
            if self.params.envelope is not None
            else EnvelopeLimits.from_aircraft(ac)
        )
        self.guard = EnvelopeGuard(self.envelope)
        self._stall = self.envelope.stall_speed_m_s
        self._trim_level = trim(ac, ac.cruise_airspeed_m_s)
        self._resume_t_ref_s: float | None = None
        self._alpha = trim(ac, ac.cruise_airspeed_m_s).alpha_rad
        self._roll = 0.0
        self._ready = False
        self._diag: ControllerDiagnostics | None = None
        self._diag_args: tuple[Any, ...] | None = None
        self._last_step: LastStep | None = None
        self._t = 0.0
        self._a_c = (0.0, 0.0, 0.0)
        self._j_c = (0.0, 0.0, 0.0)
        self._r_z = (0.0, 0.0, -1.0)
        self._s = (0.0, 0.0, 0.0)  # s, s_dot, s_ddot
        self._s3 = 0.0
        self._sd_cap = math.inf
        self._v_hat = (0.0, 0.0, 0.0)
        self._bias = (0.0, 0.0, 0.0)

    @property
    def diagnostics(self) -> ControllerDiagnostics | None:
        """What the last step saw and decided (None before the first step)."""
        if self._diag is None and self._diag_args is not None:
            self._diag = ControllerDiagnostics(*self._diag_args)
        return self._diag

    @property
    def last_step(self) -> LastStep | None:
        """The reference time, ``s_dot`` and envelope mode of the last step (None before
        the first): what the flight loop needs of :attr:`diagnostics` every tick."""
        return self._last_step

    @property
    def s_m(self) -> float:
        """Path parameter (arc length along the reference, m); ``speed * t`` in time mode."""
        return self._s[0]

    def reset(
        self,
        t_s: float,
        state: VehicleState,
        reference: Reference,
        t_ref_s: float | None = None,
    ) -> None:
        """Start tracking at ``t_s`` from the aircraft's current state.

        ``a_c`` starts at the coordinated-flight acceleration of the current state (its
        measured bank, constant airspeed); ``s = speed * t_ref_s`` (default: ``t_s``) and
        ``s_dot`` is the ground speed along the reference's tangent, within the ``s_dot``
        limits. The envelope guard keeps its mode (a reset after a recovery is inside).
        """
        par = self.params
        t_s = float(t_s) if math.isfinite(t_s) else 0.0
        self._t = t_s
        self._resume_t_ref_s = None
        vr = self._ref_speed(reference)
        v = self._vec(state.v_enu_m_s)
        w = self._vec(state.wind_enu_m_s)
        va = (v[0] - w[0], v[1] - w[1], v[2] - w[2])
        roll = float(state.roll_rad) if math.isfinite(state.roll_rad) else 0.0
        roll = _clip(roll, -par.bank_limit_rad, par.bank_limit_rad)
        # Coordinated flight at this bank: lift carries weight / cos(bank), airspeed constant.
        r_x, r_y, r_z, _, _, V = flat_state_f(
            va[0], va[1], va[2], 0.0, 0.0, G_M_S2, (0.0, 0.0, -1.0), par.a_vz_min_m_s2, 1.0
        )
        cr, sr = math.cos(roll), math.sin(roll)
        rz = (-sr * r_y[0] + cr * r_z[0], -sr * r_y[1] + cr * r_z[1], -sr * r_y[2] + cr * r_z[2])
        g_vx = -G_M_S2 * r_x[2]
        a_vz = -G_M_S2 * math.sqrt(max(1.0 - r_x[2] * r_x[2], 0.0)) / max(cr, 0.2)
        a_vz = min(a_vz, -par.a_vz_min_m_s2)
        self._a_c = (
            -g_vx * r_x[0] + a_vz * rz[0],
            -g_vx * r_x[1] + a_vz * rz[1],
            -G_M_S2 - g_vx * r_x[2] + a_vz * rz[2],
        )
        self._r_z = rz
        self._roll = roll
        # The jerk of that steady turn, x''' = R (w x a_v) with w = (0, w_vy, w_vz): the
        # first step then rotates a_c with the aircraft instead of lagging behind it.
        ry = (cr * r_y[0] + sr * r_z[0], cr * r_y[1] + sr * r_z[1], cr * r_y[2] + sr * r_z[2])
        a_vx = -g_vx
        Vc = max(V, self._v_min)
        w_vy = -(a_vz - G_M_S2 * rz[2]) / Vc
        w_vz = -G_M_S2 * ry[2] / Vc
        j_x, j_y, j_z = w_vy * a_vz, w_vz * a_vx, -w_vy * a_vx
        self._j_c = (
            j_x * r_x[0] + j_y * ry[0] + j_z * rz[0],
            j_x * r_x[1] + j_y * ry[1] + j_z * rz[1],
            j_x * r_x[2] + j_y * ry[2] + j_z * rz[2],
        )
        t_ref = t_s if t_ref_s is None or not math.isfinite(t_ref_s) else float(t_ref_s)
        s = vr * t_ref
        sample = reference.sample(s / vr)
        xs = self._vec(sample.v_enu_m_s)
        sd = (v[0] * xs[0] + v[1] * xs[1] + v[2] * xs[2]) / vr
        if not math.isfinite(sd):
            sd = vr
        self._s = (s, _clip(sd, par.s_dot_min_ratio * vr, par.s_dot_max_ratio * vr), 0.0)
        self._s3 = 0.0
        self._sd_cap = math.inf
        self._v_hat = v
        self._bias = (0.0, 0.0, 0.0)
        self._ready = True
        self._diag = None
        self._diag_args = None
        self._last_step = None

    @staticmethod
    def _vec(a: np.ndarray) -> tuple[float, float, float]:
        """A 3-vector as floats, non-finite entries replaced by 0 (never propagate NaN)."""
        try:
            x, y, z = a.tolist()
        except (AttributeError, ValueError):
            x, y, z = np.asarray(a, dtype=float).reshape(3).tolist()
        if math.isfinite(x + y + z):
            return x, y, z
        return (
            x if math.isfinite(x) else 0.0,
            y if math.isfinite(y) else 0.0,
            z if math.isfinite(z) else 0.0,
        )

    def _ref_speed(self, reference: Reference) -> float:
        vr = float(reference.speed_m_s)
        if not (math.isfinite(vr) and vr > 1.0):
            vr = self.params.aircraft.cruise_airspeed_m_s
        return vr

    def update(self, t_s: float, state: VehicleState, reference: Reference) -> AttitudeCommand:
        """One control step: ``u_c`` for the vehicle's inner loop (see the module docstring)."""
        if not self._ready:
            self.reset(t_s, state, reference, self._resume_t_ref_s)
        par = self.params
        ac_par = par.aircraft
        g = G_M_S2
        path = par.mode == "path"

        # 1. Integrate the controller's states over the elapsed time (explicit Euler with
        # the derivatives chosen last step: the commands were held over it).
        dt = float(t_s) - self._t if math.isfinite(t_s) else 0.0
        dt = _clip(dt, 0.0, par.dt_max_s)
        if math.isfinite(t_s):
            self._t = float(t_s)
        a0, a1, a2 = self._a_c
        j0, j1, j2 = self._j_c
        a_prev = (a0, a1, a2)
        a0, a1, a2 = a0 + dt * j0, a1 + dt * j1, a2 + dt * j2
        vr = self._ref_speed(reference)
        s, sd, sdd = self._s
        if path:
            s = s + dt * sd + 0.5 * dt * dt * sdd
            sd = sd + dt * sdd
            sdd = _clip(sdd + dt * self._s3, -par.s_ddot_limit_m_s2, par.s_ddot_limit_m_s2)
            sd_lo, sd_hi = par.s_dot_min_ratio * vr, par.s_dot_max_ratio * vr
            if sd <= sd_lo:
                sd, sdd = sd_lo, max(sdd, 0.0)
            elif sd >= sd_hi:
                sd, sdd = sd_hi, min(sdd, 0.0)
            if sd > self._sd_cap:
                # Ahead of where the aircraft's progress puts it (the cap of the last
                # step, below): held there, as at the ceiling.
                sd, sdd = max(self._sd_cap, sd_lo), min(sdd, 0.0)
        else:
            s, sd, sdd = vr * self._t, vr, 0.0

        # 2. Measurements (air-relative velocity with the wind estimate).
        p = self._vec(state.p_enu_m)
        v = self._vec(state.v_enu_m_s)
        w = self._vec(state.wind_enu_m_s)
        va = (v[0] - w[0], v[1] - w[1], v[2] - w[2])
        v_air = math.sqrt(va[0] * va[0] + va[1] * va[1] + va[2] * va[2])
        env = self.envelope
        mode = EnvelopeMode.NORMAL
        if par.protect_envelope:
            mode = self.guard.update(self._t, v_air, state.roll_rad, state.pitch_rad)
            if mode is EnvelopeMode.RECOVERY:
                return self._recover(t_s, state, reference, p, s if path else None, v_air)
        # Bank and load factor within the lift the airspeed gives (with a margin): at low
        # speed a turn must not stall the wing, so the path gives way first.
        bank_lim = par.bank_limit_rad
        n_lim = par.load_factor_max
        if par.protect_envelope:
            bank_lim = min(bank_lim, env.bank_available_rad(v_air))
            n_lim = min(n_lim, env.load_factor_available(v_air))

        # Velocity observer: v_hat' = a_c + b + l1 (v - v_hat), b' = l2 (v - v_hat); b is
        # the acceleration the model misses.
        b0, b1, b2 = self._bias
        if par.accel_feedback == "observer":
            wo = par.observer_rad_s
            l1, l2 = 2.0 * wo, wo * wo
            # Trapezoidal prediction: with a_c ramping over the step, Euler would leave a
            # bias of dt/2 times the jerk in b (0.01 m/s^2 in a 45 m turn at 50 Hz).
            h0 = self._v_hat[0] + dt * (0.5 * (a_prev[0] + a0) + b0)
            h1 = self._v_hat[1] + dt * (0.5 * (a_prev[1] + a1) + b1)
            h2 = self._v_hat[2] + dt * (0.5 * (a_prev[2] + a2) + b2)
            i0, i1, i2 = v[0] - h0, v[1] - h1, v[2] - h2
            self._v_hat = (h0 + l1 * dt * i0, h1 + l1 * dt * i1, h2 + l1 * dt * i2)
            b0, b1, b2 = _clip_norm(
                b0 + l2 * dt * i0, b1 + l2 * dt * i1, b2 + l2 * dt * i2, par.accel_bias_max_m_s2
            )
            self._bias = (b0, b1, b2)
        else:
            b0 = b1 = b2 = 0.0

        # 3. Reference: x_r(t) or x_r(s(t)) with the chain rule.
        t_ref = self._t if not path else s / vr
        smp = reference.sample(t_ref)
        pr = self._vec(smp.p_enu_m)
        vrv = self._vec(smp.v_enu_m_s)
        arv = self._vec(smp.a_enu_m_s2)
        jrv = self._vec(smp.j_enu_m_s3)
        if path:
            iv = 1.0 / vr
            iv3 = iv**3
            xs = (vrv[0] * iv, vrv[1] * iv, vrv[2] * iv)
            xss = (arv[0] * iv * iv, arv[1] * iv * iv, arv[2] * iv * iv)
            xsss = (jrv[0] * iv3, jrv[1] * iv3, jrv[2] * iv3)
            sd2, sd3 = sd * sd, sd * sd * sd
            # The aircraft's ground speed along the tangent and its along-track position
            # from the point: the lead cap here and the wait law (step 6) use both.
            d0, d1, d2 = p[0] - pr[0], p[1] - pr[1], p[2] - pr[2]
            along_m = d0 * xs[0] + d1 * xs[1] + d2 * xs[2]
            v_along = v[0] * xs[0] + v[1] * xs[1] + v[2] * xs[2]
            if par.s_lead_margin is not None:
                # The paper's decoupling puts the point abeam of the aircraft's heading.
                # Carried wide of a loiter by a gust, heading behind the tangent, that
                # is far ahead along the circle: the point ran 20-37 m ahead of the
                # aircraft's closest point (seeds 3, 7, 16 of the robustness grid's
                # paper mission). x_s is a unit tangent, so x_ss = kappa n and
                # (p - x_r) . x_ss = kappa y, y the offset towards the centre.
                kappa_y = d0 * xss[0] + d1 * xss[1] + d2 * xss[2]
                v_closest = max(v_along, 0.0) / max(1.0 - kappa_y, 0.5)
                self._sd_cap = (
                    1.0 + par.s_lead_margin
                ) * v_closest + par.s_wait_gain_per_s * along_m
            v_r = (xs[0] * sd, xs[1] * sd, xs[2] * sd)
            a_r = (
                xss[0] * sd2 + xs[0] * sdd,
                xss[1] * sd2 + xs[1] * sdd,
                xss[2] * sd2 + xs[2] * sdd,
            )
            j_rest = (
                xsss[0] * sd3 + 3.0 * xss[0] * sd * sdd,
                xsss[1] * sd3 + 3.0 * xss[1] * sd * sdd,
                xsss[2] * sd3 + 3.0 * xss[2] * sd * sdd,
            )
        else:
            xs = (0.0, 0.0, 0.0)
            v_r, a_r, j_rest = vrv, arv, jrv

        # 4. Jerk feedback x_c''' = x_r''' + k2 e'' + k1 e' + k0 e (errors clipped).
        e_raw = (pr[0] - p[0], pr[1] - p[1], pr[2] - p[2])
        e = _clip_hv(e_raw[0], e_raw[1], e_raw[2], par.error_limit_m)
        ed = _clip_hv(v_r[0] - v[0], v_r[1] - v[1], v_r[2] - v[2], par.error_rate_limit_m_s)
        edd = _clip_hv(
            a_r[0] - a0 - b0, a_r[1] - a1 - b1, a_r[2] - a2 - b2, par.error_accel_limit_m_s2
        )
        k0, k1, k2 = par.k0, par.k1, par.k2
        jf = _clip_norm(
            j_rest[0] + k2 * edd[0] + k1 * ed[0] + k0 * e[0],
            j_rest[1] + k2 * edd[1] + k1 * ed[1] + k0 * e[1],
            j_rest[2] + k2 * edd[2] + k1 * ed[2] + k0 * e[2],
            par.jerk_limit_m_s3,
        )

        # 5. Commanded flat state from a_c (DESIGN 5 flat map, air-relative r_x).
        r_x, r_y, r_z, a_vx, a_vz, V = flat_state_f(
            va[0], va[1], va[2], a0, a1, a2 + g, self._r_z, par.a_vz_min_m_s2, self._v_min
        )
        saturated = False
        # The normal acceleration was changed by a limit: the jerk no longer describes the
        # commanded attitude's motion, so neither does the roll rate it implies.
        shaped = False
        v_c = par.cruise_airspeed_m_s if par.cruise_airspeed_m_s is not None else vr
        if path:
            a_vx = g * r_x[2] + par.speed_gain_per_s * (v_c - v_air)
            deficit = v_c - v_air
        else:
            # Time mode lets the airspeed vary, within a band: V_dot is held within
            # k_V (V_lo - V) .. k_V (V_hi - V), and only leaving the band is a deficit.
            v_lo = par.protect_stall_ratio * self._stall
            v_hi = par.protect_max_airspeed_m_s
            a_eq = g * r_x[2]
            a_vx = _clip(
                a_vx,
                a_eq + par.speed_gain_per_s * (v_lo - v_air),
                a_eq + par.speed_gain_per_s * (v_hi - v_air),
            )
            deficit = max(v_lo - v_air, 0.0) - max(v_air - v_hi, 0.0)

        # Flight-path limit (energy first, as TECS does): with thrust at its limit the
        # airspeed holds only if gravity along the path makes up the rest, so
        # sin(gamma) <= (a_vx_max - k_V deficit) / g (and >= the same with zero thrust).
        # The upward specific force normal to the path is bounded so that gamma tends to
        # that range at k_gamma; without this a climb the motor cannot power (or a dive
        # it cannot brake) trades airspeed for height down to the stall.
        cg2 = 1.0 - r_x[2] * r_x[2]
        if cg2 > 1e-6:
            cg = math.sqrt(cg2)
            gamma = math.asin(_clip(r_x[2], -1.0, 1.0))
            a_lo, a_hi = axial_acceleration_range(ac_par, v_air, self._alpha)
            kd = par.speed_gain_per_s * deficit
            if mode is EnvelopeMode.AIRSPEED and deficit > 0.0:
                # Airspeed priority (TECS): the flight path gives twice as much for speed.
                kd *= 2.0
            g_hi = math.asin(_clip((a_hi - kd) / g, -1.0, 1.0))
            g_lo = math.asin(_clip((a_lo - kd) / g, -1.0, 1.0))
            # n_up: unit normal to r_x in the vertical plane, upwards; n_lat = r_x x n_up.
            n_up = (-r_x[2] * r_x[0] / cg, -r_x[2] * r_x[1] / cg, cg)
            n_lat = (
                r_x[1] * n_up[2] - r_x[2] * n_up[1],
                r_x[2] * n_up[0] - r_x[0] * n_up[2],
                r_x[0] * n_up[1] - r_x[1] * n_up[0],
            )
            f_up = a_vz * (r_z[0] * n_up[0] + r_z[1] * n_up[1] + r_z[2] * n_up[2])
            f_lat = a_vz * (r_z[0] * n_lat[0] + r_z[1] * n_lat[1] + r_z[2] * n_lat[2])
            vg = max(v_air, self._v_min) * par.flight_path_gain_rad_s
            f_up_hi = g * cg + vg * (g_hi - gamma)
            f_up_lo = g * cg + vg * (g_lo - gamma)
            f_up_new = _clip(f_up, min(f_up_lo, f_up_hi), f_up_hi)
            if f_up_new != f_up:
                saturated = shaped = True
                fn0 = f_up_new * n_up[0] + f_lat * n_lat[0]
                fn1 = f_up_new * n_up[1] + f_lat * n_lat[1]
                fn2 = f_up_new * n_up[2] + f_lat * n_lat[2]
                fn = math.sqrt(fn0 * fn0 + fn1 * fn1 + fn2 * fn2)
                if fn >= par.a_vz_min_m_s2:
                    r_z = (-fn0 / fn, -fn1 / fn, -fn2 / fn)
                    a_vz = -fn
                else:
                    a_vz = -par.a_vz_min_m_s2
                r_y = (
                    r_z[1] * r_x[2] - r_z[2] * r_x[1],
                    r_z[2] * r_x[0] - r_z[0] * r_x[2],
                    r_z[0] * r_x[1] - r_z[1] * r_x[0],
                )

        # Bank limit: rotate r_z about r_x to the limit, keeping the lift's vertical part.
        roll, _, _ = euler_from_axes(r_x, r_y, r_z)
        if abs(roll) > bank_lim:
            hx, hy = r_x[0], r_x[1]
            hn = math.sqrt(hx * hx + hy * hy)
            # A vertical velocity has no bank; only the command is clipped then (below).
            if hn > 1e-6:
                # Level frame: r_y0 = down x r_x (normalised), r_z0 = r_x x r_y0.
                y0 = (hy / hn, -hx / hn, 0.0)
                z0 = (
                    r_x[1] * y0[2] - r_x[2] * y0[1],
                    r_x[2] * y0[0] - r_x[0] * y0[2],
                    r_x[0] * y0[1] - r_x[1] * y0[0],
                )
                mu = math.copysign(bank_lim, roll)
                cm, sm = math.cos(mu), math.sin(mu)
                r_y = (cm * y0[0] + sm * z0[0], cm * y0[1] + sm * z0[1], cm * y0[2] + sm * z0[2])
                r_z = (-sm * y0[0] + cm * z0[0], -sm * y0[1] + cm * z0[1], -sm * y0[2] + cm * z0[2])
                a_vz = min(a_vz * math.cos(roll) / cm, -par.a_vz_min_m_s2)
                roll = mu
                saturated = shaped = True
        a_vz_lo = -n_lim * g
        if a_vz < a_vz_lo:
            a_vz, saturated, shaped = a_vz_lo, True, True

        # Thrust and angle of attack (Sec. II-A), saturated. At a limit, what they achieve
        # goes back into a_c so the integrator never winds up against it (and the bank
        # and load-factor limits above did the same).
        thrust_n, alpha, sol_a_vx, sol_a_vz, thrust_sat, alpha_sat = thrust_and_alpha_f(
            ac_par, a_vx, a_vz, v_air, min_airspeed_m_s=self._v_min
        )
        if thrust_sat or alpha_sat:
            saturated = True
            shaped = shaped or alpha_sat
            a_vx, a_vz = sol_a_vx, min(sol_a_vz, -par.a_vz_min_m_s2)
        a0 = a_vx * r_x[0] + a_vz * r_z[0]
        a1 = a_vx * r_x[1] + a_vz * r_z[1]
        a2 = a_vx * r_x[2] + a_vz * r_z[2] - g

        # 6. Inversion (Eq. differential_flatness / time_param_differential_flatness).
        g_vx, g_vy, g_vz = -g * r_x[2], -g * r_y[2], -g * r_z[2]
        w_vy = -(a_vz + g_vz) / V
        w_vz = g_vy / V
        if path:
            # d/dt of the speed law: a_vx_dot = -d(g_vx)/dt - k_V V_dot with
            # d(g_vx)/dt = g . r_x_dot = w_vz g_vy - w_vy g_vz, V_dot = a_vx + g_vx.
            a_vx_dot = -(w_vz * g_vy - w_vy * g_vz) - par.speed_gain_per_s * (a_vx + g_vx)
            bx = r_x[0] * xs[0] + r_x[1] * xs[1] + r_x[2] * xs[2]
            by = r_y[0] * xs[0] + r_y[1] * xs[1] + r_y[2] * xs[2]
            cx = r_x[0] * jf[0] + r_x[1] * jf[1] + r_x[2] * jf[2]
            decoupled = 1.0  # the paper's decoupling's share of s'''
            s3_wait = 0.0
            if bx < par.s_decouple_min:
                # The aircraft heads far off the path's tangent (a gust carried it wide of
                # a loiter): the decoupling divides by r_x . x_s, near zero there and of
                # the wrong sign when it heads against the path, so it drove the point on
                # at 18 m/s, 50 m ahead of an aircraft making 6. Blend into a law that
                # waits for the aircraft instead: s_dot tends to its ground speed along
                # the tangent plus a share of the along-track error.
                decoupled = _clip(
                    (bx - S_DECOUPLE_FLOOR) / (par.s_decouple_min - S_DECOUPLE_FLOOR), 0.0, 1.0
                )
                sd_wait = v_along + par.s_wait_gain_per_s * along_m
                s3_wait = S_WAIT_JERK_GAIN_PER_S * (S_WAIT_ACCEL_GAIN_PER_S * (sd_wait - sd) - sdd)
                hn = math.hypot(r_x[0], r_x[1])
                if cx < 0.0 and hn > 1e-6:
                    # The feedback asks to slow down along the heading: the reference is
                    # behind. At a held airspeed only a turn gives that, so it becomes a
                    # horizontal jerk across the heading, towards the reference's side
                    # (level: along r_y, tilted by the bank, it would also ask to sink).
                    lat = (-r_x[1] / hn, r_x[0] / hn)
                    side = 1.0 if e_raw[0] * lat[0] + e_raw[1] * lat[1] >= 0.0 else -1.0
                    k = (1.0 - decoupled) * -cx * side
                    jf = (jf[0] + k * lat[0], jf[1] + k * lat[1], jf[2])
            cy = r_y[0] * jf[0] + r_y[1] * jf[1] + r_y[2] * jf[2]
            # M = [b | (0, a_vz, 0) | (0, 0, -1)] is lower triangular: forward substitution
            # (its third row, a_vz_dot, is implied by integrating a_c with the jerk).
            s3 = (a_vz * w_vy + a_vx_dot - cx) / max(bx, 0.2)
            if decoupled < 1.0:
                s3 = decoupled * s3 + (1.0 - decoupled) * s3_wait
            s3 = _clip(s3, -par.s_dddot_limit_m_s3, par.s_dddot_limit_m_s3)
            # With s_dot at its floor the integration above holds the point back: a
            # s''' < 0 there is a jerk x_s s''' the aircraft would fly alone, and across
            # its heading that is a turn nobody asked for. A gust that carried the
            # aircraft wide slowed the point to its floor with s''' at -30 m/s^3, which
            # held the bank away from the reference for a second (docs/controller.md
            # section 18). At the ceiling the paper's s''' stays: dropping it there too
            # made the same flights worse.
            if s3 < 0.0 and sd <= sd_lo and sdd <= 0.0:
                s3 = 0.0
            w_vx = (a_vx * w_vz - cy - by * s3) / a_vz
            jc = (jf[0] + xs[0] * s3, jf[1] + xs[1] * s3, jf[2] + xs[2] * s3)
        else:
            s3 = 0.0
            jc = jf
            u2 = r_y[0] * jc[0] + r_y[1] * jc[1] + r_y[2] * jc[2]
            w_vx = (w_vz * a_vx - u2) / a_vz

        # 7. Commands (velocity frame ~ body frame; pitch adds the angle of attack).
        _, pitch_v, yaw = euler_from_axes(r_x, r_y, r_z)
        pitch = _clip(pitch_v + alpha, par.pitch_min_rad, par.pitch_max_rad)
        if shaped:
            # Feed forward the rate of the roll command itself (zero at the bank limit).
            w_vx = wrap_pi(roll - self._roll) / dt if dt > 1e-6 else 0.0
        w_vx_c = _clip(w_vx, -par.roll_rate_limit_rad_s, par.roll_rate_limit_rad_s)
        w_vy_c = _clip(w_vy, -par.pitch_rate_limit_rad_s, par.pitch_rate_limit_rad_s)

        state_ok = (
            _finite3((a0, a1, a2))
            and _finite3(jc)
            and math.isfinite(s3)
            and math.isfinite(roll + pitch + yaw + w_vx_c + w_vy_c + thrust_n)
        )
        if not state_ok:
            # Unreachable with finite inputs; kept so a NaN can never reach the vehicle.
            return self._fallback(t_s)
        self._a_c = (a0, a1, a2)
        self._j_c = jc
        self._r_z = r_z
        self._s = (s, sd, sdd)
        self._s3 = s3
        self._alpha = alpha
        self._roll = roll
        cmd = AttitudeCommand(
            t_s=float(t_s) if math.isfinite(t_s) else self._t,
            roll_rad=_clip(roll, -bank_lim, bank_lim),
            pitch_rad=pitch,
            roll_rate_rad_s=w_vx_c,
            pitch_rate_rad_s=w_vy_c,
            thrust_n=thrust_n,
            yaw_rad=yaw,
        )
        # The diagnostics are made when asked for (the runner reads three values a tick:
        # `last_step`); a 19-field value every step cost more than a tenth of the step.
        self._diag = None
        self._diag_args = (
            cmd.t_s, par.mode, t_ref, s, sd, sdd, e_raw, ed, edd, (b0, b1, b2), a_vx, a_vz,
            v_air, alpha, thrust_n, roll, saturated, mode,
        )  # fmt: skip
        self._last_step = LastStep(t_ref, sd, mode)
        return cmd

    def _recover(
        self,
        t_s: float,
        state: VehicleState,
        reference: Reference,
        p: tuple[float, float, float],
        s_m: float | None,
        v_air: float,
    ) -> AttitudeCommand:
        """Recovery: wings level, pitch for airspeed, full power below cruise.

        The path waits: the path parameter stays where recovery began (time mode: the
        clock runs on), and the next normal step starts afresh from the state then (the
        flight runner plans a leg back onto the mission and resets first).
        """
        ac = self.params.aircraft
        env = self.envelope
        vr = self._ref_speed(reference)
        if s_m is None:
            t_ref = self._t
        else:
            t_ref = s_m / vr
            self._s = (s_m, vr, 0.0)
        self._resume_t_ref_s = t_ref
        self._ready = False
        pitch = env.recovery_pitch_rad(v_air, self._trim_level.alpha_rad)
        thrust = ac.thrust_max_n if v_air < env.cruise_airspeed_m_s else self._trim_level.thrust_n
        smp = reference.sample(t_ref)
        pr = self._vec(smp.p_enu_m)
        t_cmd = float(t_s) if math.isfinite(t_s) else self._t
        self._roll = 0.0
        self._diag_args = None
        self._last_step = LastStep(t_ref, vr, EnvelopeMode.RECOVERY)
        self._diag = ControllerDiagnostics(
            t_s=t_cmd,
            mode=self.params.mode,
            t_ref_s=t_ref,
            s_m=vr * t_ref,
            s_dot_m_s=vr,
            s_ddot_m_s2=0.0,
            e_enu_m=(pr[0] - p[0], pr[1] - p[1], pr[2] - p[2]),
            e_dot_enu_m_s=(0.0, 0.0, 0.0),
            e_ddot_enu_m_s2=(0.0, 0.0, 0.0),
            accel_bias_enu_m_s2=self._bias,
            a_vx_m_s2=0.0,
            a_vz_m_s2=-G_M_S2,
            airspeed_m_s=v_air,
            alpha_rad=self._trim_level.alpha_rad,
            thrust_n=thrust,
            bank_rad=0.0,
            saturated=True,
            envelope=EnvelopeMode.RECOVERY,
        )
        return AttitudeCommand(
            t_s=t_cmd,
            roll_rad=0.0,
            pitch_rad=pitch,
            roll_rate_rad_s=0.0,
            pitch_rate_rad_s=0.0,
            thrust_n=thrust,
        )

    def _fallback(self, t_s: float) -> AttitudeCommand:
        """Wings level at trim, used only if a step produced a non-finite value."""
        ac = self.params.aircraft
        tr = trim(ac, ac.cruise_airspeed_m_s)
        return AttitudeCommand(
            t_s=float(t_s) if math.isfinite(t_s) else self._t,
            roll_rad=0.0,
            pitch_rad=tr.alpha_rad,
            roll_rate_rad_s=0.0,
            pitch_rate_rad_s=0.0,
            thrust_n=tr.thrust_n,
        )
