"""The JSBSim Bixler-3 behind the Vehicle interface: trim, hands-off, steps, wind, gusts."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pymap3d
import pytest

from gcs.core.vehicle import AttitudeCommand, InitialCondition, Vehicle, VehicleState
from gcs.vehicle.jsbsim_vehicle import (
    FT_M,
    JsbsimVehicle,
    SensorNoise,
    VehicleDiverged,
    _new_fdm,
)

pytestmark = pytest.mark.jsbsim

HOME = (47.3977, 8.5456, 488.0)
START = InitialCondition(p_enu_m=np.array([0.0, 0.0, 100.0]), v_enu_m_s=np.array([0.0, 14.0, 0.0]))
CONTROL_DT = 0.02  # the flight runner's 50 Hz


def _fly(vehicle: JsbsimVehicle, seconds: float, command: AttitudeCommand | None = None):
    """Fly ``seconds`` at 50 Hz, re-sending ``command`` each step; returns the states."""
    states: list[VehicleState] = []
    for _ in range(round(seconds / CONTROL_DT)):
        if command is not None:
            vehicle.send(command)
        states.append(vehicle.step(CONTROL_DT))
    return states


def _finite(s: VehicleState) -> bool:
    vectors = np.concatenate((s.p_enu_m, s.v_enu_m_s, s.omega_frd_rad_s, s.wind_enu_m_s))
    scalars = (s.t_s, s.roll_rad, s.pitch_rad, s.yaw_rad, s.airspeed_m_s, s.throttle)
    return bool(np.all(np.isfinite(vectors))) and all(math.isfinite(x) for x in scalars)


def _bank(vehicle: JsbsimVehicle, roll_deg: float, thrust_n: float | None = None):
    trim = vehicle.trim
    assert trim is not None
    return AttitudeCommand(
        t_s=0.0,
        roll_rad=math.radians(roll_deg),
        pitch_rad=trim.pitch_rad,
        roll_rate_rad_s=0.0,
        pitch_rate_rad_s=0.0,
        thrust_n=trim.thrust_n if thrust_n is None else thrust_n,
    )


@pytest.fixture
def vehicle() -> JsbsimVehicle:
    v = JsbsimVehicle(HOME)
    yield v
    v.close()


# -- the aircraft model ------------------------------------------------------------------


def test_trims_at_14_m_s_with_design_figures(vehicle: JsbsimVehicle) -> None:
    state = vehicle.reset(START)
    trim = vehicle.trim
    assert trim is not None and trim.jsbsim_trimmed
    assert trim.airspeed_m_s == pytest.approx(14.0, abs=0.01)
    assert 0.3 < trim.throttle < 0.9
    assert math.radians(0.5) < trim.alpha_rad < math.radians(3.0)
    assert 5.0 < trim.lift_to_drag < 8.0
    assert 1.5 < trim.thrust_n < 3.0
    assert state.airspeed_m_s == pytest.approx(14.0, abs=0.01)
    assert state.throttle == pytest.approx(trim.throttle)
    # Settled: five seconds hands-off later it is still in steady level flight.
    end = _fly(vehicle, 5.0)[-1]
    assert end.airspeed_m_s == pytest.approx(14.0, abs=0.1)
    assert abs(end.v_enu_m_s[2]) < 0.1
    assert end.p_enu_m[2] == pytest.approx(100.0, abs=0.5)
    assert 0.3 < end.throttle < 0.9


def test_stall_speed_from_the_lift_curve() -> None:
    """CLmax of the model's lift table puts the 1 g stall at 8-9 m/s for 1.2 kg."""
    fdm = _new_fdm(1.0 / 120.0)
    fdm["ic/h-sl-ft"] = 100.0 / FT_M
    fdm["ic/vt-fps"] = 12.0 / FT_M
    cl_max = 0.0
    for alpha_deg in np.arange(0.0, 20.0, 0.25):
        fdm["ic/alpha-deg"] = float(alpha_deg)
        fdm.run_ic()
        cl_max = max(cl_max, fdm["aero/function/cl-alpha"])
    mass_kg = fdm["inertia/mass-slugs"] * 14.593903
    area_m2 = fdm["metrics/Sw-sqft"] * FT_M**2
    stall = math.sqrt(2.0 * mass_kg * 9.80665 / (1.225 * area_m2 * cl_max))
    assert mass_kg == pytest.approx(1.2, rel=1e-3)
    assert area_m2 == pytest.approx(0.26, rel=1e-3)
    assert 8.0 < stall < 9.0


