"""Mission validation: each kind of bad mission, its item index and its reason."""

from __future__ import annotations

import dataclasses
import math
import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from gcs.mission import (
    MAX_ITEMS,
    AltitudeFrame,
    Home,
    Loiter,
    Mission,
    MissionError,
    MissionSettings,
    Problem,
    Waypoint,
    find_problems,
    load_mission,
    validate,
)
from gcs.mission.validate import name_problems, unprintable_character

HOME = Home(40.5920, -73.9990, 3.0)
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def wp(e_m: float, n_m: float, altitude_m: float = 50.0) -> Waypoint:
    return Waypoint.at_enu(HOME, e_m, n_m, altitude_m)


def lo(e_m: float, n_m: float, radius_m: float = 45.0, **fields: object) -> Loiter:
    return Loiter.at_enu(HOME, e_m, n_m, 50.0, radius_m, **fields)


def racetrack(**settings: object) -> Mission:
    """The paper's mission shape in metres: L1, B1..B4, L2, B5..B7, loop to L1.

    Indices: 0 = L1, 1..4 = B1..B4, 5 = L2, 6..8 = B5..B7.
    """
    items = (
        lo(-165.0, 0.0),
        wp(-90.0, 57.0),
        wp(-30.0, 67.0),
        wp(30.0, 63.0),
        wp(90.0, 55.0),
        lo(165.0, 0.0),
        wp(80.0, -60.0),
        wp(0.0, -68.0),
        wp(-80.0, -58.0),
    )
    return Mission("racetrack", HOME, items, MissionSettings(loop_to=0, **settings))  # type: ignore[arg-type]


def replace_item(mission: Mission, index: int, **changes: object) -> Mission:
    items = list(mission.items)
    items[index] = dataclasses.replace(items[index], **changes)  # type: ignore[arg-type]
    return mission.with_items(items)


def move_item(mission: Mission, index: int, e_m: float, n_m: float) -> Mission:
    items = list(mission.items)
    old = items[index]
    if isinstance(old, Loiter):
        items[index] = Loiter.at_enu(HOME, e_m, n_m, old.altitude_m, old.radius_m)
    else:
        items[index] = Waypoint.at_enu(HOME, e_m, n_m, old.altitude_m)
    return mission.with_items(items)


def test_the_racetrack_and_every_example_are_valid() -> None:
    mission = racetrack()
    assert validate(mission) is mission
    assert find_problems(mission) == []
    examples = sorted(EXAMPLES.glob("*.*"))
    assert {path.suffix for path in examples} >= {".plan", ".waypoints", ".json"}
    for path in examples:
        if path.suffix in (".plan", ".waypoints", ".json"):
            validate(load_mission(path))


# Each case: a bad mission, and the one problem it must give: item, field, words of reason.
BadCase = tuple[Callable[[], Mission], int | None, str, tuple[str, ...]]

