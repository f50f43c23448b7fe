"""The simulators' ground is flat at home: a mission with an item at or below it is
refused for a simulator, with the item, before it flies (gcs fly, campaigns, the server).

Before, JSBSim could not trim there ("error: JSBSim cannot trim the aircraft") and the
point mass "crashed" at its first tick.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.flight import Outcome
from gcs.mission import AltitudeFrame, Mission, Waypoint, dumps_json, load_mission
from gcs.planner.plan import plan_mission
from gcs.vehicle.ground import ground_problem, path_ground_problem
from tests.support.refusals import campaign_row, server_start
from tests.support.server import EXAMPLES

PAPER = EXAMPLES / "paper_mission.plan"


def _below_home() -> Mission:
    """The paper mission with its items written as AMSL altitudes for its sea-level field
    (53 m), and its home moved to a field at 488 m: every item 435 m under the ground."""
    paper = load_mission(PAPER)
    home = dataclasses.replace(paper.home, altitude_amsl_m=488.0)
    items = [
        dataclasses.replace(item, altitude_m=53.0, altitude_frame=AltitudeFrame.AMSL)
        for item in paper.items
    ]
    return dataclasses.replace(paper, home=home).with_items(items)


def test_the_first_item_under_the_ground_is_named() -> None:
    assert ground_problem(load_mission(PAPER)) is None
    problem = ground_problem(_below_home())
    assert problem is not None and (problem.item, problem.field) == (0, "altitude_m")
    assert "435 m below home, in the simulators' ground (home's 488 m AMSL everywhere)" in str(
        problem
    )


@pytest.mark.parametrize("vehicle", ["pointmass", "jsbsim"])
def test_gcs_fly_refuses_it_on_a_simulator_with_exit_2(
    vehicle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "low.json"
    path.write_text(dumps_json(_below_home()))
    code = main(["fly", str(path), "--vehicle", vehicle, "--duration", "5"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "gcs fly: refused: item 0 (loiter): 435 m below home" in err
    assert "Traceback" not in err


def test_a_campaign_row_of_it_is_refused() -> None:
    row = campaign_row(_below_home())
    assert row["status"] == Outcome.REFUSED.value, row
    assert "435 m below home" in row["reason"]


def test_the_server_refuses_to_fly_it_on_its_simulator(tmp_path: Path) -> None:
    r, flights = server_start(tmp_path, _below_home())
    assert r.status_code == 422, r.text
    (problem,) = r.json()["problems"]
    assert (problem["item"], problem["field"]) == (0, "altitude_m")
    assert "in the simulators' ground" in problem["reason"]
    assert flights == []


def _dipping() -> Mission:
    """Down from 40 m to waypoints 2 m above home, then level: every item is above the
    simulators' 1 m, but the smooth leg levelling off there dips to 0.6 m."""
    home = load_mission(PAPER).home
    items = [
        Waypoint.at_enu(home, 0.0, 0.0, 40.0),
        Waypoint.at_enu(home, 380.0, 0.0, 2.0),
        Waypoint.at_enu(home, 480.0, 0.0, 2.0),
        Waypoint.at_enu(home, 580.0, 100.0, 2.0),
    ]
    return Mission("dipping", home, tuple(items))


def test_a_path_that_dips_into_the_ground_is_named_though_its_items_are_above_it() -> None:
    mission = _dipping()
    assert ground_problem(mission) is None
    problem = path_ground_problem(plan_mission(mission))
    assert problem is not None and (problem.item, problem.field) == (1, "altitude_m")
    assert "the path as planned goes down to 0.6 m above home" in problem.reason
    assert "the lowest item is 2.0 m above home" in problem.reason
    assert path_ground_problem(plan_mission(load_mission(PAPER))) is None


def test_gcs_fly_refuses_a_dipping_path_instead_of_crashing_in_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # It flew, and the point mass "crashed" 28.6 s in (exit 1).
    path = tmp_path / "dipping.json"
    path.write_text(dumps_json(_dipping()))
    code = main(["fly", str(path), "--vehicle", "pointmass", "--duration", "60"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "gcs fly: refused: item 1 (waypoint): the path as planned goes down to 0.6 m" in err


def test_a_dipping_path_is_refused_by_a_campaign_and_the_server(tmp_path: Path) -> None:
    row = campaign_row(_dipping())
    assert row["status"] == Outcome.REFUSED.value, row
    assert "goes down to 0.6 m above home" in row["reason"]
    r, flights = server_start(tmp_path, _dipping())
    assert r.status_code == 422, r.text
    (problem,) = r.json()["problems"]
    assert (problem["item"], problem["field"]) == (1, "altitude_m")
    assert "goes down to 0.6 m above home" in problem["reason"]
    assert flights == []
