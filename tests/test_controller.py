"""Flatness controller and aero model: fixed cases, closed loop on the point mass, limits.

What a step costs (tens of microseconds in CPython) is `gcs bench controller`'s figure.
"""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError, dataclass, fields, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.aircraft.aero import (
    G_M_S2,
    AircraftParams,
    aero_accelerations,
    axial_acceleration_range,
    excess_thrust_n,
    thrust_and_alpha,
    trim,
)
from gcs.bench.controller import (
    MODEL_ERROR_VEHICLE,
    fly,
    path_distance_m,
    standard_cases,
)
from gcs.control.analytic import CircleReference, SCurveReference
from gcs.control.controller import ControllerParams, FlatnessController
from gcs.core.reference import Reference, ReferenceSample
from gcs.core.vehicle import AttitudeCommand, InitialCondition, VehicleState
from gcs.vehicle.pointmass import PointMassParams, PointMassVehicle

AC = AircraftParams()


@dataclass(frozen=True)
class StraightReference:
    """Level straight line at constant speed."""

    speed: float = 14.0
    course_rad: float = 0.0
    altitude_m: float = 100.0

    @property
    def speed_m_s(self) -> float:
        return self.speed

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample:
        t = np.asarray(t_s, dtype=float)[..., None]
        d = np.array([math.sin(self.course_rad), math.cos(self.course_rad), 0.0])
        z = np.zeros_like(t * d)
        return ReferenceSample(
            t_s=t_s,
            p_enu_m=t * self.speed * d + np.array([0.0, 0.0, self.altitude_m]),
            v_enu_m_s=z + self.speed * d,
            a_enu_m_s2=z,
            j_enu_m_s3=z,
        )


@dataclass(frozen=True)
class FixedReference:
    """Returns the same (possibly absurd) sample at any time."""

    speed: float
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray

    @property
    def speed_m_s(self) -> float:
        return self.speed

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample:
        return ReferenceSample(t_s, self.p, self.v, self.a, self.j)


def _state_on(ref: Reference, t: float, roll: float = 0.0, wind=(0.0, 0.0, 0.0)) -> VehicleState:
    smp = ref.sample(t)
    v = np.asarray(smp.v_enu_m_s)
    return VehicleState(
        t_s=t,
        p_enu_m=np.asarray(smp.p_enu_m),
        v_enu_m_s=v,
        roll_rad=roll,
        pitch_rad=0.0,
        yaw_rad=math.atan2(v[0], v[1]),
        omega_frd_rad_s=np.zeros(3),
        airspeed_m_s=float(np.linalg.norm(v - np.asarray(wind))),
        wind_enu_m_s=np.asarray(wind, dtype=float),
    )


def _finite(cmd: AttitudeCommand) -> bool:
    vals = [cmd.roll_rad, cmd.pitch_rad, cmd.roll_rate_rad_s, cmd.pitch_rate_rad_s, cmd.thrust_n]
    return all(math.isfinite(x) for x in vals) and (
        cmd.yaw_rad is None or math.isfinite(cmd.yaw_rad)
    )


# -- aero model (Sec. II-A) ---------------------------------------------------------------


def test_trim_at_cruise_matches_the_trial_airframe() -> None:
    """DESIGN 6: about 2.1 N of thrust and L/D about 5.7 at 14 m/s; stall near 8 m/s."""
    tr = trim(AC, 14.0)
    assert tr.thrust_n == pytest.approx(2.1, abs=0.1)
    assert AC.mass_kg * G_M_S2 / tr.thrust_n == pytest.approx(5.7, abs=0.2)
    assert abs(math.degrees(tr.alpha_rad)) < 1.0
    assert tr.a_vx_m_s2 == pytest.approx(0.0, abs=1e-9)
    assert tr.a_vz_m_s2 == pytest.approx(-G_M_S2, abs=1e-9)
    assert AC.stall_speed_m_s == pytest.approx(8.2, abs=0.3)
    # The paper's T is the excess over drag: zero in level cruise.
    assert excess_thrust_n(AC, 14.0, tr.alpha_rad, tr.thrust_n) == pytest.approx(0.0, abs=0.05)


