"""The flight log can be georeferenced and lined up with the aircraft's own log: UTC
time, mode, armed and battery columns, and a metadata file (docs/flight-log.md)."""

from __future__ import annotations

import csv
import json
import math
import time
from itertools import pairwise
from pathlib import Path

from gcs.cli import main
from gcs.core.geodesy import geodetic_from_enu
from gcs.core.resources import resolve_mission
from gcs.core.vehicle import InitialCondition, VehicleState
from gcs.flight import FlightConfig, FlightRunner
from gcs.flight.log import TICK_COLUMNS, metadata_path
from gcs.mission import Home, load_mission
from gcs.vehicle.pointmass import PointMassVehicle
from tests.support.server import LiveServer, server_config
from tests.support.wait import wait_until


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_cli_flight_log_has_utc_mode_armed_battery_and_metadata(tmp_path: Path) -> None:
    log = tmp_path / "flight.csv"
    before = time.time()
    argv = ["fly", "simple", "--vehicle", "pointmass", "--duration", "10", "--log", str(log)]
    assert main([*argv, "--json"]) == 0
    after = time.time()
    rows = _rows(log)
    assert list(rows[0]) == list(TICK_COLUMNS)
    utc = [float(r["utc_s"]) for r in rows]
    assert before <= utc[0] <= utc[-1] <= after
    assert all(b >= a for a, b in pairwise(utc))
    assert {r["mode"] for r in rows} and all(r["mode"] for r in rows)
    assert {r["armed"] for r in rows} <= {"0", "1"}
    battery = [float(r["battery_fraction"]) for r in rows]
    assert all(math.isnan(b) or 0.0 <= b <= 1.0 for b in battery)

    meta = json.loads(metadata_path(log).read_text())
    mission = load_mission(resolve_mission("simple"))
    assert meta["home"] == {
        "latitude_deg": mission.home.latitude_deg,
        "longitude_deg": mission.home.longitude_deg,
        "altitude_amsl_m": mission.home.altitude_amsl_m,
    }
    assert meta["airframe"] == "bixler3" and meta["gcs_version"]
    assert meta["command_line"] == ["gcs", *argv, "--json"]
    assert meta["mission"]["name"] == "simple"
    assert meta["columns"]["ticks"] == list(TICK_COLUMNS)
    # Georeferenced with the metadata's home, the track is where the mission is.
    home = Home(**meta["home"])
    lat, lon, _alt = geodetic_from_enu(
        home, float(rows[-1]["x_m"]), float(rows[-1]["y_m"]), float(rows[-1]["z_m"])
    )
    item = mission.items[0]
    assert abs(float(lat) - item.latitude_deg) < 0.01
    assert abs(float(lon) - item.longitude_deg) < 0.01


def test_server_flight_log_metadata_names_the_mission_revision(tmp_path: Path) -> None:
    with LiveServer(server_config(tmp_path)) as live, live.client() as http:
        paper = next(m for m in http.get("/api/missions").json() if m["name"] == "simple")
        started = http.post(
            "/api/flights", json={"mission_id": paper["id"], "duration_s": 5, "speed": 20.0}
        )
        assert started.status_code in (200, 201), started.text
        fid = started.json()["id"]
        wait_until(
            lambda: http.get(f"/api/flights/{fid}").json()["ended_at"] is not None,
            180.0,
            "the flight to end",
        )
        log = next(tmp_path.rglob(f"*{fid}*/flight.csv"), None) or next(
            tmp_path.rglob("flight.csv")
        )
        meta = json.loads(metadata_path(log).read_text())
        # Listed with the flight's files and served beside its log.
        files = {f["kind"]: f["url"] for f in http.get(f"/api/flights/{fid}").json()["files"]}
        assert files["meta"] == f"/api/flights/{fid}/log?kind=meta"
        assert http.get(files["meta"]).json() == meta
        assert http.get(files["events"]).status_code == 200
        assert meta["mission"]["id"] == paper["id"]
        assert meta["mission"]["revision"] == paper["revision"]
        assert meta["flight"]["speed"] == 20.0


class _Untrimmable(PointMassVehicle):
    """A simulator that fails at its start, as JSBSim does when it cannot trim."""

    made = False

    def reset(self, initial: InitialCondition) -> VehicleState:
        if not self.made:  # the constructor's own reset
            self.made = True
            return super().reset(initial)
        raise ValueError("JSBSim cannot trim the aircraft at 10.0 m/s")


def test_a_flight_that_fails_at_its_start_still_leaves_its_metadata_and_outcome(
    tmp_path: Path,
) -> None:
    """The logs are opened before the vehicle is: a flight that never flew a tick says
    what it was and how it ended, not only in its report."""
    mission = load_mission(resolve_mission("paper_mission"))
    log = tmp_path / "flight.csv"
    runner = FlightRunner(mission, _Untrimmable(), FlightConfig(duration_s=5.0), log_path=log)
    report = runner.run().report
    assert report["status"] == "error" and "cannot trim" in report["reason"], report
    assert json.loads(metadata_path(log).read_text())["mission"]["name"] == mission.name
    events = _rows(log.with_suffix(".events.csv"))
    assert events[-1]["kind"] == "outcome" and "cannot trim" in events[-1]["detail"], events
    assert _rows(log) == []  # its ticks: none, under the header