BAD_MISSIONS: dict[str, BadCase] = {
    # --- non-finite numbers ---------------------------------------------------------
    "nan latitude": (
        lambda: replace_item(racetrack(), 2, latitude_deg=math.nan),
        2,
        "latitude_deg",
        ("latitude_deg is nan", "not a finite number"),
    ),
    "infinite loiter altitude": (
        lambda: replace_item(racetrack(), 0, altitude_m=math.inf),
        0,
        "altitude_m",
        ("altitude_m is inf", "not a finite number"),
    ),
    "nan hold": (
        lambda: replace_item(racetrack(), 3, hold_s=math.nan),
        3,
        "hold_s",
        ("hold_s is nan",),
    ),
    "nan loiter radius": (
        lambda: replace_item(racetrack(), 5, radius_m=math.nan),
        5,
        "radius_m",
        ("radius_m is nan",),
    ),
    "nan home altitude": (
        lambda: dataclasses.replace(racetrack(), home=Home(40.592, -73.999, math.nan)),
        None,
        "home.altitude_amsl_m",
        ("altitude_amsl_m is nan",),
    ),
    "infinite kappa_max": (
        lambda: racetrack(kappa_max=math.inf),
        None,
        "settings.kappa_max",
        ("kappa_max is inf", "not a finite number"),
    ),
    "nan airspeed": (
        lambda: racetrack(cruise_airspeed_m_s=math.nan),
        None,
        "settings.cruise_airspeed_m_s",
        ("cruise_airspeed_m_s is nan",),
    ),
    # --- coordinates ----------------------------------------------------------------
    "latitude above 90": (
        lambda: replace_item(racetrack(), 1, latitude_deg=90.5),
        1,
        "latitude_deg",
        ("latitude_deg 90.5 deg", "outside [-90, 90]"),
    ),
    "longitude below -180": (
        lambda: replace_item(racetrack(), 5, longitude_deg=-180.25),
        5,
        "longitude_deg",
        ("longitude_deg -180.25 deg", "outside [-180, 180]"),
    ),
    "home latitude": (
        lambda: dataclasses.replace(racetrack(), home=Home(-91.0, -73.999, 3.0)),
        None,
        "home.latitude_deg",
        ("latitude_deg -91 deg", "outside [-90, 90]"),
    ),
    "wrong type altitude": (
        lambda: replace_item(racetrack(), 4, altitude_m="50"),
        4,
        "altitude_m",
        ("altitude_m must be a number, not str",),
    ),
    "bool is not a number": (
        lambda: replace_item(racetrack(), 4, altitude_m=True),
        4,
        "altitude_m",
        ("must be a number, not bool",),
    ),
    "altitude frame": (
        lambda: replace_item(racetrack(), 6, altitude_frame="agl"),
        6,
        "altitude_frame",
        ("altitude_frame 'agl' is not one of relative, amsl",),
    ),
    # --- settings -------------------------------------------------------------------
    "zero airspeed": (
        lambda: racetrack(cruise_airspeed_m_s=0.0),
        None,
        "settings.cruise_airspeed_m_s",
        ("cruise_airspeed_m_s 0 m/s is outside [5, 60] m/s",),
    ),
    "airspeed above 60": (
        lambda: racetrack(cruise_airspeed_m_s=61.0),
        None,
        "settings.cruise_airspeed_m_s",
        ("61 m/s is outside [5, 60] m/s",),
    ),
    "zero bank": (
        lambda: racetrack(bank_limit_deg=0.0),
        None,
        "settings.bank_limit_deg",
        ("bank_limit_deg 0 deg is outside [1, 75) deg",),
    ),
    "bank 75": (
        lambda: racetrack(bank_limit_deg=75.0),
        None,
        "settings.bank_limit_deg",
        ("bank_limit_deg 75 deg is outside [1, 75) deg",),
    ),
    "kappa_max zero": (
        lambda: racetrack(kappa_max=0.0),
        None,
        "settings.kappa_max",
        ("kappa_max 0 must be at least 0.0001",),
    ),
    "kappa_max negative": (
        lambda: racetrack(kappa_max=-0.01),
        None,
        "settings.kappa_max",
        ("kappa_max -0.01 must be at least 0.0001",),
    ),
    "kappa_max above the bank limit": (
        lambda: racetrack(kappa_max=0.05),
        None,
        "settings.kappa_max",
        ("kappa_max 0.05 is above 0.0350, the curvature the 35 deg bank limit allows",),
    ),
    "degree too low": (
        lambda: racetrack(degree=6),
        None,
        "settings.degree",
        ("degree 6 is outside [7, 15]",),
    ),
    "degree too high": (
        lambda: racetrack(degree=16),
        None,
        "settings.degree",
        ("degree 16 is outside [7, 15]",),
    ),
    "degree not an integer": (
        lambda: racetrack(degree=9.0),
        None,
        "settings.degree",
        ("degree must be an integer, not float",),
    ),
    "replan rate zero": (
        lambda: racetrack(replan_rate_hz=0.0),
        None,
        "settings.replan_rate_hz",
        ("replan_rate_hz 0 Hz is outside [0.5, 50] Hz",),
    ),
    "replan rate above 50": (
        lambda: racetrack(replan_rate_hz=50.5),
        None,
        "settings.replan_rate_hz",
        ("replan_rate_hz 50.5 Hz is outside [0.5, 50] Hz",),
    ),
    "loop_to past the end": (
        lambda: racetrack().with_settings(loop_to=9),
        None,
        "settings.loop_to",
        ("loop_to 9 is not an item index (valid: 0..8)",),
    ),
    "loop_to negative": (
        lambda: racetrack().with_settings(loop_to=-1),
        None,
        "settings.loop_to",
        ("loop_to -1 is not an item index",),
    ),
    "loop_to not an integer": (
        lambda: racetrack().with_settings(loop_to=1.5),
        None,
        "settings.loop_to",
        ("loop_to must be an item index, not float",),
    ),
    "loop_repeat below -1": (
        lambda: racetrack(loop_repeat=-2),
        None,
        "settings.loop_repeat",
        ("loop_repeat -2 must be -1 (forever) or a count in 0..10000",),
    ),
    # --- spacing --------------------------------------------------------------------
    "consecutive points closer than 1 m": (
        lambda: move_item(racetrack(), 2, -90.0, 57.6),
        2,
        "position",
        ("is 0.60 m from item 1", "at least 1 m apart"),
    ),
    "closer than 1 m across the loop wrap": (
        lambda: move_item(
            Mission("m", HOME, (wp(0.0, 0.0), lo(200.0, 0.0), wp(0.5, 0.3))),
            2,
            0.5,
            0.3,
        ).with_settings(loop_to=0),
        2,
        "position",
        ("is 0.58 m from item 0 it loops back to", "at least 1 m apart"),
    ),
    "spacing is horizontal": (
        lambda: Mission("m", HOME, (lo(0.0, 0.0), wp(100.0, 0.0, 50.0), wp(100.0, 0.5, 80.0))),
        2,
        "position",
        ("is 0.50 m from item 1",),
    ),
    # --- loiter radius --------------------------------------------------------------
    "loiter radius below the bank limit": (
        lambda: replace_item(racetrack(), 5, radius_m=25.0),
        5,
        "radius_m",
        (
            "radius_m 25.0 m is below the smallest radius 28.5 m the 35 deg bank limit "
            "allows at 14.0 m/s",
        ),
    ),
    "radius zero": (
        lambda: replace_item(racetrack(), 0, radius_m=0.0),
        0,
        "radius_m",
        ("radius_m 0 m must be above 0",),
    ),
    "radius negative": (
        lambda: replace_item(racetrack(), 0, radius_m=-45.0),
        0,
        "radius_m",
        ("radius_m -45 m must be above 0", "'clockwise', not the sign"),
    ),
    "negative turns": (
        lambda: replace_item(racetrack(), 0, turns=-1.0),
        0,
        "turns",
        ("turns -1 must not be negative",),
    ),
    "negative time": (
        lambda: replace_item(racetrack(), 5, time_s=-3.0),
        5,
        "time_s",
        ("time_s -3 s must not be negative",),
    ),
    "negative hold": (
        lambda: replace_item(racetrack(), 1, hold_s=-1.0),
        1,
        "hold_s",
        ("hold_s -1 s must not be negative",),
    ),
    "negative acceptance radius": (
        lambda: replace_item(racetrack(), 1, acceptance_radius_m=-2.0),
        1,
        "acceptance_radius_m",
        ("acceptance_radius_m -2 m must not be negative",),
    ),
    # --- tangents -------------------------------------------------------------------
    "waypoint before a loiter inside its circle": (
        lambda: move_item(racetrack(), 4, 140.0, 10.0),
        4,
        "position",
        ("from the centre of loiter 5", "inside its 45.0 m circle", "no tangent"),
    ),
    "waypoint after a loiter inside its circle": (
        lambda: move_item(racetrack(), 1, -150.0, 20.0),
        1,
        "position",
        ("from the centre of loiter 0", "inside its 45.0 m circle"),
    ),
    "waypoint inside the loiter it loops back to": (
        lambda: move_item(racetrack(), 8, -180.0, -30.0),
        8,
        "position",
        ("from the centre of loiter 0", "inside its 45.0 m circle"),
    ),
    # --- legs -----------------------------------------------------------------------
    "two loiters in a row": (
        lambda: Mission("m", HOME, (lo(-165.0, 0.0), lo(165.0, 0.0), wp(0.0, -70.0))),
        1,
        "kind",
        ("loiter follows loiter 0 with no waypoint between them", "at least one waypoint"),
    ),
    "two loiters across the loop wrap": (
        lambda: Mission(
            "m", HOME, (lo(-165.0, 0.0), wp(0.0, 60.0), lo(165.0, 0.0)), MissionSettings(loop_to=0)
        ),
        2,
        "kind",
        ("loiter follows loiter 0 it loops back to", "no waypoint"),
    ),
    # --- counts and loops -----------------------------------------------------------
    "empty mission": (
        lambda: Mission("m", HOME, ()),
        None,
        "items",
        ("the mission has no items",),
    ),
    "too many items": (
        lambda: Mission(
            "m",
            HOME,
            (lo(0.0, 0.0), *(Waypoint(40.60 + 1e-4 * k, -74.0, 50.0) for k in range(MAX_ITEMS))),
        ),
        None,
        "items",
        ("the mission has 2001 items, more than 2000",),
    ),
    "loop without a loiter": (
        lambda: racetrack().with_settings(loop_to=6),
        None,
        "settings.loop_to",
        ("a loop must contain at least one loiter",),
    ),
    "not an item": (
        lambda: Mission("m", HOME, (lo(0.0, 0.0), "waypoint")),  # type: ignore[arg-type]
        1,
        "kind",
        ("expected a waypoint or a loiter, got str",),
    ),
    # Issue 12: missions that validated but never finished planning.
    "waypoint 5,058 km from home": (
        lambda: replace_item(racetrack(), 3, latitude_deg=40.0, longitude_deg=-14.0),
        3,
        "position",
        ("km from home, beyond the limit 100 km",),
    ),
    "a million turns": (
        lambda: replace_item(racetrack(), 0, turns=1e6),
        0,
        "turns",
        ("turns 1e+06 is above the limit 100",),
    ),
    "turns 1e308": (
        lambda: replace_item(racetrack(), 5, turns=1e308),
        5,
        "turns",
        ("is above the limit 100",),
    ),
    "loiter an hour and more": (
        lambda: replace_item(racetrack(), 5, time_s=3601.0),
        5,
        "time_s",
        ("time_s 3601 s is above the limit 3600 s",),
    ),
    "hold 1e9 s": (
        lambda: replace_item(racetrack(), 2, hold_s=1e9),
        2,
        "hold_s",
        ("hold_s 1e+09 s is above the limit 3600 s",),
    ),
    "loiter radius 1000 km": (
        lambda: replace_item(racetrack(), 0, radius_m=1.0e6),
        0,
        "radius_m",
        ("radius_m 1e+06 m is above the limit 10000 m",),
    ),
    "airspeed 1e-200": (
        lambda: racetrack(cruise_airspeed_m_s=1e-200),
        None,
        "settings.cruise_airspeed_m_s",
        ("is outside [5, 60] m/s",),
    ),
    "name with NUL": (
        lambda: dataclasses.replace(racetrack(), name="race\x00track"),
        None,
        "name",
        ("unprintable character U+0000",),
    ),
    "name with a right-to-left override": (
        lambda: dataclasses.replace(racetrack(), name="kcart\u202eecar"),
        None,
        "name",
        ("U+202E (RIGHT-TO-LEFT OVERRIDE)",),
    ),
    "name of 201 characters": (
        lambda: dataclasses.replace(racetrack(), name="x" * 201),
        None,
        "name",
        ("201 characters, more than 200",),
    ),
    "lap of 90 points 2 km apart, 100 times": (
        lambda: Mission(
            "long",
            HOME,
            (
                lo(0.0, 0.0),
                *(wp(95_000.0 * (k % 2) - 47_000.0, 100.0 * k) for k in range(1, 90)),
            ),
            MissionSettings(loop_to=0),
        ),
        None,
        "items",
        ("beyond the limit 200 km",),
    ),
}