@pytest.mark.parametrize(
    ("V", "a_vx", "a_vz"), [(14.0, 0.0, -10.73), (12.0, 1.0, -9.0), (18.0, -0.5, -14.0)]
)
def test_inversion_then_forward_model_round_trip(V: float, a_vx: float, a_vz: float) -> None:
    sol = thrust_and_alpha(AC, a_vx, a_vz, V)
    assert not (sol.thrust_saturated or sol.alpha_saturated)
    assert aero_accelerations(AC, V, sol.alpha_rad, sol.thrust_n) == pytest.approx(
        (a_vx, a_vz), abs=1e-5
    )


def test_inversion_saturates_instead_of_failing() -> None:
    slow = thrust_and_alpha(AC, 5.0, -30.0, 6.0)  # more lift and thrust than it has
    assert slow.alpha_rad == pytest.approx(AC.alpha_max_rad)
    assert slow.thrust_n == pytest.approx(AC.thrust_max_n)
    assert slow.thrust_saturated and slow.alpha_saturated
    glide = thrust_and_alpha(AC, -5.0, -9.0, 14.0)  # decelerate harder than drag can
    assert glide.thrust_n == 0.0 and glide.thrust_saturated


@settings(max_examples=200, deadline=None)
@given(
    a_vx=st.floats(allow_nan=True, allow_infinity=True),
    a_vz=st.floats(allow_nan=True, allow_infinity=True),
    V=st.floats(allow_nan=True, allow_infinity=True),
)
def test_inversion_is_never_nan(a_vx: float, a_vz: float, V: float) -> None:
    sol = thrust_and_alpha(AC, a_vx, a_vz, V)
    for x in (sol.thrust_n, sol.alpha_rad, sol.a_vx_m_s2, sol.a_vz_m_s2):
        assert math.isfinite(x)
    assert 0.0 <= sol.thrust_n <= AC.thrust_max_n
    assert AC.alpha_min_rad <= sol.alpha_rad <= AC.alpha_max_rad


# -- parameters ---------------------------------------------------------------------------


def test_gains_must_be_hurwitz() -> None:
    with pytest.raises(ValueError, match="Hurwitz"):
        ControllerParams(k0=1.0, k1=1.0, k2=1.0)  # k2 k1 = k0: a pair on the imaginary axis
    p = ControllerParams.from_pole(1.5)
    assert (p.k2, p.k1, p.k0) == pytest.approx((4.5, 6.75, 3.375))
    assert np.all(np.real(np.roots([1.0, p.k2, p.k1, p.k0])) < 0)
    with pytest.raises(ValueError):
        ControllerParams(mode="fast")  # type: ignore[arg-type]


# -- fixed cases --------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["time", "path"])
def test_straight_level_flight_commands_trim(mode: str) -> None:
    ref = StraightReference(course_rad=math.radians(60.0))
    ctrl = FlatnessController(ControllerParams(mode=mode))  # type: ignore[arg-type]
    ctrl.reset(0.0, _state_on(ref, 0.0), ref)
    for k in range(1, 50):
        cmd = ctrl.update(0.02 * k, _state_on(ref, 0.02 * k), ref)
    tr = trim(AC, 14.0)
    d = ctrl.diagnostics
    assert d is not None
    assert d.a_vz_m_s2 == pytest.approx(-G_M_S2, abs=1e-9)
    assert d.a_vx_m_s2 == pytest.approx(0.0, abs=1e-9)
    assert cmd.roll_rad == pytest.approx(0.0, abs=1e-9)
    assert cmd.pitch_rad == pytest.approx(tr.alpha_rad, abs=1e-7)
    assert cmd.roll_rate_rad_s == pytest.approx(0.0, abs=1e-9)
    assert cmd.pitch_rate_rad_s == pytest.approx(0.0, abs=1e-9)
    assert cmd.thrust_n == pytest.approx(tr.thrust_n, abs=1e-6)
    assert cmd.yaw_rad == pytest.approx(math.radians(60.0))
    assert np.allclose(d.e_enu_m, 0.0, atol=1e-9)


