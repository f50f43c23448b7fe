"""The controller step's arithmetic as compiled kernels (:mod:`gcs.core.jit`).

:meth:`gcs.control.controller.FlatnessController.update` is the paper's Sec. III law on
plain floats; run by the interpreter it was the largest part of a simulated flight's
tick (about 70 us of 230). Its two halves run here as machine code, between the parts
that stay in Python (the envelope guard's mode changes and the reference lookup):

- :func:`advance`: step 1 and the airspeed of step 2 (integrating ``a_c`` and the path
  parameter over the elapsed time);
- :func:`track`: steps 2-7 (observer, chain rule, jerk feedback, flat map, saturations,
  inversion and the commands).

The numbered steps and the comments on why each limit is there are in
:meth:`~gcs.control.controller.FlatnessController.update`'s module docstring and in
the body of :func:`track`; the kernels give the interpreter's figures to the last bit
(``tests/test_flight_pinned.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gcs.aircraft.aero import (
    AircraftParams,
    axial_acceleration_range_core,
    thrust_and_alpha_core,
)
from gcs.core.frames import euler_from_axes, wrap_pi
from gcs.core.jit import kernel
from gcs.core.units import G_M_S2

from .flatness import flat_state_f

#: r_x . x_s at and below which the path parameter follows the wait law alone.
S_DECOUPLE_FLOOR = 0.2
#: The wait law: s'' tends to S_WAIT_ACCEL_GAIN (s_dot target - s_dot) at S_WAIT_JERK_GAIN,
#: a second-order lag of about 1 s (critically damped enough, and slower than the
#: tracking loop, so the point does not chase the aircraft's velocity noise).
S_WAIT_ACCEL_GAIN_PER_S = 1.0
S_WAIT_JERK_GAIN_PER_S = 3.0

# The packed parameters of :func:`track`: indices into the array :func:`pack_params` makes.
_K0, _K1, _K2 = 0, 1, 2
_OBSERVER_RAD_S = 3
_ACCEL_BIAS_MAX = 4
_SPEED_GAIN = 5
_FLIGHT_PATH_GAIN = 6
_PROTECT_STALL_RATIO = 7
_PROTECT_MAX_AIRSPEED = 8
_A_VZ_MIN = 9
_ROLL_RATE_LIMIT = 10
_PITCH_RATE_LIMIT = 11
_JERK_LIMIT = 12
_ERROR_LIMIT = 13
_ERROR_RATE_LIMIT = 14
_ERROR_ACCEL_LIMIT = 15
_S_DDDOT_LIMIT = 16
_S_DECOUPLE_MIN = 17
_S_WAIT_GAIN = 18
_S_LEAD_MARGIN = 19
_PITCH_MIN = 20
_PITCH_MAX = 21
_V_MIN = 22
_STALL = 23
# The aircraft model (gcs.aircraft.aero).
_RHO = 24
_WING_AREA = 25
_MASS = 26
_CL0 = 27
_CLA = 28
_CL_MIN = 29
_CL_MAX = 30
_CD0 = 31
_K_INDUCED = 32
_LIFT_OFFSET = 33
_THRUST_MAX = 34
_ALPHA_MIN = 35
_ALPHA_MAX = 36
_N_PARAMS = 37


#: The controller's parameters the kernel reads, by attribute, at their index.
_CONTROLLER_FIELDS = (
    ("k0", _K0),
    ("k1", _K1),
    ("k2", _K2),
    ("observer_rad_s", _OBSERVER_RAD_S),
    ("accel_bias_max_m_s2", _ACCEL_BIAS_MAX),
    ("speed_gain_per_s", _SPEED_GAIN),
    ("flight_path_gain_rad_s", _FLIGHT_PATH_GAIN),
    ("protect_stall_ratio", _PROTECT_STALL_RATIO),
    ("protect_max_airspeed_m_s", _PROTECT_MAX_AIRSPEED),
    ("a_vz_min_m_s2", _A_VZ_MIN),
    ("roll_rate_limit_rad_s", _ROLL_RATE_LIMIT),
    ("pitch_rate_limit_rad_s", _PITCH_RATE_LIMIT),
    ("jerk_limit_m_s3", _JERK_LIMIT),
    ("error_limit_m", _ERROR_LIMIT),
    ("error_rate_limit_m_s", _ERROR_RATE_LIMIT),
    ("error_accel_limit_m_s2", _ERROR_ACCEL_LIMIT),
    ("s_dddot_limit_m_s3", _S_DDDOT_LIMIT),
    ("s_decouple_min", _S_DECOUPLE_MIN),
    ("s_wait_gain_per_s", _S_WAIT_GAIN),
    ("pitch_min_rad", _PITCH_MIN),
    ("pitch_max_rad", _PITCH_MAX),
)
#: The aircraft model's figures the kernel reads (gcs.aircraft.aero), at their index.
_AIRCRAFT_FIELDS = (
    ("air_density_kg_m3", _RHO),
    ("wing_area_m2", _WING_AREA),
    ("mass_kg", _MASS),
    ("CL0", _CL0),
    ("CL_alpha_per_rad", _CLA),
    ("CL_min", _CL_MIN),
    ("CL_max", _CL_MAX),
    ("CD0", _CD0),
    ("induced_drag_factor", _K_INDUCED),
    ("lift_offset_m_s2", _LIFT_OFFSET),
    ("thrust_max_n", _THRUST_MAX),
    ("alpha_min_rad", _ALPHA_MIN),
    ("alpha_max_rad", _ALPHA_MAX),
)


def pack_params(params: Any, v_min_m_s: float, stall_speed_m_s: float) -> np.ndarray:
    """A :class:`~gcs.control.controller.ControllerParams`' gains, limits and aircraft
    model as :func:`track` reads them (``s_lead_margin`` None: 0, the cap is off), with
    the controller's speed floor and stall speed."""
    out = np.empty(_N_PARAMS)
    for name, i in _CONTROLLER_FIELDS:
        out[i] = getattr(params, name)
    lead = params.s_lead_margin
    out[_S_LEAD_MARGIN] = lead if lead is not None else 0.0
    out[_V_MIN] = v_min_m_s
    out[_STALL] = stall_speed_m_s
    aircraft: AircraftParams = params.aircraft
    for name, i in _AIRCRAFT_FIELDS:
        out[i] = getattr(aircraft, name)
    return out