@pytest.mark.parametrize("case", BAD_MISSIONS.values(), ids=BAD_MISSIONS.keys())
def test_each_bad_mission_names_its_item_and_reason(case: BadCase) -> None:
    build, item, field, words = case
    with pytest.raises(MissionError) as caught:
        validate(build())
    problems = caught.value.problems
    assert len(problems) == 1, problems
    problem = problems[0]
    assert (problem.item, problem.field) == (item, field)
    for word in words:
        assert word in problem.reason
    message = str(caught.value)
    assert "\n" not in message
    if item is not None:
        assert message.startswith(f"item {item}")


def test_the_message_reads_like_the_documentation() -> None:
    with pytest.raises(MissionError) as caught:
        validate(replace_item(racetrack(), 0, radius_m=25.0))
    assert str(caught.value) == (
        "item 0 (loiter): radius_m 25.0 m is below the smallest radius 28.5 m the 35 deg "
        "bank limit allows at 14.0 m/s"
    )


def test_settings_and_home_messages_say_where() -> None:
    with pytest.raises(MissionError) as caught:
        validate(racetrack(kappa_max=0.05))
    assert str(caught.value) == (
        "settings: kappa_max 0.05 is above 0.0350, the curvature the 35 deg bank limit "
        "allows at 14.0 m/s: lower it (0.0200 keeps the default's margin to the bank limit)"
    )
    with pytest.raises(MissionError) as caught:
        validate(dataclasses.replace(racetrack(), home=Home(40.6, 181.0, 3.0)))
    assert str(caught.value) == "home: longitude_deg 181 deg is outside [-180, 180] deg"


