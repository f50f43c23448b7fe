"""A mission that cannot be flown, tried where a flight starts: a campaign's row and the
server's flight start (each test names the mission and what the refusal must say)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from gcs.campaign.grid import AirframeSource, FlightSpec, MissionSource
from gcs.campaign.worker import fly
from gcs.mission import Mission, dumps_json
from tests.support.server import LiveServer, server_config


def campaign_row(mission: Mission) -> dict[str, Any]:
    """The row a campaign files for 3 s of ``mission`` on the point mass, in calm air."""
    spec = FlightSpec(
        mission=MissionSource.of(mission, f"{mission.name}.json"), vehicle="pointmass",
        airframe=AirframeSource.builtin(), field_alt_m=None, controller="path",
        wind_speed_m_s=0.0, wind_from_deg=0.0, turbulence="none", seed=0, laps=None,
        duration_s=3.0,
    )  # fmt: skip
    return fly(spec)


def server_start(tmp_path: Path, mission: Mission) -> tuple[Any, list[dict[str, Any]]]:
    """``mission`` stored through the API of a fresh server and a 5 s flight of it asked
    for: the answer to the start, and the flights the server then lists."""
    body = json.loads(dumps_json(mission))
    body.pop("format")
    body.pop("version")
    with LiveServer(server_config(tmp_path)) as live, live.client() as client:
        created = client.post("/api/missions", json=body)
        assert created.status_code == 201, created.text
        started = client.post(
            "/api/flights", json={"mission_id": created.json()["id"], "duration_s": 5.0}
        )
        return started, client.get("/api/flights").json()