def test_a_steps_command_is_a_whole_attitude_command() -> None:
    """The step builds its command field by field (its cost): every field is there, and it
    is the value the constructor makes from them."""
    ref = StraightReference(course_rad=math.radians(60.0))
    ctrl = FlatnessController(ControllerParams())
    ctrl.reset(0.0, _state_on(ref, 0.0), ref)
    cmd = ctrl.update(0.02, _state_on(ref, 0.02), ref)
    assert set(vars(cmd)) == {f.name for f in fields(AttitudeCommand)}
    assert cmd == AttitudeCommand(**vars(cmd))
    assert replace(cmd, thrust_n=1.0).thrust_n == 1.0
    with pytest.raises(FrozenInstanceError):
        cmd.roll_rad = 0.0  # type: ignore[misc]


@pytest.mark.parametrize("mode", ["time", "path"])
def test_on_a_45_m_circle_it_commands_the_turn(mode: str) -> None:
    ref = CircleReference(radius_m=45.0, speed=14.0, clockwise=True)
    bank = math.atan(14.0**2 / (G_M_S2 * 45.0))
    ctrl = FlatnessController(ControllerParams(mode=mode))  # type: ignore[arg-type]
    ctrl.reset(0.0, _state_on(ref, 0.0, roll=bank), ref)
    for k in range(1, 50):
        cmd = ctrl.update(0.02 * k, _state_on(ref, 0.02 * k, roll=bank), ref)
    assert math.degrees(cmd.roll_rad) == pytest.approx(23.94, abs=0.05)
    omega = 14.0 / 45.0
    # a_c is integrated with explicit Euler: O((omega dt)^2) per step, corrected by feedback.
    assert cmd.pitch_rate_rad_s == pytest.approx(omega * math.sin(bank), rel=1e-3)
    assert cmd.roll_rate_rad_s == pytest.approx(0.0, abs=2e-3)
    assert cmd.thrust_n == pytest.approx(trim(AC, 14.0, 0.0, bank).thrust_n, abs=1e-3)


# -- closed loop on the point mass --------------------------------------------------------


def _circle_rmse(log, ref: CircleReference, settle_s: float = 10.0) -> float:
    k = log.t_s >= settle_s
    c = np.asarray(ref.center_enu_m)
    p = log.p_enu_m[k]
    d = np.hypot(np.linalg.norm(p[:, :2] - c[:2], axis=1) - ref.radius_m, p[:, 2] - c[2])
    return float(np.sqrt(np.mean(d**2)))


# Measured (lam = 1 rad/s, 50 Hz): calm 0.03 m both modes; 3 m/s wind: circle 0.18 m time,
# 0.04 m path; S-curve 0.12 m time, 0.06 m path. Bounds leave a margin of about 3x.
@pytest.mark.parametrize("mode", ["time", "path"])
@pytest.mark.parametrize(
    ("case", "bound_m"),
    [
        ("circle r45", 0.15),
        ("circle r45, wind 3 m/s", 0.5),
        ("S-curve", 0.15),
        ("S-curve, wind 3 m/s", 0.4),
    ],
)
def test_closed_loop_tracks_the_path(case: str, bound_m: float, mode: str) -> None:
    c = standard_cases()[case]
    log = fly(c.reference, ControllerParams(mode=mode), **c.fly_kwargs)  # type: ignore[arg-type]
    k = log.t_s >= c.settle_s
    rmse = float(np.sqrt(np.mean(path_distance_m(c.reference, log)[k] ** 2)))
    assert rmse < bound_m
    if isinstance(c.reference, CircleReference):
        assert _circle_rmse(log, c.reference) == pytest.approx(rmse, abs=0.01)
    assert not np.any(log.saturated[k])


