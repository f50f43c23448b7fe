"""`gcs airframe fit` (issue 13): coefficients recovered from JSBSim flights of each
built-in, and what a flight did not excite said, not invented."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gcs.aircraft import load_airframe
from gcs.aircraft.airframe import AirframeError
from gcs.aircraft.identify import fit_airframe, read_flight_log
from gcs.cli import main
from gcs.core.vehicle import InitialCondition
from gcs.core.wind import parse_wind
from gcs.mission import Home
from gcs.vehicle.registry import make_vehicle
from tests.support.identification import COLUMNS, identification_flight

HOME = Home(40.592, -73.999, 3.0)
#: The JSBSim models' own coefficients (their XML), which the fit must find within 10 %.
#: The thrust scale is 1: the simulated autopilot turns the thrust demand into throttle
#: through the model's own measured thrust curve.
JSBSIM_TRUTH = {
    "bixler3": {"CL_alpha_per_rad": 4.4, "CD0": 0.06, "thrust_scale": 1.0},
    "aerosonde": {"CL_alpha_per_rad": 3.45, "CD0": 0.0437, "thrust_scale": 1.0},
}
#: The lift slope the point-mass equations see: the XML's is the wing-body's, but a
#: trimmed aircraft holds its elevator at de = -(Cm0 + Cm_alpha alpha) / Cm_de, whose
#: lift CL_de de takes CL_de Cm_alpha / Cm_de off the slope (the XMLs' CL_de, Cm_alpha,
#: Cm_de). A log without the elevator's deflection can only show this one.
TRIMMED_LIFT_SLOPE = {
    "bixler3": 4.4 - 0.13 * -1.25 / -0.43,  # 4.02
    "aerosonde": 3.45 - 0.13 * -0.38 / -0.5,  # 3.35
}


def gcs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=300
    )


def assert_recovered(report: dict, name: str) -> None:
    for key, truth in JSBSIM_TRUTH[name].items():
        c = report["coefficients"][key]
        assert c["excited"], (name, key, c)
        assert c["value"] == pytest.approx(truth, rel=0.10), (name, key, c["value"])
    slope = report["coefficients"]["CL_alpha_per_rad"]["value"]
    assert slope == pytest.approx(TRIMMED_LIFT_SLOPE[name], rel=0.03), (name, slope)


@pytest.mark.jsbsim
def test_fit_recovers_the_aerosonde_from_an_identification_flight(tmp_path):
    aerosonde = load_airframe("aerosonde")
    wind = parse_wind("2@45")
    vehicle = make_vehicle("jsbsim", HOME, wind, airframe=aerosonde)
    log = identification_flight(vehicle, aerosonde, tmp_path / "id.csv", wind.enu_m_s)
    out_file = tmp_path / "fitted.toml"
    out = gcs("airframe", "fit", str(log), "--aircraft", "aerosonde", "--out", str(out_file),
              "--json")  # fmt: skip
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert_recovered(report, "aerosonde")
    fitted = load_airframe(str(out_file))
    assert fitted.aero.CL_alpha_per_rad == pytest.approx(
        report["coefficients"]["CL_alpha_per_rad"]["value"]
    )
    assert fitted.name == "aerosonde-fit" and fitted.aero.mass_kg == 13.5


@pytest.mark.jsbsim
@pytest.mark.slow
def test_fit_recovers_the_bixler_from_an_identification_flight(tmp_path):
    bixler = load_airframe("bixler3")
    wind = parse_wind("2@45")
    vehicle = make_vehicle("jsbsim", HOME, wind, airframe=bixler)
    log = identification_flight(vehicle, bixler, tmp_path / "id.csv", wind.enu_m_s)
    out = gcs("airframe", "fit", str(log), "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert_recovered(report, "bixler3")
    # The electric motor and its propeller take a third of a second to follow a thrust
    # step; fitted against the raw demand, CD0 and the thrust scale came out 15 % and
    # 13 % low. The lag is found from the log and said.
    lag = report["coefficients"]["thrust_time_constant_s"]
    assert lag["excited"] and 0.1 < lag["value"] < 1.0, lag


@pytest.mark.jsbsim
@pytest.mark.slow
def test_fit_recovers_the_bixler_from_a_paper_mission_flight(tmp_path):
    log = tmp_path / "paper.csv"
    out = gcs("fly", "paper_mission", "--wind", "2@45", "--log", str(log))
    assert out.returncode == 0, out.stderr
    out = gcs("airframe", "fit", str(log), "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    # Flown at one airspeed, the lap holds thrust in step with drag: the thrust scale is
    # either recovered or said to be inseparable from CD0, never a number made up.
    thrust = report["coefficients"]["thrust_scale"]
    if not thrust["excited"]:
        assert "cannot be told from CD0" in thrust["why_not"]
        truth = {k: v for k, v in JSBSIM_TRUTH["bixler3"].items() if k != "thrust_scale"}
        for key, value in truth.items():
            c = report["coefficients"][key]
            assert c["excited"] and c["value"] == pytest.approx(value, rel=0.10), (key, c)
    else:
        assert_recovered(report, "bixler3")
    # The paper mission's lift coefficients span 0.2: induced drag cannot be told apart
    # from the drag at zero lift, and the fit says so instead of giving a number.
    assert not report["coefficients"]["k_induced"]["excited"]
    assert "not excited" in report["coefficients"]["k_induced"]["why_not"]


@pytest.mark.jsbsim
def test_a_flight_that_excites_nothing_says_so(tmp_path):
    # Thirty seconds hands-off at trim: one angle of attack, one thrust.
    bixler = load_airframe("bixler3")
    vehicle = make_vehicle("jsbsim", HOME, airframe=bixler)
    vehicle.reset(InitialCondition(np.array([0.0, 0.0, 150.0]), np.array([0.0, 14.0, 0.0])))
    hold = vehicle.hold_command  # type: ignore[attr-defined]
    log = tmp_path / "level.csv"
    rows = []
    for i in range(1500):
        vehicle.send(hold)
        s = vehicle.step(0.02)
        rows.append([0.02 * (i + 1), *s.v_enu_m_s, s.roll_rad, s.pitch_rad, s.yaw_rad,
                     hold.thrust_n, s.throttle, s.airspeed_m_s, *s.wind_enu_m_s,
                     s.p_enu_m[2]])  # fmt: skip
    np.savetxt(log, np.array(rows), delimiter=",", header=",".join(COLUMNS), comments="")
    result = fit_airframe(read_flight_log(log), bixler)
    for name in ("CL_alpha_per_rad", "k_induced", "thrust_scale", "thrust_time_constant_s"):
        assert name in result.not_excited, (name, result.values)
        assert "not excited" in result.not_excited[name]
    # What was not excited keeps the profile's value in the written profile.
    assert result.airframe.aero.CL_alpha_per_rad == bixler.aero.CL_alpha_per_rad
    assert result.airframe.px4_thrust == bixler.px4_thrust


def test_a_file_that_is_no_flight_log_is_refused(tmp_path):
    bad = tmp_path / "notes.csv"
    bad.write_text("a,b\n1,2\n")
    out = gcs("airframe", "fit", str(bad), "--out", str(tmp_path / "x.toml"))
    assert out.returncode == 2 and "not a flight log" in out.stderr
    # Said once, as what it is (not also as "a value is not a number").
    assert "not a number" not in out.stderr, out.stderr
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.jsbsim
def test_fit_reads_a_mavlink_tlog(tmp_path):
    from tests.support.identification import csv_to_tlog

    aerosonde = load_airframe("aerosonde")
    wind = parse_wind("2@45")
    vehicle = make_vehicle("jsbsim", HOME, wind, airframe=aerosonde)
    log = identification_flight(vehicle, aerosonde, tmp_path / "id.csv", wind.enu_m_s)
    tlog = csv_to_tlog(log, tmp_path / "id.tlog", aerosonde)
    out = gcs("airframe", "fit", str(tlog), "--aircraft", "aerosonde", "--json")
    assert out.returncode == 0, out.stderr
    # MAVLink's float32 fields and the thrust through the PX4 mapping, the same fit.
    assert_recovered(json.loads(out.stdout), "aerosonde")


def test_a_log_cut_off_mid_row_is_fitted_without_its_last_row(tmp_path):
    """A killed flight's log ends in the middle of the row it was writing (docs/flight-log.md):
    that row is left out, not a traceback; a short row anywhere else is refused."""
    flight = tmp_path / "flight.csv"
    assert main(["fly", "paper_mission", "--vehicle", "pointmass", "--duration", "20",
                 "--log", str(flight)]) == 0  # fmt: skip
    text = flight.read_text()
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: len(text) - 40])  # mid-row: a few figures short, no line end
    whole = read_flight_log(flight)
    assert len(read_flight_log(cut).t_s) == len(whole.t_s) - 1
    lines = text.splitlines(keepends=True)
    short = tmp_path / "short.csv"
    short.write_text("".join([*lines[:10], ",".join(lines[10].split(",")[:3]) + "\n", *lines[11:]]))
    with pytest.raises(AirframeError, match="a row has fewer values than columns"):
        read_flight_log(short)


def test_a_fitted_profile_is_not_named_as_a_built_in(tmp_path):
    out = gcs("airframe", "fit", str(tmp_path / "any.csv"), "--name", "bixler3")
    assert out.returncode == 2, out.stderr
    assert "--name bixler3 is a built-in airframe's (reserved)" in out.stderr


def test_a_fit_that_explains_little_of_the_flight_says_so(tmp_path):
    """A log with its attitude in degrees is fitted to something (a few samples pass
    the filters), and that profile would be written without a word: the lift residual,
    larger than the aircraft's weight, is told as a poor fit."""
    flight = tmp_path / "flight.csv"
    assert main(["fly", "paper_mission", "--vehicle", "pointmass", "--duration", "60",
                 "--log", str(flight)]) == 0  # fmt: skip
    rows = list(csv.DictReader(flight.open(newline="")))
    for row in rows:
        for angle in ("roll_rad", "pitch_rad", "yaw_rad"):
            row[angle] = str(math.degrees(float(row[angle])))
    degrees = tmp_path / "degrees.csv"
    with degrees.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    good = gcs("airframe", "fit", str(flight), "--json")
    assert good.returncode == 0 and "warning" not in json.loads(good.stdout), good.stderr
    poor = gcs("airframe", "fit", str(degrees))
    assert poor.returncode == 0, poor.stderr
    assert "warning: a poor fit: the lift is off by" in poor.stdout, poor.stdout
    assert "check the log's units" in poor.stdout


