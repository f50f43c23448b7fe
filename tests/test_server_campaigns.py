"""Campaigns over the API: start one of a stored mission, watch it, read its plots and worst
flights, open one of its flights in History; bad requests are 422 with the field."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import pytest

from gcs.campaign import CampaignGrid
from gcs.server.storage import ENDED_FLIGHT_STATES
from tests.support.server import LiveServer, server_config
from tests.support.wait import wait_until

DEADLINE_S = 600.0


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    with LiveServer(server_config(tmp_path_factory.mktemp("campaigns"))) as live:
        yield live


@pytest.fixture(scope="module")
def paper_id(server: LiveServer) -> int:
    with server.client() as client:
        missions = client.get("/api/missions").json()
    return int(next(m for m in missions if m["name"] == "paper_mission")["id"])


def _priority(pid: int) -> int:
    try:
        return os.getpriority(os.PRIO_PROCESS, pid)
    except ProcessLookupError:
        return -100


@pytest.fixture(scope="module")
def finished(server: LiveServer, paper_id: int) -> dict[str, Any]:
    body = {
        "mission_id": paper_id,
        "vehicle": "pointmass",
        "duration_s": 5.0,
        "wind_speeds_m_s": [2.0, 5.0],
        "wind_from_deg": [0.0, 90.0],
        "workers": 1,
    }
    with server.client() as client:
        r = client.post("/api/campaigns", json=body)
        assert r.status_code == 201, r.text
        started = r.json()
        assert started["state"] == "running" and started["total"] == 4
        # Its process runs below the server's priority (and its workers lower still).
        run = server.app.state.campaigns.service._runs[started["id"]]
        ours = os.getpriority(os.PRIO_PROCESS, 0)
        niced = wait_until(
            lambda: _priority(run.process.pid) - ours >= 10 or run.process.poll() is not None,
            60,
            "the campaign's process to lower its priority",
        )
        assert (niced and run.process.poll() is None) or run.process.returncode == 0
        seen: list[int] = []

        def done() -> dict[str, Any] | None:
            c = client.get(f"/api/campaigns/{started['id']}").json()
            seen.append(c["done"])
            return c if c["state"] == "done" else None

        out = wait_until(done, DEADLINE_S, "the campaign to finish", poll_s=0.2)
    out["progress_seen"] = seen
    return out


def test_a_campaign_runs_beside_the_server_and_is_summarised(finished: dict[str, Any]) -> None:
    assert finished["done"] == finished["total"] == 4
    assert finished["by_status"] == {"completed": 4}
    assert finished["progress_seen"] == sorted(finished["progress_seen"])
    summary = finished["summary"]
    assert summary["flown"] == 4 and len(summary["worst"]) == 4
    assert set(finished["plots"]) == {"rmse.png", "loss.png", "failed.png"}
    assert all(w["fly_command"].startswith("gcs fly ") for w in summary["worst"])


def test_plots_rows_and_a_flight_opened_in_history(
    server: LiveServer, finished: dict[str, Any]
) -> None:
    cid = finished["id"]
    with server.client() as client:
        png = client.get(f"/api/campaigns/{cid}/plots/rmse.png")
        assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
        assert client.get(f"/api/campaigns/{cid}/plots/..%2Fmission.json").status_code == 404
        rows = client.get(f"/api/campaigns/{cid}/flights").json()
        assert len(rows) == 4 and {r["status"] for r in rows} == {"completed"}
        worst = finished["summary"]["worst"][0]
        r = client.post(f"/api/campaigns/{cid}/flights/{worst['flight_id']}/history")
        assert r.status_code == 201, r.text
        flight_id = r.json()["id"]
        record = wait_until(
            lambda: (
                (f := client.get(f"/api/flights/{flight_id}").json())["state"]
                in ("completed", "failed", "aborted")
                and f
            ),
            DEADLINE_S,
            "the History flight to end",
            poll_s=0.2,
        )
        assert record["state"] == "completed", record
        # The same seed, the same flight: its figures are the campaign's.
        assert record["metrics"]["rmse_pos_m"] == worst["rmse_pos_m"]
        assert "(campaign" in record["mission_name"]
        log = client.get(f"/api/flights/{flight_id}/log")
        assert log.status_code == 200 and len(log.text.splitlines()) > 100
        assert {p["name"] for p in client.get(f"/api/flights/{flight_id}/plots").json()}
        missing = client.post(f"/api/campaigns/{cid}/flights/0123456789abcdef/history")
        assert missing.status_code == 404


def test_one_campaign_flight_is_flown_again_at_a_time_and_cannot_be_paused(
    server: LiveServer, finished: dict[str, Any]
) -> None:
    cid = finished["id"]
    worst = finished["summary"]["worst"]

    def open_in_history(i: int) -> httpx.Response:
        with server.client() as client:
            flight_id = worst[i % len(worst)]["flight_id"]
            return client.post(f"/api/campaigns/{cid}/flights/{flight_id}/history")

    # A dozen at once once started a dozen `gcs fly` processes at once.
    with ThreadPoolExecutor(12) as pool:
        answers = list(pool.map(open_in_history, range(12)))
    started = [r for r in answers if r.status_code == 201]
    refused = [r for r in answers if r.status_code == 409]
    assert len(started) == 1 and len(refused) == 11, [r.text for r in answers]
    record = started[0].json()
    assert all(
        r.json()["detail"].startswith(f"flight {record['id']} is being flown again")
        and "one at a time" in r.json()["detail"]
        for r in refused
    ), refused[0].text
    # Not "flying": the live flight's state, which pause and abort act on.
    assert record["state"] == "reflying"
    with server.client() as client:
        for action in ("pause", "abort"):
            r = client.post(f"/api/flights/{record['id']}/{action}")
            assert r.status_code == 409, r.text
            assert "cannot be paused or aborted" in r.json()["detail"], r.text
        ended = wait_until(
            lambda: (
                (f := client.get(f"/api/flights/{record['id']}").json())["state"]
                in ENDED_FLIGHT_STATES
                and f
            ),
            DEADLINE_S,
            "the History flight to end",
            poll_s=0.2,
        )
        assert ended["state"] == "completed", ended
        # Once it has ended, the next one is flown.
        again = client.post(f"/api/campaigns/{cid}/flights/{worst[-1]['flight_id']}/history")
        assert again.status_code == 201, again.text
        wait_until(
            lambda: (
                client.get(f"/api/flights/{again.json()['id']}").json()["state"]
                in ENDED_FLIGHT_STATES
            ),
            DEADLINE_S,
            "the second History flight to end",
            poll_s=0.2,
        )


def test_a_flight_whose_process_cannot_start_is_an_error_not_starting(
    server: LiveServer,
    finished: dict[str, Any],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    cid = finished["id"]
    worst = finished["summary"]["worst"]
    # The interpreter the flight runs in is gone (an upgrade under a running server):
    # exec fails, and the record once claimed "starting" for good.
    monkeypatch.setattr(sys, "executable", str(tmp_path / "no-python"))
    with server.client() as client:
        r = client.post(f"/api/campaigns/{cid}/flights/{worst[0]['flight_id']}/history")
        assert r.status_code == 201, r.text
        record = client.get(f"/api/flights/{r.json()['id']}").json()
        assert record["state"] == "error", record
        assert record["error"].startswith("the flight could not be started:"), record
        assert "no-python" in record["error"] and record["ended_at"], record
        monkeypatch.undo()
        # The slot is free: the next one is flown.
        again = client.post(f"/api/campaigns/{cid}/flights/{worst[0]['flight_id']}/history")
        assert again.status_code == 201, again.text
        assert again.json()["state"] == "reflying", again.text
        wait_until(
            lambda: (
                client.get(f"/api/flights/{again.json()['id']}").json()["state"]
                in ENDED_FLIGHT_STATES
            ),
            DEADLINE_S,
            "the History flight to end",
            poll_s=0.2,
        )


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"wind_speeds_m_s": [40.0]}, "wind_speeds_m_s.0"),
        ({"turbulence": ["stormy"]}, "turbulence.0"),
        ({"vehicle": "mavlink"}, "vehicle"),
        ({"seeds": 0}, "seeds"),
        ({"vehicle": "pointmass", "turbulence": ["light"]}, "turbulence"),
        ({"wind_speeds_m_s": []}, "wind_speeds_m_s"),
        ({"aircraft": ["cessna"]}, "aircraft"),
        # Names are held to the missions' rule: shown in lists, they must read as they are.
        ({"name": "a\u0000b"}, "name"),
        ({"name": "invoice\u202egpj.exe"}, "name"),
    ],
)
def test_bad_campaigns_are_422_with_the_field(
    server: LiveServer, paper_id: int, change: dict[str, Any], field: str
) -> None:
    with server.client() as client:
        before = client.get("/api/campaigns").json()
        r = client.post("/api/campaigns", json={"mission_id": paper_id, **change})
        assert r.status_code == 422, r.text
        assert field in [p["field"] for p in r.json()["problems"]], r.json()
        assert client.get("/api/campaigns").json() == before


def _grid_listed(self: CampaignGrid) -> list[Any]:
    raise AssertionError("a list of the grid's flights was made")


def test_a_grid_of_10_to_the_8_flights_is_422_at_once_without_listing_it(
    server: LiveServer, paper_id: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Every list within its own limit; their product, 83 million flights, once filled the
    # server's memory (at 100 % CPU) before its length was compared with the limit.
    monkeypatch.setattr(CampaignGrid, "flights", _grid_listed)
    body = {
        "mission_id": paper_id,
        "wind_speeds_m_s": [0.5 * i for i in range(1, 61)],
        "wind_from_deg": [5.0 * i for i in range(72)],
        "turbulence": ["none", "light", "moderate", "severe"],
        "seeds": 100,
        "controllers": ["path", "time"],
        "aircraft": ["bixler3", "aerosonde"],
        "field_alts_m": [100.0 * i for i in range(16)],
    }
    with server.client(timeout=10.0) as client:
        before = client.get("/api/campaigns").json()
        t0 = time.monotonic()
        r = client.post("/api/campaigns", json=body)
        took_s = time.monotonic() - t0
        assert r.status_code == 422, r.text
        assert took_s < 2.0
        (problem,) = r.json()["problems"]
        # The grid as a whole is too large, not any one list of it.
        assert problem["field"] == "body"
        assert problem["reason"] == (
            "the grid has 83220480 flights (60 wind speeds x 72 directions x (none + 3 "
            "turbulence levels x 100 seeds) x 2 controllers x 2 aircraft x 16 field "
            "altitudes); at most 5000"
        )
        assert client.get("/api/campaigns").json() == before


def test_a_grid_over_the_limit_names_the_grid_not_the_seeds(
    server: LiveServer, paper_id: int
) -> None:
    body = {
        "mission_id": paper_id,
        "vehicle": "pointmass",
        "wind_speeds_m_s": [float(i) for i in range(1, 31)],
        "wind_from_deg": [5.0 * i for i in range(72)],
        "controllers": ["path", "time"],
        "aircraft": ["bixler3", "aerosonde"],
    }
    with server.client() as client:
        r = client.post("/api/campaigns", json=body)
    assert r.status_code == 422, r.text
    (problem,) = r.json()["problems"]
    assert problem["field"] == "body", problem
    assert r.json()["detail"] == (
        "the grid has 8640 flights (30 wind speeds x 72 directions x 2 controllers x "
        "2 aircraft); at most 5000"
    )


def test_an_unknown_aircraft_is_named_as_the_command_line_names_it(
    server: LiveServer, paper_id: int
) -> None:
    with server.client() as client:
        r = client.post("/api/campaigns", json={"mission_id": paper_id, "aircraft": ["nosuch"]})
    assert r.status_code == 422, r.text
    (problem,) = r.json()["problems"]
    assert problem["field"] == "aircraft"
    # Not "name: ...": the airframe file's key is no field of this request.
    assert r.json()["detail"].startswith("no airframe named 'nosuch' (built-in: "), r.json()


def test_unknown_campaigns_and_missions_are_404(server: LiveServer) -> None:
    with server.client() as client:
        assert client.get("/api/campaigns/999").status_code == 404
        assert client.post("/api/campaigns/999/stop").status_code == 404
        assert client.post("/api/campaigns", json={"mission_id": 999}).status_code == 404


def test_a_campaign_stopped_half_way_resumes_to_the_end(server: LiveServer, paper_id: int) -> None:
    body = {
        "mission_id": paper_id,
        "vehicle": "pointmass",
        "duration_s": 20.0,  # long enough for the stop to land half way
        "wind_speeds_m_s": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        "workers": 1,
    }
    with server.client() as client:
        started = client.post("/api/campaigns", json=body)
        assert started.status_code == 201, started.text
        cid = started.json()["id"]
        # One at a time: a second campaign is refused while this one runs.
        assert client.post("/api/campaigns", json=body).status_code == 409
        wait_until(
            lambda: client.get(f"/api/campaigns/{cid}").json()["done"] >= 1,
            DEADLINE_S,
            "a first flight",
            poll_s=0.1,
        )
        assert client.post(f"/api/campaigns/{cid}/stop").json()["state"] in ("stopping", "stopped")
        stopped = wait_until(
            lambda: (c := client.get(f"/api/campaigns/{cid}").json())["state"] == "stopped" and c,
            DEADLINE_S,
            "the campaign to stop",
            poll_s=0.2,
        )
        assert 1 <= stopped["done"] < 6, stopped
        resumed = client.post(f"/api/campaigns/{cid}/resume")
        assert resumed.status_code == 200 and resumed.json()["state"] == "running"
        done = wait_until(
            lambda: (c := client.get(f"/api/campaigns/{cid}").json())["state"] == "done" and c,
            DEADLINE_S,
            "the resumed campaign to finish",
            poll_s=0.2,
        )
        rows = client.get(f"/api/campaigns/{cid}/flights").json()
        assert done["done"] == 6 and len({r["flight_id"] for r in rows}) == 6


def test_resuming_a_campaign_that_is_running_is_409_at_once(
    server: LiveServer, paper_id: int
) -> None:
    body = {
        "mission_id": paper_id,
        "vehicle": "pointmass",
        "duration_s": 20.0,
        "wind_speeds_m_s": [1.0, 2.0, 3.0],
        "workers": 1,
    }
    # A short timeout: the resume once held the campaigns' lock and waited on it forever,
    # and every campaign request after it hung behind it.
    with server.client(timeout=10.0) as client:
        started = client.post("/api/campaigns", json=body)
        assert started.status_code == 201, started.text
        cid = started.json()["id"]
        try:
            r = client.post(f"/api/campaigns/{cid}/resume")
            assert r.status_code == 409, r.text
            assert r.json()["detail"] == f"campaign {cid} is already running"
            assert cid in [c["id"] for c in client.get("/api/campaigns").json()]
            assert client.get(f"/api/campaigns/{cid}").json()["state"] == "running"
        finally:
            client.post(f"/api/campaigns/{cid}/stop")
            wait_until(
                lambda: client.get(f"/api/campaigns/{cid}").json()["state"] in ("stopped", "done"),
                DEADLINE_S,
                "the campaign to stop",
                poll_s=0.2,
            )


def _campaign_to_the_end(client: Any, body: dict[str, Any]) -> dict[str, Any]:
    started = client.post("/api/campaigns", json=body)
    assert started.status_code == 201, started.text
    cid = started.json()["id"]
    return wait_until(
        lambda: (c := client.get(f"/api/campaigns/{cid}").json())["state"] == "done" and c,
        DEADLINE_S,
        "the campaign to finish",
        poll_s=0.2,
    )


def _flown_in_history(client: Any, campaign_id: int, flight_id: str) -> dict[str, Any]:
    """The History record of a campaign's flight flown again, once it has ended."""
    r = client.post(f"/api/campaigns/{campaign_id}/flights/{flight_id}/history")
    assert r.status_code == 201, r.text
    new_id = r.json()["id"]
    return wait_until(
        lambda: (
            (f := client.get(f"/api/flights/{new_id}").json())["state"] in ENDED_FLIGHT_STATES and f
        ),
        DEADLINE_S,
        "the History flight to end",
        poll_s=0.2,
    )


