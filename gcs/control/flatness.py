"""Differential flatness of coordinated flight (paper Sec. II-III, DESIGN 5).

The flat output is the position ``x`` (world frame W, ENU). The velocity frame V has x
along the air-relative velocity and z "down" in the symmetry plane; ``R_world_vel`` maps
V to W. With ``a_v = [a_vx, 0, a_vz]`` the model is (paper Eq. system_dynamics4-5)

    x_dot = V R e1,   x_ddot = g + R a_v,   R_dot = R hat(w_v),
    w_vy = -(a_vz + g_vz) / V,   w_vz = g_vy / V,   g_v = R^T g.

Differentiating ``x_ddot`` gives ``x''' = R (w_v x a_v + a_v_dot)``; with ``u = R^T x'''``
the inversion (paper Eq. differential_flatness, derived in DESIGN 5) is

    a_vx_dot = u1 - w_vy a_vz,   w_vx = (w_vz a_vx - u2) / a_vz,   a_vz_dot = u3 + w_vy a_vx.

For an arc-length reference ``x_r(s(t))`` (paper Eq. time_param_differential_flatness,
time_param_M) the axial acceleration is prescribed and ``s'''`` takes its place:

    M [s''', w_vx, a_vz_dot]^T = [a_vz w_vy + a_vx_dot, a_vx w_vz, -a_vx w_vy]^T - R^T j_rest,
    M = [R^T x_s | (0, a_vz, 0)^T | (0, 0, -1)^T],

where ``x''' = x_s s''' + j_rest`` and ``j_rest = x_sss s_dot^3 + 3 x_ss s_dot s_ddot``
(+ any feedback jerk). The paper's first right-hand entry reads ``a_vz_dot`` and its
feedback term ``k2 e'''``: both are typesetting slips; the derivation gives ``a_vx_dot``
and ``k2 e''``.

Public functions take numpy arrays of shape (3,) or (N, 3) (rotations (3, 3) or
(N, 3, 3)). The controller's hot path uses the plain-float twins at the bottom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.core.frames import euler_from_R_world
from gcs.core.units import G_M_S2

V_MIN_M_S = 1.0
"""Speeds are clamped to at least this in divisions (the flatness singularity V -> 0)."""

A_VZ_MIN_M_S2 = 0.2 * G_M_S2
"""|a_vz| is bounded below by this (the singularity of zero load factor, a_vz -> 0)."""


@dataclass(frozen=True)
class FlatAttitude:
    """Velocity-frame attitude and accelerations of a flat state.

    ``R_world_vel`` is (3, 3) or (N, 3, 3), columns ``r_x, r_y, r_z`` in ENU;
    ``a_vx`` and ``a_vz`` in m/s^2, ``V`` (airspeed, clamped) in m/s.
    """

    R_world_vel: np.ndarray
    a_vx: float | np.ndarray
    a_vz: float | np.ndarray
    V: float | np.ndarray


@dataclass(frozen=True)
class FlatInputs:
    """Inputs of the coordinated-flight model (paper u = [a_vx_dot, w_vx, a_vz_dot]).

    Rates in rad/s (velocity frame), acceleration rates in m/s^3. ``w_vy`` and ``w_vz``
    are the coordinated-flight rates of Eq. system_dynamics5.
    """

    a_vx_dot: float | np.ndarray
    w_vx: float | np.ndarray
    w_vy: float | np.ndarray
    w_vz: float | np.ndarray
    a_vz_dot: float | np.ndarray


@dataclass(frozen=True)
class PathFlatInputs:
    """Solution of Eq. time_param_differential_flatness: ``[s''', w_vx, a_vz_dot]``."""

    s_dddot: float | np.ndarray
    w_vx: float | np.ndarray
    w_vy: float | np.ndarray
    w_vz: float | np.ndarray
    a_vz_dot: float | np.ndarray


def _gravity(g_m_s2: float) -> np.ndarray:
    return np.array([0.0, 0.0, -g_m_s2])


def _normalise(v: np.ndarray, fallback: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > eps
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def level_r_z(r_x: np.ndarray) -> np.ndarray:
    """The wings-level z axis for a velocity direction: in the vertical plane, downwards.

    Falls back to world east-pointing-down when ``r_x`` is vertical.
    """
    down = np.array([0.0, 0.0, -1.0])
    rz = down - np.sum(down * r_x, axis=-1, keepdims=True) * r_x
    # A nearly vertical r_x leaves a tiny, inaccurate horizontal part: use east instead.
    return _normalise(rz, np.broadcast_to(np.array([1.0, 0.0, 0.0]), rz.shape), eps=1e-6)


def flat_state(
    v_air_enu_m_s: np.ndarray,
    a_enu_m_s2: np.ndarray,
    g_m_s2: float = G_M_S2,
    *,
    r_z_hint: np.ndarray | None = None,
    a_vz_min_m_s2: float = A_VZ_MIN_M_S2,
    v_min_m_s: float = V_MIN_M_S,
) -> FlatAttitude:
    """Attitude and accelerations from velocity and acceleration (DESIGN 5, Sec. III-A).

    ``r_x = v/|v|``, ``a_vx = r_x.(a - g)``, ``a_n = a - g - a_vx r_x``,
    ``a_vz = -|a_n|``, ``r_z = a_n / a_vz``, ``r_y = r_z x r_x``.

    Guards: ``V`` is clamped to ``v_min_m_s`` (and ``r_x`` falls back to east for a zero
    velocity); ``|a_vz|`` is bounded below by ``a_vz_min_m_s2``, and below that bound
    ``r_z`` blends continuously towards ``r_z_hint`` (the previous ``r_z``) or, without a
    hint, the wings-level axis, so a vanishing normal acceleration never flips the frame.
    """
    v = np.asarray(v_air_enu_m_s, dtype=float)
    a = np.asarray(a_enu_m_s2, dtype=float)
    v, a = np.broadcast_arrays(v, a)
    speed = np.linalg.norm(v, axis=-1)
    r_x = _normalise(v, np.broadcast_to(np.array([1.0, 0.0, 0.0]), v.shape))
    f = a - _gravity(g_m_s2)
    a_vx = np.sum(r_x * f, axis=-1)
    a_n = f - a_vx[..., None] * r_x
    n = np.linalg.norm(a_n, axis=-1)
    if r_z_hint is None:
        fallback = level_r_z(r_x)
    else:
        h = np.broadcast_to(np.asarray(r_z_hint, dtype=float), v.shape)
        h = h - np.sum(h * r_x, axis=-1, keepdims=True) * r_x
        fallback = _normalise(h, level_r_z(r_x))
    # Below the bound the direction is -a_n plus a share of the fallback that grows to
    # a_vz_min when a_n vanishes: continuous at the bound, defined at zero.
    deficit = np.maximum(a_vz_min_m_s2 - n, 0.0)[..., None]
    r_z = _normalise(-a_n + deficit * fallback, fallback)
    # One Gram-Schmidt step: the blend and the fallbacks are perpendicular to r_x only up
    # to rounding, and a frame must be orthonormal to machine precision.
    r_z = _normalise(r_z - np.sum(r_z * r_x, axis=-1, keepdims=True) * r_x, fallback)
    r_y = np.cross(r_z, r_x)
    R = np.stack([r_x, r_y, r_z], axis=-1)
    a_vz = -np.maximum(n, a_vz_min_m_s2)
    V = np.maximum(speed, v_min_m_s)
    if R.ndim == 2:
        return FlatAttitude(R, float(a_vx), float(a_vz), float(V))
    return FlatAttitude(R, a_vx, a_vz, V)


def coordinated_rates(
    R_world_vel: np.ndarray,
    a_vz: float | np.ndarray,
    V: float | np.ndarray,
    g_m_s2: float = G_M_S2,
    v_min_m_s: float = V_MIN_M_S,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. system_dynamics5: ``w_vy = -(a_vz + g_vz)/V``, ``w_vz = g_vy/V``, ``g_v = R^T g``."""
    R = np.asarray(R_world_vel, dtype=float)
    # g_v = R^T g = -g * (third row of R); only the z row of R matters.
    g_vy = -g_m_s2 * R[..., 2, 1]
    g_vz = -g_m_s2 * R[..., 2, 2]
    Vc = np.maximum(V, v_min_m_s)
    return -(np.asarray(a_vz) + g_vz) / Vc, g_vy / Vc


def flat_inputs(
    R_world_vel: np.ndarray,
    a_vx: float | np.ndarray,
    a_vz: float | np.ndarray,
    V: float | np.ndarray,
    j_enu_m_s3: np.ndarray,
    g_m_s2: float = G_M_S2,
    *,
    a_vz_min_m_s2: float = A_VZ_MIN_M_S2,
) -> FlatInputs:
    """Eq. differential_flatness: the model inputs that produce the jerk ``x'''``.

    ``u = R^T x'''``; ``a_vx_dot = u1 - w_vy a_vz``, ``w_vx = (w_vz a_vx - u2)/a_vz``,
    ``a_vz_dot = u3 + w_vy a_vx``. ``a_vz`` is bounded away from zero in the division.
    """
    R = np.asarray(R_world_vel, dtype=float)
    u = np.einsum("...ji,...j->...i", R, np.asarray(j_enu_m_s3, dtype=float))
    w_vy, w_vz = coordinated_rates(R, a_vz, V, g_m_s2)
    a_vz_safe = np.minimum(np.asarray(a_vz, dtype=float), -a_vz_min_m_s2)
    a_vx_dot = u[..., 0] - w_vy * a_vz
    w_vx = (w_vz * a_vx - u[..., 1]) / a_vz_safe
    a_vz_dot = u[..., 2] + w_vy * a_vx
    return FlatInputs(a_vx_dot, w_vx, w_vy, w_vz, a_vz_dot)


def path_flat_inputs(
    R_world_vel: np.ndarray,
    a_vx: float | np.ndarray,
    a_vz: float | np.ndarray,
    V: float | np.ndarray,
    a_vx_dot: float | np.ndarray,
    x_s: np.ndarray,
    j_rest_enu_m_s3: np.ndarray,
    g_m_s2: float = G_M_S2,
    *,
    a_vz_min_m_s2: float = A_VZ_MIN_M_S2,
    tangent_min: float = 0.2,
) -> PathFlatInputs:
    """Eq. time_param_differential_flatness with the decoupling matrix M (time_param_M).

    Solves ``M [s''', w_vx, a_vz_dot] = [a_vz w_vy + a_vx_dot, a_vx w_vz, -a_vx w_vy]
    - R^T j_rest`` for a prescribed ``a_vx_dot``, where ``x''' = x_s s''' + j_rest``.
    M is lower triangular: ``det M = -a_vz (r_x . x_s)``. The tangent projection
    ``r_x . x_s`` (1 when the aircraft flies along the path) is bounded below by
    ``tangent_min``, ``|a_vz|`` by ``a_vz_min_m_s2``.
    """
    R = np.asarray(R_world_vel, dtype=float)
    b = np.einsum("...ji,...j->...i", R, np.asarray(x_s, dtype=float))
    c = np.einsum("...ji,...j->...i", R, np.asarray(j_rest_enu_m_s3, dtype=float))
    w_vy, w_vz = coordinated_rates(R, a_vz, V, g_m_s2)
    rhs1 = a_vz * w_vy + a_vx_dot - c[..., 0]
    rhs2 = a_vx * w_vz - c[..., 1]
    rhs3 = -a_vx * w_vy - c[..., 2]
    b1 = np.maximum(b[..., 0], tangent_min)
    a_vz_safe = np.minimum(np.asarray(a_vz, dtype=float), -a_vz_min_m_s2)
    s3 = rhs1 / b1
    w_vx = (rhs2 - b[..., 1] * s3) / a_vz_safe
    a_vz_dot = b[..., 2] * s3 - rhs3
    return PathFlatInputs(s3, w_vx, w_vy, w_vz, a_vz_dot)


@dataclass(frozen=True)
class FlatReference:
    """Everything a reference implies for the aircraft, sample by sample."""

    attitude: FlatAttitude
    inputs: FlatInputs
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rad: np.ndarray


def flat_reference(
    v_air_enu_m_s: np.ndarray,
    a_enu_m_s2: np.ndarray,
    j_enu_m_s3: np.ndarray,
    g_m_s2: float = G_M_S2,
) -> FlatReference:
    """Attitude, bank and model inputs along a sampled reference (no wind: pass v - w).

    Useful to show the bank a plan needs: ``flat_reference(v, a, j).roll_rad``.
    """
    att = flat_state(v_air_enu_m_s, a_enu_m_s2, g_m_s2)
    inp = flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, j_enu_m_s3, g_m_s2)
    roll, pitch, yaw = euler_from_R_world(att.R_world_vel)
    return FlatReference(att, inp, roll, pitch, yaw)


# --------------------------------------------------------------------------------------
# Plain-float twins for the controller's hot path. numpy costs about a microsecond per
# call on 3-vectors; these keep a controller step well under 100 us. Tested against the
# array versions above.

Vec3 = tuple[float, float, float]


def flat_state_f(
    vx: float,
    vy: float,
    vz: float,
    fx: float,
    fy: float,
    fz: float,
    hint: Vec3,
    a_vz_min: float,
    v_min: float,
) -> tuple[Vec3, Vec3, Vec3, float, float, float]:
    """:func:`flat_state` for one sample, given the specific force ``f = a - g``.

    Returns ``(r_x, r_y, r_z, a_vx, a_vz, V)``; ``hint`` is the previous ``r_z`` (or any
    vector; it is projected and falls back to the level axis).
    """
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed > 1e-9:
        rx0, rx1, rx2 = vx / speed, vy / speed, vz / speed
    else:
        rx0, rx1, rx2 = 1.0, 0.0, 0.0
    a_vx = rx0 * fx + rx1 * fy + rx2 * fz
    n0, n1, n2 = fx - a_vx * rx0, fy - a_vx * rx1, fz - a_vx * rx2
    n = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if n >= a_vz_min:
        rz0, rz1, rz2 = -n0 / n, -n1 / n, -n2 / n
    else:
        h0, h1, h2 = hint
        d = h0 * rx0 + h1 * rx1 + h2 * rx2
        h0, h1, h2 = h0 - d * rx0, h1 - d * rx1, h2 - d * rx2
        hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
        if hn > 1e-6:
            h0, h1, h2 = h0 / hn, h1 / hn, h2 / hn
        else:
            # Level axis: down minus its projection on r_x.
            h0, h1, h2 = rx2 * rx0, rx2 * rx1, -1.0 + rx2 * rx2
            hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
            if hn > 1e-6:
                h0, h1, h2 = h0 / hn, h1 / hn, h2 / hn
            else:
                h0, h1, h2 = 1.0, 0.0, 0.0
        k = a_vz_min - n
        z0, z1, z2 = -n0 + k * h0, -n1 + k * h1, -n2 + k * h2
        d = z0 * rx0 + z1 * rx1 + z2 * rx2
        z0, z1, z2 = z0 - d * rx0, z1 - d * rx1, z2 - d * rx2
        zn = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        if zn > 1e-9:
            rz0, rz1, rz2 = z0 / zn, z1 / zn, z2 / zn
        else:
            rz0, rz1, rz2 = h0, h1, h2
        n = a_vz_min
    # r_y = r_z x r_x
    ry0 = rz1 * rx2 - rz2 * rx1
    ry1 = rz2 * rx0 - rz0 * rx2
    ry2 = rz0 * rx1 - rz1 * rx0
    V = speed if speed > v_min else v_min
    return (rx0, rx1, rx2), (ry0, ry1, ry2), (rz0, rz1, rz2), a_vx, -n, V


def coordinated_flight_rhs(y: np.ndarray, u: np.ndarray, g_m_s2: float = G_M_S2) -> np.ndarray:
    """The coordinated-flight model as an ODE (paper Eq. system_dynamics4-5), no wind.

    ``y = [p_enu (3), V, R_world_vel row-major (9), a_vx, a_vz]`` (15,),
    ``u = [a_vx_dot, w_vx, a_vz_dot]`` (the flat inputs). Returns ``dy/dt``:
    ``p_dot = V r_x``, ``V_dot = a_vx + g_vx``, ``R_dot = R hat(w_v)`` with ``w_vy, w_vz``
    from the coordinated-flight constraints. It is the forward map that
    :func:`flat_inputs` inverts (the round-trip tests integrate it).
    """
    R = y[4:13].reshape(3, 3)
    V = max(float(y[3]), V_MIN_M_S)
    a_vx, a_vz = float(y[13]), float(y[14])
    g_v = R.T @ np.array([0.0, 0.0, -g_m_s2])
    w_vx = float(u[1])
    w_vy = -(a_vz + g_v[2]) / V
    w_vz = g_v[1] / V
    w_hat = np.array([[0.0, -w_vz, w_vy], [w_vz, 0.0, -w_vx], [-w_vy, w_vx, 0.0]])
    dy = np.empty(15)
    dy[0:3] = V * R[:, 0]
    dy[3] = a_vx + g_v[0]
    dy[4:13] = (R @ w_hat).reshape(9)
    dy[13] = u[0]
    dy[14] = u[2]
    return dy
