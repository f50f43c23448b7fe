"""Airframe profiles (issue 13): the TOML contract, its refusals, the built-ins, the CLI."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from gcs.aircraft import (
    AircraftParams,
    AirframeError,
    LinearThrustMap,
    TableThrustMap,
    builtin_names,
    dump_airframe,
    dumps_airframe,
    load_airframe,
    parse_airframe,
    parse_airframe_text,
)
from gcs.aircraft.airframe import airframe_document
from gcs.campaign import with_field_altitude
from gcs.cli import main
from gcs.control import ControllerParams
from gcs.control.airframe import controller_params_of
from gcs.mission import Mission, MissionError, dumps_json, load_mission
from gcs.planner.airframe import airframe_problems, check_mission, scaled_for, thrust_climb_deg
from gcs.vehicle.inner_loop import InnerLoopParams
from gcs.vehicle.jsbsim_vehicle import inner_loop_params_of
from tests.support.missions import enu_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper_mission.plan"


def gcs(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def bixler_doc() -> dict[str, Any]:
    return airframe_document(load_airframe("bixler3"))


# ---------------------------------------------------------------- the Bixler built-in


def test_bixler_profile_is_exactly_the_defaults_it_replaces():
    # Seeded flights stay bit-identical only if every number is the same float.
    bixler = load_airframe("bixler3")
    assert bixler.aero == AircraftParams()
    assert bixler.px4_thrust == LinearThrustMap()
    assert inner_loop_params_of(bixler) == InnerLoopParams()
    assert controller_params_of(bixler) == ControllerParams()
    assert bixler.jsbsim().xml_path.name == "bixler3.xml"


def test_builtins_round_trip_through_toml(tmp_path):
    for name in builtin_names():
        airframe = load_airframe(name)
        again = parse_airframe_text(dumps_airframe(airframe))
        assert dataclasses.replace(again, source=airframe.source) == airframe
        path = dump_airframe(airframe, tmp_path / f"{name}.toml")
        assert dataclasses.replace(load_airframe(str(path)), source=airframe.source) == airframe


def test_limits_follow_from_bank_and_cruise():
    bixler = load_airframe("bixler3")
    lim = bixler.limits()
    # DESIGN 3: kappa_max = g tan(phi) / V^2.
    assert lim["kappa_max"] == pytest.approx(9.80665 * 1.0 / 14.0**2)
    assert lim["min_turn_radius_m"] == pytest.approx(1.0 / lim["kappa_max"])
    assert 8.0 < lim["stall_speed_m_s"] < 8.5


def test_table_thrust_map_inverts_itself():
    m = TableThrustMap((0.0, 0.5, 1.0), (0.0, 1.0, 4.0))
    assert m.throttle_from_thrust(2.5) == pytest.approx(0.75)
    assert m.thrust_from_throttle(0.75) == pytest.approx(2.5)
    assert m.throttle_from_thrust(9.0) == 1.0 and m.throttle_from_thrust(float("nan")) == 0.0


# ---------------------------------------------------------------- bad profiles


def _set(doc: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    *path, key = dotted.split(".")
    table = doc
    for part in path:
        table = table.setdefault(part, {})
    if value is _DELETE:
        del table[key]
    else:
        table[key] = value
    return doc


_DELETE = object()

#: (what is wrong, dotted key changed, new value, key the refusal must name)
BAD_PROFILES: list[tuple[str, str, Any, str]] = [
    ("unknown top-level key", "colour", "red", "colour"),
    ("unknown key in a section", "aero.CL_alfa", 4.0, "aero.CL_alfa"),
    ("missing name", "name", _DELETE, "name"),
    ("name that is no file name", "name", "../evil", "name"),
    ("missing section", "geometry", _DELETE, "geometry"),
    ("missing mass", "geometry.mass_kg", _DELETE, "geometry.mass_kg"),
    ("mass as text", "geometry.mass_kg", "1.2 kg", "geometry.mass_kg"),
    ("mass in grams", "geometry.mass_kg", 13500.0, "geometry.mass_kg"),
    ("negative wing area", "geometry.wing_area_m2", -0.26, "geometry.wing_area_m2"),
    ("aspect ratio of a brick", "geometry.span_m", 0.2, "geometry.span_m"),
    ("infinite chord", "geometry.chord_m", float("inf"), "geometry.chord_m"),
    ("NaN lift slope", "aero.CL_alpha_per_rad", float("nan"), "aero.CL_alpha_per_rad"),
    ("lift slope in 1/deg", "aero.CL_alpha_per_rad", 0.08, "aero.CL_alpha_per_rad"),
    ("CL_max below CL0", "aero.CL_max", 0.4, "aero.CL_max"),
    ("CL_min above CL0", "aero.CL_min", 0.5, "aero.CL_min"),
    ("CD0 out of range", "aero.CD0", 0.9, "aero.CD0"),
    ("Oswald efficiency above 1", "aero.oswald_efficiency", 1.3, "aero.oswald_efficiency"),
    ("boolean thrust", "thrust.max_thrust_n", True, "thrust.max_thrust_n"),
    ("thrust that cannot hold level flight", "thrust.max_thrust_n", 1.0, "thrust.max_thrust_n"),
    ("thrust table not ascending", "thrust", "table-descending", "thrust.airspeed_m_s"),
    ("unknown PX4 thrust map", "px4.thrust_map", "cubic", "px4.thrust_map"),
    ("PX4 table with throttle above 1", "px4.thrust_map", "table-bad", "px4.thrust_n"),
    ("cruise above the maximum airspeed", "envelope.cruise_airspeed_m_s", 30.0, "envelope"),
    ("minimum airspeed below stall", "envelope.min_airspeed_m_s", 6.0, "envelope.min_airspeed_m_s"),
    ("bank limit in radians", "envelope.bank_limit_deg", 0.7, "envelope.bank_limit_deg"),
    ("negative climb angle", "envelope.max_climb_deg", -1.0, "envelope.max_climb_deg"),
    ("negative gain", "inner_loop.roll_rate_p", -0.25, "inner_loop.roll_rate_p"),
    ("zero time constant", "inner_loop.roll_time_constant_s", 0.0, "inner_loop"),
    ("unknown gain", "inner_loop.roll_rate_d", 0.1, "inner_loop.roll_rate_d"),
    ("unknown JSBSim model", "jsbsim.model", "concorde-mk9", "jsbsim.model"),
    ("JSBSim file missing", "jsbsim.model", "nowhere/plane.xml", "jsbsim.model"),
]


@pytest.mark.parametrize(
    ("what", "key", "value", "named"), BAD_PROFILES, ids=[b[0] for b in BAD_PROFILES]
)
def test_bad_profile_is_refused_with_the_key_named(what, key, value, named):
    doc = bixler_doc()
    if value == "table-bad":
        doc["px4"] = {"thrust_map": "table", "throttle": [0.0, 1.5], "thrust_n": [0.0, 4.3]}
    elif value == "table-descending":
        doc["thrust"] = {"airspeed_m_s": [14.0, 10.0], "max_thrust_at_n": [4.3, 4.5]}
    else:
        _set(doc, key, value)
    with pytest.raises(AirframeError) as err:
        parse_airframe(doc)
    assert err.value.key.startswith(named), (what, str(err.value))
    assert "\n" not in str(err.value)


def test_more_than_twenty_kinds_of_bad_profile():
    assert len(BAD_PROFILES) >= 20


def test_not_toml_and_not_xml_are_refused(tmp_path):
    with pytest.raises(AirframeError) as err:
        parse_airframe_text("name = [unclosed")
    assert err.value.key == "file"
    fake = tmp_path / "plane.xml"
    fake.write_text("<notjsbsim/>")
    doc = _set(bixler_doc(), "jsbsim.model", str(fake))
    with pytest.raises(AirframeError) as err:
        parse_airframe(doc)
    assert err.value.key == "jsbsim.model" and "fdm_config" in err.value.reason


def test_a_jsbsim_file_jsbsim_cannot_load_is_refused_by_the_cli(tmp_path):
    plane = tmp_path / "plane"
    (plane / "engine").mkdir(parents=True)
    (plane / "plane.xml").write_text(
        '<fdm_config name="plane"><propulsion><engine file="missing_motor">'
        '<thruster file="missing_prop"/></engine></propulsion></fdm_config>'
    )
    profile = tmp_path / "plane.toml"
    doc = _set(bixler_doc(), "name", "plane")
    profile.write_text(tomli_w.dumps(_set(doc, "jsbsim.model", "plane/plane.xml")))
    before = sorted(p.name for p in tmp_path.rglob("*"))
    out = gcs("fly", str(PAPER), "--aircraft", str(profile), "--duration", "1")
    assert out.returncode == 2
    assert "jsbsim.model" in out.stderr and "Traceback" not in out.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def test_a_jsbsim_model_flies_from_a_folder_of_any_name(tmp_path):
    """The built-in Bixler's XML and engines copied into ``m/`` (not ``bixler3/``): JSBSim
    loads it from its own folder and it flies the built-in's flight to the last digit.
    It was refused ("JSBSim could not load aircraft"), JSBSim looking for
    ``m/bixler3/bixler3.xml``."""
    builtin = load_airframe("bixler3").jsbsim()
    folder = tmp_path / "m"
    shutil.copytree(builtin.aircraft_dir, folder)
    profile = tmp_path / "copy.toml"
    doc = _set(bixler_doc(), "name", "bixler3-copy")
    profile.write_text(tomli_w.dumps(_set(doc, "jsbsim.model", "m/bixler3.xml")))
    reports = []
    for aircraft in (str(profile), "bixler3"):
        out = gcs("fly", str(PAPER), "--aircraft", aircraft, "--duration", "5", "--json")
        assert out.returncode == 0, out.stderr
        reports.append(json.loads(out.stdout))
    assert reports[0]["rmse_pos_m"] == reports[1]["rmse_pos_m"]


# ---------------------------------------------------------------- missions and airframes


def test_the_paper_mission_fits_the_bixler():
    mission = load_mission(PAPER)
    assert airframe_problems(mission, load_airframe("bixler3")) == []


def test_a_mission_beyond_the_airframe_is_refused_with_the_reason():
    bixler = load_airframe("bixler3")
    mission = load_mission(PAPER)
    fast = mission.with_settings(cruise_airspeed_m_s=30.0)
    with pytest.raises(MissionError) as err:
        check_mission(fast, bixler)
    assert err.value.problems[0].field == "settings.cruise_airspeed_m_s"
    steep = mission.with_settings(bank_limit_deg=50.0)
    fields = {p.field for p in airframe_problems(steep, bixler)}
    assert "settings.bank_limit_deg" in fields
    # At 21 m/s the 45 m loiters need 45 deg of bank, beyond the 45 deg limit.
    quick = mission.with_settings(cruise_airspeed_m_s=21.5)
    assert any(p.field == "radius_m" for p in airframe_problems(quick, bixler))


def test_a_cruise_under_the_minimum_in_a_high_fields_thin_air_is_refused(capsys):
    """The envelope's minimum airspeed holds at sea level: at a 5000 m field the
    Aerosonde's 21 m/s is 27.1 m/s true airspeed, above its 25 m/s cruise. JSBSim could
    not trim it there, and the flight ended as an error; now it is refused with the
    reason, before anything flies (exit 2)."""
    aerosonde = load_airframe("aerosonde")
    mission = scaled_for(load_mission(PAPER), aerosonde)
    assert airframe_problems(with_field_altitude(mission, 2500.0), aerosonde) == []
    (problem,) = airframe_problems(with_field_altitude(mission, 5000.0), aerosonde)
    assert problem.field == "settings.cruise_airspeed_m_s"
    assert "at a field 5000 m above sea level: 27.1 m/s true airspeed" in problem.reason
    argv = ["fly", "paper_mission", "--aircraft", "aerosonde", "--scale-to-aircraft"]
    assert main([*argv, "--field-alt", "5000", "--duration", "5"]) == 2
    assert "27.1 m/s true airspeed" in capsys.readouterr().err


# ---------------------------------------------------------------- the command line


def test_cli_lists_and_shows_airframes(tmp_path):
    saved = tmp_path / "airframes"
    saved.mkdir()
    (saved / "mine.toml").write_text(tomli_w.dumps(_set(bixler_doc(), "name", "mine")))
    (saved / "broken.toml").write_text("name = 3")
    out = gcs("airframe", "list", "--json", "--data", str(tmp_path))
    assert out.returncode == 0, out.stderr
    names = [a["name"] for a in json.loads(out.stdout)["airframes"]]
    assert set(builtin_names()) <= set(names) and "mine" in names
    assert "broken.toml" in out.stderr and "name" in out.stderr
    out = gcs("airframe", "show", "bixler3")
    assert out.returncode == 0
    shown = tomllib.loads(out.stdout)
    assert shown["geometry"]["mass_kg"] == 1.2 and shown["jsbsim"]["model"] == "bixler3"


def test_cli_refuses_a_bad_aircraft_with_exit_2_and_the_key(tmp_path):
    profile = tmp_path / "heavy.toml"
    profile.write_text(tomli_w.dumps(_set(bixler_doc(), "geometry.mass_kg", "heavy")))
    for command in ("plan", "fly"):
        out = gcs(command, str(PAPER), "--aircraft", str(profile))
        assert out.returncode == 2, out.stderr
        assert "geometry.mass_kg" in out.stderr and "Traceback" not in out.stderr
    out = gcs("plan", str(PAPER), "--aircraft", "no-such-plane")
    assert out.returncode == 2 and "no-such-plane" in out.stderr
    out = gcs("airframe", "show", str(tmp_path / "absent.toml"))
    assert out.returncode == 2 and "does not exist" in out.stderr


def test_a_changed_copy_of_a_builtin_under_its_name_is_refused(tmp_path):
    """A copy of the Bixler's profile with its mass changed, still named ``bixler3``, was
    flown and its report, log and campaign rows said ``bixler3``: the built-in's name on
    another aircraft's figures."""
    changed = tmp_path / "mine.toml"
    changed.write_text(tomli_w.dumps(_set(bixler_doc(), "geometry.mass_kg", 1.5)))
    for command in (
        ("fly", str(PAPER), "--vehicle", "pointmass", "--duration", "1"),
        ("plan", str(PAPER)),
        ("campaign", str(PAPER), "--vehicle", "pointmass", "--duration", "1",
         "--out", str(tmp_path / "campaign")),
    ):  # fmt: skip
        out = gcs(*command, "--aircraft", str(changed))
        assert out.returncode == 2, out.stderr
        assert "'bixler3' is a built-in airframe's name, and this profile differs" in out.stderr
        assert "Traceback" not in out.stderr
    assert not (tmp_path / "campaign").exists()
    # The built-in's own profile copied as it is flies, as the built-in.
    same = tmp_path / "same.toml"
    same.write_text(tomli_w.dumps(bixler_doc()))
    out = gcs(
        "fly", str(PAPER), "--vehicle", "pointmass", "--duration", "1", "--aircraft", str(same)
    )
    assert out.returncode == 0, out.stderr
    # Renamed, the changed copy flies under its own name.
    renamed = tmp_path / "heavier.toml"
    renamed.write_text(
        tomli_w.dumps(_set(_set(bixler_doc(), "geometry.mass_kg", 1.5), "name", "heavier"))
    )
    out = gcs(
        "fly", str(PAPER), "--vehicle", "pointmass", "--duration", "1", "--json",
        "--aircraft", str(renamed),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["aircraft"] == "heavier"


def test_cli_show_names_no_option_it_was_not_given(tmp_path):
    out = gcs("airframe", "show", "nope")
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert out.stderr.startswith("gcs airframe show: no airframe named 'nope' (built-in: ")
    assert "--aircraft" not in out.stderr and "name:" not in out.stderr
    # A profile's own bad key is still named.
    profile = tmp_path / "heavy.toml"
    profile.write_text(tomli_w.dumps(_set(bixler_doc(), "geometry.mass_kg", "heavy")))
    out = gcs("airframe", "show", str(profile))
    assert out.returncode == 2 and "geometry.mass_kg" in out.stderr


def test_cli_plan_names_its_aircraft():
    out = gcs("plan", str(PAPER), "--json", "--aircraft", "bixler3")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["aircraft"] == "bixler3"


# ---------------------------------------------------------------- the same flight


def _without_wall_clock(log: str) -> list[str]:
    """The log's rows without the columns of the wall clock (when it was flown)."""
    rows = [line.split(",") for line in log.splitlines()]
    keep = [i for i, name in enumerate(rows[0]) if not name.startswith("utc")]
    return [",".join(row[i] for i in keep) for row in rows]


@pytest.mark.jsbsim
def test_flying_the_bixler_profile_is_bit_identical_to_the_defaults(tmp_path):
    from gcs.flight import FlightConfig, FlightRunner
    from gcs.vehicle.registry import make_vehicle

    mission = load_mission(PAPER)
    bixler = load_airframe("bixler3")
    logs = []
    for name, airframe in (("defaults", None), ("profile", bixler)):
        for spec in ("pointmass", "jsbsim"):
            vehicle = make_vehicle(spec, mission.home, airframe=airframe)
            log = tmp_path / f"{name}-{spec}.csv"
            report = (
                FlightRunner(
                    mission,
                    vehicle,
                    FlightConfig(laps=None, duration_s=15.0),
                    log,
                    airframe=airframe,
                )
                .run()
                .report
            )
            assert report["aircraft"] == "bixler3"  # a flight names its airframe
            logs.append(_without_wall_clock(log.read_text()))
    assert logs[0] == logs[2] and logs[1] == logs[3]
    assert len(logs[1]) > 1000


def _climbing(rise_m: float) -> Mission:
    """A loop whose first leg climbs ``rise_m`` over 400 m from the loiter's centre."""
    return enu_mission(
        [
            ("loiter", 0, 0, 60, 60, True, 1),
            ("wp", 400, 0, 60 + rise_m),
            ("wp", 800, 0, 60 + rise_m),
            ("loiter", 1200, 0, 60 + rise_m, 60, True, 1),
            ("wp", 600, -400, 60 + rise_m / 2),
        ],
        loop_to=0,
    )


def test_a_climb_steeper_than_the_thrust_holds_is_refused(tmp_path):
    """A profile of 3.1 N (the Bixler's 4.3 N cut down; 2.08 N flies it level) climbs
    3 deg with its 2 deg reserve: a 5 deg climb between two items was flown at full
    thrust under its path (the profile's climb limit is the default 7 deg)."""
    weak_doc = _set(_set(bixler_doc(), "name", "weak"), "thrust.max_thrust_n", 3.1)
    weak = parse_airframe_text(tomli_w.dumps(weak_doc))
    steep, gentle = _climbing(35.0), _climbing(14.0)  # 5.0 and 2.0 deg
    cap_deg = thrust_climb_deg(steep, weak)
    assert 2.5 < cap_deg < 3.5 < weak.envelope.max_climb_deg
    (problem,) = airframe_problems(steep, weak)
    assert problem.item == 1 and "5.0 deg, more than the weak's thrust holds" in problem.reason
    assert "3.1 N at most, 2.08 N to fly level" in problem.reason
    # A gentler climb flies, held to what the thrust holds.
    assert airframe_problems(gentle, weak) == []
    assert check_mission(gentle, weak).settings.max_climb_deg == pytest.approx(cap_deg)
    profile = tmp_path / "weak.toml"
    profile.write_text(tomli_w.dumps(weak_doc))
    for mission, code in ((steep, 2), (gentle, 0)):
        path = tmp_path / "mission.json"
        path.write_text(dumps_json(mission))
        out = gcs("fly", str(path), "--vehicle", "pointmass", "--duration", "20",
                  "--aircraft", str(profile))  # fmt: skip
        assert out.returncode == code, out.stderr
    # The built-ins climb well past their 7 deg limit: their missions are as before.
    for name in builtin_names():
        airframe = load_airframe(name)
        mission = scaled_for(load_mission(PAPER), airframe)
        assert thrust_climb_deg(mission, airframe) > airframe.envelope.max_climb_deg
