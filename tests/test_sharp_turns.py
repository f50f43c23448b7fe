"""A leg whose waypoints are too close for their turn (the planner returns a cusp, radius
under a metre) is refused for flight everywhere, naming the waypoint: `gcs fly`, a
campaign row, the server's flight start. The preview still draws it, flagged.

Before, it was flown: the aircraft banked to its cap at the cusp, left the path and the
flight still ended "completed".
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.flight import Outcome
from gcs.mission import Mission, dumps_json, dumps_plan
from gcs.planner.plan import plan_mission
from gcs.planner.report import plan_report
from tests.support.missions import enu_mission
from tests.support.refusals import campaign_row, server_start


def _zigzag() -> Mission:
    """Five waypoints 10 m apart, turning 90 deg at each: no 29 m turn fits between."""
    return enu_mission(
        [
            ("loiter", 0, 0, 60, 60, True, 1),
            ("wp", 200, 0, 60),
            ("wp", 210, 10, 60),
            ("wp", 220, 0, 60),
            ("wp", 230, 10, 60),
            ("wp", 240, 0, 60),
            ("loiter", 400, 400, 60, 60, True, 1),
            ("wp", -200, 300, 60),
        ],
        loop_to=0,
    )


def test_gcs_fly_refuses_it_with_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "zigzag.json"
    path.write_text(dumps_json(_zigzag()))
    assert main(["fly", str(path), "--vehicle", "pointmass", "--duration", "5"]) == 2
    err = capsys.readouterr().err
    assert "(waypoint): the leg turns here at a radius under 1 m" in err, err
    assert "too close together" in err


def test_a_campaign_row_of_it_is_refused() -> None:
    row = campaign_row(_zigzag())
    assert row["status"] == Outcome.REFUSED.value, row
    assert "too close together" in row["reason"]


def test_the_server_refuses_to_fly_it_and_the_preview_draws_it_flagged(tmp_path: Path) -> None:
    r, flights = server_start(tmp_path, _zigzag())
    assert r.status_code == 422, r.text
    (problem,) = r.json()["problems"]
    assert problem["item"] in range(1, 6) and "too close together" in problem["reason"]
    assert flights == []
    # The preview plans it as drawn (not refused) and flags the leg.
    report = plan_report(plan_mission(_zigzag(), check_climb=False, check_turns=False))
    assert {"leg": 1, "kind": "kappa"} in report["violations"]


def test_a_file_with_a_take_off_is_told_the_item_of_the_file_too(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # QGroundControl puts a take-off first; the planner skips it, so its flown items are
    # one behind the file's (whose read errors count the take-off).
    document = json.loads(dumps_plan(_zigzag()))
    items = document["mission"]["items"]
    take_off = {**items[0], "command": 22, "params": [0, 0, 0, None, *items[0]["params"][4:]]}
    document["mission"]["items"] = [take_off, *items]
    path = tmp_path / "zigzag.plan"
    path.write_text(json.dumps(document))
    assert main(["fly", str(path), "--vehicle", "pointmass", "--duration", "5"]) == 2
    err = capsys.readouterr().err
    told = re.search(r"item (\d) \(waypoint, item (\d) of the file\): the leg turns here", err)
    assert told is not None, err
    assert int(told[2]) == int(told[1]) + 1
