"""Differential flatness of coordinated flight (paper Sec. III, DESIGN 5): laws and cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.analytic import CircleReference, FigureEightReference, SCurveReference
from gcs.control.flatness import (
    A_VZ_MIN_M_S2,
    coordinated_flight_rhs,
    coordinated_rates,
    flat_inputs,
    flat_reference,
    flat_state,
    flat_state_f,
    level_r_z,
    path_flat_inputs,
)
from gcs.core import frames
from gcs.core.frames import (
    R_world_from_euler,
    enu_from_ned,
    euler_from_axes,
    euler_from_R_world,
    ned_from_enu,
)
from gcs.core.units import G_M_S2

G_ENU = np.array([0.0, 0.0, -G_M_S2])

finite = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)


def _assert_rotation(R: np.ndarray) -> None:
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)


# -- fixed cases ------------------------------------------------------------------------


@pytest.mark.parametrize("course_deg", [0.0, 90.0, 200.0, -45.0])
def test_straight_level_flight_needs_one_g_and_no_rates(course_deg: float) -> None:
    c = math.radians(course_deg)
    v = 14.0 * np.array([math.sin(c), math.cos(c), 0.0])
    att = flat_state(v, np.zeros(3))
    assert att.a_vx == pytest.approx(0.0, abs=1e-12)
    assert att.a_vz == pytest.approx(-G_M_S2, abs=1e-12)
    assert pytest.approx(14.0) == att.V
    assert np.allclose(att.R_world_vel[:, 2], [0.0, 0.0, -1.0])  # DESIGN 2: r_z = -e_up
    _assert_rotation(att.R_world_vel)
    inp = flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, np.zeros(3))
    for rate in (inp.a_vx_dot, inp.w_vx, inp.w_vy, inp.w_vz, inp.a_vz_dot):
        assert rate == pytest.approx(0.0, abs=1e-12)
    roll, pitch, yaw = euler_from_R_world(att.R_world_vel)
    assert roll == pytest.approx(0.0, abs=1e-12)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    assert math.remainder(float(yaw) - c, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("clockwise", [True, False])
def test_45_m_circle_at_14_m_s_needs_23_94_deg_of_bank(clockwise: bool) -> None:
    ref = CircleReference(radius_m=45.0, speed=14.0, clockwise=clockwise, phase_rad=0.7)
    smp = ref.sample(3.0)
    att = flat_state(smp.v_enu_m_s, smp.a_enu_m_s2)
    roll, pitch, _ = euler_from_R_world(att.R_world_vel)
    # Right turn (clockwise seen from above) = right wing down = positive roll.
    assert math.degrees(roll) == pytest.approx(23.94 if clockwise else -23.94, abs=0.05)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    # Load factor 1/cos(phi): the lift carries weight and centripetal force.
    assert att.a_vz == pytest.approx(-math.hypot(G_M_S2, 14.0**2 / 45.0), rel=1e-12)
    # Steady turn at omega = V / r: the body rates are omega (sin phi, cos phi) about y, z.
    inp = flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, smp.j_enu_m_s3)
    omega = 14.0 / 45.0
    assert inp.w_vx == pytest.approx(0.0, abs=1e-12)
    assert inp.w_vy == pytest.approx(omega * math.sin(abs(roll)), rel=1e-9)
    assert inp.w_vz == pytest.approx(math.copysign(omega * math.cos(roll), roll), rel=1e-9)
    assert inp.a_vx_dot == pytest.approx(0.0, abs=1e-12)
    assert inp.a_vz_dot == pytest.approx(0.0, abs=1e-12)


def test_kappa_0_02_at_14_m_s_needs_21_8_deg() -> None:
    """DESIGN 3: kappa_max = g tan(phi) / V^2; kappa 0.02 is 21.8 deg at 14 m/s."""
    att = flat_state(np.array([0.0, 14.0, 0.0]), np.array([-0.02 * 14.0**2, 0.0, 0.0]))
    roll, _, _ = euler_from_R_world(att.R_world_vel)
    assert math.degrees(roll) == pytest.approx(-21.8, abs=0.05)


def test_climb_and_dive_pitch_sign() -> None:
    gamma = math.radians(10.0)
    v = 14.0 * np.array([0.0, math.cos(gamma), math.sin(gamma)])
    att = flat_state(v, np.zeros(3))
    _, pitch, yaw = euler_from_R_world(att.R_world_vel)
    assert math.degrees(pitch) == pytest.approx(10.0)
    assert yaw == pytest.approx(0.0, abs=1e-12)
    # Constant-speed climb: thrust beats the weight's axial part, a_vx = g sin(gamma).
    assert att.a_vx == pytest.approx(G_M_S2 * math.sin(gamma))
    assert att.a_vz == pytest.approx(-G_M_S2 * math.cos(gamma))
    att = flat_state(v * np.array([1.0, 1.0, -1.0]), np.zeros(3))
    assert math.degrees(euler_from_R_world(att.R_world_vel)[1]) == pytest.approx(-10.0)


C30 = math.cos(math.radians(30.0))

# Euler cases: (roll, pitch, yaw) in degrees -> expected body axes in ENU.
EULER_CASES = [
    ((0, 0, 0), {"x": (0, 1, 0), "y": (1, 0, 0), "z": (0, 0, -1)}),  # north, right wing east
    ((0, 0, 90), {"x": (1, 0, 0), "y": (0, -1, 0), "z": (0, 0, -1)}),  # east, wing south
    ((0, 0, 180), {"x": (0, -1, 0), "y": (-1, 0, 0), "z": (0, 0, -1)}),
    ((0, 30, 0), {"x": (0, C30, 0.5), "z": (0, 0.5, -C30)}),
    ((30, 0, 0), {"x": (0, 1, 0), "y": (C30, 0, -0.5), "z": (-0.5, 0, -C30)}),  # right wing down
    ((-30, 0, 90), {"x": (1, 0, 0), "y": (0, -C30, 0.5)}),  # east, left bank: right wing up
]


@pytest.mark.parametrize(("euler_deg", "axes"), EULER_CASES)
def test_euler_fixed_cases(euler_deg: tuple[float, float, float], axes: dict) -> None:
    roll, pitch, yaw = (math.radians(a) for a in euler_deg)
    R = R_world_from_euler(roll, pitch, yaw)
    _assert_rotation(R)
    for name, col in (("x", 0), ("y", 1), ("z", 2)):
        if name in axes:
            assert np.allclose(R[:, col], axes[name], atol=1e-12), name
    back = euler_from_R_world(R)
    assert np.allclose(back, (roll, pitch, yaw), atol=1e-12)
    cols = (tuple(R[:, 0]), tuple(R[:, 1]), tuple(R[:, 2]))
    assert np.allclose(euler_from_axes(*cols), (roll, pitch, yaw), atol=1e-12)


def test_euler_agrees_with_the_mavlink_boundary_frames() -> None:
    """Same convention as the PX4 boundary: R_ned_frd = P R_enu_frd, ZYX."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        roll, yaw = rng.uniform(-math.pi, math.pi, 2)
        pitch = rng.uniform(-1.4, 1.4)
        R_enu = R_world_from_euler(roll, pitch, yaw)
        R_ned = frames.R_ENU_NED @ R_enu
        assert np.allclose(R_ned, frames.rotation_from_euler(roll, pitch, yaw), atol=1e-12)