def test_every_problem_is_collected_not_just_the_first() -> None:
    mission = replace_item(racetrack(kappa_max=0.05, degree=3), 0, radius_m=20.0)
    mission = replace_item(mission, 6, latitude_deg=math.nan)
    mission = move_item(mission, 2, -90.0, 57.2)
    with pytest.raises(MissionError) as caught:
        validate(mission)
    found = {(problem.item, problem.field) for problem in caught.value.problems}
    assert found == {
        (None, "settings.kappa_max"),
        (None, "settings.degree"),
        (0, "radius_m"),
        (6, "latitude_deg"),
        (2, "position"),
    }
    message = str(caught.value)  # one line naming every problem
    assert "\n" not in message and all(str(p) in message for p in caught.value.problems)
    assert find_problems(mission) == list(caught.value.problems)


def test_settings_that_break_the_radius_check_do_not_cascade() -> None:
    # With no valid airspeed there is no smallest radius to compare against: one problem.
    mission = replace_item(racetrack(cruise_airspeed_m_s=-5.0), 0, radius_m=10.0)
    problems = find_problems(mission)
    assert [problem.field for problem in problems] == ["settings.cruise_airspeed_m_s"]


def test_bad_positions_skip_geometry_instead_of_crashing() -> None:
    mission = replace_item(racetrack(), 1, longitude_deg=math.inf)
    assert [problem.field for problem in find_problems(mission)] == ["longitude_deg"]
    # A bad home leaves nothing to measure from.
    mission = dataclasses.replace(move_item(racetrack(), 2, -90.0, 57.2), home=Home(0, 0, None))
    assert [problem.field for problem in find_problems(mission)] == ["home.altitude_amsl_m"]