def test_path_mode_holds_cruise_airspeed_in_wind_where_time_mode_surges() -> None:
    """Sec. III-C: a constant-ground-speed reference in 3 m/s wind makes time mode swing
    the airspeed by the wind's +-3 m/s (and the thrust with it); path mode lets s take up
    the difference and keeps cruise."""
    c = standard_cases()["circle r45, wind 3 m/s"]
    logs = {m: fly(c.reference, ControllerParams(mode=m), **c.fly_kwargs) for m in ("time", "path")}
    k = logs["time"].t_s >= 10.0
    va_time = logs["time"].airspeed_m_s[k]
    va_path = logs["path"].airspeed_m_s[k]
    assert np.ptp(va_time) > 5.0
    assert np.max(np.abs(va_path - 14.0)) < 0.1
    assert np.std(logs["path"].thrust_n[k]) < 0.1 < 0.5 < np.std(logs["time"].thrust_n[k])
    # In path mode the ground speed, hence s_dot, varies instead.
    s_dot = np.gradient(logs["path"].s_m[k], logs["path"].t_s[k])
    assert np.ptp(s_dot) > 5.0


def test_path_mode_catches_up_without_a_speed_surge() -> None:
    c = standard_cases()["circle, start 20 m behind"]
    time_log = fly(c.reference, ControllerParams(mode="time"), **c.fly_kwargs)
    path_log = fly(c.reference, ControllerParams(mode="path"), **c.fly_kwargs)
    assert np.max(time_log.airspeed_m_s) > 17.0  # time mode chases the point
    assert np.max(time_log.thrust_n) == pytest.approx(AC.thrust_max_n)
    assert np.max(np.abs(path_log.airspeed_m_s - 14.0)) < 0.1
    for log in (time_log, path_log):
        late = log.t_s >= 20.0
        assert np.max(path_distance_m(c.reference, log)[late]) < 0.2


def test_model_errors_are_absorbed_by_the_acceleration_observer() -> None:
    """A heavier, draggier airframe with less lift and a slower inner loop than the
    controller assumes. The observer's integral action keeps the path error under 1.5 m
    (measured 0.8 m); without it ("command") the error is more than twice as large."""
    wrong = MODEL_ERROR_VEHICLE
    c = standard_cases()["circle r45, wind 3 m/s"]
    rmse = {}
    for fb in ("observer", "command"):
        log = fly(
            c.reference,
            ControllerParams(accel_feedback=fb),  # type: ignore[arg-type]
            vehicle_params=wrong,
            **c.fly_kwargs,
        )
        rmse[fb] = _circle_rmse(log, c.reference)
    assert rmse["observer"] < 1.5
    assert rmse["command"] > 1.5 * rmse["observer"]


def test_stable_without_rate_feed_forward_and_a_slow_inner_loop() -> None:
    """Pure first-order lag of 0.5 s on roll and pitch, no feed-forward: slower tracking
    (measured 4.3 m RMSE in 3 m/s wind) but no divergence."""
    slow = PointMassParams(tau_roll_s=0.5, tau_pitch_s=0.5, rate_feedforward=0.0)
    c = standard_cases()["circle r45, wind 3 m/s"]
    log = fly(c.reference, ControllerParams(), vehicle_params=slow, **c.fly_kwargs)
    late = log.t_s >= 30.0
    assert _circle_rmse(log, c.reference, 30.0) < 4.0
    assert np.max(np.abs(log.roll_rad[late])) < math.radians(45.0)
    assert np.all(np.isfinite(log.p_enu_m))


@pytest.mark.parametrize("mode", ["time", "path"])
@pytest.mark.parametrize("climb_m_s", [5.0, -5.0])
def test_a_climb_or_dive_beyond_the_motor_keeps_the_airspeed(mode: str, climb_m_s: float) -> None:
    """A 5 m/s climb at 14 m/s needs about 6.3 N, the motor gives 4.3 N; a 5 m/s descent
    needs more drag than the airframe has. The flight-path limit gives up height, not
    airspeed: the aircraft climbs (or descends) at what the thrust sustains, about 2.6 m/s
    for sin(gamma) = (T_max/m - a_D) / g, and stays far from the stall. It starts 300 m up:
    the point-mass model has a ground (at zero height) that a 40 s descent would reach."""
    ref = CircleReference(center_enu_m=(0.0, 0.0, 300.0), radius_m=60.0, climb_rate_m_s=climb_m_s)
    log = fly(ref, ControllerParams(mode=mode), duration_s=40.0)  # type: ignore[arg-type]
    k = log.t_s >= 20.0
    tr = trim(AC, 14.0)
    vz_max = 14.0 * (AC.thrust_max_n - tr.thrust_n) / (AC.mass_kg * G_M_S2)
    assert abs(np.mean(log.v_enu_m_s[k, 2])) == pytest.approx(vz_max, rel=0.1)
    if mode == "path":
        assert np.max(np.abs(log.airspeed_m_s[k] - 14.0)) < 0.1
    else:
        assert np.min(log.airspeed_m_s[k]) > 13.0 and np.max(log.airspeed_m_s[k]) < 15.0


