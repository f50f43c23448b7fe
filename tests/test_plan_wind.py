"""Turns planned for a wind (``plan_wind_m_s``): the bank limit held over the ground.

The paper bounds the path's curvature with the airspeed, ``kappa_max = g tan(phi) / V^2``
(Sec. IV-B). Downwind the aircraft covers the ground at ``V + w``, and a turn of the
ground path needs ``(V + w)^2 kappa / g``: the paper mission's 45 m loiters need 24 deg
of bank in still air and 48 deg in 8 m/s of wind. A mission planned for a wind is held
to the bank limit at that ground speed, and refused, with the radius that flies, where
it cannot be.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gcs.aircraft.airframe import load_airframe
from gcs.cli import main
from gcs.core.units import G_M_S2
from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner, NoticeEvent
from gcs.flight.events import WIND_OVER_PLAN
from gcs.flight.windwatch import WindWatch, turns_fly_up_to_m_s
from gcs.mission import Loiter, Mission, MissionError, dumps_json, load_mission, validate
from gcs.mission.formats.native import loads_json
from gcs.mission.formats.plan import dumps_plan, loads_plan
from gcs.planner.airframe import airframe_problems
from gcs.planner.plan import plan_mission
from gcs.planner.report import plan_report
from gcs.vehicle.registry import make_vehicle

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"
WIND_M_S = 8.0


def for_the_wind(mission: Mission, wind_m_s: float) -> Mission:
    """The mission with loiters and kappa_max its bank limit flies in ``wind_m_s``."""
    s = mission.settings
    v = s.cruise_airspeed_m_s + wind_m_s
    kappa = G_M_S2 * math.tan(math.radians(s.bank_limit_deg)) / v**2
    radius_m = math.ceil(1.0 / kappa)
    items = [
        dataclasses.replace(item, radius_m=float(radius_m)) if isinstance(item, Loiter) else item
        for item in mission.items
    ]
    return validate(
        mission.with_items(items).with_settings(plan_wind_m_s=wind_m_s, kappa_max=0.98 * kappa)
    )


def test_still_air_is_the_papers_bound() -> None:
    s = load_mission(PAPER).settings
    assert s.plan_wind_m_s == 0.0 and s.turn_speed_m_s == s.cruise_airspeed_m_s
    assert s.kappa_bank == pytest.approx(G_M_S2 * math.tan(math.radians(35.0)) / 14.0**2)
    assert s.wind_note == ""


def test_a_mission_too_tight_for_the_wind_is_refused_with_the_radius_that_flies() -> None:
    paper = load_mission(PAPER)
    with pytest.raises(MissionError) as refused:
        validate(paper.with_settings(plan_wind_m_s=WIND_M_S))
    problems = {(p.item, p.field): p.reason for p in refused.value.problems}
    # (14 + 8)^2 / (g tan 35 deg) = 70.5 m; g tan 35 deg / 22^2 = 0.0142 1/m.
    assert set(problems) == {(None, "settings.kappa_max"), (0, "radius_m"), (5, "radius_m")}
    assert "0.0142" in problems[(None, "settings.kappa_max")]
    for reason in (problems[(0, "radius_m")], problems[(5, "radius_m")]):
        assert "70.5 m" in reason and "8 m/s of wind" in reason, reason
        assert "22 m/s over the ground" in reason, reason
    # Up to sqrt(g R tan(phi)) - V = 3.6 m/s the paper's loiters still fly.
    assert validate(paper.with_settings(plan_wind_m_s=3.5)).settings.plan_wind_m_s == 3.5
    with pytest.raises(MissionError, match="plan_wind_m_s"):
        validate(paper.with_settings(plan_wind_m_s=-1.0))
    with pytest.raises(MissionError, match="plan_wind_m_s"):
        validate(paper.with_settings(plan_wind_m_s=math.nan))
    # As strong as the airspeed: upwind there is no headway, whatever the radius.
    wide = paper.with_settings(kappa_max=0.001).with_items(
        dataclasses.replace(item, radius_m=900.0) if isinstance(item, Loiter) else item
        for item in paper.items
    )
    for wind in (14.0, 20.0):
        with pytest.raises(MissionError) as headwind:
            validate(wide.with_settings(plan_wind_m_s=wind))
        (reason,) = [p.reason for p in headwind.value.problems if p.field.endswith("plan_wind_m_s")]
        assert "not below the cruise airspeed 14 m/s" in reason and "no headway" in reason


def test_an_airframe_checks_its_turns_at_the_ground_speed_too() -> None:
    mission = for_the_wind(load_mission(PAPER), WIND_M_S)
    bixler = load_airframe("bixler3")
    assert airframe_problems(mission, bixler) == []
    tighter = mission.with_items(
        [
            dataclasses.replace(item, radius_m=45.0) if isinstance(item, Loiter) else item
            for item in mission.items
        ]
    )
    reasons = [p.reason for p in airframe_problems(tighter, bixler)]
    assert reasons and all("8 m/s of wind" in r for r in reasons), reasons


def test_the_report_gives_the_bank_downwind() -> None:
    paper = load_mission(PAPER)
    calm = plan_report(plan_mission(paper), plan_mission(paper).reference())
    windy_mission = paper.with_settings(plan_wind_m_s=3.0)
    plan = plan_mission(windy_mission)
    windy = plan_report(plan, plan.reference())
    assert calm["legs"][0]["max_bank_deg"] == pytest.approx(
        math.degrees(math.atan(14.0**2 / (G_M_S2 * 45.0))), abs=0.05
    )
    assert windy["legs"][0]["max_bank_deg"] == pytest.approx(
        math.degrees(math.atan(17.0**2 / (G_M_S2 * 45.0))), abs=0.05
    )
    assert windy["plan_wind_m_s"] == 3.0 and not windy["violations"]


def test_the_wind_planned_for_travels_in_every_format_and_still_air_writes_as_before() -> None:
    paper = load_mission(PAPER)
    assert "plan_wind_m_s" not in dumps_json(paper) and "plan_wind_m_s" not in dumps_plan(paper)
    windy = for_the_wind(paper, WIND_M_S)
    assert loads_json(dumps_json(windy)).settings.plan_wind_m_s == WIND_M_S
    assert loads_plan(dumps_plan(windy)) == windy


def test_gcs_plan_refuses_the_papers_loiters_in_8_m_s_of_wind(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["plan", str(PAPER), "--plan-wind", "8"]) == 2
    err = capsys.readouterr().err
    assert "70.5 m" in err and "Traceback" not in err
    assert main(["plan", str(PAPER), "--plan-wind", "3"]) == 0
    assert "in 3 m/s of wind" in capsys.readouterr().out


def _roll_after_deg(log: Path, after_s: float) -> float:
    with log.open() as f:
        return max(
            abs(math.degrees(float(row["roll_rad"])))
            for row in csv.DictReader(f)
            if float(row["t_s"]) > after_s
        )


@pytest.mark.slow
@pytest.mark.parametrize("wind_from_deg", [0.0, 180.0])
def test_turns_planned_for_the_wind_are_flown_within_the_bank_limit(
    tmp_path: Path, wind_from_deg: float
) -> None:
    """A lap of the paper mission in 8 m/s of wind: planned for still air, the loiters
    need 48 deg of bank downwind and the aircraft rolls to the controller's 45 deg cap;
    planned for the wind (70.5 m loiters, kappa_max for 22 m/s), it stays within the
    mission's 35 deg once the start's transient is over (the simulator starts it banked
    for the still-air circle)."""
    paper = load_mission(PAPER)
    wind = parse_wind(f"{WIND_M_S:g}@{wind_from_deg:g}")
    rolls, over = {}, {}
    for name, mission in (("still air", paper), ("the wind", for_the_wind(paper, WIND_M_S))):
        log = tmp_path / f"{name}.csv"
        vehicle = make_vehicle("pointmass", mission.home, wind)
        report = FlightRunner(mission, vehicle, FlightConfig(laps=1), log_path=log).run().report
        assert report["status"] == "completed", report["reason"]
        rolls[name] = _roll_after_deg(log, after_s=5.0)
        over[name] = report["over_bank_fraction"]
    limit = paper.settings.bank_limit_deg
    assert rolls["the wind"] <= limit + 1.0, rolls
    assert rolls["still air"] >= limit + 5.0, rolls
    # Past the limit: a tenth of the lap and more, against the start's second or two.
    assert over["still air"] >= 0.08 and over["the wind"] <= 0.02, over


# --- told in flight ------------------------------------------------------------------------


def test_the_wind_watch_tells_a_steady_wind_once_and_lets_a_gust_pass() -> None:
    paper = load_mission(PAPER)
    assert turns_fly_up_to_m_s(paper) == pytest.approx(3.58, abs=0.01)  # sqrt(g R tan) - V
    gusty = WindWatch(paper)
    for k in range(600):  # calm, with a 2 s gust of 15 m/s
        wind = np.array([15.0, 0.0, 0.0]) if 100 <= k < 102 else np.zeros(3)
        assert gusty.update(float(k), wind) is None
    unknown = WindWatch(paper)
    assert unknown.update(0.0, np.array([math.nan, math.nan, 0.0])) is None
    steady = WindWatch(paper)
    said = [steady.update(float(k), np.array([0.0, -8.0, 0.0])) for k in range(60)]
    assert said[0] is not None and said[1:] == [None] * 59
    assert "48 deg of bank" in said[0] and "45 m loiter" in said[0], said[0]
    assert "plan_wind_m_s 8" in said[0] and "70.5 m" in said[0], said[0]
    # A wind the aircraft cannot fly against: no plan for it is offered.
    storm = WindWatch(paper)
    (told,) = [t for k in range(60) if (t := storm.update(float(k), np.array([0.0, -20.0, 0.0])))]
    assert "no headway" in told and "plan_wind_m_s" not in told, told
    # Just under the airspeed: the plan offered is one validation takes.
    near = WindWatch(paper)
    (told,) = [t for k in range(60) if (t := near.update(float(k), np.array([0.0, -13.3, 0.0])))]
    offered = float(told.split("plan_wind_m_s ")[1].split(")")[0])
    assert 13.3 <= offered < 14.0, told


@pytest.mark.parametrize(
    ("mission_file", "wind", "told"),
    [
        ("paper_mission.plan", "8@0", True),
        ("paper_mission.plan", "3@0", False),
        ("paper_mission_wind8.plan", "8@0", False),
    ],
)
def test_a_flight_in_more_wind_than_its_turns_fly_in_says_so(
    tmp_path: Path, mission_file: str, wind: str, told: bool
) -> None:
    mission = load_mission(PAPER.parent / mission_file)
    vehicle = make_vehicle("pointmass", mission.home, parse_wind(wind))
    log = tmp_path / "flight.csv"
    runner = FlightRunner(mission, vehicle, FlightConfig(duration_s=3.0), log_path=log)
    heard: list[NoticeEvent] = []
    runner.add_listener(lambda e: heard.append(e) if isinstance(e, NoticeEvent) else None)
    assert runner.run().report["status"] == "completed"
    notices = [e for e in heard if e.kind == WIND_OVER_PLAN]
    assert len(notices) == int(told), notices
    events = log.with_suffix(".events.csv").read_text()
    assert (WIND_OVER_PLAN in events) is told
    if told:
        assert notices[0].t_s == 0.0 and "48 deg" in notices[0].detail


@pytest.mark.parametrize("wind", ["8@0", "8@90", "8@225"])
def test_a_simulated_start_in_wind_is_crabbed_onto_the_path(tmp_path: Path, wind: str) -> None:
    """The simulator starts at cruise airspeed with its track along the path (crabbed
    into the wind) and banked for the path's turn at that ground speed: the aircraft
    starts on its reference, not across it (pointed along the path, banked for the
    still-air circle, it rolled to 44 deg in the first two seconds in 8 m/s)."""
    mission = for_the_wind(load_mission(PAPER), WIND_M_S)
    w = parse_wind(wind)
    log = tmp_path / "flight.csv"
    vehicle = make_vehicle("pointmass", mission.home, w)
    FlightRunner(mission, vehicle, FlightConfig(duration_s=2.0), log_path=log).run()
    with log.open() as f:
        rows = list(csv.DictReader(f))
    first = rows[0]
    v = np.array([float(first[k]) for k in ("vx_m_s", "vy_m_s", "vz_m_s")])
    v_ref = np.array([float(first[k]) for k in ("ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s")])
    tangent = v_ref / np.linalg.norm(v_ref)
    assert np.linalg.norm(v - (v @ tangent) * tangent) < 1e-6  # along the path
    assert float(first["airspeed_m_s"]) == pytest.approx(14.0, abs=1e-6)
    v_ground = float(v @ tangent)
    kappa = abs(float(first["ref_kappa_1_m"]))
    # The turn's acceleration V_g^2 kappa is square to the track; the bank carries its
    # part square to the air velocity (the crab angle's cosine), thrust the rest.
    v_air = v - np.array([float(first[k]) for k in ("wind_x_m_s", "wind_y_m_s", "wind_z_m_s")])
    cos_crab = float(v_air[:2] @ v[:2]) / (np.linalg.norm(v_air[:2]) * np.linalg.norm(v[:2]))
    expected_roll_deg = math.degrees(math.atan(v_ground**2 * kappa * cos_crab / G_M_S2))
    assert abs(math.degrees(float(first["roll_rad"]))) == pytest.approx(expected_roll_deg, abs=0.2)
    # And it stays on it: within 1 m, banked within the limit, for the first 2 s.
    for row in rows:
        p = np.array([float(row[k]) for k in ("x_m", "y_m", "z_m")])
        r = np.array([float(row[k]) for k in ("ref_x_m", "ref_y_m", "ref_z_m")])
        assert np.linalg.norm(p - r) < 1.0, row["t_s"]
        assert abs(math.degrees(float(row["roll_rad"]))) <= 35.5, row["t_s"]


def test_gcs_fly_tells_the_operator_on_stderr(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["fly", "paper_mission", "--vehicle", "pointmass", "--wind", "8@0", "--duration", "2"]
    assert main([*args, "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["status"] == "completed"  # stdout stays the report
    lines = [line for line in err.splitlines() if WIND_OVER_PLAN in line]
    assert len(lines) == 1 and "WARNING" in lines[0] and "T+0.0 s" in lines[0], err
    assert "48 deg of bank" in lines[0] and "70.5 m" in lines[0]


def _qgc_plan(cruise_m_s: float, loiter_radius_m: float) -> str:
    """A plan as QGroundControl writes it (no "gcs" block): a loiter and three waypoints."""
    items = [
        {"type": "SimpleItem", "command": 17, "frame": 3, "doJumpId": 1, "autoContinue": True,
         "params": [0, 0, loiter_radius_m, None, 40.0, -105.0, 100]},
        *[
            {"type": "SimpleItem", "command": 16, "frame": 3, "doJumpId": 2 + k,
             "autoContinue": True, "params": [0, 0, 0, None, lat, lon, 100]}
            for k, (lat, lon) in enumerate(((40.006, -105.0), (40.006, -104.992), (40.0, -104.99)))
        ],
    ]  # fmt: skip
    return json.dumps(
        {
            "fileType": "Plan",
            "version": 1,
            "groundStation": "QGroundControl",
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2},
            "mission": {
                "cruiseSpeed": cruise_m_s,
                "firmwareType": 12,
                "vehicleType": 1,
                "version": 2,
                "plannedHomePosition": [40.0, -105.0, 1600],
                "items": items,
            },
        }
    )


def test_a_plan_naming_no_bound_gets_one_its_speed_leaves_room_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """QGroundControl writes no kappa_max: at 19 m/s the bank limit allows 0.019 1/m, and
    the default 0.02 refused every such plan for a setting its author never saw. A file
    that names none gets the default's share of what the bank limit allows; a file that
    names one keeps it; the paper's speed keeps the paper's 0.02."""
    fast = loads_plan(_qgc_plan(19.0, 80.0))
    s = fast.settings
    assert s.kappa_max == pytest.approx(
        0.02 * s.kappa_bank / (G_M_S2 * math.tan(math.radians(35)) / 14**2)
    )
    assert s.kappa_max < s.kappa_bank < 0.02
    plan_mission(fast)
    assert loads_plan(_qgc_plan(14.0, 80.0)).settings.kappa_max == pytest.approx(0.02)
    assert loads_plan(_qgc_plan(12.0, 80.0)).settings.kappa_max == 0.02  # never above it
    assert load_mission(PAPER).settings.kappa_max == 0.02  # named in its "gcs" block
    # Planned for a wind on the command line, the fitted bound is fitted to the wind.
    path = tmp_path / "qgc.plan"
    path.write_text(_qgc_plan(14.0, 120.0))
    assert main(["plan", str(path), "--plan-wind", "6"]) == 0
    assert "allows 0.0172 in 6 m/s of wind" in capsys.readouterr().out
    # A bound the file names and the wind leaves no room for: refused, with the fix.
    named = validate(load_mission(PAPER).with_settings(kappa_max=0.03))
    with pytest.raises(MissionError, match=r"lower it \(0\.0\d+ keeps the default's margin"):
        validate(named.with_settings(cruise_airspeed_m_s=18.0))
