"""A leg whose waypoints are too close for their turn (the planner returns a cusp, radius
under a metre) is refused for flight everywhere, naming the waypoint: `gcs fly`, a
campaign row, the server's flight start. The preview still draws it, flagged.

Before, it was flown: the aircraft banked to its cap at the cusp, left the path and the
flight still ended "completed".
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs.campaign.grid import AirframeSource, FlightSpec, MissionSource
from gcs.campaign.worker import fly
from gcs.cli import main
from gcs.flight import Outcome
from gcs.mission import Mission, dumps_json
from tests.support.missions import enu_mission
from tests.support.server import LiveServer, server_config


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
    spec = FlightSpec(
        mission=MissionSource.of(_zigzag(), "zigzag.json"), vehicle="pointmass",
        airframe=AirframeSource.builtin(), field_alt_m=None, controller="path",
        wind_speed_m_s=0.0, wind_from_deg=0.0, turbulence="none", seed=0, laps=None,
        duration_s=3.0,
    )  # fmt: skip
    row = fly(spec)
    assert row["status"] == Outcome.REFUSED.value, row
    assert "too close together" in row["reason"]


def test_the_server_draws_it_flagged_and_refuses_to_fly_it(tmp_path: Path) -> None:
    body = json.loads(dumps_json(_zigzag()))
    body.pop("format")
    body.pop("version")
    with LiveServer(server_config(tmp_path)) as live, live.client() as client:
        preview = client.post("/api/missions/preview", json=body, params={"samples": False})
        assert preview.status_code == 200, preview.text
        assert {"leg": 1, "kind": "kappa"} in preview.json()["violations"]
        created = client.post("/api/missions", json=body)
        assert created.status_code == 201, created.text
        r = client.post(
            "/api/flights", json={"mission_id": created.json()["id"], "duration_s": 5.0}
        )
        assert r.status_code == 422, r.text
        (problem,) = r.json()["problems"]
        assert problem["item"] in range(1, 6) and "too close together" in problem["reason"]
        assert client.get("/api/flights").json() == []
