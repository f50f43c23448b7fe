"""JSBSim's own light aircraft, flown as a user flies them: a TOML profile written by
hand from the model's figures, pointing at the model by path inside the jsbsim package
(JSBSim's layout: ``aircraft/NAME/NAME.xml`` with ``engine/`` at the root). Nothing of
them is in the repo; the package ships them, so these run wherever JSBSim does.

A Piper J-3 Cub (piston engine, fixed-pitch propeller), a Cessna 182 (constant-speed
propeller), a Piper PA-28 and a Cessna 310 twin: each once showed a fault that a flight
of the project's own aircraft never could."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import jsbsim
import numpy as np
import pytest
import tomli_w

from gcs.aircraft import load_airframe
from gcs.aircraft.airframe import Airframe
from gcs.campaign import with_field_altitude
from gcs.campaign.grid import AirframeSource, FlightSpec, MissionSource
from gcs.campaign.worker import fly
from gcs.control import EnvelopeLimits, EnvelopeMode
from gcs.core.resources import resolve_mission
from gcs.core.vehicle import AttitudeCommand, InitialCondition
from gcs.flight import FlightConfig
from gcs.flight.outcome import Outcome
from gcs.flight.safety import OutcomeJudge
from gcs.mission import Mission, dumps_json, load_mission
from gcs.planner.airframe import scaled_for
from gcs.planner.plan import plan_mission
from tests.support.server import LiveServer, server_config

JSBSIM_AIRCRAFT = Path(jsbsim.get_default_root_dir()) / "aircraft"

#: Figures of each model (its XML: mass with pilot and fuel, wing, lift and drag tables)
#: and of its handbook (cruise, stall), as a user writes them.
MODELS: dict[str, dict[str, Any]] = {
    "J3Cub": {
        "geometry": {"mass_kg": 438.7, "wing_area_m2": 16.58, "span_m": 10.74, "chord_m": 1.6},
        "aero": {"CL0": 0.53, "CL_alpha_per_rad": 5.5, "CL_max": 1.6, "CL_min": -0.5,
                 "CD0": 0.03, "oswald_efficiency": 0.8},
        "thrust": {"max_thrust_n": 700.0},
        "envelope": {"cruise_airspeed_m_s": 30.0, "min_airspeed_m_s": 20.0,
                     "max_airspeed_m_s": 45.0},
    },
    "c182": {
        "geometry": {"mass_kg": 1034.0, "wing_area_m2": 16.17, "span_m": 10.91, "chord_m": 1.49},
        "aero": {"CL0": 0.25, "CL_alpha_per_rad": 5.5, "CL_max": 1.45, "CL_min": -0.4,
                 "CD0": 0.032, "oswald_efficiency": 0.6},
        "thrust": {"max_thrust_n": 1900.0},
        "envelope": {"cruise_airspeed_m_s": 55.0, "min_airspeed_m_s": 30.0,
                     "max_airspeed_m_s": 75.0},
    },
    "pa28": {
        "geometry": {"mass_kg": 898.0, "wing_area_m2": 14.86, "span_m": 9.14, "chord_m": 1.6},
        "aero": {"CL0": 0.52, "CL_alpha_per_rad": 5.9, "CL_max": 1.8, "CL_min": -0.4,
                 "CD0": 0.049, "oswald_efficiency": 0.95},
        "thrust": {"max_thrust_n": 1400.0},  # short of the model's 2000 N at 50 m/s
        "envelope": {"cruise_airspeed_m_s": 50.0, "min_airspeed_m_s": 30.0,
                     "max_airspeed_m_s": 65.0},
    },
    "c310": {
        "geometry": {"mass_kg": 1973.0, "wing_area_m2": 16.26, "span_m": 11.13, "chord_m": 1.49},
        "aero": {"CL0": 0.3, "CL_alpha_per_rad": 5.0, "CL_max": 1.4, "CL_min": -0.4,
                 "CD0": 0.028, "oswald_efficiency": 0.75},
        "thrust": {"max_thrust_n": 4000.0},
        "envelope": {"cruise_airspeed_m_s": 58.0, "min_airspeed_m_s": 45.0,
                     "max_airspeed_m_s": 80.0},
    },
}  # fmt: skip


def profile(tmp_path: Path, model: str, **changes: dict[str, float]) -> Path:
    """A user's profile of JSBSim's ``model``, by path; ``changes`` per section."""
    doc: dict[str, Any] = {"name": f"my-{model.lower()}", "description": f"JSBSim's {model}"}
    for section, values in MODELS[model].items():
        doc[section] = {**values, **changes.get(section, {})}
    doc["px4"] = {"thrust_map": "linear", "max_thrust_n": doc["thrust"]["max_thrust_n"]}
    doc["envelope"].update(
        {"bank_limit_deg": 35.0, "pitch_max_deg": 15.0, "pitch_min_deg": -15.0,
         "load_factor_max": 2.0}
    )  # fmt: skip
    doc["inner_loop"] = {
        "roll_time_constant_s": 0.6,
        "pitch_time_constant_s": 0.6,
        "roll_rate_ff": 0.9,
        **changes.get("inner_loop", {}),
    }
    doc["jsbsim"] = {"model": str(JSBSIM_AIRCRAFT / model / f"{model}.xml")}
    path = tmp_path / f"{doc['name']}.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def gcs(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=600
    )


def paper_mission() -> Mission:
    return load_mission(resolve_mission("paper_mission"))


def vehicle_of(airframe: Airframe, field_m: float = 0.0) -> Any:
    from gcs.vehicle.jsbsim_vehicle import JsbsimVehicle

    return JsbsimVehicle((45.0, 7.0, field_m), airframe=airframe)


def level_start(airspeed_m_s: float, height_m: float = 100.0) -> InitialCondition:
    return InitialCondition(
        p_enu_m=np.array([0.0, 0.0, height_m]), v_enu_m_s=np.array([airspeed_m_s, 0.0, 0.0])
    )


# ------------------------------------------------------------------ engines and propellers


@pytest.mark.jsbsim
def test_a_piston_engine_runs_over_a_high_field(tmp_path):
    # JSBSim's start leaned the Cub's engine for its own sea level, which this simulator
    # puts at the field: over 1500 m and more the engine drowned, and every flight was
    # "error: JSBSim cannot trim the aircraft at 30.0 m/s".
    cub = load_airframe(profile(tmp_path, "J3Cub"))
    for field_m in (1500.0, 2500.0):
        vehicle = vehicle_of(cub, field_m)
        vehicle.reset(level_start(30.0))
        assert vehicle.trim is not None and vehicle.trim.jsbsim_trimmed
        assert vehicle.engines_running
        assert 0.4 < vehicle.trim.throttle < 0.9
        # Idle does not stop it either (full rich at 2500 m, it did).
        assert (
            vehicle.throttle_map.thrust_for(0.0, 30.0)
            < 0.0
            < vehicle.throttle_map.thrust_for(0.2, 30.0)
        )


@pytest.mark.jsbsim
def test_a_constant_speed_propeller_gives_thrust_at_every_speed(tmp_path):
    # Under JSBSim's steady-state solver the Cessna 182's governor hunted and stalled its
    # engine: no thrust at all below 48 m/s in the throttle map, no trim at 40 m/s.
    c182 = load_airframe(profile(tmp_path, "c182"))
    vehicle = vehicle_of(c182)
    table = vehicle.throttle_map
    for v in (30.0, 40.0, 46.0, 55.0):
        full = table.thrust_for(1.0, v)
        assert full > 1500.0
        # Thrust rises with the throttle over the range a flight uses.
        row = [table.thrust_for(t, v) for t in np.linspace(0.3, 1.0, 8)]
        assert all(b > a for a, b in itertools.pairwise(row)), (v, row)
    for v in (35.0, 40.0, 55.0):
        vehicle.reset(level_start(v))
        assert vehicle.trim is not None and vehicle.trim.jsbsim_trimmed, v
        assert vehicle.engines_running


@pytest.mark.jsbsim
def test_a_twin_flies_on_both_engines(tmp_path):
    # Only engine 0's throttle was written and only its thrust measured.
    c310 = load_airframe(profile(tmp_path, "c310"))
    vehicle = vehicle_of(c310)
    vehicle.reset(level_start(58.0))
    trim = vehicle.trim
    assert trim is not None and trim.jsbsim_trimmed
    fdm = vehicle._fdm
    each = [fdm[f"propulsion/engine[{i}]/thrust-lbs"] * 4.4482216152605 for i in range(2)]
    assert trim.thrust_n == pytest.approx(sum(each), rel=1e-9)
    assert each[0] == pytest.approx(each[1], rel=0.05) and each[0] > 1000.0
    vehicle.send(
        AttitudeCommand(t_s=0.0, roll_rad=0.0, pitch_rad=trim.pitch_rad, roll_rate_rad_s=0.0,
                        pitch_rate_rad_s=0.0, thrust_n=0.6 * trim.thrust_n)
    )  # fmt: skip
    vehicle.step(2.0)
    throttles = [fdm[f"fcs/throttle-pos-norm[{i}]"] for i in range(2)]
    assert throttles[0] == pytest.approx(throttles[1]) and throttles[0] < trim.throttle


# ------------------------------------------------------------------ the ground


@pytest.mark.jsbsim
def test_a_light_aircraft_on_its_wheels_has_crashed(tmp_path):
    # Its centre of gravity rests over 1 m above the ground on its gear: a PA-28 rolled
    # 20 s along the ground at 48 m/s never under the 1 m the judge looked for, and its
    # 60 s flight was reported completed.
    pa28 = load_airframe(profile(tmp_path, "pa28", thrust={"max_thrust_n": 2000.0}))
    vehicle = vehicle_of(pa28)
    state = vehicle.reset(level_start(45.0, height_m=6.0))
    assert not state.ground_contact
    trim = vehicle.trim
    assert trim is not None
    vehicle.send(
        AttitudeCommand(t_s=0.0, roll_rad=0.0, pitch_rad=trim.pitch_rad - math.radians(6.0),
                        roll_rate_rad_s=0.0, pitch_rate_rad_s=0.0, thrust_n=trim.thrust_n)
    )  # fmt: skip
    judge = OutcomeJudge(FlightConfig(), EnvelopeLimits(stall_speed_m_s=20.0), simulated=True)
    for k in range(1, 400):
        state = vehicle.step(0.02)
        outcome = judge.judge(0.02 * k, state, 0.0, EnvelopeMode.NORMAL)
        if outcome is not None:
            break
    assert outcome is not None and outcome.status is Outcome.CRASHED, outcome
    assert state.ground_contact and state.height_agl_m is not None
    assert state.height_agl_m > 1.0  # the old judge's test would not have seen it
    assert "in contact with it" in outcome.reason


# ------------------------------------------------------------------ refused before flight


@pytest.mark.jsbsim
def test_a_profile_short_of_thrust_for_the_turns_is_refused(tmp_path):
    # The PA-28's profile holds its 24 deg loiter with 3 % of its thrust to spare: it was
    # flown, sank at 0.8 m/s with the thrust at its limit and hit the ground (reported
    # completed after 60 s, before the ground was seen).
    pa28 = profile(tmp_path, "pa28")
    for command in ("plan", "fly"):
        out = gcs(command, "paper_mission", "--aircraft", str(pa28), "--scale-to-aircraft",
                  *(("--duration", "20") if command == "fly" else ()))  # fmt: skip
        assert out.returncode == 2, (command, out.stdout, out.stderr)
        assert "Traceback" not in out.stderr
        assert "loiter" in out.stderr and "climb back lost height at 2 deg" in out.stderr
        assert "over its 1400 N" in out.stderr


@pytest.mark.jsbsim
def test_a_model_that_cannot_trim_over_the_field_is_refused_everywhere(tmp_path):
    # At 2500 m the Cessna 310's engines give 2500 N at 58 m/s, not the 4000 N of its
    # profile: `gcs fly` flew it as "error: ValueError: JSBSim cannot trim the aircraft",
    # exit 1, and a campaign filed the flight as an error.
    c310 = profile(tmp_path, "c310")
    out = gcs("fly", "paper_mission", "--aircraft", str(c310), "--scale-to-aircraft",
              "--field-alt", "2500", "--duration", "20", "--json")  # fmt: skip
    assert out.returncode == 2, out.stdout + out.stderr
    assert "refused" in out.stderr and "JSBSim cannot trim the my-c310" in out.stderr
    assert "2500 m above sea level" in out.stderr and out.stdout == ""
    airframe = load_airframe(c310)
    mission = scaled_for(paper_mission(), airframe)
    spec = FlightSpec(
        mission=MissionSource.of(mission, "scaled.json"), vehicle="jsbsim",
        airframe=AirframeSource.of(airframe, str(c310)), field_alt_m=2500.0,
        controller="path", wind_speed_m_s=0.0, wind_from_deg=0.0, turbulence="none", seed=0,
        laps=None, duration_s=10.0,
    )  # fmt: skip
    row = fly(spec)
    assert row["status"] == Outcome.REFUSED.value, row
    assert "JSBSim cannot trim the my-c310" in row["reason"]
    # From a sea-level field its turns ask more than its profile's 4000 N (with the
    # reserve), which the check says with the figures.
    out = gcs("fly", "paper_mission", "--aircraft", str(c310), "--scale-to-aircraft",
              "--duration", "20")  # fmt: skip
    assert out.returncode == 2, out.stdout + out.stderr
    assert "cannot hold the mission's tightest turn" in out.stderr
    assert "its profile lets the controller ask for 4000 N" in out.stderr


@pytest.mark.jsbsim
def test_a_mission_flown_near_the_stall_is_refused_for_its_turns(tmp_path):
    # The Cub's mission (30 m/s, 207 m loiters) is within the Cessna 182's 30..75 m/s,
    # but at 1.13 times its stall the controller's lift margin gives it 19.7 deg of bank
    # for the loiters' 23.9: flown, every flight of a campaign hit the ground in 15-18 s.
    cub, c182 = load_airframe(profile(tmp_path, "J3Cub")), profile(tmp_path, "c182")
    mission_path = tmp_path / "cub-mission.json"
    mission_path.write_text(dumps_json(scaled_for(paper_mission(), cub)))
    for vehicle in ("jsbsim", "pointmass"):
        out = gcs("fly", str(mission_path), "--aircraft", str(c182), "--field-alt", "0",
                  "--vehicle", vehicle, "--duration", "20")  # fmt: skip
        assert out.returncode == 2, (vehicle, out.stdout, out.stderr)
        assert "the my-c182 banks at most 19.7 deg at 30 m/s" in out.stderr
        assert "its loiter of radius 207 m, needs 23.9 deg" in out.stderr
    airframe = load_airframe(c182)
    spec = FlightSpec(
        mission=MissionSource.of(scaled_for(paper_mission(), cub), "cub.json"),
        vehicle="jsbsim", airframe=AirframeSource.of(airframe, str(c182)), field_alt_m=0.0,
        controller="path", wind_speed_m_s=4.0, wind_from_deg=90.0, turbulence="none",
        seed=0, laps=None, duration_s=20.0,
    )  # fmt: skip
    row = fly(spec)
    assert row["status"] == Outcome.REFUSED.value and "banks at most" in row["reason"], row
    # Its own mission, at its 55 m/s cruise, is flown.
    out = gcs("fly", "paper_mission", "--aircraft", str(c182), "--scale-to-aircraft",
              "--duration", "20", "--json")  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["status"] == "completed"


@pytest.mark.jsbsim
def test_the_server_refuses_a_start_jsbsim_cannot_trim(tmp_path):
    # The server started it: the flight's record was an error a moment later.
    c310 = profile(tmp_path, "c310")
    mission = with_field_altitude(scaled_for(paper_mission(), load_airframe(c310)), 2500.0)
    body = json.loads(dumps_json(mission))
    body.pop("format")
    body.pop("version")
    config = server_config(tmp_path / "data", vehicle="jsbsim")
    with LiveServer(config) as live, live.client() as client:
        imported = client.post("/api/airframes", json={"toml": c310.read_text()})
        assert imported.status_code in (200, 201), imported.text
        created = client.post("/api/missions", json=body)
        assert created.status_code == 201, created.text
        started = client.post(
            "/api/flights",
            json={"mission_id": created.json()["id"], "aircraft": "my-c310", "duration_s": 5.0},
        )
        assert started.status_code == 422, started.text
        problem = started.json()["problems"][0]
        assert problem["field"] == "settings.cruise_airspeed_m_s"
        assert "JSBSim cannot trim the my-c310" in problem["reason"]
        assert client.get("/api/flights").json() == []


@pytest.mark.jsbsim
def test_jsbsims_own_light_aircraft_fly_the_scaled_paper_mission(tmp_path):
    # What flies is flown and reported honestly: the Cub from sea level and from 2500 m
    # (where it was an error), the PA-28 with a profile that has its model's thrust.
    cases = (
        (profile(tmp_path, "J3Cub"), ()),
        (profile(tmp_path, "J3Cub"), ("--field-alt", "2500", "--turbulence", "light")),
        (profile(tmp_path, "pa28", thrust={"max_thrust_n": 2000.0}), ("--wind", "3@200")),
    )
    for path, extra in cases:
        out = gcs("fly", "paper_mission", "--aircraft", str(path), "--scale-to-aircraft",
                  "--duration", "40", "--json", *extra)  # fmt: skip
        assert out.returncode == 0, (path.name, extra, out.stderr)
        r = json.loads(out.stdout)
        assert r["status"] == "completed" and not r["error"], r
        assert r["rmse_pos_m"] < 12.0, (path.name, extra, r["rmse_pos_m"])
        airframe = load_airframe(path)
        assert r["bank_limit_deg"] == 35.0
        assert r["stall_speed_m_s"] >= airframe.stall_speed_m_s  # true airspeed at the field
        assert r["airspeed_min_m_s"] > r["min_airspeed_m_s"] > r["stall_speed_m_s"]


@pytest.mark.jsbsim
def test_a_start_at_the_envelopes_minimum_airspeed_is_not_refused(tmp_path):
    # |v_ground - wind| of a start at the minimum came out a rounding error under it:
    # "initial airspeed |v - wind| = 30.0 m/s is outside 30..75 m/s", a campaign error.
    c182 = load_airframe(profile(tmp_path, "c182"))
    vehicle = vehicle_of(c182)
    vehicle.reset(level_start(float(np.nextafter(30.0, 0.0))))
    assert vehicle.trim is not None


# ------------------------------------------------------------------ the planner


def test_a_mission_scaled_to_a_light_aircrafts_speed_plans_within_its_bounds():
    # Split into 200 m segments, the scaled paper mission's legs at 57-60 m/s were some 30
    # segments of 3 s; OSQP came out "solved inaccurate", then with kinks of radius under
    # 1 m, and the mission was refused as too sharp for its bank limit.
    aerosonde = load_airframe("aerosonde")
    for v in (50.0, 57.0, 60.0):
        envelope = dataclasses.replace(
            aerosonde.envelope, cruise_airspeed_m_s=v, max_airspeed_m_s=80.0
        )
        mission = scaled_for(paper_mission(), dataclasses.replace(aerosonde, envelope=envelope))
        plan = plan_mission(mission)  # raised MissionError at 57 and 60 m/s
        for piece in plan.legs():
            d = piece.diagnostics
            if d is None:
                continue
            assert d.status == "solved", (v, d.status)
            # Legs end on their loiters' circles, curvature 1.11 x kappa_max here.
            assert d.max_abs_kappa <= 1.12 * mission.settings.kappa_max, (v, d.max_abs_kappa)


# ------------------------------------------------------------------ the fit


@pytest.mark.jsbsim
@pytest.mark.slow
def test_a_fit_of_a_light_aircrafts_log(tmp_path):
    # Fitted from its own profile, a PA-28's loiter comes out near its model: CL0 0.522
    # in its lift table (0.465 with the elevator's lift of the trim), CD0 0.049 with the
    # gear (0.054). A Cessna 182's log fitted from the Bixler's profile was refused only
    # for "CL_alpha_per_rad: -51.3 is outside 1..8", not that the fit explains nothing of
    # the flight (its lift off by 30 times the Bixler's weight).
    pa28 = profile(tmp_path, "pa28", thrust={"max_thrust_n": 2000.0})
    log = tmp_path / "pa28.csv"
    flown = gcs("fly", "paper_mission", "--aircraft", str(pa28), "--scale-to-aircraft",
                "--duration", "40", "--log", str(log), "--json")  # fmt: skip
    assert flown.returncode == 0, flown.stderr
    out = gcs("airframe", "fit", str(log), "--aircraft", str(pa28), "--json")
    assert out.returncode == 0, out.stderr
    fit = json.loads(out.stdout)
    c = fit["coefficients"]
    assert c["CL0"]["excited"] and 0.40 < c["CL0"]["value"] < 0.56
    assert c["CD0"]["excited"] and 0.040 < c["CD0"]["value"] < 0.065
    assert "warning" not in fit
    c182 = profile(tmp_path, "c182")
    flown = gcs("fly", "paper_mission", "--aircraft", str(c182), "--scale-to-aircraft",
                "--duration", "40", "--log", str(log))  # fmt: skip
    assert flown.returncode == 0, flown.stderr
    out = gcs("airframe", "fit", str(log), "--aircraft", "bixler3")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "the fitted profile is refused" in out.stderr
    assert "a poor fit" in out.stderr and "that it is this aircraft's" in out.stderr