def test_enu_ned_vectors() -> None:
    assert np.allclose(enu_from_ned(np.array([1.0, 2.0, 3.0])), [2.0, 1.0, -3.0])
    assert np.allclose(ned_from_enu(np.array([2.0, 1.0, -3.0])), [1.0, 2.0, 3.0])


# -- laws (hypothesis) ------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(v=vec3, a=vec3)
def test_flat_state_is_a_frame_that_reproduces_the_acceleration(
    v: np.ndarray, a: np.ndarray
) -> None:
    att = flat_state(v, a)
    R = att.R_world_vel
    assert np.all(np.isfinite(R)) and math.isfinite(att.a_vx) and math.isfinite(att.a_vz)
    _assert_rotation(R)
    assert att.a_vz <= -A_VZ_MIN_M_S2
    speed = float(np.linalg.norm(v))
    if speed > 1e-6:
        assert np.allclose(R[:, 0], v / speed, atol=1e-9)
    n = np.linalg.norm(a - G_ENU - att.a_vx * R[:, 0])
    if n > A_VZ_MIN_M_S2 and speed > 1e-6:
        # x_ddot = g + R a_v: the model reproduces the acceleration it came from.
        assert np.allclose(G_ENU + R @ np.array([att.a_vx, 0.0, att.a_vz]), a, atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(v=vec3, a=vec3, hint=vec3)
def test_scalar_twin_matches_array_flat_state(
    v: np.ndarray, a: np.ndarray, hint: np.ndarray
) -> None:
    f = a - G_ENU
    r_x, r_y, r_z, a_vx, a_vz, V = flat_state_f(*v, *f, tuple(hint), A_VZ_MIN_M_S2, 1.0)
    att = flat_state(v, a, r_z_hint=hint if np.linalg.norm(hint) > 1e-3 else None)
    if np.linalg.norm(hint) <= 1e-3 or np.linalg.norm(np.cross(hint, att.R_world_vel[:, 0])) < 1e-3:
        # Degenerate hints fall back to the level axis in both, up to the tie-break.
        return
    assert np.allclose(np.column_stack([r_x, r_y, r_z]), att.R_world_vel, atol=1e-9)
    assert a_vx == pytest.approx(att.a_vx, abs=1e-9)
    assert a_vz == pytest.approx(att.a_vz, abs=1e-9)
    assert pytest.approx(att.V) == V


def test_flat_state_vectorises() -> None:
    ref = SCurveReference()
    smp = ref.sample(np.linspace(0.0, 30.0, 61))
    att = flat_state(smp.v_enu_m_s, smp.a_enu_m_s2)
    assert att.R_world_vel.shape == (61, 3, 3)
    for k in (0, 17, 60):
        one = flat_state(smp.v_enu_m_s[k], smp.a_enu_m_s2[k])
        assert np.allclose(one.R_world_vel, att.R_world_vel[k])
        assert one.a_vz == pytest.approx(att.a_vz[k])
    fr = flat_reference(smp.v_enu_m_s, smp.a_enu_m_s2, smp.j_enu_m_s3)
    assert fr.roll_rad.shape == (61,)
    assert np.max(np.abs(fr.roll_rad)) == pytest.approx(
        math.atan(0.02 * 14.0**2 / G_M_S2), abs=1e-3
    )


# -- guards -------------------------------------------------------------------------------


def test_zero_velocity_is_clamped_not_nan() -> None:
    att = flat_state(np.zeros(3), np.zeros(3))
    assert np.all(np.isfinite(att.R_world_vel))
    assert att.V == 1.0
    inp = flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, np.array([5.0, -3.0, 2.0]))
    assert all(math.isfinite(float(x)) for x in (inp.a_vx_dot, inp.w_vx, inp.w_vy, inp.a_vz_dot))