@pytest.mark.parametrize("mode", ["time", "path"])
def test_a_circle_too_tight_for_the_bank_limit(mode: str) -> None:
    """A 15 m circle at 14 m/s needs 53 deg of bank; the limit is 45. Height and a safe
    airspeed win: roll commands stay at the limit, altitude within 1 m."""
    par = ControllerParams(mode=mode)  # type: ignore[arg-type]
    ctrl_log = fly(CircleReference(radius_m=15.0), par, duration_s=40.0)
    assert np.max(np.abs(ctrl_log.roll_cmd_rad)) <= par.bank_limit_rad + 1e-9
    assert np.max(np.abs(ctrl_log.p_enu_m[:, 2] - 100.0)) < 1.0
    assert np.min(ctrl_log.airspeed_m_s) > 1.25 * AC.stall_speed_m_s


def test_update_without_reset_and_with_a_replaced_reference() -> None:
    ref = SCurveReference()
    ctrl = FlatnessController()
    assert ctrl.diagnostics is None
    cmd = ctrl.update(0.0, _state_on(ref, 0.0), ref)
    assert _finite(cmd) and ctrl.diagnostics is not None
    other = CircleReference(center_enu_m=(100.0, 0.0, 100.0), radius_m=100.0, phase_rad=math.pi)
    cmd = ctrl.update(0.02, _state_on(ref, 0.02), other)
    assert _finite(cmd)


# -- extreme inputs -----------------------------------------------------------------------

big = st.floats(-1e4, 1e4, allow_nan=False)
vec = st.tuples(big, big, big).map(np.array)
small = st.floats(-60.0, 60.0, allow_nan=False)
svec = st.one_of(st.just(np.zeros(3)), st.tuples(small, small, small).map(np.array))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mode=st.sampled_from(["time", "path"]),
    p=vec,
    v=svec,
    wind=svec,
    roll=st.floats(-10.0, 10.0),
    ref_p=vec,
    ref_v=svec,
    ref_a=st.one_of(st.just(np.array([0.0, 0.0, -G_M_S2])), vec),
    ref_j=vec,
    speed=st.floats(0.0, 40.0),
    dts=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=5),
)
def test_outputs_are_finite_and_limited_for_any_input(
    mode, p, v, wind, roll, ref_p, ref_v, ref_a, ref_j, speed, dts
) -> None:
    """V near 0 (v = wind), a_vz near 0 (reference in free fall), huge errors and jerks."""
    par = ControllerParams(mode=mode)
    ref = FixedReference(speed, ref_p, ref_v, ref_a, ref_j)
    state = VehicleState(
        t_s=0.0,
        p_enu_m=p,
        v_enu_m_s=v,
        roll_rad=roll,
        pitch_rad=0.0,
        yaw_rad=0.0,
        omega_frd_rad_s=np.zeros(3),
        airspeed_m_s=float(np.linalg.norm(v - wind)),
        wind_enu_m_s=wind,
    )
    ctrl = FlatnessController(par)
    ctrl.reset(0.0, state, ref)
    t = 0.0
    for dt in dts:
        t += dt
        cmd = ctrl.update(t, replace(state, t_s=t), ref)
        assert _finite(cmd)
        assert abs(cmd.roll_rad) <= par.bank_limit_rad + 1e-9
        assert par.pitch_min_rad - 1e-9 <= cmd.pitch_rad <= par.pitch_max_rad + 1e-9
        assert 0.0 <= cmd.thrust_n <= AC.thrust_max_n
        assert abs(cmd.roll_rate_rad_s) <= par.roll_rate_limit_rad_s + 1e-9
        assert abs(cmd.pitch_rate_rad_s) <= par.pitch_rate_limit_rad_s + 1e-9
        d = ctrl.diagnostics
        assert d is not None
        assert all(math.isfinite(x) for x in (d.s_m, d.s_dot_m_s, d.a_vx_m_s2, d.a_vz_m_s2))
        assert np.all(np.isfinite(d.e_enu_m)) and np.all(np.isfinite(d.e_ddot_enu_m_s2))