_flat_state = kernel(flat_state_f)
_euler = kernel(euler_from_axes)
_wrap_pi = kernel(wrap_pi)
_thrust_and_alpha = kernel(thrust_and_alpha_core)
_axial_range = kernel(axial_acceleration_range_core)


@kernel
def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@kernel
def _clip_norm(x: float, y: float, z: float, limit: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        k = limit / n
        return x * k, y * k, z * k
    return x, y, z


@kernel
def _clip_hv(x: float, y: float, z: float, limit: float) -> tuple[float, float, float]:
    """Clip the horizontal part's norm and the vertical part separately: a height error
    the motor cannot make up (a climb too steep) must not shrink the lateral feedback."""
    n = math.sqrt(x * x + y * y)
    if n > limit:
        x, y = x * limit / n, y * limit / n
    return x, y, _clip(z, -limit, limit)


@kernel
def finite3(x: float, y: float, z: float) -> tuple[float, float, float]:
    """A 3-vector with non-finite entries replaced by 0 (never propagate NaN)."""
    if math.isfinite(x + y + z):
        return x, y, z
    return (
        x if math.isfinite(x) else 0.0,
        y if math.isfinite(y) else 0.0,
        z if math.isfinite(z) else 0.0,
    )


@kernel
def advance(
    t_s: float,
    t_prev_s: float,
    dt_max_s: float,
    path: bool,
    a0: float,
    a1: float,
    a2: float,
    j0: float,
    j1: float,
    j2: float,
    s: float,
    sd: float,
    sdd: float,
    s3: float,
    sd_cap: float,
    vr: float,
    s_dot_min_ratio: float,
    s_dot_max_ratio: float,
    s_ddot_limit_m_s2: float,
    vx: float,
    vy: float,
    vz: float,
    wx: float,
    wy: float,
    wz: float,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:
    """Step 1 (integrate ``a_c`` with last step's jerk, and ``s, s_dot, s_ddot`` in path
    mode) and the airspeed: ``(t, dt, a_c, s, s_dot, s_ddot, s_dot_lo, s_dot_hi, V)``."""
    finite_t = math.isfinite(t_s)
    dt = t_s - t_prev_s if finite_t else 0.0
    dt = _clip(dt, 0.0, dt_max_s)
    t = t_s if finite_t else t_prev_s
    a0, a1, a2 = a0 + dt * j0, a1 + dt * j1, a2 + dt * j2
    sd_lo = sd_hi = 0.0
    if path:
        s = s + dt * sd + 0.5 * dt * dt * sdd
        sd = sd + dt * sdd
        sdd = _clip(sdd + dt * s3, -s_ddot_limit_m_s2, s_ddot_limit_m_s2)
        sd_lo, sd_hi = s_dot_min_ratio * vr, s_dot_max_ratio * vr
        if sd <= sd_lo:
            sd, sdd = sd_lo, max(sdd, 0.0)
        elif sd >= sd_hi:
            sd, sdd = sd_hi, min(sdd, 0.0)
        if sd > sd_cap:
            # Ahead of where the aircraft's progress puts it (the cap of the last step):
            # held there, as at the ceiling.
            sd, sdd = max(sd_cap, sd_lo), min(sdd, 0.0)
    else:
        s, sd, sdd = vr * t, vr, 0.0
    vx, vy, vz = finite3(vx, vy, vz)
    wx, wy, wz = finite3(wx, wy, wz)
    va0, va1, va2 = vx - wx, vy - wy, vz - wz
    v_air = math.sqrt(va0 * va0 + va1 * va1 + va2 * va2)
    return t, dt, a0, a1, a2, s, sd, sdd, sd_lo, sd_hi, v_air


@kernel
def track(
    par: np.ndarray,
    path: bool,
    observer: bool,
    lead_cap: bool,
    airspeed_priority: bool,
    dt: float,
    vr: float,
    v_c: float,
    ap0: float,
    ap1: float,
    ap2: float,
    a0: float,
    a1: float,
    a2: float,
    s: float,
    sd: float,
    sdd: float,
    sd_lo: float,
    bank_lim: float,
    n_lim: float,
    px: float,
    py: float,
    pz: float,
    vx: float,
    vy: float,
    vz: float,
    wx: float,
    wy: float,
    wz: float,
    h0: float,
    h1: float,
    h2: float,
    b0: float,
    b1: float,
    b2: float,
    pr0: float,
    pr1: float,
    pr2: float,
    vr0: float,
    vr1: float,
    vr2: float,
    ar0: float,
    ar1: float,
    ar2: float,
    jr0: float,
    jr1: float,
    jr2: float,
    rzp0: float,
    rzp1: float,
    rzp2: float,
    alpha_prev: float,
    roll_prev: float,
) -> tuple[Any, ...]:
    """Steps 2-7 of :meth:`~gcs.control.controller.FlatnessController.update` for one
    step: ``ap`` is ``a_c`` before step 1's integration, ``a`` after; ``h``, ``b`` the
    observer's velocity and bias; ``pr, vr, ar, jr`` the reference sample; ``rzp``,
    ``alpha_prev``, ``roll_prev`` the last step's ``r_z``, angle of attack and roll."""
    g = G_M_S2
    p = finite3(px, py, pz)
    v = finite3(vx, vy, vz)
    w = finite3(wx, wy, wz)
    va = (v[0] - w[0], v[1] - w[1], v[2] - w[2])
    v_air = math.sqrt(va[0] * va[0] + va[1] * va[1] + va[2] * va[2])
    v_min = par[_V_MIN]

    # 2. Velocity observer: v_hat' = a_c + b + l1 (v - v_hat), b' = l2 (v - v_hat).
    if observer:
        wo = par[_OBSERVER_RAD_S]
        l1, l2 = 2.0 * wo, wo * wo
        # Trapezoidal prediction: with a_c ramping over the step, Euler would leave a
        # bias of dt/2 times the jerk in b (0.01 m/s^2 in a 45 m turn at 50 Hz).
        h0 = h0 + dt * (0.5 * (ap0 + a0) + b0)
        h1 = h1 + dt * (0.5 * (ap1 + a1) + b1)
        h2 = h2 + dt * (0.5 * (ap2 + a2) + b2)
        i0, i1, i2 = v[0] - h0, v[1] - h1, v[2] - h2
        h0, h1, h2 = h0 + l1 * dt * i0, h1 + l1 * dt * i1, h2 + l1 * dt * i2
        b0, b1, b2 = _clip_norm(
            b0 + l2 * dt * i0, b1 + l2 * dt * i1, b2 + l2 * dt * i2, par[_ACCEL_BIAS_MAX]
        )
        fb0, fb1, fb2 = b0, b1, b2
    else:
        fb0 = fb1 = fb2 = 0.0

    # 3. Reference: x_r(t) or x_r(s(t)) with the chain rule.
    pr = finite3(pr0, pr1, pr2)
    vrv = finite3(vr0, vr1, vr2)
    arv = finite3(ar0, ar1, ar2)
    jrv = finite3(jr0, jr1, jr2)
    sd_cap = math.inf
    along_m = v_along = 0.0
    if path:
        iv = 1.0 / vr
        iv3 = iv**3.0
        xs = (vrv[0] * iv, vrv[1] * iv, vrv[2] * iv)
        xss = (arv[0] * iv * iv, arv[1] * iv * iv, arv[2] * iv * iv)
        xsss = (jrv[0] * iv3, jrv[1] * iv3, jrv[2] * iv3)
        sd2, sd3 = sd * sd, sd * sd * sd
        # The aircraft's ground speed along the tangent and its along-track position
        # from the point: the lead cap here and the wait law (step 6) use both.
        d0, d1, d2 = p[0] - pr[0], p[1] - pr[1], p[2] - pr[2]
        along_m = d0 * xs[0] + d1 * xs[1] + d2 * xs[2]
        v_along = v[0] * xs[0] + v[1] * xs[1] + v[2] * xs[2]
        if lead_cap:
            # The paper's decoupling puts the point abeam of the aircraft's heading.
            # Carried wide of a loiter by a gust, heading behind the tangent, that
            # is far ahead along the circle: the point ran 20-37 m ahead of the
            # aircraft's closest point (seeds 3, 7, 16 of the robustness grid's
            # paper mission). x_s is a unit tangent, so x_ss = kappa n and
            # (p - x_r) . x_ss = kappa y, y the offset towards the centre.
            kappa_y = d0 * xss[0] + d1 * xss[1] + d2 * xss[2]
            v_closest = max(v_along, 0.0) / max(1.0 - kappa_y, 0.5)
            sd_cap = (1.0 + par[_S_LEAD_MARGIN]) * v_closest + par[_S_WAIT_GAIN] * along_m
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
    e = _clip_hv(e_raw[0], e_raw[1], e_raw[2], par[_ERROR_LIMIT])
    ed = _clip_hv(v_r[0] - v[0], v_r[1] - v[1], v_r[2] - v[2], par[_ERROR_RATE_LIMIT])
    edd = _clip_hv(a_r[0] - a0 - fb0, a_r[1] - a1 - fb1, a_r[2] - a2 - fb2, par[_ERROR_ACCEL_LIMIT])
    k0, k1, k2 = par[_K0], par[_K1], par[_K2]
    jf = _clip_norm(
        j_rest[0] + k2 * edd[0] + k1 * ed[0] + k0 * e[0],
        j_rest[1] + k2 * edd[1] + k1 * ed[1] + k0 * e[1],
        j_rest[2] + k2 * edd[2] + k1 * ed[2] + k0 * e[2],
        par[_JERK_LIMIT],
    )

    # 5. Commanded flat state from a_c (DESIGN 5 flat map, air-relative r_x).
    a_vz_min = par[_A_VZ_MIN]
    r_x, r_y, r_z, a_vx, a_vz, V = _flat_state(
        va[0], va[1], va[2], a0, a1, a2 + g, (rzp0, rzp1, rzp2), a_vz_min, v_min
    )
    saturated = False
    # The normal acceleration was changed by a limit: the jerk no longer describes the
    # commanded attitude's motion, so neither does the roll rate it implies.
    shaped = False
    k_v = par[_SPEED_GAIN]
    if path:
        a_vx = g * r_x[2] + k_v * (v_c - v_air)
        deficit = v_c - v_air
    else:
        # Time mode lets the airspeed vary, within a band: V_dot is held within
        # k_V (V_lo - V) .. k_V (V_hi - V), and only leaving the band is a deficit.
        v_lo = par[_PROTECT_STALL_RATIO] * par[_STALL]
        v_hi = par[_PROTECT_MAX_AIRSPEED]
        a_eq = g * r_x[2]
        a_vx = _clip(a_vx, a_eq + k_v * (v_lo - v_air), a_eq + k_v * (v_hi - v_air))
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
        q = par[_RHO] * v_air * v_air * par[_WING_AREA] / (2.0 * par[_MASS])
        a_lo, a_hi = _axial_range(
            q,
            par[_CL0],
            par[_CLA],
            par[_CL_MIN],
            par[_CL_MAX],
            par[_CD0],
            par[_K_INDUCED],
            par[_THRUST_MAX],
            par[_MASS],
            alpha_prev,
        )
        kd = k_v * deficit
        if airspeed_priority and deficit > 0.0:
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
        vg = max(v_air, v_min) * par[_FLIGHT_PATH_GAIN]
        f_up_hi = g * cg + vg * (g_hi - gamma)
        f_up_lo = g * cg + vg * (g_lo - gamma)
        f_up_new = _clip(f_up, min(f_up_lo, f_up_hi), f_up_hi)
        if f_up_new != f_up:
            saturated = shaped = True
            fn0 = f_up_new * n_up[0] + f_lat * n_lat[0]
            fn1 = f_up_new * n_up[1] + f_lat * n_lat[1]
            fn2 = f_up_new * n_up[2] + f_lat * n_lat[2]
            fn = math.sqrt(fn0 * fn0 + fn1 * fn1 + fn2 * fn2)
            if fn >= a_vz_min:
                r_z = (-fn0 / fn, -fn1 / fn, -fn2 / fn)
                a_vz = -fn
            else:
                a_vz = -a_vz_min
            r_y = (
                r_z[1] * r_x[2] - r_z[2] * r_x[1],
                r_z[2] * r_x[0] - r_z[0] * r_x[2],
                r_z[0] * r_x[1] - r_z[1] * r_x[0],
            )

    # Bank limit: rotate r_z about r_x to the limit, keeping the lift's vertical part.
    roll, _, _ = _euler(r_x, r_y, r_z)
    if abs(roll) > bank_lim:
        hx, hy = r_x[0], r_x[1]
        hn = math.sqrt(hx * hx + hy * hy)
        # A vertical velocity has no bank; only the command is clipped then (in the
        # controller, which clips the roll it sends).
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
            a_vz = min(a_vz * math.cos(roll) / cm, -a_vz_min)
            roll = mu
            saturated = shaped = True
    a_vz_lo = -n_lim * g
    if a_vz < a_vz_lo:
        a_vz, saturated, shaped = a_vz_lo, True, True

    # Thrust and angle of attack (Sec. II-A), saturated; what they achieve goes back
    # into a_c (anti-windup). thrust_and_alpha_f's clamp of the airspeed and its test
    # for finite inputs, then the solve.
    v_clamped = min(max(v_air, v_min), 100.0)
    if math.isfinite(a_vx) and math.isfinite(a_vz) and math.isfinite(v_clamped):
        q = par[_RHO] * v_clamped * v_clamped * par[_WING_AREA] / (2.0 * par[_MASS])
        thrust_n, alpha, sol_a_vx, sol_a_vz, thrust_sat, alpha_sat = _thrust_and_alpha(
            q,
            par[_CL0],
            par[_CLA],
            par[_CL_MIN],
            par[_CL_MAX],
            par[_CD0],
            par[_K_INDUCED],
            par[_LIFT_OFFSET],
            par[_MASS],
            par[_THRUST_MAX],
            par[_ALPHA_MIN],
            par[_ALPHA_MAX],
            a_vx,
            a_vz,
            3,
        )
    else:
        thrust_n, alpha, sol_a_vx, sol_a_vz, thrust_sat, alpha_sat = (
            0.0,
            0.0,
            0.0,
            0.0,
            True,
            True,
        )
    if thrust_sat or alpha_sat:
        saturated = True
        shaped = shaped or alpha_sat
        a_vx, a_vz = sol_a_vx, min(sol_a_vz, -a_vz_min)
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
        a_vx_dot = -(w_vz * g_vy - w_vy * g_vz) - k_v * (a_vx + g_vx)
        bx = r_x[0] * xs[0] + r_x[1] * xs[1] + r_x[2] * xs[2]
        by = r_y[0] * xs[0] + r_y[1] * xs[1] + r_y[2] * xs[2]
        cx = r_x[0] * jf[0] + r_x[1] * jf[1] + r_x[2] * jf[2]
        decoupled = 1.0  # the paper's decoupling's share of s'''
        s3_wait = 0.0
        s_decouple_min = par[_S_DECOUPLE_MIN]
        if bx < s_decouple_min:
            # The aircraft heads far off the path's tangent (a gust carried it wide of
            # a loiter): the decoupling divides by r_x . x_s, near zero there and of
            # the wrong sign when it heads against the path, so it drove the point on
            # at 18 m/s, 50 m ahead of an aircraft making 6. Blend into a law that
            # waits for the aircraft instead: s_dot tends to its ground speed along
            # the tangent plus a share of the along-track error.
            decoupled = _clip(
                (bx - S_DECOUPLE_FLOOR) / (s_decouple_min - S_DECOUPLE_FLOOR), 0.0, 1.0
            )
            sd_wait = v_along + par[_S_WAIT_GAIN] * along_m
            s3_wait = S_WAIT_JERK_GAIN_PER_S * (S_WAIT_ACCEL_GAIN_PER_S * (sd_wait - sd) - sdd)
            # The interpreted form used math.hypot; a kernel cannot give its bits
            # (gcs.core.jit), and this branch is one of the rare ones.
            hn = math.sqrt(r_x[0] * r_x[0] + r_x[1] * r_x[1])
            if cx < 0.0 and hn > 1e-6:
                # The feedback asks to slow down along the heading: the reference is
                # behind. At a held airspeed only a turn gives that, so it becomes a
                # horizontal jerk across the heading, towards the reference's side
                # (level: along r_y, tilted by the bank, it would also ask to sink).
                lat = (-r_x[1] / hn, r_x[0] / hn)
                side = 1.0 if e_raw[0] * lat[0] + e_raw[1] * lat[1] >= 0.0 else -1.0
                kk = (1.0 - decoupled) * -cx * side
                jf = (jf[0] + kk * lat[0], jf[1] + kk * lat[1], jf[2])
        cy = r_y[0] * jf[0] + r_y[1] * jf[1] + r_y[2] * jf[2]
        # M = [b | (0, a_vz, 0) | (0, 0, -1)] is lower triangular: forward substitution
        # (its third row, a_vz_dot, is implied by integrating a_c with the jerk).
        s3 = (a_vz * w_vy + a_vx_dot - cx) / max(bx, 0.2)
        if decoupled < 1.0:
            s3 = decoupled * s3 + (1.0 - decoupled) * s3_wait
        s3 = _clip(s3, -par[_S_DDDOT_LIMIT], par[_S_DDDOT_LIMIT])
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
    _, pitch_v, yaw = _euler(r_x, r_y, r_z)
    pitch = _clip(pitch_v + alpha, par[_PITCH_MIN], par[_PITCH_MAX])
    if shaped:
        # Feed forward the rate of the roll command itself (zero at the bank limit).
        w_vx = _wrap_pi(roll - roll_prev) / dt if dt > 1e-6 else 0.0
    w_vx_c = _clip(w_vx, -par[_ROLL_RATE_LIMIT], par[_ROLL_RATE_LIMIT])
    w_vy_c = _clip(w_vy, -par[_PITCH_RATE_LIMIT], par[_PITCH_RATE_LIMIT])
    ok = (
        math.isfinite(a0)
        and math.isfinite(a1)
        and math.isfinite(a2)
        and math.isfinite(jc[0])
        and math.isfinite(jc[1])
        and math.isfinite(jc[2])
        and math.isfinite(s3)
        and math.isfinite(roll + pitch + yaw + w_vx_c + w_vy_c + thrust_n)
    )
    return (
        ok,
        (a0, a1, a2),
        jc,
        r_z,
        (s, sd, sdd),
        s3,
        alpha,
        roll,
        sd_cap,
        (h0, h1, h2),
        (b0, b1, b2),
        (fb0, fb1, fb2),
        pitch,
        yaw,
        w_vx_c,
        w_vy_c,
        thrust_n,
        e_raw,
        ed,
        edd,
        a_vx,
        a_vz,
        v_air,
        saturated,
    )