def test_zero_load_factor_keeps_the_previous_z_axis() -> None:
    """Free fall (a = g): a_n = 0, so r_z is undefined; the hint (previous r_z) is kept."""
    v = np.array([14.0, 0.0, 0.0])
    banked = np.array([0.0, 0.5, -math.sqrt(0.75)])  # 30 deg of bank, heading east
    att = flat_state(v, G_ENU, r_z_hint=banked)
    assert att.a_vz == pytest.approx(-A_VZ_MIN_M_S2)
    assert np.allclose(att.R_world_vel[:, 2], banked)
    level = flat_state(v, G_ENU)
    assert np.allclose(level.R_world_vel[:, 2], [0.0, 0.0, -1.0])
    assert np.allclose(level_r_z(np.array([[0.0, 0.0, 1.0]])), [[1.0, 0.0, 0.0]])


def test_r_z_is_continuous_through_the_load_factor_bound() -> None:
    """Shrinking a sideways a_n through the bound turns r_z smoothly, no flip."""
    v = np.array([14.0, 0.0, 0.0])
    prev = None
    for n in np.linspace(2 * A_VZ_MIN_M_S2, 0.0, 401):
        a = G_ENU + np.array([0.0, n, 0.0])  # a_n points north (left of an east heading)
        r_z = flat_state(v, a).R_world_vel[:, 2]
        if prev is not None:
            assert np.linalg.norm(r_z - prev) < 0.02
        prev = r_z
    assert np.allclose(prev, [0.0, 0.0, -1.0])


def test_coordinated_rates_use_gravity_in_the_velocity_frame() -> None:
    R = R_world_from_euler(math.radians(30.0), 0.0, 0.0)
    w_vy, w_vz = coordinated_rates(R, -G_M_S2 / math.cos(math.radians(30.0)), 14.0)
    omega = G_M_S2 * math.tan(math.radians(30.0)) / 14.0
    assert w_vy == pytest.approx(omega * 0.5)
    assert w_vz == pytest.approx(omega * math.cos(math.radians(30.0)))


# -- round trips --------------------------------------------------------------------------