def test_nan_in_the_state_or_reference_gives_a_finite_command() -> None:
    ref = CircleReference()
    ctrl = FlatnessController()
    good = _state_on(ref, 0.0)
    ctrl.reset(0.0, good, ref)
    bad = replace(
        good,
        p_enu_m=np.array([np.nan, 0.0, 0.0]),
        v_enu_m_s=np.array([np.inf, np.nan, 0.0]),
        wind_enu_m_s=np.array([np.nan] * 3),
        roll_rad=math.nan,
    )
    assert _finite(ctrl.update(0.02, bad, ref))
    nan_ref = FixedReference(math.nan, *(np.full(3, np.nan) for _ in range(4)))
    assert _finite(ctrl.update(0.04, good, nan_ref))
    assert _finite(ctrl.update(math.nan, good, ref))
    assert _finite(ctrl.update(0.06, good, ref))


@given(
    st.floats(min_value=1.0, max_value=40.0),
    st.floats(min_value=-0.5, max_value=0.5),
)
def test_the_axial_acceleration_range_is_the_forward_model_at_zero_and_full_thrust(
    airspeed_m_s: float, alpha_rad: float
) -> None:
    """The flight-path limit's one call stands for two of the forward model, bit for bit."""
    ac = AircraftParams()
    lo, hi = axial_acceleration_range(ac, airspeed_m_s, alpha_rad)
    assert lo == aero_accelerations(ac, airspeed_m_s, alpha_rad, 0.0)[0]
    assert hi == aero_accelerations(ac, airspeed_m_s, alpha_rad, ac.thrust_max_n)[0]


@pytest.mark.parametrize("lateral_m", [0.0, 10.0])
def test_path_form_turns_back_to_a_reference_behind_it(lateral_m: float) -> None:
    """A gust carried the aircraft past and behind its reference point, heading away from
    it along the path's line (docs/controller.md section 17). At a held airspeed only a
    turn closes that error; before, the path parameter's decoupling (which divides by
    the heading's share of the tangent, negative here) took the error, ran the point off
    at 1.5 V and the aircraft flew on straight: 2.2 km apart after 60 s. Now the point
    waits and the aircraft turns back to it, level."""
    ref = StraightReference()  # north at 14 m/s from (0, 0, 100)
    vehicle = PointMassVehicle(None)
    state = vehicle.reset(
        InitialCondition(
            p_enu_m=np.array([lateral_m, -40.0, 100.0]), v_enu_m_s=np.array([0.0, -14.0, 0.0])
        )
    )
    ctrl = FlatnessController(ControllerParams(mode="path"))
    ctrl.reset(0.0, state, ref)
    apart_m, heights_m = [], []
    for _ in range(round(60.0 / 0.02)):
        vehicle.send(ctrl.update(state.t_s, state, ref))
        state = vehicle.step(0.02)
        step = ctrl.last_step
        assert step is not None
        apart_m.append(float(np.linalg.norm(state.p_enu_m - ref.sample(step.t_ref_s).p_enu_m)))
        heights_m.append(float(state.p_enu_m[2]))
    assert max(apart_m[round(30.0 / 0.02) :]) < 2.0, "back on the reference within 30 s"
    assert max(apart_m) < 100.0, "the point waited for the aircraft"
    assert max(abs(h - 100.0) for h in heights_m) < 1.0, "the turn is level"