def test_throttle_map_matches_the_trim(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(START)
    trim = vehicle.trim
    assert trim is not None
    # Measured at zero alpha with the airframe frozen; the trim has alpha 1 deg.
    assert vehicle.throttle_map.throttle_for(trim.thrust_n, 14.0) == pytest.approx(
        trim.throttle, abs=0.02
    )
    assert vehicle.throttle_map.thrust_for(1.0, 14.0) > 2.0 * trim.thrust_n


# -- flying ------------------------------------------------------------------------------


def test_hands_off_straight_and_level_for_30_s(vehicle: JsbsimVehicle) -> None:
    start = vehicle.reset(START)
    hold = vehicle.hold_command
    assert hold.roll_rad == 0.0
    assert hold.pitch_rad == pytest.approx(vehicle.trim.pitch_rad)
    states = _fly(vehicle, 30.0, hold)
    alt = np.array([s.p_enu_m[2] for s in states])
    yaw_err = [math.degrees(math.remainder(s.yaw_rad - start.yaw_rad, math.tau)) for s in states]
    assert np.max(np.abs(alt - 100.0)) < 3.0
    assert max(abs(e) for e in yaw_err) < 3.0
    assert max(abs(math.degrees(s.roll_rad)) for s in states) < 2.0
    assert states[-1].p_enu_m[1] == pytest.approx(30.0 * 14.0, rel=0.02)
    assert all(s.mode == "OFFBOARD" for s in states)


def test_no_command_holds_wings_level(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(InitialCondition(START.p_enu_m, START.v_enu_m_s, roll_rad=math.radians(30.0)))
    assert vehicle.trim.jsbsim_trimmed
    assert math.degrees(vehicle.trim.roll_rad) == pytest.approx(30.0, abs=0.1)
    states = _fly(vehicle, 6.0)
    assert abs(math.degrees(states[-1].roll_rad)) < 2.0
    assert all(s.mode == "STABILIZED" for s in states)


def test_bank_steps_and_full_throttle_stay_finite_and_track(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(START)
    for bank in (45.0, -45.0, 0.0):
        states = _fly(vehicle, 5.0, _bank(vehicle, bank))
        assert all(_finite(s) for s in states)
        t0 = states[0].t_s - CONTROL_DT
        roll = {round(s.t_s - t0, 2): math.degrees(s.roll_rad) for s in states}
        # A 45 deg step is within a few degrees after a second; a 90 deg reversal at the
        # 70 deg/s rate limit (FW_R_RMAX) takes a second more.
        settle = 2.0 if bank == -45.0 else 1.0
        assert abs(roll[settle] - bank) < 6.0
        assert max(abs(r - bank) for t, r in roll.items() if t >= settle + 0.5) < 3.5
    full = _fly(vehicle, 5.0, _bank(vehicle, 0.0, thrust_n=50.0))
    idle = _fly(vehicle, 5.0, _bank(vehicle, 0.0, thrust_n=-50.0))
    assert all(_finite(s) for s in full + idle)
    assert full[-1].throttle == 1.0
    assert full[-1].airspeed_m_s > 16.0
    assert idle[-1].airspeed_m_s < full[-1].airspeed_m_s - 2.0
    assert all(abs(math.degrees(s.roll_rad)) < 10.0 for s in full + idle)


def test_steady_bank_holds_pitch(vehicle: JsbsimVehicle) -> None:
    """Turn coordination puts the turn's pitch rate into the setpoint: no sag in a turn."""
    vehicle.reset(START)
    states = _fly(vehicle, 8.0, _bank(vehicle, 30.0))
    pitch_cmd = math.degrees(vehicle.trim.pitch_rad)
    late = [s for s in states if s.t_s > 3.0]
    assert max(abs(math.degrees(s.pitch_rad) - pitch_cmd) for s in late) < 2.0
    assert max(abs(math.degrees(s.roll_rad) - 30.0) for s in late) < 2.0
    # A coordinated turn: yaw rate about g tan(phi) / V.
    yaw_rate = math.remainder(late[-1].yaw_rad - late[0].yaw_rad, math.tau) / (
        late[-1].t_s - late[0].t_s
    )
    assert yaw_rate == pytest.approx(9.80665 * math.tan(math.radians(30.0)) / 14.0, rel=0.1)


# -- frames, wind, turbulence ------------------------------------------------------------


def test_wind_from_north_east_is_air_moving_south_west() -> None:
    vehicle = JsbsimVehicle(HOME, wind_speed_m_s=2.0, wind_from_deg=45.0)
    start = vehicle.reset(START)
    expected = np.array([-math.sqrt(2.0), -math.sqrt(2.0), 0.0])
    np.testing.assert_allclose(start.wind_enu_m_s, expected, atol=1e-9)
    # Ground velocity is the initial condition's; the air-relative velocity is trimmed.
    np.testing.assert_allclose(start.v_enu_m_s, START.v_enu_m_s, atol=1e-3)
    assert start.airspeed_m_s == pytest.approx(np.linalg.norm(START.v_enu_m_s - expected), abs=1e-3)
    # JSBSim's psiw is the direction the air moves towards: 225 deg.
    assert math.degrees(vehicle._fdm["atmosphere/psiw-rad"]) == pytest.approx(225.0)
    for s in _fly(vehicle, 10.0)[::50]:
        np.testing.assert_allclose(s.wind_enu_m_s, expected, atol=1e-9)
        air = s.v_enu_m_s - s.wind_enu_m_s
        assert np.linalg.norm(air) == pytest.approx(s.airspeed_m_s, abs=0.02)
        # The nose points along the air-relative velocity (no sideslip).
        heading = math.atan2(air[0], air[1])
        assert math.degrees(math.remainder(heading - s.yaw_rad, math.tau)) == pytest.approx(
            0.0, abs=1.0
        )
    vehicle.close()


def test_set_wind_applies_in_flight_and_at_reset(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(START)
    vehicle.set_wind((3.0, 0.0, 0.0))  # air moving east: wind from the west
    s = vehicle.step(CONTROL_DT)
    np.testing.assert_allclose(s.wind_enu_m_s, (3.0, 0.0, 0.0), atol=1e-9)
    start = vehicle.reset(START)
    np.testing.assert_allclose(start.wind_enu_m_s, (3.0, 0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(start.v_enu_m_s, START.v_enu_m_s, atol=1e-3)
    np.testing.assert_allclose(vehicle.wind_enu_m_s, (3.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        vehicle.set_wind((np.nan, 0.0, 0.0))


def _flight(turbulence: str, seed: int) -> np.ndarray:
    v = JsbsimVehicle(HOME, turbulence=turbulence, seed=seed)
    v.reset(START)
    states = _fly(v, 10.0)
    v.close()
    return np.array([[*s.p_enu_m, s.airspeed_m_s, s.roll_rad, *s.wind_enu_m_s] for s in states])


def test_turbulence_levels_change_the_flight_deterministically() -> None:
    runs = {level: _flight(level, seed=7) for level in ("none", "light", "moderate", "severe")}
    gust = {level: float(np.std(r[:, 5:8])) for level, r in runs.items()}
    assert gust["none"] == 0.0
    assert 0.0 < gust["light"] < gust["moderate"] < gust["severe"]
    airspeed_spread = {level: float(np.std(r[:, 3])) for level, r in runs.items()}
    assert airspeed_spread["none"] < 0.01 < airspeed_spread["light"] < airspeed_spread["severe"]
    # Same seed, same flight; another seed, another flight.
    np.testing.assert_allclose(_flight("moderate", seed=7), runs["moderate"], atol=1e-6)
    assert np.max(np.abs(_flight("moderate", seed=8) - runs["moderate"])) > 0.1


def test_seeds_0_1_and_2_fly_three_different_gust_histories() -> None:
    # JSBSim's generator takes seed 0 as 1; a campaign's seeds 0..N-1 must all differ.
    flights = [_flight("light", seed=s) for s in (0, 1, 2)]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert np.max(np.abs(flights[i] - flights[j])) > 0.01, (i, j)


def test_repeated_reset_repeats_the_flight() -> None:
    v = JsbsimVehicle(HOME, turbulence="light", seed=3, wind_speed_m_s=3.0, wind_from_deg=200.0)
    runs = []
    for _ in range(2):
        v.reset(START)
        runs.append(np.array([s.p_enu_m for s in _fly(v, 5.0)]))
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-6)


def test_position_is_geodetic_enu_relative_to_home(vehicle: JsbsimVehicle) -> None:
    p0 = np.array([300.0, -200.0, 120.0])
    start = vehicle.reset(InitialCondition(p0, np.array([10.0, 10.0, 0.0])))
    np.testing.assert_allclose(start.p_enu_m, p0, atol=0.01)
    fdm = vehicle._fdm
    # JSBSim's world is shifted down to the field (its sea level is the home, so that
    # its turbulence model sees the height above ground): ENU around (lat, lon, 0).
    sim_home = (HOME[0], HOME[1], 0.0)
    lat, lon, _ = pymap3d.enu2geodetic(*p0, *sim_home)
    assert fdm["position/lat-geod-deg"] == pytest.approx(lat, abs=1e-9)
    assert fdm["position/long-gc-deg"] == pytest.approx(lon, abs=1e-9)
    assert fdm["position/h-agl-ft"] * FT_M == pytest.approx(p0[2], abs=0.05)
    # The shift moves a point 360 m from home by under 3 cm horizontally (alt / R_earth).
    lat_true, lon_true, _ = pymap3d.enu2geodetic(*p0, *HOME)
    assert abs(lat - lat_true) * 111e3 < 0.03 and abs(lon - lon_true) * 85e3 < 0.03
    s = _fly(vehicle, 3.0)[-1]
    enu = pymap3d.geodetic2enu(
        fdm["position/lat-geod-deg"],
        fdm["position/long-gc-deg"],
        fdm["position/geod-alt-ft"] * FT_M,
        *sim_home,
    )
    assert s.height_agl_m == pytest.approx(s.p_enu_m[2], abs=0.05)
    np.testing.assert_allclose(s.p_enu_m, enu, atol=1e-3)
    # Ground velocity (10, 10) m/s for 3 s.
    np.testing.assert_allclose(s.p_enu_m[:2], p0[:2] + 3.0 * np.array([10.0, 10.0]), atol=1.0)


def test_sensor_noise_is_seeded_and_leaves_the_flight_alone() -> None:
    noise = SensorNoise(position_m=0.5, velocity_m_s=0.2, attitude_rad=0.01)
    clean = JsbsimVehicle(HOME)
    noisy = [JsbsimVehicle(HOME, sensor_noise=noise, seed=11) for _ in range(2)]
    clean.reset(START)
    for v in noisy:
        v.reset(START)
    a, b, c = (
        np.array([[*s.p_enu_m, *s.v_enu_m_s, s.roll_rad] for s in _fly(v, 4.0)])
        for v in (clean, *noisy)
    )
    np.testing.assert_array_equal(b, c)
    err = b - a
    assert np.std(err[:, 0:3]) == pytest.approx(0.5, rel=0.2)
    assert np.std(err[:, 3:6]) == pytest.approx(0.2, rel=0.2)
    assert np.std(err[:, 6]) == pytest.approx(0.01, rel=0.2)
    with pytest.raises(ValueError):
        SensorNoise(position_m=-1.0)


# -- interface and safety ----------------------------------------------------------------


def test_implements_the_vehicle_protocol(vehicle: JsbsimVehicle) -> None:
    assert isinstance(vehicle, Vehicle)
    assert vehicle.info.simulated
    vehicle.connect()
    with pytest.raises(RuntimeError):
        vehicle.step(0.1)  # not reset yet
    state = vehicle.reset(START)
    assert state.t_s == 0.0 and state.mode == "STABILIZED" and state.armed
    vehicle.send(_bank(vehicle, 0.0))
    assert vehicle.step(0.0).mode == "OFFBOARD"


def test_step_runs_whole_physics_steps_without_drift(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(START)
    for _ in range(50):
        s = vehicle.step(0.02)  # 2.4 physics steps each
    assert s.t_s == pytest.approx(1.0, abs=vehicle.physics_dt_s)
    for _ in range(10):
        s = vehicle.step(0.05)
    assert s.t_s == pytest.approx(1.5, abs=vehicle.physics_dt_s)
    assert vehicle.step(0.0).t_s == s.t_s


def test_rejects_bad_inputs(vehicle: JsbsimVehicle) -> None:
    with pytest.raises(ValueError):
        JsbsimVehicle(HOME, dt_s=1.0 / 60.0)
    with pytest.raises(ValueError):
        JsbsimVehicle(HOME, turbulence="gale")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        vehicle.reset(InitialCondition(np.zeros(3), np.array([0.0, 6.0, 0.0])))  # too slow
    with pytest.raises(ValueError):
        vehicle.reset(InitialCondition(np.array([0.0, np.nan, 100.0]), START.v_enu_m_s))
    vehicle.reset(START)
    with pytest.raises(ValueError):
        vehicle.send(_bank(vehicle, float("nan")))
    with pytest.raises(ValueError):
        vehicle.step(-1.0)


def test_state_is_a_whole_vehicle_state(vehicle: JsbsimVehicle) -> None:
    """state() fills the frozen dataclass field by field, past its __init__: every field
    is there, and the state behaves as one built by the constructor."""
    state = vehicle.reset(START)
    assert type(state) is VehicleState
    assert set(vars(state)) == {f.name for f in dataclasses.fields(VehicleState)}
    again = dataclasses.replace(state)
    assert all(
        np.array_equal(getattr(again, f.name), getattr(state, f.name))
        for f in dataclasses.fields(VehicleState)
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.roll_rad = 0.0  # type: ignore[misc]
    # Each vector its own row of the state's arrays, not shared with the next state.
    later = vehicle.step(CONTROL_DT)
    assert not np.shares_memory(later.p_enu_m, state.p_enu_m)


def test_divergence_raises_instead_of_returning_nan(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(START)
    vehicle._fdm["atmosphere/wind-north-fps"] = float("nan")  # poison the air data
    with pytest.raises(VehicleDiverged):
        vehicle.step(0.1)
    with pytest.raises(RuntimeError):
        vehicle.step(0.1)  # must reset first
    # A reset recovers a clean aircraft.
    vehicle._fdm["atmosphere/wind-north-fps"] = 0.0
    state = vehicle.reset(START)
    assert _finite(state)
    assert _finite(_fly(vehicle, 2.0)[-1])


@pytest.mark.parametrize("home", [HOME, (47.0, 8.0, 450.0)])
def test_flying_into_the_ground_never_gives_nan(home: tuple[float, float, float]) -> None:
    """A crash either ends on the ground with a finite state or raises VehicleDiverged."""
    vehicle = JsbsimVehicle(home)
    vehicle.reset(InitialCondition(np.array([0.0, 0.0, 30.0]), START.v_enu_m_s))
    dive = AttitudeCommand(0.0, 0.0, -1.0, 0.0, 0.0, 5.0)
    lowest = math.inf
    try:
        for _ in range(500):
            vehicle.send(dive)
            s = vehicle.step(CONTROL_DT)
            assert _finite(s)
            lowest = min(lowest, s.p_enu_m[2])
    except VehicleDiverged as e:
        assert "ground" in str(e)
    else:
        assert lowest < 1.0
    vehicle.close()


def test_closed_vehicle_refuses_to_fly(vehicle: JsbsimVehicle) -> None:
    vehicle.reset(START)
    vehicle.close()
    with pytest.raises(RuntimeError):
        vehicle.step(0.1)


def test_quiet_and_no_output_files(tmp_path, capfd, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    v = JsbsimVehicle(HOME, turbulence="light")
    v.reset(START)
    with pytest.raises(ValueError):  # a failing trim is silent too
        v.reset(InitialCondition(START.p_enu_m, np.array([0.0, 21.5, 0.0])))
    v.reset(START)
    _fly(v, 1.0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert list(tmp_path.iterdir()) == []
    done = subprocess.run(
        [sys.executable, "-c", "import gcs.vehicle.jsbsim_vehicle"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout == "" and done.stderr == ""


def test_a_60_s_hands_off_flight_stays_level_and_finite() -> None:
    """A minute of trimmed flight, untouched: the integration neither drifts nor blows up.

    How much faster than real time it runs (hundreds of times) is `gcs bench flight`'s
    figure ("vehicle x real time"), not a test's.
    """
    v = JsbsimVehicle(HOME)
    v.reset(START)
    states = _fly(v, 60.0)
    assert all(_finite(s) for s in states)
    end = states[-1]
    assert end.t_s == pytest.approx(60.0)
    assert end.airspeed_m_s == pytest.approx(14.0, abs=0.2)
    assert end.p_enu_m[2] == pytest.approx(100.0, abs=1.0)
    assert end.p_enu_m[1] == pytest.approx(14.0 * 60.0, rel=0.02)  # north, as it started


def _gusts(altitude_amsl_m: float, level: str = "moderate") -> tuple[np.ndarray, float]:
    """Turbulence velocities (m/s, NED) 50 m above a field, airframe frozen at 14 m/s."""
    v = JsbsimVehicle((HOME[0], HOME[1], altitude_amsl_m), turbulence=level, seed=5)  # type: ignore[arg-type]
    v.reset(InitialCondition(np.array([0.0, 0.0, 50.0]), np.array([0.0, 14.0, 0.0])))
    fdm = v._fdm
    for name in (
        "simulation/integrator/rate/rotational",
        "simulation/integrator/rate/translational",
        "simulation/integrator/position/rotational",
        "simulation/integrator/position/translational",
    ):
        fdm[name] = 0
    rows = []
    for _ in range(120 * 60):
        fdm.run()
        rows.append([fdm[f"atmosphere/turb-{a}-fps"] for a in ("north", "east", "down")])
    return np.array(rows) * FT_M, fdm["atmosphere/rho-slugs_ft3"] * 515.379


def test_turbulence_is_the_low_altitude_model_above_the_ground_at_any_field() -> None:
    """JSBSim evaluates MIL-F-8785C at the altitude above sea level; the vehicle shifts
    its world to the field, so the gusts 50 m above a field at 1500 m AMSL are those 50 m
    above one at sea level (same seed, same gusts, to a millimetre a second), in the
    thinner air of the field."""
    low, rho_low = _gusts(0.0)
    high, rho_high = _gusts(1500.0)
    np.testing.assert_allclose(high, low, atol=1e-3)  # the trim speed differs by a hair
    # sigma_w = 0.1 W20 = 1.54 m/s for moderate (30 kt); a minute of it is within 40 %.
    assert 0.9 < float(np.std(low[:, 2])) < 2.2
    assert rho_low == pytest.approx(1.2191, abs=2e-3)  # ISA at 50 m
    assert rho_high == pytest.approx(1.0528, abs=2e-3)  # ISA at 1550 m