def test_a_flight_that_diverged_is_filed_in_history_as_diverged(
    server: LiveServer, paper_id: int
) -> None:
    # 20 m/s of headwind against 14 m/s of airspeed: the aircraft is carried off its path.
    body = {
        "mission_id": paper_id,
        "vehicle": "pointmass",
        "duration_s": 40.0,
        "wind_speeds_m_s": [20.0],
        "wind_from_deg": [0.0],
        "workers": 1,
    }
    with server.client() as client:
        done = _campaign_to_the_end(client, body)
        assert done["by_status"] == {"diverged": 1}, done
        (row,) = client.get(f"/api/campaigns/{done['id']}/flights").json()
        record = _flown_in_history(client, done["id"], row["flight_id"])
    # Not "aborted": what the campaign's row says, with its reason.
    assert record["state"] == "diverged", record
    assert record["error"] == row["reason"] and "tracking error" in record["error"]
    assert record["metrics"]["rmse_pos_m"] == row["rmse_pos_m"]


def test_a_refused_flight_is_counted_apart_and_not_flown_in_history(
    server: LiveServer, paper_id: int
) -> None:
    # The aerosonde's envelope starts above the paper mission's 14 m/s cruise.
    body = {
        "mission_id": paper_id,
        "vehicle": "pointmass",
        "duration_s": 3.0,
        "aircraft": ["bixler3", "aerosonde"],
        "workers": 1,
    }
    with server.client() as client:
        done = _campaign_to_the_end(client, body)
        assert done["by_status"] == {"completed": 1, "refused": 1}, done
        summary = done["summary"]
        assert [w["aircraft"] for w in summary["worst"]] == ["bixler3"]
        (refusal,) = summary["refused"]
        assert refusal["flights"] == 1 and "outside the aerosonde's" in refusal["reason"]
        rows = client.get(f"/api/campaigns/{done['id']}/flights").json()
        refused = next(r for r in rows if r["status"] == "refused")
        before = client.get("/api/flights").json()
        r = client.post(f"/api/campaigns/{done['id']}/flights/{refused['flight_id']}/history")
        assert r.status_code == 422, r.text
        (problem,) = r.json()["problems"]
        assert problem["field"] == "flight_id" and refusal["reason"] in problem["reason"]
        assert client.get("/api/flights").json() == before


