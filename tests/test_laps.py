"""How many laps a flight flies and reports: the file's DO_JUMP count, a mission that
does not loop, and a flight of a set duration that ends before the mission does."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.flight import FlightConfig, FlightRunner
from gcs.flight.config import laps_of_file, laps_refusal
from gcs.mission import dumps_json
from gcs.vehicle.registry import make_vehicle
from tests.support.missions import enu_mission

#: A small racetrack: a 60 m loiter and two waypoints, about 1.3 km a lap.
TRACK = [("loiter", 0, 0, 50, 60, True, 1), ("wp", 500, 0, 50), ("wp", 500, 300, 50)]


def test_a_flight_shorter_than_a_mission_that_does_not_loop_completed_no_lap() -> None:
    """30 s of a mission of about 100 s: the duration is flown (completed), the mission
    is not (0 laps; it said 1)."""
    mission = enu_mission(TRACK)
    vehicle = make_vehicle("pointmass", mission.home)
    report = FlightRunner(mission, vehicle, FlightConfig(laps=None, duration_s=30.0)).run().report
    assert report["status"] == "completed" and report["laps_completed"] == 0, report
    whole = FlightRunner(mission, make_vehicle("pointmass", mission.home)).run().report
    assert whole["status"] == "completed" and whole["laps_completed"] == 1, whole


def test_laps_a_mission_cannot_fly_are_refused() -> None:
    once = enu_mission(TRACK)
    assert laps_refusal(once, 1) is None and laps_refusal(once, None) is None
    assert "does not loop" in str(laps_refusal(once, 2))
    assert laps_refusal(enu_mission(TRACK, loop_to=0), 2) is None


@pytest.mark.parametrize(("repeat", "laps"), [(-1, None), (0, 1), (2, 3)])
def test_the_files_do_jump_count_is_the_laps_px4_flies(repeat: int, laps: int | None) -> None:
    assert laps_of_file(enu_mission(TRACK, loop_to=0, loop_repeat=repeat)) == laps
    assert laps_of_file(enu_mission(TRACK)) is None


def test_gcs_fly_flies_the_files_laps_and_refuses_more_of_a_mission_that_ends(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    looping = tmp_path / "twice.json"
    looping.write_text(dumps_json(enu_mission(TRACK, loop_to=0, loop_repeat=1)))
    assert main(["fly", str(looping), "--vehicle", "pointmass", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["laps_completed"] == 2, report  # the DO_JUMP taken once: two laps
    once = tmp_path / "once.json"
    once.write_text(dumps_json(enu_mission(TRACK)))
    assert main(["fly", str(once), "--vehicle", "pointmass", "--laps", "2"]) == 2
    assert "does not loop" in capsys.readouterr().err
