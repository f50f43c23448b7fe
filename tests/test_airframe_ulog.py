"""`gcs airframe fit` on a PX4 ULog (issue 13): a JSBSim identification flight of the
Aerosonde written as a ``.ulg`` (tests/support/ulog.py), read back with pyulog."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gcs.aircraft import load_airframe
from gcs.aircraft.airframe import AirframeError
from gcs.aircraft.identify import read_flight_log, read_ulog
from gcs.core.wind import parse_wind
from gcs.vehicle.registry import make_vehicle
from tests.support.identification import identification_flight
from tests.support.ulog import csv_to_ulog
from tests.test_airframe_fit import HOME, assert_recovered


def gcs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def aerosonde_flight(tmp_path_factory):
    aerosonde = load_airframe("aerosonde")
    wind = parse_wind("2@45")
    vehicle = make_vehicle("jsbsim", HOME, wind, airframe=aerosonde)
    path = tmp_path_factory.mktemp("ulog") / "id.csv"
    return identification_flight(vehicle, aerosonde, path, wind.enu_m_s)


@pytest.mark.jsbsim
def test_fit_reads_a_px4_ulog(aerosonde_flight, tmp_path):
    aerosonde = load_airframe("aerosonde")
    ulg = csv_to_ulog(aerosonde_flight, tmp_path / "id.ulg", aerosonde)
    out_file = tmp_path / "fitted.toml"
    out = gcs("airframe", "fit", str(ulg), "--aircraft", "aerosonde", "--out", str(out_file),
              "--json")  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert_recovered(json.loads(out.stdout), "aerosonde")
    assert load_airframe(str(out_file)).aero.mass_kg == 13.5


@pytest.mark.jsbsim
def test_a_ulog_gives_the_samples_of_the_flight(aerosonde_flight, tmp_path):
    # The frames: NED velocity and wind to ENU, the quaternion back to the same Euler
    # angles, the normalised thrust back to newtons through the PX4 mapping.
    aerosonde = load_airframe("aerosonde")
    ulg = csv_to_ulog(aerosonde_flight, tmp_path / "id.ulg", aerosonde)
    got = read_ulog(ulg, aerosonde)
    want = read_flight_log(aerosonde_flight)
    assert np.allclose(got.t_s, want.t_s - want.t_s[0], atol=1e-6)
    assert np.allclose(got.v_enu_m_s, want.v_enu_m_s, atol=1e-4)
    assert np.allclose(got.wind_enu_m_s[:, :2], want.wind_enu_m_s[:, :2], atol=1e-4)
    for a, b in ((got.roll_rad, want.roll_rad), (got.pitch_rad, want.pitch_rad),
                 (got.yaw_rad, want.yaw_rad)):  # fmt: skip
        assert np.allclose(np.angle(np.exp(1j * (a - b))), 0.0, atol=1e-5)
    assert np.allclose(got.airspeed_m_s, want.airspeed_m_s, atol=1e-4)
    assert np.allclose(got.thrust_n, want.thrust_n, rtol=1e-4, atol=1e-3)


@pytest.mark.jsbsim
def test_fit_reads_an_older_px4_ulog(aerosonde_flight, tmp_path):
    # Before vehicle_thrust_setpoint, wind and airspeed_validated: actuator_controls_0,
    # wind_estimate and airspeed; the velocity from vehicle_global_position.
    aerosonde = load_airframe("aerosonde")
    ulg = csv_to_ulog(aerosonde_flight, tmp_path / "old.ulg", aerosonde, legacy=True)
    old = read_ulog(ulg, aerosonde)
    new = read_ulog(csv_to_ulog(aerosonde_flight, tmp_path / "new.ulg", aerosonde), aerosonde)
    for field in ("v_enu_m_s", "wind_enu_m_s", "airspeed_m_s", "thrust_n"):
        assert np.array_equal(getattr(old, field), getattr(new, field)), field
    out = gcs("airframe", "fit", str(ulg), "--aircraft", "aerosonde", "--json")
    assert out.returncode == 0, out.stderr
    assert_recovered(json.loads(out.stdout), "aerosonde")


@pytest.mark.jsbsim
@pytest.mark.parametrize(
    ("omit", "named"),
    [("vehicle_attitude", "vehicle_attitude"),
     ("vehicle_local_position", "vehicle_local_position or vehicle_global_position"),
     ("airspeed_validated", "airspeed_validated or airspeed"),
     ("vehicle_thrust_setpoint", "vehicle_thrust_setpoint or actuator_controls_0")],
)  # fmt: skip
def test_a_ulog_without_a_needed_topic_is_refused_naming_it(aerosonde_flight, tmp_path, omit,
                                                            named):  # fmt: skip
    aerosonde = load_airframe("aerosonde")
    ulg = csv_to_ulog(aerosonde_flight, tmp_path / "part.ulg", aerosonde, omit=omit)
    with pytest.raises(AirframeError, match=named):
        read_ulog(ulg, aerosonde)
    out = gcs("airframe", "fit", str(ulg), "--out", str(tmp_path / "x.toml"))
    assert out.returncode == 2 and named in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / "x.toml").exists()


def test_a_file_that_is_no_ulog_is_refused(tmp_path):
    bad = tmp_path / "notes.ulg"
    bad.write_bytes(b"not a log at all, just some text\n")
    out = gcs("airframe", "fit", str(bad), "--out", str(tmp_path / "x.toml"))
    assert out.returncode == 2 and "not a PX4 ULog" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.jsbsim
def test_an_invalid_airspeed_in_a_ulog_is_left_out_not_fitted(aerosonde_flight, tmp_path):
    # PX4 logs NaN for an airspeed it does not trust: those seconds are left out of the
    # fit, which still recovers the model from the rest.
    aerosonde = load_airframe("aerosonde")
    whole = csv_to_ulog(aerosonde_flight, tmp_path / "whole.ulg", aerosonde)
    gap = csv_to_ulog(
        aerosonde_flight, tmp_path / "gap.ulg", aerosonde, invalid_airspeed_s=(20.0, 24.0)
    )
    assert np.isnan(read_ulog(gap, aerosonde).airspeed_m_s).any()
    reports = []
    for ulg in (whole, gap):
        out = gcs("airframe", "fit", str(ulg), "--aircraft", "aerosonde", "--json")
        assert out.returncode == 0, out.stderr
        reports.append(json.loads(out.stdout))
    assert_recovered(reports[1], "aerosonde")
    assert reports[1]["samples"] < reports[0]["samples"]


@pytest.mark.jsbsim
def test_a_wind_logged_seldom_is_read_as_the_wind(aerosonde_flight, tmp_path):
    """PX4 logs its wind estimate at 1 Hz: a 40 s log has 40 of them (here 25, one every
    2 s of the 50 s flight), which is enough for a steady wind. Such a log was refused as
    "too few" wind samples, while a log without the topic was fitted in still air."""
    aerosonde = load_airframe("aerosonde")
    ulg = csv_to_ulog(aerosonde_flight, tmp_path / "slow.ulg", aerosonde, wind_every_s=2.0)
    samples = read_ulog(ulg, aerosonde)
    # The identification flight's 2 m/s from 45 deg, blowing towards the south-west.
    assert np.allclose(samples.wind_enu_m_s[100], [-1.414, -1.414, 0.0], atol=0.01)
