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

from gcs.aircraft.aero import AircraftParams, trim
from gcs.core.reference import Reference
from gcs.core.units import G_M_S2
from gcs.core.vehicle import AttitudeCommand, VehicleState

from .envelope import EnvelopeGuard, EnvelopeLimits, EnvelopeMode
from .flatness import flat_state_f
from .step import advance, finite3, pack_params, track

Mode = Literal["path", "time"]
AccelFeedback = Literal["observer", "command"]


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


_new_object = object.__new__


def _floats3(a: np.ndarray) -> list[float]:
    """A 3-vector's entries as Python floats (non-finite ones are the kernels' to clean)."""
    try:
        out: list[float] = a.tolist()
    except AttributeError:
        out = np.asarray(a, dtype=float).reshape(3).tolist()
    if len(out) != 3:
        out = np.asarray(a, dtype=float).reshape(3).tolist()
    return out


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
        self._packed_for: ControllerParams | None = None
        self._packed = np.empty(0)

    def _pack(self) -> None:
        par = self.params
        self._packed = pack_params(par, self._v_min, self._stall)
        self._packed_for = par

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
        x, y, z = _floats3(a)
        return finite3(float(x), float(y), float(z))

    def _ref_speed(self, reference: Reference) -> float:
        vr = float(reference.speed_m_s)
        if not (math.isfinite(vr) and vr > 1.0):
            vr = self.params.aircraft.cruise_airspeed_m_s
        return vr

    def update(self, t_s: float, state: VehicleState, reference: Reference) -> AttitudeCommand:
        """One control step: ``u_c`` for the vehicle's inner loop (see the module docstring).

        The arithmetic runs as two compiled kernels (:mod:`gcs.control.step`): step 1 and
        the airspeed, then, after the envelope guard and the reference lookup, steps 2-7.
        """
        if not self._ready:
            self.reset(t_s, state, reference, self._resume_t_ref_s)
        par = self.params
        path = par.mode == "path"
        if par is not self._packed_for:
            self._pack()
        vr = self._ref_speed(reference)
        t_s = float(t_s)
        try:
            v = state.v_enu_m_s.tolist()
            w = state.wind_enu_m_s.tolist()
            vx, vy, vz = v
            wx, wy, wz = w
        except (AttributeError, ValueError):  # not an array of 3 (a test's tuple)
            vx, vy, vz = _floats3(state.v_enu_m_s)
            wx, wy, wz = _floats3(state.wind_enu_m_s)
        a_prev = self._a_c
        j_c = self._j_c
        s, sd, sdd = self._s
        # 1. Integrate the controller's states over the elapsed time (explicit Euler with
        # the derivatives chosen last step: the commands were held over it); 2. the
        # air-relative velocity with the wind estimate.
        t, dt, a0, a1, a2, s, sd, sdd, sd_lo, _, v_air = advance(
            t_s, self._t, par.dt_max_s, path, a_prev[0], a_prev[1], a_prev[2],
            j_c[0], j_c[1], j_c[2], s, sd, sdd, self._s3, self._sd_cap, vr,
            par.s_dot_min_ratio, par.s_dot_max_ratio, par.s_ddot_limit_m_s2,
            vx, vy, vz, wx, wy, wz,
        )  # fmt: skip
        self._t = t
        env = self.envelope
        mode = EnvelopeMode.NORMAL
        if par.protect_envelope:
            mode = self.guard.update(t, v_air, state.roll_rad, state.pitch_rad)
            if mode is EnvelopeMode.RECOVERY:
                p_now = self._vec(state.p_enu_m)
                return self._recover(t_s, state, reference, p_now, s if path else None, v_air)
        # Bank and load factor within the lift the airspeed gives (with a margin): at low
        # speed a turn must not stall the wing, so the path gives way first.
        bank_lim = par.bank_limit_rad
        n_lim = par.load_factor_max
        if par.protect_envelope:
            bank_lim = min(bank_lim, env.bank_available_rad(v_air))
            n_lim = min(n_lim, env.load_factor_available(v_air))

        # 3. Reference: x_r(t) or x_r(s(t)) (the chain rule is in the kernel).
        t_ref = t if not path else s / vr
        smp = reference.sample(t_ref)
        try:
            px, py, pz = state.p_enu_m.tolist()
            pr0, pr1, pr2 = smp.p_enu_m.tolist()
            vr0, vr1, vr2 = smp.v_enu_m_s.tolist()
            ar0, ar1, ar2 = smp.a_enu_m_s2.tolist()
            jr0, jr1, jr2 = smp.j_enu_m_s3.tolist()
        except (AttributeError, ValueError):
            px, py, pz = _floats3(state.p_enu_m)
            pr0, pr1, pr2 = _floats3(smp.p_enu_m)
            vr0, vr1, vr2 = _floats3(smp.v_enu_m_s)
            ar0, ar1, ar2 = _floats3(smp.a_enu_m_s2)
            jr0, jr1, jr2 = _floats3(smp.j_enu_m_s3)
        h, b, rz = self._v_hat, self._bias, self._r_z
        v_c = par.cruise_airspeed_m_s if par.cruise_airspeed_m_s is not None else vr
        (
            ok, a_c, j_c, r_z, s_state, s3, alpha, roll, sd_cap, v_hat, bias, b_used,
            pitch, yaw, w_vx_c, w_vy_c, thrust_n, e_raw, ed, edd, a_vx, a_vz, _, saturated,
        ) = track(
            self._packed, path, par.accel_feedback == "observer", par.s_lead_margin is not None,
            mode is EnvelopeMode.AIRSPEED, dt, vr, v_c, a_prev[0], a_prev[1], a_prev[2],
            a0, a1, a2, s, sd, sdd, sd_lo, bank_lim, n_lim, px, py, pz,
            vx, vy, vz, wx, wy, wz, h[0], h[1], h[2], b[0], b[1], b[2],
            pr0, pr1, pr2, vr0, vr1, vr2, ar0, ar1, ar2,
            jr0, jr1, jr2, rz[0], rz[1], rz[2], self._alpha, self._roll,
        )  # fmt: skip
        # The observer and the lead cap keep what they saw even if the step is dropped.
        self._v_hat, self._bias = v_hat, bias
        if path and par.s_lead_margin is not None:
            self._sd_cap = sd_cap
        if not ok:
            # Unreachable with finite inputs; kept so a NaN can never reach the vehicle.
            return self._fallback(t_s)
        self._a_c = a_c
        self._j_c = j_c
        self._r_z = r_z
        self._s = s_state
        self._s3 = s3
        self._alpha = alpha
        self._roll = roll
        t_cmd = t_s if math.isfinite(t_s) else self._t
        # Built field by field (every field, as tests/test_controller.py checks): the
        # frozen dataclass's __init__ sets each through object.__setattr__.
        cmd = _new_object(AttitudeCommand)
        cmd.__dict__.update(
            t_s=t_cmd,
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
            t_cmd, par.mode, t_ref, s, sd, sdd, e_raw, ed, edd, b_used, a_vx, a_vz,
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