def test_a_stored_airframe_is_flown_by_name_and_again_in_history(
    server: LiveServer, paper_id: int
) -> None:
    with server.client() as client:
        # The operator's own aircraft, imported into the ground station: a heavier Bixler.
        toml = client.get("/api/airframes/bixler3/toml").text
        toml = toml.replace('name = "bixler3"', 'name = "my-bixler"', 1)
        toml = toml.replace("mass_kg = 1.2", "mass_kg = 1.4", 1)
        stored = client.post("/api/airframes", json={"toml": toml, "replace": True})
        assert stored.status_code == 201, stored.text
        body = {
            "mission_id": paper_id,
            "vehicle": "pointmass",
            "duration_s": 5.0,
            "aircraft": ["bixler3", "my-bixler"],
            "workers": 1,
        }
        done = _campaign_to_the_end(client, body)
        assert done["by_status"] == {"completed": 2}, done
        rows = {r["aircraft"]: r for r in client.get(f"/api/campaigns/{done['id']}/flights").json()}
        assert set(rows) == {"bixler3", "my-bixler"}
        # Another airframe, another flight.
        assert rows["my-bixler"]["rmse_pos_m"] != rows["bixler3"]["rmse_pos_m"]
        mine = rows["my-bixler"]
        assert "--aircraft my-bixler" in mine["fly_command"]
        record = _flown_in_history(client, done["id"], mine["flight_id"])
    # Flown again with the same stored profile: the same flight.
    assert record["state"] == "completed", record
    assert record["metrics"]["rmse_pos_m"] == mine["rmse_pos_m"]