def test_a_point_mass_log_is_read_as_its_bodys_attitude():
    """The point mass logs its velocity frame's angles (bank about the air velocity,
    course, and gamma + alpha as pitch); the fit reads them as the body's Euler angles
    that frame turned up by alpha makes, as scipy composes the rotations."""
    from scipy.spatial.transform import Rotation

    from gcs.aircraft.identify import _point_mass_body_euler

    rng = np.random.default_rng(5)
    n = 500
    chi, gamma = rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.5, 0.5, n)
    mu, alpha = rng.uniform(-1.3, 1.3, n), rng.uniform(-0.2, 0.3, n)
    v_air = 14.0 * np.column_stack(
        [np.cos(gamma) * np.sin(chi), np.cos(gamma) * np.cos(chi), np.sin(gamma)]
    )
    roll, pitch, yaw = _point_mass_body_euler(v_air, mu, gamma + alpha, chi)
    want = (
        Rotation.from_euler("ZYX", np.column_stack([chi, gamma, mu]))
        * Rotation.from_euler("Y", alpha[:, None])
    ).as_euler("ZYX")
    np.testing.assert_allclose(roll, want[:, 2], atol=1e-9)
    np.testing.assert_allclose(pitch, want[:, 1], atol=1e-9)
    np.testing.assert_allclose(
        np.remainder(yaw - want[:, 0] + math.pi, 2 * math.pi) - math.pi, 0.0, atol=1e-9
    )


def test_a_point_mass_flight_in_wind_gives_its_own_lift_slope(tmp_path):
    """The paper mission in 5 m/s of wind, banking up to 39 deg: its log's angles read as
    a body's, the fit found CL_alpha 5.05 /rad for the point mass's 4.5."""
    bixler = load_airframe("bixler3")
    for wind in ("0@0", "5@45"):
        flight = tmp_path / f"flight-{wind}.csv"
        assert main(["fly", "paper_mission", "--vehicle", "pointmass", "--wind", wind,
                     "--duration", "120", "--log", str(flight)]) == 0  # fmt: skip
        fitted = fit_airframe(read_flight_log(flight), bixler).airframe.aero
        assert abs(fitted.CL_alpha_per_rad / bixler.aero.CL_alpha_per_rad - 1.0) < 0.01, wind
        assert abs(fitted.CL0 / bixler.aero.CL0 - 1.0) < 0.01, wind