def test_a_point_on_the_circle_has_no_tangent() -> None:
    mission = racetrack()
    positions = mission.enu_positions()
    on_circle_m = float(np.hypot(*(positions[1, :2] - positions[0, :2])))
    mission = replace_item(mission, 0, radius_m=on_circle_m)
    problems = find_problems(mission)
    assert [(problem.item, problem.field) for problem in problems] == [(1, "position")]


def test_a_two_item_loop_reports_a_shared_problem_once() -> None:
    mission = Mission("m", HOME, (lo(0.0, 0.0), wp(10.0, 0.0)), MissionSettings(loop_to=0))
    problems = find_problems(mission)
    assert [(problem.item, problem.field) for problem in problems] == [(1, "position")]


def test_valid_edge_cases() -> None:
    loop_to_last = Mission(
        "m", HOME, (wp(0.0, 0.0), lo(200.0, 0.0)), MissionSettings(loop_to=1, loop_repeat=0)
    )
    amsl = Mission(
        "m", HOME, (lo(0.0, 0.0), Waypoint.at_enu(HOME, 200.0, 0.0, 60.0, AltitudeFrame.AMSL))
    )
    single_waypoint = Mission("m", HOME, (wp(0.0, 0.0),))
    smallest_radius = replace_item(racetrack(), 0, radius_m=MissionSettings().min_loiter_radius_m)
    kappa_at_bank = racetrack(kappa_max=MissionSettings().kappa_bank)
    for mission in (loop_to_last, amsl, single_waypoint, smallest_radius, kappa_at_bank):
        assert validate(mission) is mission


def _climbing() -> Mission:
    """The racetrack with B2 30 m up: a leg that climbs 26 deg and one that descends."""
    return replace_item(racetrack(), 2, altitude_m=80.0)