def _fly_open_loop(ref, duration_s: float, dt_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Flatness inputs of ``ref`` -> the model (Eq. system_dynamics4-5) integrated open loop.

    RK4 with the inputs evaluated at each stage's time, from the exact initial state.
    Returns (model positions, reference positions) at every step.
    """

    def inputs(t: float) -> np.ndarray:
        smp = ref.sample(t)
        att = flat_state(smp.v_enu_m_s, smp.a_enu_m_s2)
        inp = flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, smp.j_enu_m_s3)
        return np.array([inp.a_vx_dot, inp.w_vx, inp.a_vz_dot])

    s0 = ref.sample(0.0)
    a0 = flat_state(s0.v_enu_m_s, s0.a_enu_m_s2)
    y = np.concatenate([s0.p_enu_m, [a0.V], a0.R_world_vel.reshape(9), [a0.a_vx, a0.a_vz]])
    n = round(duration_s / dt_s)
    model, truth = [], []
    for i in range(n):
        t = i * dt_s
        k1 = coordinated_flight_rhs(y, inputs(t))
        k2 = coordinated_flight_rhs(y + 0.5 * dt_s * k1, inputs(t + 0.5 * dt_s))
        k3 = coordinated_flight_rhs(y + 0.5 * dt_s * k2, inputs(t + 0.5 * dt_s))
        k4 = coordinated_flight_rhs(y + dt_s * k3, inputs(t + dt_s))
        y = y + dt_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        # Re-orthonormalise R (polar decomposition): RK4 drifts off SO(3) by ~dt^5.
        u, _, vt = np.linalg.svd(y[4:13].reshape(3, 3))
        y[4:13] = (u @ vt).reshape(9)
        model.append(y[0:3].copy())
        truth.append(ref.sample(t + dt_s).p_enu_m)
    return np.array(model), np.array(truth)


@pytest.mark.parametrize(
    "ref",
    [
        CircleReference(radius_m=60.0, speed=14.0, clockwise=True, climb_rate_m_s=1.5),
        FigureEightReference(a_m=150.0, b_m=100.0, c_m=10.0, omega_rad_s=0.1),
    ],
    ids=["climbing turn", "figure-eight with varying speed"],
)
def test_round_trip_reference_to_inputs_to_model_reproduces_the_path(ref) -> None:
    """Forward map then inverse: the open-loop model flies the reference within 1 um in 25 s.

    Nothing closes the loop, so the bound measures only the flatness algebra and RK4
    (dt = 0.02 s, measured error about 1e-9 m): an error in a sign or a term of Eq.
    differential_flatness drifts metres within seconds.
    """
    model, truth = _fly_open_loop(ref, duration_s=25.0, dt_s=0.02)
    err = np.linalg.norm(model - truth, axis=1)
    assert np.max(err) < 1e-6


def test_inversion_recovers_the_inputs_of_the_model_jerk() -> None:
    """DESIGN 5: x''' = R (w x a_v + a_v_dot) with the coordinated w_vy, w_vz; the
    inversion gives back [a_vx_dot, w_vx, a_vz_dot] for random states and inputs."""
    rng = np.random.default_rng(7)
    for _ in range(100):
        v = rng.normal(size=3) * 10 + np.array([14.0, 0.0, 0.0])
        a = rng.normal(size=3) * 3
        att = flat_state(v, a)
        R = att.R_world_vel
        a_v = np.array([att.a_vx, 0.0, att.a_vz])
        u = rng.normal(size=3)  # a_vx_dot, w_vx, a_vz_dot
        w_vy, w_vz = coordinated_rates(R, att.a_vz, att.V)
        w = np.array([u[1], w_vy, w_vz])
        jerk = R @ (np.cross(w, a_v) + np.array([u[0], 0.0, u[2]]))
        inp = flat_inputs(R, att.a_vx, att.a_vz, att.V, jerk)
        assert np.allclose([inp.a_vx_dot, inp.w_vx, inp.a_vz_dot], u, atol=1e-9)


def test_path_form_with_M_recovers_the_time_inputs() -> None:
    """Eq. time_param_differential_flatness: for x(t) = x_r(s(t)) with a known s(t), solving
    M [s''', w_vx, a_vz_dot] with the true a_vx_dot gives back s''' and the time-form
    inputs (the paper's M, with its first entry a_vx_dot, not a_vz_dot)."""
    ref = SCurveReference()
    V = ref.speed_m_s
    for t in np.linspace(5.0, 30.0, 26):
        # s(t) with varying speed: s_dot = V (1 + 0.2 sin t), so s_ddot, s''' are non-zero.
        s = V * (t - 0.2 * math.cos(t))
        sd, sdd, sddd = V * (1 + 0.2 * math.sin(t)), V * 0.2 * math.cos(t), -V * 0.2 * math.sin(t)
        smp = ref.sample(s / V)
        xs, xss, xsss = smp.v_enu_m_s / V, smp.a_enu_m_s2 / V**2, smp.j_enu_m_s3 / V**3
        v = xs * sd
        a = xss * sd**2 + xs * sdd
        j_rest = xsss * sd**3 + 3 * xss * sd * sdd
        jerk = j_rest + xs * sddd
        att = flat_state(v, a)
        ti = flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, jerk)
        pi = path_flat_inputs(att.R_world_vel, att.a_vx, att.a_vz, att.V, ti.a_vx_dot, xs, j_rest)
        assert pi.s_dddot == pytest.approx(sddd, abs=1e-9)
        assert pi.w_vx == pytest.approx(ti.w_vx, abs=1e-9)
        assert pi.a_vz_dot == pytest.approx(ti.a_vz_dot, abs=1e-9)
