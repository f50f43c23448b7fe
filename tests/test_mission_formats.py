"""Mission file formats: golden files, round trips, and every malformed input's message."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.mission import (
    AltitudeFrame,
    Home,
    Loiter,
    LoiterExit,
    MavMissionItem,
    Mission,
    MissionError,
    MissionSettings,
    Waypoint,
    dumps_json,
    dumps_mission,
    dumps_plan,
    dumps_wpl,
    from_mav_items,
    load_mission,
    loads_json,
    loads_mission,
    loads_plan,
    loads_wpl,
    save_mission,
    to_mav_items,
    validate,
)
from gcs.mission.formats.mav import item_from_command
from gcs.mission.formats.native import mission_from_json
from gcs.mission.formats.plan import mission_from_plan
from gcs.mission.formats.wpl import mission_from_wpl

DATA = Path(__file__).resolve().parent / "data" / "missions"
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
EXAMPLE_FILES = sorted(
    p for p in EXAMPLES.iterdir() if p.suffix in (".plan", ".waypoints", ".json")
)

GOLDEN_HOME = Home(40.5898231, -73.9987544, 2.6)

# The mission behind the written_by_gcs.* golden files: every kind of item and exit.
GOLDEN = Mission(
    "golden",
    GOLDEN_HOME,
    (
        Loiter(40.5901, -73.9995, 50.0, 45.0),
        Waypoint(40.5910, -73.9980, 55.0, hold_s=1.5),
        Loiter(
            40.5921,
            -73.9962,
            60.0,
            50.0,
            clockwise=False,
            exit=LoiterExit.TIME,
            time_s=20.0,
            heading_required=True,
        ),
        Waypoint(40.5908, -73.9969, 58.0, AltitudeFrame.AMSL, acceptance_radius_m=8.0),
        Loiter(40.5893, -73.9975, 55.0, 40.0, exit=LoiterExit.ALTITUDE),
        Waypoint(40.5890, -73.9992, 50.0),
    ),
    MissionSettings(
        cruise_airspeed_m_s=15.0,
        bank_limit_deg=40.0,
        kappa_max=0.018,
        degree=11,
        replan_rate_hz=20.0,
        loop_to=0,
        loop_repeat=2,
    ),
)


# --- golden files written by other tools --------------------------------------------------


def test_golden_plan_written_by_qgroundcontrol_loads() -> None:
    mission = load_mission(DATA / "qgc_racetrack.plan")
    relative = AltitudeFrame.RELATIVE

    def waypoint(lat: float, lon: float, alt: float = 50.0, **fields: Any) -> Waypoint:
        return Waypoint(lat, lon, alt, **fields)

    assert mission == Mission(
        # No "gcs" block: the name is the file's, settings are defaults but cruiseSpeed.
        "qgc_racetrack",
        GOLDEN_HOME,
        (
            Loiter(40.59018329267082, -74.00064442772872, 50.0, 45.0, exit=LoiterExit.TURNS),
            waypoint(40.59069660031977, -73.99975848490848),
            waypoint(40.590795661529974, -73.99904971952651),
            waypoint(
                40.590759640359124, -73.99834095288469, 55.0, hold_s=2.0, acceptance_radius_m=10.0
            ),
            waypoint(40.59065157322119, -73.99763218820792),
            Loiter(
                40.59018329168933,
                -73.99680530890477,
                50.0,
                50.0,
                clockwise=False,
                exit=LoiterExit.TIME,
                time_s=30.0,
            ),
            waypoint(40.589597965013134, -73.99769126867201, altitude_frame=relative),
            waypoint(40.589534933477324, -73.9987544, 52.6, altitude_frame=AltitudeFrame.AMSL),
            waypoint(40.58964299156125, -73.99975846914984),
        ),
        # kappa_max: none named, the one 15 m/s leaves room for (0.02 at 14 m/s).
        MissionSettings(
            cruise_airspeed_m_s=15.0,
            kappa_max=MissionSettings(cruise_airspeed_m_s=15.0).fitted_kappa_max(),
            loop_to=0,
            loop_repeat=-1,
        ),
    )


def test_golden_waypoints_written_by_mission_planner_load() -> None:
    text = (DATA / "mission_planner.waypoints").read_bytes()
    assert b"\r\n" in text  # Windows line ends, as Mission Planner writes them
    # Read as written; this aircraft cannot fly its climb to the loiter at 80 m (see below).
    mission = mission_from_wpl(text.decode(), "mission_planner", MissionSettings())
    assert mission == Mission(
        "mission_planner",
        GOLDEN_HOME,
        (
            Loiter(40.5900032, -73.99840002, 50.0, 40.0, exit=LoiterExit.TURNS, turns=2.0),
            Waypoint(40.59117388, -73.99769124, 55.0),
            Waypoint(40.59216445, -73.9975731, 60.0),
            Loiter(
                40.59342518,
                -73.9984,
                80.0,
                60.0,
                clockwise=False,
                exit=LoiterExit.ALTITUDE,
                heading_required=True,
            ),
            Waypoint(40.59468591, -73.9991088, 70.0),
            Waypoint(40.59576653, -73.99899067, 65.0),
            Loiter(
                40.59720736,
                -73.99839998,
                62.6,
                50.0,
                exit=LoiterExit.UNLIMITED,
                altitude_frame=AltitudeFrame.AMSL,
            ),
        ),
        MissionSettings(),
    )
    # 20 m up over a 145 m run to the loiter-to-altitude: 7.9 deg, steeper than the default
    # climb limit; validation names the item, and a mission that allows it loads.
    with pytest.raises(MissionError) as err:
        load_mission(DATA / "mission_planner.waypoints")
    assert [(p.item, p.field) for p in err.value.problems] == [(3, "altitude_m")]
    assert "climbs 20.0 m over 144.6 m from item 2: 7.9 deg" in str(err.value)
    assert validate(mission.with_settings(max_climb_deg=8.0)) is not None


def test_golden_minimal_json_fills_in_defaults() -> None:
    mission = load_mission(DATA / "minimal.json")
    assert mission == Mission(
        "minimal",
        GOLDEN_HOME,
        (
            Loiter(40.5900032, -73.9984, 50.0, 40.0),
            Waypoint(40.5911739, -73.9976912, 55.0),
            Loiter(40.5934252, -73.9984, 60.0, 50.0, clockwise=False, exit=LoiterExit.UNLIMITED),
        ),
        MissionSettings(),
    )


# --- golden files written by us: the layout must not drift unnoticed ----------------------


@pytest.mark.parametrize("suffix", [".plan", ".waypoints", ".json"])
def test_writers_match_their_golden_files(suffix: str) -> None:
    expected = (DATA / f"written_by_gcs{suffix}").read_text(encoding="utf-8")
    assert dumps_mission(GOLDEN, f"x{suffix}") == expected


def test_written_plan_is_what_qgroundcontrol_expects() -> None:
    plan = json.loads(dumps_plan(GOLDEN))
    assert plan["fileType"] == "Plan"
    assert plan["version"] == 1
    assert plan["mission"]["version"] == 2
    assert plan["mission"]["plannedHomePosition"] == [40.5898231, -73.9987544, 2.6]
    assert plan["mission"]["cruiseSpeed"] == 15.0
    items = plan["mission"]["items"]
    assert [item["command"] for item in items] == [18, 16, 19, 16, 31, 16, 177]
    assert [item["frame"] for item in items] == [3, 3, 3, 0, 3, 3, 2]
    assert [item["doJumpId"] for item in items] == [1, 2, 3, 4, 5, 6, 7]
    assert all(len(item["params"]) == 7 and item["type"] == "SimpleItem" for item in items)
    assert items[2]["params"][:4] == [20.0, 1.0, -50.0, 0.0]  # time, heading, CCW radius
    assert items[4]["params"][:2] == [0.0, 40.0]  # LOITER_TO_ALT: radius in param2
    assert items[1]["params"][3] is None  # yaw left to the autopilot, as QGC writes it
    assert items[-1]["params"][:2] == [1, 2]  # DO_JUMP to doJumpId 1, twice
    assert plan["gcs"] == {
        "version": 1,
        "name": "golden",
        "bank_limit_deg": 40.0,
        "kappa_max": 0.018,
        "degree": 11,
        "replan_rate_hz": 20.0,
        "max_climb_deg": 7.0,
        "max_descent_deg": 6.0,
        "max_join_distance_m": 20000.0,
    }


# --- round trips ---------------------------------------------------------------------------


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda path: path.name)
def test_examples_round_trip_through_every_format(path: Path) -> None:
    mission = load_mission(path)
    assert loads_plan(dumps_plan(mission)) == mission
    assert loads_json(dumps_json(mission)) == mission
    # WPL carries no planner settings: hand them back in.
    assert loads_wpl(dumps_wpl(mission), mission.name, mission.settings) == mission
    assert from_mav_items(to_mav_items(mission), mission.home, mission.settings, mission.name) == (
        mission
    )


def test_golden_mission_round_trips_through_files(tmp_path: Path) -> None:
    for suffix in (".plan", ".waypoints", ".json", ".txt"):
        path = tmp_path / f"golden{suffix}"
        save_mission(GOLDEN, path)
        loaded = load_mission(path)
        if suffix in (".waypoints", ".txt"):
            loaded = dataclasses.replace(loaded, settings=GOLDEN.settings)
        assert loaded == GOLDEN, suffix


latitudes = st.floats(-89.0, 89.0, allow_nan=False)
longitudes = st.floats(-179.0, 179.0, allow_nan=False)
altitudes = st.floats(-100.0, 5000.0, allow_nan=False)
frames = st.sampled_from(list(AltitudeFrame))


@st.composite
def waypoints(draw: st.DrawFn, lat: st.SearchStrategy[float] = latitudes) -> Waypoint:
    return Waypoint(
        draw(lat),
        draw(longitudes),
        draw(altitudes),
        draw(frames),
        hold_s=draw(st.floats(0.0, 600.0)),
        acceptance_radius_m=draw(st.floats(0.0, 100.0)),
    )


@st.composite
def loiters(draw: st.DrawFn, lat: st.SearchStrategy[float] = latitudes) -> Loiter:
    # Only the parameter the exit uses survives a MAVLink command: the others take the
    # model's defaults, as a file could not carry them.
    exit_ = draw(st.sampled_from(list(LoiterExit)))
    return Loiter(
        draw(lat),
        draw(longitudes),
        draw(altitudes),
        radius_m=draw(st.floats(1.0, 2000.0)),
        clockwise=draw(st.booleans()),
        exit=exit_,
        turns=draw(st.floats(0.0, 50.0)) if exit_ is LoiterExit.TURNS else 1.0,
        time_s=draw(st.floats(0.0, 3600.0)) if exit_ is LoiterExit.TIME else 0.0,
        altitude_frame=draw(frames),
        heading_required=draw(st.booleans()) if exit_ is not LoiterExit.UNLIMITED else False,
    )


@st.composite
def missions(draw: st.DrawFn, lat: st.SearchStrategy[float] = latitudes) -> Mission:
    items = draw(st.lists(st.one_of(waypoints(lat), loiters(lat)), min_size=1, max_size=12))
    loop_to = draw(st.none() | st.integers(0, len(items) - 1))
    mission_settings = MissionSettings(
        cruise_airspeed_m_s=draw(st.floats(5.0, 60.0)),
        bank_limit_deg=draw(st.floats(5.0, 70.0)),
        kappa_max=draw(st.floats(1e-4, 0.05)),
        degree=draw(st.integers(7, 15)),
        replan_rate_hz=draw(st.floats(0.5, 50.0)),
        loop_to=loop_to,
        # Without a loop there is no DO_JUMP to carry a repeat count.
        loop_repeat=-1 if loop_to is None else draw(st.integers(-1, 100)),
    )
    home = Home(draw(latitudes), draw(longitudes), draw(altitudes))
    name = draw(st.text(min_size=1, max_size=20))
    return Mission(name, home, tuple(items), mission_settings)


# The serialisers are exercised below the validation layer: random missions are rarely
# flyable, and what is tested here is that nothing is lost or changed on the way.
@settings(max_examples=150, deadline=None)
@given(mission=missions())
def test_plan_round_trip_property(mission: Mission) -> None:
    assert mission_from_plan(json.loads(dumps_plan(mission))) == mission


@settings(max_examples=150, deadline=None)
@given(mission=missions())
def test_json_round_trip_property(mission: Mission) -> None:
    assert mission_from_json(json.loads(dumps_json(mission))) == mission


@settings(max_examples=150, deadline=None)
@given(mission=missions())
def test_wpl_round_trip_property_is_exact(mission: Mission) -> None:
    loaded = mission_from_wpl(dumps_wpl(mission), mission.name, mission.settings)
    assert loaded == mission


# On the wire coordinates are integer 1e-7 degrees: draw them on that grid.
grid_latitudes = st.integers(-890_000_000, 890_000_000).map(lambda k: k / 1e7)


@settings(max_examples=100, deadline=None)
@given(mission=missions(grid_latitudes))
def test_mav_round_trip_property(mission: Mission) -> None:
    mission = mission.with_items(
        dataclasses.replace(item, longitude_deg=round(item.longitude_deg * 1e7) / 1e7)
        for item in mission.items
    )
    mav = to_mav_items(mission)
    assert [m.seq for m in mav] == list(range(len(mav)))
    items = []
    for m in mav[: len(mission.items)]:
        items.append(
            item_from_command(
                m.seq,
                m.command,
                m.frame,
                (m.param1, m.param2, m.param3, m.param4),
                m.x_lat_e7 / 1e7,
                m.y_lon_e7 / 1e7,
                m.z_alt_m,
            )
        )
    assert tuple(items) == mission.items
    if mission.settings.loop_to is None:
        assert len(mav) == len(mission.items)
    else:
        jump = mav[-1]
        assert (jump.command, jump.param1, jump.param2) == (
            177,
            mission.settings.loop_to,
            mission.settings.loop_repeat,
        )


# --- MAVLink mission items ------------------------------------------------------------------


def test_to_mav_items_for_the_golden_mission() -> None:
    mav = to_mav_items(GOLDEN)
    assert mav[0] == MavMissionItem(
        seq=0,
        frame=3,
        command=18,
        current=0,
        autocontinue=1,
        param1=1.0,
        param2=0.0,
        param3=45.0,
        param4=0.0,
        x_lat_e7=405901000,
        y_lon_e7=-739995000,
        z_alt_m=50.0,
    )
    assert [(m.command, m.frame) for m in mav] == [
        (18, 3),
        (16, 3),
        (19, 3),
        (16, 0),
        (31, 3),
        (16, 3),
        (177, 2),
    ]
    assert (mav[2].param1, mav[2].param2, mav[2].param3) == (20.0, 1.0, -50.0)
    assert (mav[-1].param1, mav[-1].param2) == (0.0, 2.0)  # seq 0, repeat twice


def _mav(seq: int, command: int, frame: int = 3, **params: float) -> MavMissionItem:
    fields: dict[str, Any] = {"param1": 0.0, "param2": 0.0, "param3": 0.0, "param4": 0.0}
    fields.update(params)
    return MavMissionItem(
        seq,
        frame,
        command,
        0,
        1,
        **fields,
        x_lat_e7=405901000 + 10000 * seq,
        y_lon_e7=-739995000,
        z_alt_m=50.0,
    )


@pytest.mark.parametrize(
    ("items", "index", "words"),
    [
        ([_mav(0, 84)], 0, "command 84 (NAV_VTOL_TAKEOFF) is not supported"),
        ([_mav(0, 17, param3=45.0), _mav(1, 16, frame=10)], 1, "frame 10"),
        ([_mav(0, 17, param3=45.0), _mav(2, 16)], 1, "seq 2 is out of order"),
        (
            [_mav(0, 17, param3=45.0), _mav(1, 177), _mav(2, 16)],
            1,
            "only supported as the last item",
        ),
        (
            [_mav(0, 17, param3=45.0), _mav(1, 16), _mav(2, 177, param1=5.0)],
            2,
            "DO_JUMP target 5 is not one of the mission's items (seq 0..1)",
        ),
        (
            [_mav(0, 17, param3=45.0), _mav(1, 16), _mav(2, 177, param2=0.5)],
            2,
            "repeat count 0.5 is not a whole number",
        ),
        ([_mav(0, 18, param3=math.nan)], 0, "the loiter radius (param3) is not set"),
    ],
)
def test_from_mav_items_refusals(items: list[MavMissionItem], index: int, words: str) -> None:
    with pytest.raises(MissionError) as caught:
        from_mav_items(items, GOLDEN_HOME)
    assert caught.value.problems[0].item == index
    assert words in str(caught.value)


def test_from_mav_items_validates_and_sets_the_loop() -> None:
    items = [_mav(0, 18, param1=1.0, param3=45.0), _mav(1, 16), _mav(2, 177, param2=-1.0)]
    mission = from_mav_items(items, GOLDEN_HOME, name="downloaded")
    assert (mission.name, mission.settings.loop_to, mission.settings.loop_repeat) == (
        "downloaded",
        0,
        -1,
    )
    too_small = [_mav(0, 18, param1=1.0, param3=20.0), _mav(1, 16)]
    with pytest.raises(MissionError, match=r"item 0 \(loiter\): radius_m 20.0 m is below"):
        from_mav_items(too_small, GOLDEN_HOME)


# --- malformed input: one table per format, each with the item and words it must give ------


def plan_text(*items: dict[str, Any], **extra: Any) -> str:
    """A small valid-looking .plan around the given items."""
    mission: dict[str, Any] = {
        "version": 2,
        "plannedHomePosition": [40.5898231, -73.9987544, 2.6],
        "items": list(items),
    }
    top: dict[str, Any] = {"fileType": "Plan", "version": 1, "mission": mission}
    for key, value in extra.items():
        if key.startswith("mission_"):
            mission[key.removeprefix("mission_")] = value
        else:
            top[key] = value
    return json.dumps(top)


def simple(command: int = 16, params: list[Any] | None = None, **fields: Any) -> dict[str, Any]:
    item: dict[str, Any] = {
        "type": "SimpleItem",
        "command": command,
        "frame": 3,
        "autoContinue": True,
        "params": params if params is not None else [0, 0, 0, None, 40.5905, -73.9985, 50],
    }
    item.update(fields)
    return item


LOITER = simple(18, [1, 0, 45, 0, 40.5890, -73.9990, 50])

BAD_PLANS: dict[str, tuple[str, int | None, str]] = {
    "not JSON": ("{not json", None, "not valid JSON: Expecting property name"),
    "empty file": ("", None, "not valid JSON"),
    "a list": ("[]", None, "a .plan file must be an object, not a list"),
    "no fileType": ('{"mission": {}}', None, "not a QGroundControl plan: fileType is missing"),
    "wrong fileType": ('{"fileType": "GeoFence"}', None, "fileType is 'GeoFence', not 'Plan'"),
    "no mission": ('{"fileType": "Plan"}', None, "missing key 'mission'"),
    "mission not an object": ('{"fileType": "Plan", "mission": 3}', None, "must be an object"),
    "mission version 1": (
        '{"fileType": "Plan", "mission": {"version": 1}}',
        None,
        "mission version 1 is not supported",
    ),
    "no home": (
        '{"fileType": "Plan", "mission": {"version": 2, "items": []}}',
        None,
        "missing key 'mission.plannedHomePosition'",
    ),
    "home of two numbers": (
        plan_text(LOITER, mission_plannedHomePosition=[40.5, -74.0]),
        None,
        "'mission.plannedHomePosition' must be [latitude, longitude, altitude AMSL]",
    ),
    "home of strings": (
        plan_text(LOITER, mission_plannedHomePosition=["40.5", "-74", "3"]),
        None,
        "plannedHomePosition' must be [latitude, longitude, altitude AMSL]",
    ),
    "items not a list": (
        plan_text(mission_items={"0": LOITER}),
        None,
        "'mission.items' must be a list, not an object",
    ),
    "no items": (plan_text(), None, "the mission has no items"),
    "cruiseSpeed a string": (
        plan_text(LOITER, mission_cruiseSpeed="fast"),
        None,
        "'mission.cruiseSpeed' must be a number, not a string",
    ),
    "item not an object": (
        plan_text(LOITER, 5),
        1,
        "item 1: the item must be an object, not a number",
    ),
    "item without type": (plan_text({"command": 16}), 0, "missing key 'type'"),
    "item without command": (plan_text({"type": "SimpleItem"}), 0, "missing key 'command'"),
    "command a string": (
        plan_text(simple("16")),  # type: ignore[arg-type]
        0,
        "'command' must be a whole number, not a string",
    ),
    "params too short": (
        plan_text(simple(16, [0, 0, 0, None, 40.59, -74.0])),
        0,
        "'params' must be a list of 7 numbers, not 6 entries",
    ),
    "params not a list": (plan_text(simple() | {"params": "0,0"}), 0, "not a string"),
    "param a string": (
        plan_text(simple(16, [0, 0, 0, None, "40.59", -74.0, 50])),
        0,
        "params[4] must be a number or null, not a string",
    ),
    "latitude null": (
        plan_text(LOITER, simple(16, [0, 0, 0, None, None, -74.0, 50])),
        1,
        "item 1 (waypoint): latitude is missing",
    ),
    "no frame": (
        plan_text({k: v for k, v in simple().items() if k != "frame"}),
        0,
        "missing key 'frame'",
    ),
    "terrain frame": (
        plan_text(LOITER, simple(frame=10)),
        1,
        "frame 10 (MAV_FRAME_GLOBAL_TERRAIN_ALT) is not supported",
    ),
    "autoContinue a string": (
        plan_text(simple(autoContinue="yes")),
        0,
        "'autoContinue' must be true or false, not a string",
    ),
    "unknown item type": (plan_text({"type": "FancyItem"}), 0, "item type 'FancyItem' is not"),
    "DO_JUMP not last": (
        plan_text(LOITER, simple(177, [1, -1, 0, 0, 0, 0, 0]), simple()),
        1,
        "command 177 (DO_JUMP) is only supported as the last item",
    ),
    "DO_JUMP to nothing": (
        plan_text(LOITER, simple(), simple(177, [42, -1, 0, 0, 0, 0, 0])),
        2,
        "DO_JUMP target 42 is not one of the mission's items (doJumpId 1, 2)",
    ),
    "DO_JUMP repeat not whole": (
        plan_text(LOITER, simple(), simple(177, [1, 2.5, 0, 0, 0, 0, 0])),
        2,
        "DO_JUMP repeat count 2.5 is not a whole number",
    ),
    "duplicate doJumpId": (
        plan_text(LOITER | {"doJumpId": 1}, simple(doJumpId=1)),
        1,
        "doJumpId 1 is also item 0's",
    ),
    "loiter radius null": (
        plan_text(simple(18, [1, 0, None, 0, 40.589, -73.999, 50])),
        0,
        "the loiter radius (param3) is not set",
    ),
    "gcs block not an object": (plan_text(LOITER, gcs=[]), None, "'gcs' must be an object"),
    "gcs block version": (
        plan_text(LOITER, gcs={"version": 2}),
        None,
        "'gcs.version' 2 is not supported",
    ),
    "gcs block typo": (
        plan_text(LOITER, gcs={"version": 1, "kapa_max": 0.02}),
        None,
        "unknown key 'gcs.kapa_max'",
    ),
    "gcs degree not whole": (
        plan_text(LOITER, gcs={"version": 1, "degree": 9.5}),
        None,
        "'gcs.degree' must be a whole number, not 9.5",
    ),
    "gcs name a number": (
        plan_text(LOITER, gcs={"version": 1, "name": 7}),
        None,
        "'gcs.name' must be a string, not a number",
    ),
    # Well-formed but not flyable: validation runs on load.
    "loiter too small": (
        plan_text(simple(18, [1, 0, 20, 0, 40.589, -73.999, 50])),
        0,
        "item 0 (loiter): radius_m 20.0 m is below the smallest radius 28.5 m",
    ),
    "loop without a loiter": (
        plan_text(
            LOITER,
            simple(),
            simple(16, [0, 0, 0, None, 40.5915, -73.998, 50]),
            simple(177, [2, -1, 0, 0, 0, 0, 0]),
        ),
        None,
        "a loop must contain at least one loiter",
    ),
    "kappa above the bank limit": (
        plan_text(LOITER, gcs={"version": 1, "kappa_max": 0.05}),
        None,
        "kappa_max 0.05 is above 0.0350",
    ),
    "NaN in a param": (
        plan_text(simple(18, [1, 0, 45, 0, float("nan"), -73.999, 50])),
        0,
        "latitude_deg is nan",
    ),
    # MAVLink commands are uint16: a number outside is no command to keep and skip.
    "command beyond uint16": (
        plan_text(LOITER, simple(70000)),
        1,
        "item 1: command 70000 is not a MAVLink command (0 to 65535)",
    ),
    "negative command": (
        plan_text(LOITER, simple(-1)),
        1,
        "item 1: command -1 is not a MAVLink command (0 to 65535)",
    ),
    # Whole numbers too large for any field are shown as written, not as 309 digits.
    "command 1e308": (plan_text(LOITER, simple(1e308)), 1, "'command' 1e+308 is out of range"),  # type: ignore[arg-type]
    "frame 1e308": (plan_text(LOITER, simple(frame=1e308)), 1, "'frame' 1e+308 is out of range"),
    "DO_JUMP to 1e308": (
        plan_text(LOITER, simple(), simple(177, [1e308, -1, 0, 0, 0, 0, 0])),
        2,
        "DO_JUMP target 1e+308 is not one of the mission's items (doJumpId 1, 2)",
    ),
    "DO_JUMP repeat 1e308": (
        plan_text(LOITER, simple(), simple(177, [1, 1e308, 0, 0, 0, 0, 0])),
        2,
        "DO_JUMP repeat count 1e+308 must be -1 (forever) or a count in 0..10000",
    ),
}


def _check_error(caught: pytest.ExceptionInfo[MissionError], index: int | None, words: str) -> None:
    assert words in str(caught.value)
    assert "\n" not in str(caught.value)
    assert caught.value.problems[0].item == index
    assert not re.search(r"\d{12}", str(caught.value)), "a number shown as its digits"


@pytest.mark.parametrize("case", BAD_PLANS.values(), ids=BAD_PLANS.keys())
def test_each_bad_plan_gives_its_message(case: tuple[str, int | None, str]) -> None:
    text, index, words = case
    with pytest.raises(MissionError) as caught:
        loads_mission(text, "bad.plan")
    _check_error(caught, index, words)
    assert str(caught.value).startswith("bad.plan: ")


def test_plan_errors_from_several_items_are_all_reported() -> None:
    text = plan_text(simple(frame=10), LOITER, simple(frame=11), {"type": "FancyItem"})
    with pytest.raises(MissionError) as caught:
        loads_plan(text)
    assert [(p.item, p.field) for p in caught.value.problems] == [
        (0, "frame"),
        (2, "frame"),
        (3, "type"),
    ]
    # ... and the one-line message names every one of them, not the first.
    message = str(caught.value)
    assert all(str(p) in message for p in caught.value.problems)


def test_a_check_names_the_item_of_the_file_as_a_read_error_does() -> None:
    # A take-off and a camera trigger before the loiter: the planner flies neither.
    take_off = simple(22, [0, 0, 0, None, 40.5898, -73.9987, 30])
    trigger = simple(206, [25, 0, 1, 0, 0, 0, 0], frame=2)
    small = simple(18, [1, 0, 20, 0, 40.589, -73.999, 50])
    with pytest.raises(MissionError) as caught:
        loads_mission(plan_text(take_off, trigger, small), "survey.plan")
    (problem,) = caught.value.problems
    assert (problem.item, problem.file_item) == (0, 2)
    assert str(caught.value).startswith("survey.plan: item 0 (loiter, item 2 of the file): ")
    # The reader's own errors count every item of the file: the same item is item 2.
    unreadable = simple(18, [1, 0, "20", 0, 40.589, -73.999, 50])
    with pytest.raises(MissionError) as caught:
        loads_mission(plan_text(take_off, trigger, unreadable), "survey.plan")
    assert [p.item for p in caught.value.problems] == [2]
    # Without items the planner skips, the two are one number, said once.
    with pytest.raises(MissionError) as caught:
        loads_mission(plan_text(small), "plain.plan")
    assert str(caught.value).startswith("plain.plan: item 0 (loiter): ")


def test_plan_details_that_are_accepted() -> None:
    loop = simple(177, [1, None, 0, 0, 0, 0, 0], frame=2)  # null repeat: forever
    relative_int = simple(frame=6)
    amsl_int = simple(16, [0, 0, 0, None, 40.5915, -73.998, 60], frame=5)
    no_jump_ids = plan_text(LOITER, relative_int, amsl_int, loop, mission_cruiseSpeed=12)
    mission = loads_plan(no_jump_ids, "named")
    assert mission.name == "named"
    assert mission.settings == MissionSettings(cruise_airspeed_m_s=12.0, loop_to=0)
    assert [item.altitude_frame for item in mission.items] == [
        AltitudeFrame.RELATIVE,
        AltitudeFrame.RELATIVE,
        AltitudeFrame.AMSL,
    ]
    # doJumpId chooses the DO_JUMP target, whatever the position.
    ids = plan_text(
        LOITER | {"doJumpId": 7}, simple(doJumpId=3), simple(177, [7, 4, 0, 0, 0, 0, 0])
    )
    assert loads_plan(ids).settings.loop_to == 0
    assert loads_plan(ids).settings.loop_repeat == 4
    # Negative radius = counter-clockwise; the gcs block's name wins over the file name.
    ccw = plan_text(
        simple(17, [0, 0, -60, None, 40.589, -73.999, 50]), gcs={"version": 1, "name": "x"}
    )
    loaded = loads_plan(ccw, "file-name")
    assert loaded.name == "x"
    assert loaded.items[0] == Loiter(
        40.589, -73.999, 50.0, 60.0, clockwise=False, exit=LoiterExit.UNLIMITED
    )


WPL_HOME = "0\t1\t0\t16\t0\t0\t0\t0\t40.5898231\t-73.9987544\t2.6\t1"
WPL_LOITER = "1\t0\t3\t18\t1\t0\t45\t0\t40.5901\t-73.9995\t50\t1"
WPL_WAYPOINT = "2\t0\t3\t16\t0\t0\t0\t0\t40.5910\t-73.9980\t55\t1"


def wpl(*lines: str, header: str = "QGC WPL 110") -> str:
    return "\n".join([header, *lines]) + "\n"


BAD_WPL: dict[str, tuple[str, int | None, str]] = {
    "empty file": ("", None, "the file is empty, expected 'QGC WPL 110'"),
    "wrong header": (wpl(WPL_HOME, header="QGC WPL 100"), None, "the first line is 'QGC WPL 100'"),
    "no header": (WPL_HOME + "\n", None, "expected 'QGC WPL 110'"),
    "a plan in a .waypoints file": (
        '{"fileType": "Plan"}',
        None,
        'the first line is \'{"fileType"',
    ),
    "header only": (wpl(), None, "no home line"),
    "home only": (wpl(WPL_HOME), None, "the mission has no items"),
    "too few columns": (
        wpl(WPL_HOME, "1\t0\t3\t16\t0\t0\t0\t0\t40.59"),
        0,
        "line 3 has 9 columns, expected 12",
    ),
    "too few columns in home": (wpl("0\t1\t0\t16"), None, "line 2 has 4 columns"),
    "not a number": (
        wpl(WPL_HOME, "1\t0\t3\t16\t0\t0\t0\t0\tnorth\t-73.99\t50\t1"),
        0,
        "line 3: latitude 'north' is not a number",
    ),
    "fractional frame": (
        wpl(WPL_HOME, "1\t0\t3.5\t16\t0\t0\t0\t0\t40.59\t-73.99\t50\t1"),
        0,
        "line 3: frame '3.5' is not an integer",
    ),
    "index out of order": (
        wpl(WPL_HOME, WPL_LOITER.replace("1\t", "4\t", 1)),
        0,
        "line 3: index 4 is out of order (expected 1)",
    ),
    "DO_JUMP not last": (
        wpl(
            WPL_HOME,
            WPL_LOITER,
            "2\t0\t2\t177\t1\t-1\t0\t0\t0\t0\t0\t1",
            WPL_WAYPOINT.replace("2", "3", 1),
        ),
        1,
        "only supported as the last item",
    ),
    "DO_JUMP to home": (
        wpl(WPL_HOME, WPL_LOITER, WPL_WAYPOINT, "3\t0\t2\t177\t0\t-1\t0\t0\t0\t0\t0\t1"),
        2,
        "DO_JUMP target 0 is not one of the mission's items "
        "(the line index of a waypoint or loiter)",
    ),
    "AGL frame": (
        wpl(WPL_HOME, "1\t0\t10\t18\t1\t0\t45\t0\t40.5901\t-73.9995\t50\t1"),
        0,
        "frame 10 (MAV_FRAME_GLOBAL_TERRAIN_ALT) is not supported",
    ),
    "loiter inside": (
        wpl(WPL_HOME, WPL_LOITER, "2\t0\t3\t16\t0\t0\t0\t0\t40.5902\t-73.9995\t55\t1"),
        1,
        "inside its 45.0 m circle",
    ),
    "command beyond uint16": (
        wpl(WPL_HOME, WPL_LOITER, WPL_WAYPOINT.replace("\t16\t", "\t70000\t")),
        1,
        "item 1: command 70000 is not a MAVLink command (0 to 65535)",
    ),
    "frame 1e308": (
        wpl(WPL_HOME, WPL_LOITER, WPL_WAYPOINT.replace("\t3\t16\t", "\t1e308\t16\t")),
        1,
        "line 4: frame '1e308' is out of range",
    ),
    "DO_JUMP repeat 1e308": (
        wpl(WPL_HOME, WPL_LOITER, WPL_WAYPOINT, "3\t0\t2\t177\t1\t1e308\t0\t0\t0\t0\t0\t1"),
        2,
        "DO_JUMP repeat count 1e+308 must be -1 (forever) or a count in 0..10000",
    ),
}


@pytest.mark.parametrize("case", BAD_WPL.values(), ids=BAD_WPL.keys())
def test_each_bad_wpl_gives_its_message(case: tuple[str, int | None, str]) -> None:
    text, index, words = case
    with pytest.raises(MissionError) as caught:
        loads_mission(text, "bad.waypoints")
    _check_error(caught, index, words)


def test_wpl_details_that_are_accepted() -> None:
    # Spaces instead of tabs, blank lines, a byte-order mark, DO_JUMP with NaN repeat.
    text = "\ufeffQGC WPL 110\n\n" + "\n".join(
        line.replace("\t", "  ")
        for line in (WPL_HOME, WPL_LOITER, WPL_WAYPOINT, "3 0 2 177 1 nan 0 0 0 0 0 1")
    )
    mission = loads_wpl(text, "spaced")
    assert len(mission.items) == 2
    assert (mission.settings.loop_to, mission.settings.loop_repeat) == (0, -1)


def test_a_loiter_radius_of_0_is_the_planners_default_in_every_mavlink_format() -> None:
    """Mission Planner and QGroundControl write 0 for the autopilot's default loiter
    radius: it is flown at the planner's own turn radius (1 / kappa_max, 50 m by
    default), not refused as a zero radius; the sign still gives the direction."""
    zero = WPL_LOITER.replace("\t45\t", "\t0\t")
    assert zero != WPL_LOITER
    (loiter, _) = loads_wpl(wpl(WPL_HOME, zero, WPL_WAYPOINT), "zero").items
    assert isinstance(loiter, Loiter) and loiter.radius_m == pytest.approx(50.0)
    (loiter, _) = loads_plan(
        plan_text(
            simple(17, [0, 0, 0, None, 40.589, -73.999, 50]),
            simple(16, [0, 0, 0, None, 40.5910, -73.9980, 55]),
            gcs={"version": 1, "kappa_max": 0.01},
        )
    ).items
    assert isinstance(loiter, Loiter) and loiter.radius_m == pytest.approx(100.0)
    assert loiter.clockwise


def ours(**changes: Any) -> str:
    data: dict[str, Any] = json.loads(dumps_json(GOLDEN))
    for key, value in changes.items():
        if value is _DROP:
            data.pop(key)
        else:
            data[key] = value
    return json.dumps(data)


_DROP = object()
GOLDEN_JSON: dict[str, Any] = json.loads(dumps_json(GOLDEN))


def with_item(index: int, **changes: Any) -> list[dict[str, Any]]:
    items = [dict(item) for item in GOLDEN_JSON["items"]]
    for key, value in changes.items():
        if value is _DROP:
            items[index].pop(key)
        else:
            items[index][key] = value
    return items


BAD_JSON: dict[str, tuple[str, int | None, str]] = {
    "not JSON": ('{"format": ', None, "not valid JSON"),
    "neither format": ('{"hello": 1}', None, "neither a QGroundControl plan"),
    "a string": ('"mission"', None, "neither a QGroundControl plan"),
    "version 2": (ours(version=2), None, "gcs-mission version 2 is not supported"),
    "version a string": (ours(version="1"), None, "'version' must be a whole number"),
    "unknown top-level key": (ours(extra=1), None, "unknown key 'extra'"),
    "no home": (ours(home=_DROP), None, "missing key 'home'"),
    "home missing a key": (
        ours(home={"latitude_deg": 40.5, "longitude_deg": -74.0}),
        None,
        "home: missing key 'altitude_amsl_m'",
    ),
    "home latitude a string": (
        ours(home={"latitude_deg": "N", "longitude_deg": -74.0, "altitude_amsl_m": 3}),
        None,
        "home: 'latitude_deg' must be a number, not a string",
    ),
    "settings typo": (ours(settings={"kappa": 0.02}), None, "settings: unknown key 'kappa'"),
    "degree not whole": (
        ours(settings={"degree": 9.5}),
        None,
        "settings: 'degree' must be a whole number",
    ),
    "loop_to a string": (
        ours(settings={"loop_to": "0"}),
        None,
        "settings: 'loop_to' must be a whole number",
    ),
    "items not a list": (ours(items={}), None, "'items' must be a list"),
    "item not an object": (ours(items=[1]), 0, "item 0: the item must be an object, not a number"),
    "unknown kind": (
        ours(items=with_item(0, kind="circle")),
        0,
        "'kind' is 'circle', not one of waypoint, loiter",
    ),
    "missing radius": (
        ours(items=with_item(0, radius_m=_DROP)),
        0,
        "item 0 (loiter): missing key 'radius_m'",
    ),
    "clockwise a string": (
        ours(items=with_item(2, clockwise="yes")),
        2,
        "'clockwise' must be true or false",
    ),
    "unknown exit": (
        ours(items=with_item(2, exit="forever")),
        2,
        "'exit' is 'forever', not one of turns",
    ),
    "unknown frame": (
        ours(items=with_item(1, altitude_frame="agl")),
        1,
        "'altitude_frame' is 'agl'",
    ),
    "loiter key on a waypoint": (
        ours(items=with_item(1, radius_m=5.0)),
        1,
        "unknown key 'radius_m'",
    ),
    "null altitude": (
        ours(items=with_item(3, altitude_m=None)),
        3,
        "'altitude_m' must be a number, not null",
    ),
    "huge integer": (ours(items=with_item(3, altitude_m=10**400)), 3, "'altitude_m' is too large"),
    "not flyable": (ours(items=with_item(0, radius_m=10.0)), 0, "radius_m 10.0 m is below"),
}


@pytest.mark.parametrize("case", BAD_JSON.values(), ids=BAD_JSON.keys())
def test_each_bad_json_gives_its_message(case: tuple[str, int | None, str]) -> None:
    text, index, words = case
    with pytest.raises(MissionError) as caught:
        loads_mission(text, "bad.json")
    _check_error(caught, index, words)


# --- choosing the format, files -------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "hint"),
    [
        (dumps_plan(GOLDEN), "a.plan"),
        (dumps_plan(GOLDEN), "a.json"),  # a plan saved as .json
        (dumps_plan(GOLDEN), ""),
        (dumps_json(GOLDEN), "a.json"),
        (dumps_json(GOLDEN), "a.mission"),  # unknown suffix, JSON content
        (dumps_json(GOLDEN), ""),
        (dumps_wpl(GOLDEN), "a.waypoints"),
        (dumps_wpl(GOLDEN), "a.txt"),
        (dumps_wpl(GOLDEN), ""),
        (dumps_wpl(GOLDEN), "a.JSON"),  # content wins over a wrong suffix
    ],
)
def test_the_format_comes_from_the_name_and_the_content(text: str, hint: str) -> None:
    mission = loads_mission(text, hint)
    assert mission.items == GOLDEN.items
    assert mission.settings.loop_to == GOLDEN.settings.loop_to


def test_an_unknown_suffix_with_unknown_content_is_refused() -> None:
    with pytest.raises(MissionError, match=r"^a\.kml: unknown mission format '\.kml'"):
        loads_mission("<kml/>", "a.kml")


def test_a_plan_file_must_hold_a_plan() -> None:
    with pytest.raises(MissionError, match="not a QGroundControl plan"):
        loads_mission(dumps_json(GOLDEN), "a.plan")


def test_file_problems_are_mission_errors(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match="no such file"):
        load_mission(tmp_path / "missing.plan")
    with pytest.raises(MissionError, match="is a directory"):
        load_mission(tmp_path)
    latin1 = tmp_path / "latin1.waypoints"
    latin1.write_bytes("QGC WPL 110\n# caf\u00e9\n".encode("latin-1"))
    with pytest.raises(MissionError, match=r"latin1\.waypoints: is not UTF-8 text"):
        load_mission(latin1)
    with pytest.raises(MissionError, match="cannot be written"):
        save_mission(GOLDEN, tmp_path / "no-such-dir" / "a.plan")


def test_a_byte_order_mark_is_fine(tmp_path: Path) -> None:
    path = tmp_path / "bom.plan"
    path.write_bytes(b"\xef\xbb\xbf" + dumps_plan(GOLDEN).encode())
    assert load_mission(path).items == GOLDEN.items


def test_non_finite_numbers_are_not_written_as_json() -> None:
    broken = dataclasses.replace(GOLDEN, home=Home(math.nan, 0.0, 0.0))
    for dump in (dumps_plan, dumps_json):
        with pytest.raises(MissionError, match="non-finite number"):
            dump(broken)


# --- the examples ---------------------------------------------------------------------------


def test_there_are_examples_in_every_format() -> None:
    assert {path.suffix for path in EXAMPLE_FILES} == {".plan", ".waypoints", ".json"}
    assert len(EXAMPLE_FILES) >= 4


def test_paper_mission_is_shaped_like_the_paper() -> None:
    mission = load_mission(EXAMPLES / "paper_mission.plan")
    kinds = [item.kind for item in mission.items]
    assert kinds == ["loiter"] + ["waypoint"] * 4 + ["loiter"] + ["waypoint"] * 3
    settings_ = mission.settings
    assert (settings_.loop_to, settings_.loop_repeat) == (0, -1)
    assert (settings_.cruise_airspeed_m_s, settings_.kappa_max, settings_.bank_limit_deg) == (
        14.0,
        0.02,
        35.0,
    )
    home = mission.home
    assert home.latitude_deg == pytest.approx(40.5920, abs=2e-3)
    assert home.longitude_deg == pytest.approx(-73.9990, abs=2e-3)
    assert home.altitude_amsl_m == pytest.approx(3.0, abs=2.0)
    loiters_ = [item for item in mission.items if isinstance(item, Loiter)]
    assert all(
        (item.radius_m, item.exit, item.turns) == (45.0, LoiterExit.TURNS, 1.0) for item in loiters_
    )
    assert all(
        (item.altitude_m, item.altitude_frame) == (50.0, AltitudeFrame.RELATIVE)
        for item in mission.items
    )
    positions = mission.enu_positions()[:, :2]
    l1, l2 = positions[0], positions[5]
    assert float(np.hypot(*(l2 - l1))) == pytest.approx(330.0, abs=10.0)
    axis = (l2 - l1) / np.linalg.norm(l2 - l1)
    normal = np.array([-axis[1], axis[0]])
    for index in (1, 2, 3, 4, 6, 7, 8):
        point = positions[index]
        for centre in (l1, l2):
            assert np.hypot(*(point - centre)) - 45.0 >= 40.0
        # 10-25 m outside the straight line between tangent points (r = 45 m off axis).
        side = float(np.dot(point - l1, normal))
        assert 10.0 <= abs(side) - 45.0 <= 25.0
        # Leg 1 (B1..B4) on one side, leg 2 (B5..B7) on the other.
        assert (side > 0) == (index < 5)