@pytest.mark.parametrize("limit", [0, 0.0, -0.0, 1e-300, 0.49, -5.0, 30.5, 90.0])
@pytest.mark.parametrize("name", ["max_climb_deg", "max_descent_deg"])
def test_a_path_angle_limit_outside_its_range_is_the_one_problem(name: str, limit: float) -> None:
    # 0 divided by tan(0) (ZeroDivisionError), 1e-300 asked for 1e302 m and -5 for -0 m:
    # no leg is held to a limit that is itself refused.
    mission = _climbing().with_settings(**{name: limit})  # type: ignore[arg-type]
    problems = find_problems(mission)
    assert [(p.item, p.field) for p in problems] == [(None, f"settings.{name}")], problems
    assert problems[0].reason == f"{name} {limit:g} deg is outside [0.5, 30] deg"


@pytest.mark.parametrize("limit", [0.5, 30.0])
def test_the_path_angle_range_holds_its_ends(limit: float) -> None:
    flat = racetrack(max_climb_deg=limit, max_descent_deg=limit)
    assert validate(flat) is flat


def test_a_level_leg_is_never_a_climb_or_a_descent() -> None:
    # 90 and 99 km north of home at the same altitude: their ENU heights differ by 134 m
    # (the Earth curves away under the tangent plane), and that was read as a 0.9 deg climb.
    for north_m in ((90_000.0, 99_000.0), (99_000.0, 90_000.0)):
        level = Mission(
            "level",
            HOME,
            tuple(wp(0.0, n_m) for n_m in north_m),
            MissionSettings(max_climb_deg=0.5, max_descent_deg=0.5),
        )
        assert find_problems(level) == []
    # The paper racetrack is level too: its few mm of ENU height are no climb either.
    assert find_problems(racetrack(max_climb_deg=0.5, max_descent_deg=0.5)) == []


def test_a_climb_is_measured_between_the_items_altitudes() -> None:
    # 30 m up over the 60.8 m between B1 and B2 is 26 deg (whatever the frame says of it).
    problems = find_problems(_climbing())
    assert [(p.item, p.field) for p in problems] == [(2, "altitude_m"), (3, "altitude_m")]
    assert problems[0].reason.startswith("climbs 30.0 m over 60.8 m from item 1: 26.3 deg")
    assert problems[1].reason.startswith("descends 30.0 m over 60.1 m from item 2")


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("n\x00ul", "the name holds the unprintable character U+0000 (unnamed)"),
        ("a\u202eb", "the name holds the unprintable character U+202E (RIGHT-TO-LEFT OVERRIDE)"),
        ("a\tb", "the name holds the unprintable character U+0009 (unnamed)"),
        ("a\ue000", "the name holds the unprintable character U+E000 (unnamed)"),
        ("x" * 201, "the name has 201 characters, more than 200"),
    ],
)
def test_a_name_given_beside_a_mission_is_held_to_the_missions_rule(name: str, reason: str) -> None:
    assert name_problems(name) == [Problem(None, "name", reason)]
    assert find_problems(dataclasses.replace(racetrack(), name=name)) == name_problems(name)


def test_a_readable_name_has_no_problem() -> None:
    assert name_problems("Field day, 2nd – ünïcode ok") == []
    assert unprintable_character("a b") is None


def test_mission_error_is_a_value_error_and_pickles() -> None:
    err = MissionError([Problem(3, "radius_m", "too small", "loiter")], source="a.plan")
    assert isinstance(err, ValueError)
    assert str(err) == "a.plan: item 3 (loiter): too small"
    again = pickle.loads(pickle.dumps(err))
    assert again.problems == err.problems
    assert str(again) == str(err)
    with pytest.raises(ValueError, match="at least one problem"):
        MissionError([])


@pytest.mark.parametrize(
    ("problem", "expected"),
    [
        (Problem(3, "radius_m", "too small", "loiter"), "item 3 (loiter): too small"),
        (Problem(0, "command", "not supported"), "item 0: not supported"),
        (Problem(None, "settings.degree", "degree 3 is low"), "settings: degree 3 is low"),
        (Problem(None, "home.latitude_deg", "latitude_deg is nan"), "home: latitude_deg is nan"),
        (Problem(None, "items", "the mission has no items"), "the mission has no items"),
        (Problem(None, "file", "not valid JSON"), "not valid JSON"),
    ],
)
def test_problem_text_says_where(problem: Problem, expected: str) -> None:
    assert str(problem) == expected
    assert str(MissionError([problem], source="m.plan")) == f"m.plan: {expected}"