@pytest.mark.parametrize("heading_deg", [100.0, 120.0, 150.0])
def test_the_command_holds_no_path_jerk_the_point_cannot_make(heading_deg: float) -> None:
    """Carried wide of the path and heading off it (seed 16's gust in a loiter), the path
    parameter's law slows the point to its floor and keeps asking for less: s''' < 0
    with s_dot already at the floor. The point cannot make that jerk, so the aircraft
    must not fly it (x_s s''' across the heading is a turn away from the reference):
    the s''' in the command is never negative with the point at its floor. Before, it
    was -30 m/s^3 there, and the aircraft held its bank away for a second."""
    ref = StraightReference()  # north at 14 m/s from (0, 0, 100)
    vehicle = PointMassVehicle(None)
    h = math.radians(heading_deg)
    state = vehicle.reset(
        InitialCondition(
            p_enu_m=np.array([-25.0, -20.0, 100.0]),
            v_enu_m_s=np.array([14.0 * math.sin(h), 14.0 * math.cos(h), 0.0]),
        )
    )
    par = ControllerParams(mode="path")
    ctrl = FlatnessController(par)
    ctrl.reset(0.0, state, ref)
    floor_m_s = par.s_dot_min_ratio * ref.speed_m_s
    held, apart_m = 0, []
    for _ in range(round(40.0 / 0.02)):
        vehicle.send(ctrl.update(state.t_s, state, ref))
        state = vehicle.step(0.02)
        _, s_dot, s_ddot = ctrl._s
        if s_dot <= floor_m_s and s_ddot <= 0.0:
            held += 1
            assert ctrl._s3 >= 0.0, (s_dot, s_ddot, ctrl._s3)
        step = ctrl.last_step
        assert step is not None
        apart_m.append(float(np.linalg.norm(state.p_enu_m - ref.sample(step.t_ref_s).p_enu_m)))
    assert held > 0, "the scenario slows the point to its floor"
    assert max(apart_m[round(30.0 / 0.02) :]) < 2.0, "back on the reference"


@pytest.mark.parametrize("wind_enu_m_s", [(0.0, 0.0, 0.0), (-8.0, 0.0, 0.0)])
def test_the_point_keeps_abeam_of_an_aircraft_carried_wide_of_a_loiter(
    wind_enu_m_s: tuple[float, float, float],
) -> None:
    """40 m outside a 45 m loiter, flying its tangent (a gust carried it wide): the
    paper's decoupling alone puts the point abeam of the heading, which is well ahead
    along the circle of the aircraft's closest point (19.5 m in 8 m/s of wind). The cap
    at the aircraft's closest-point progress keeps it within a few metres, and the
    aircraft still rejoins the loiter."""
    leads_m: dict[float | None, float] = {}
    for margin in (None, ControllerParams().s_lead_margin):
        ref = CircleReference(radius_m=45.0, speed=14.0, clockwise=True)
        vehicle = PointMassVehicle(None, wind_enu_m_s)
        state = vehicle.reset(
            InitialCondition(
                p_enu_m=np.array([85.0, 0.0, 100.0]), v_enu_m_s=np.array([0.0, -14.0, 0.0])
            )
        )
        ctrl = FlatnessController(ControllerParams(mode="path", s_lead_margin=margin))
        ctrl.reset(0.0, state, ref)
        lead_m, apart_m = 0.0, math.inf
        for _ in range(round(40.0 / 0.02)):
            vehicle.send(ctrl.update(state.t_s, state, ref))
            state = vehicle.step(0.02)
            step = ctrl.last_step
            assert step is not None
            point = ref.sample(step.t_ref_s).p_enu_m
            # Clockwise angle from the aircraft's closest point to the point, as metres
            # along the circle.
            p = state.p_enu_m
            angle = math.atan2(point[1], point[0]) - math.atan2(p[1], p[0])
            lead_m = max(lead_m, -math.remainder(angle, 2.0 * math.pi) * ref.radius_m)
            apart_m = float(np.linalg.norm(state.p_enu_m - point))
        leads_m[margin] = lead_m
        assert apart_m < 1.0, "back on the loiter"
    assert leads_m[None] > 8.0, "the paper's decoupling alone leads (the case is one)"
    assert leads_m[ControllerParams().s_lead_margin] < 5.0
