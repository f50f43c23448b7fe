"""The coordinated-flight vehicle: physics of trim, turns, the inner loop and wind."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.aircraft.aero import AircraftParams, aero_accelerations, trim
from gcs.core.units import G_M_S2
from gcs.core.vehicle import AttitudeCommand, InitialCondition, Vehicle
from gcs.vehicle.pointmass import PointMassParams, PointMassVehicle


def _fly(vehicle: PointMassVehicle, seconds: float, dt: float = 0.02) -> list:
    return [vehicle.step(dt) for _ in range(round(seconds / dt))]


def test_is_a_vehicle() -> None:
    v = PointMassVehicle()
    assert isinstance(v, Vehicle)
    assert v.info.simulated
    v.connect()
    v.close()


def test_trimmed_level_flight_stays_level() -> None:
    v = PointMassVehicle()
    s0 = v.reset(InitialCondition(np.array([0.0, 0.0, 100.0]), np.array([0.0, 14.0, 0.0])))
    tr = trim(AircraftParams(), 14.0)
    assert s0.pitch_rad == pytest.approx(tr.alpha_rad)  # level: pitch = alpha
    assert s0.yaw_rad == pytest.approx(0.0)
    assert s0.throttle == pytest.approx(tr.thrust_n / AircraftParams().thrust_max_n)
    s = _fly(v, 30.0)[-1]
    assert s.t_s == pytest.approx(30.0)
    assert np.allclose(s.p_enu_m, [0.0, 14.0 * 30.0, 100.0], atol=1e-6)
    assert s.airspeed_m_s == pytest.approx(14.0, abs=1e-9)
    assert np.allclose(s.omega_frd_rad_s, 0.0, atol=1e-12)


def test_constant_bank_flies_the_flatness_circle() -> None:
    """About 23.94 deg at 14 m/s is the 45 m circle (tan(phi) = V^2 / (g r))."""
    v = PointMassVehicle()
    bank = math.atan(14.0**2 / (G_M_S2 * 45.0))
    assert math.degrees(bank) == pytest.approx(23.94, abs=0.05)
    v.reset(InitialCondition(np.zeros(3), np.array([14.0, 0.0, 0.0]), roll_rad=bank))
    states = _fly(v, 2 * math.pi * 45.0 / 14.0)
    p = np.array([s.p_enu_m for s in states])
    # Right bank heading east: the centre is 45 m south of the start.
    r = np.linalg.norm(p[:, :2] - np.array([0.0, -45.0]), axis=1)
    assert np.max(np.abs(r - 45.0)) < 0.02
    assert np.max(np.abs(p[:, 2])) < 1e-6
    # Body rates of a steady turn: omega (0, sin phi, cos phi), omega = V / r.
    w = states[-1].omega_frd_rad_s
    omega = 14.0 / 45.0
    assert np.allclose(w, [0.0, omega * math.sin(bank), omega * math.cos(bank)], atol=2e-4)


def test_roll_responds_to_first_order_with_the_time_constant() -> None:
    par = PointMassParams(tau_roll_s=0.3, rate_feedforward=0.0)
    v = PointMassVehicle(par)
    s = v.reset(InitialCondition(np.zeros(3), np.array([0.0, 14.0, 0.0])))
    target = math.radians(30.0)
    v.send(AttitudeCommand(0.0, target, s.pitch_rad, float("nan"), float("nan"), v.thrust_n))
    rolls = [st.roll_rad for st in _fly(v, 1.5, dt=0.01)]
    t = np.arange(1, len(rolls) + 1) * 0.01
    # Level flight: Euler roll rate = body roll rate (gamma = 0), so the lag is exact.
    expected = target * (1.0 - np.exp(-t / 0.3))
    assert np.max(np.abs(np.array(rolls) - expected)) < math.radians(0.05)


def test_rate_feedforward_follows_a_ramp_without_lag() -> None:
    """With feed-forward, a roll command ramping at the commanded rate is tracked."""
    v = PointMassVehicle()
    s = v.reset(InitialCondition(np.zeros(3), np.array([0.0, 14.0, 0.0])))
    rate = math.radians(20.0)
    th = v.thrust_n
    for k in range(100):
        t = k * 0.01
        v.send(AttitudeCommand(t, rate * (t + 0.01), s.pitch_rad, rate, 0.0, th))
        s = v.step(0.01)
    assert s.roll_rad == pytest.approx(rate * 1.0, abs=math.radians(0.5))


def test_pitch_sets_the_angle_of_attack_and_the_climb() -> None:
    v = PointMassVehicle()
    s = v.reset(InitialCondition(np.zeros(3), np.array([0.0, 14.0, 0.0])))
    # A pitch step of +2 deg at full thrust: alpha first grows, the flight path follows.
    v.send(AttitudeCommand(0.0, 0.0, s.pitch_rad + math.radians(2.0), 0.0, 0.0, 4.3))
    states = _fly(v, 3.0, dt=0.01)
    assert states[-1].v_enu_m_s[2] > 0.3
    a_vx, a_vz = aero_accelerations(AircraftParams(), 14.0, v.alpha_rad, v.thrust_n)
    assert math.isfinite(a_vx) and a_vz < 0.0
    assert states[-1].pitch_rad == pytest.approx(s.pitch_rad + math.radians(2.0), abs=1e-3)


def test_wind_drifts_the_ground_track_and_is_reported() -> None:
    wind = np.array([3.0, 0.0, 0.0])
    v = PointMassVehicle(wind_enu_m_s=wind)
    s = v.reset(InitialCondition(np.zeros(3), np.array([3.0, 14.0, 0.0])))
    assert s.airspeed_m_s == pytest.approx(14.0)
    assert s.yaw_rad == pytest.approx(0.0)  # air-relative course: north
    assert np.allclose(s.wind_enu_m_s, wind)
    s = _fly(v, 10.0)[-1]
    assert np.allclose(s.p_enu_m, [30.0, 140.0, 0.0], atol=1e-6)
    assert np.allclose(s.v_enu_m_s - s.wind_enu_m_s, [0.0, 14.0, 0.0], atol=1e-9)
    v.set_wind(np.zeros(3))
    assert np.allclose(v.state().wind_enu_m_s, 0.0)
    with pytest.raises(ValueError):
        v.set_wind(np.array([np.nan, 0.0, 0.0]))


def test_step_size_does_not_change_the_result() -> None:
    """RK4 sub-steps: one 0.1 s step and ten 0.01 s steps agree."""
    runs = []
    for dt in (0.1, 0.01):
        v = PointMassVehicle()
        v.reset(InitialCondition(np.zeros(3), np.array([14.0, 0.0, 0.0]), roll_rad=0.2))
        v.send(AttitudeCommand(0.0, -0.4, 0.05, 0.0, 0.0, 3.0))
        runs.append(_fly(v, 5.0, dt=dt)[-1].p_enu_m)
    assert np.allclose(runs[0], runs[1], atol=1e-6)


def test_limits_and_nan_commands() -> None:
    v = PointMassVehicle()
    s = v.reset(InitialCondition(np.zeros(3), np.array([0.0, 14.0, 0.0])))
    v.send(AttitudeCommand(0.0, math.nan, math.nan, math.nan, math.nan, math.nan))
    s2 = _fly(v, 2.0)[-1]
    assert s2.roll_rad == pytest.approx(s.roll_rad, abs=1e-9)  # NaN: previous command kept
    # No rate feed-forward (NaN rates): the angles settle at the limits.
    v.send(AttitudeCommand(0.0, 3.0, 3.0, math.nan, math.nan, 100.0))
    s3 = _fly(v, 3.0)[-1]
    assert abs(s3.roll_rad) <= PointMassParams().roll_limit_rad + 1e-9
    assert s3.pitch_rad <= PointMassParams().pitch_max_rad + 1e-9
    assert s3.throttle == pytest.approx(1.0, abs=1e-3)


@settings(max_examples=40, deadline=None)
@given(
    roll=st.floats(-10, 10),
    pitch=st.floats(-10, 10),
    p=st.floats(-100, 100),
    q=st.floats(-100, 100),
    thrust=st.floats(-10, 100),
    speed=st.floats(0.0, 40.0),
)
def test_state_stays_finite_under_any_command(
    roll: float, pitch: float, p: float, q: float, thrust: float, speed: float
) -> None:
    v = PointMassVehicle(wind_enu_m_s=(2.0, -1.0, 0.0))
    v.reset(InitialCondition(np.zeros(3), np.array([speed, 0.0, 0.0])))
    v.send(AttitudeCommand(0.0, roll, pitch, p, q, thrust))
    for s in _fly(v, 4.0, dt=0.05):
        vals = [s.roll_rad, s.pitch_rad, s.yaw_rad, s.airspeed_m_s, s.throttle]
        assert all(math.isfinite(x) for x in vals)
        assert np.all(np.isfinite(s.p_enu_m)) and np.all(np.isfinite(s.v_enu_m_s))
        assert np.all(np.isfinite(s.omega_frd_rad_s))


def test_climb_at_full_thrust_matches_the_excess_power() -> None:
    """Steady climb: sin(gamma) = (T - D) / W at constant airspeed (Sec. II-A)."""
    ac = AircraftParams()
    v = PointMassVehicle()
    v.reset(InitialCondition(np.zeros(3), np.array([0.0, 14.0, 0.0])))
    gamma = math.asin((ac.thrust_max_n - trim(ac, 14.0).thrust_n) / (ac.mass_kg * G_M_S2))
    tr = trim(ac, 14.0, gamma)
    assert tr.thrust_n == pytest.approx(ac.thrust_max_n, rel=0.02)
    v.reset(InitialCondition(np.zeros(3), 14.0 * np.array([0.0, math.cos(gamma), math.sin(gamma)])))
    s = _fly(v, 10.0)[-1]
    assert s.airspeed_m_s == pytest.approx(14.0, abs=1e-6)
    assert s.p_enu_m[2] == pytest.approx(140.0 * math.sin(gamma), rel=1e-6)


def test_a_trimmed_climbing_turn_is_steady() -> None:
    """Reset trims bank, climb and their body rates (a climbing turn rolls about body x)."""
    v = PointMassVehicle()
    gamma = math.radians(5.0)
    s0 = v.reset(
        InitialCondition(
            np.zeros(3), 14.0 * np.array([math.cos(gamma), 0.0, math.sin(gamma)]), roll_rad=0.3
        )
    )
    s = _fly(v, 10.0)[-1]
    assert s.roll_rad == pytest.approx(0.3, abs=1e-9)
    assert s.pitch_rad == pytest.approx(s0.pitch_rad, abs=1e-9)
    assert s.airspeed_m_s == pytest.approx(14.0, abs=1e-9)
    assert s.v_enu_m_s[2] == pytest.approx(14.0 * math.sin(gamma), abs=1e-9)
    # Climbing, the Euler roll rate is p + tan(gamma) (sin(mu) q + cos(mu) r): a steady bank
    # needs p = -tan(gamma) (sin(mu) q + cos(mu) r), negative in this right turn.
    p, q, r = s.omega_frd_rad_s
    assert p == pytest.approx(-math.tan(gamma) * (math.sin(0.3) * q + math.cos(0.3) * r), abs=1e-9)
    assert p < 0.0
