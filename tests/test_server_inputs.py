"""Input the API answered badly, found by probing the API: each test failed before its fix.

Over real HTTP, on a live server with the fake runner, as tests/test_server_hardening.py.
"""

from __future__ import annotations

import asyncio
import contextlib
import copy
import json
import socket
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import websockets.sync.client

from gcs.mission import Home, Loiter, Mission, MissionSettings, Waypoint, dumps_json
from gcs.planner.plan import PlanningError
from gcs.server.preview import PreviewPool
from tests.support.server import EXAMPLES, LiveServer, fake_runner, mission_body, server_config

PAPER = EXAMPLES / "paper_mission.plan"


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    config = server_config(tmp_path_factory.mktemp("inputs"))
    with LiveServer(config, runner_factory=fake_runner()) as server:
        yield server


@pytest.fixture
def client(live: LiveServer) -> Iterator[httpx.Client]:
    with live.client() as c:
        yield c


def _stored(client: httpx.Client) -> list[tuple[int, int]]:
    """(id, revision) of every mission: what a refused request must leave as it was."""
    return [(m["id"], m["revision"]) for m in client.get("/api/missions").json()]


def _paper_with(**settings: Any) -> dict[str, Any]:
    body = copy.deepcopy(mission_body(PAPER))
    body["settings"].update(settings)
    return body


def _file_of(body: dict[str, Any]) -> bytes:
    """The API's mission body as a project mission file."""
    return json.dumps({"format": "gcs-mission", "version": 1, **body}).encode()


def _plan_file_with(**gcs: Any) -> bytes:
    """The paper mission's .plan with the keys added to its "gcs" block."""
    plan = json.loads(PAPER.read_text())
    plan["gcs"].update(gcs)
    return json.dumps(plan).encode()


# ----------------------------------------------------------------------------------------
# A climb or descent limit of 0 (or next to it)
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("limit", [0, 0.0, 1e-300, 0.3])
@pytest.mark.parametrize("name", ["max_climb_deg", "max_descent_deg"])
def test_a_path_angle_limit_of_zero_is_a_422_on_the_setting_everywhere(
    client: httpx.Client, name: str, limit: float
) -> None:
    # 0 was a 500 (ZeroDivisionError working out the distance a climb needs), 1e-300 a
    # 422 on every level leg ("climbs 0.0 m ... needs 1.79e+302 m").
    body = _paper_with(**{name: limit})
    mid = client.post("/api/missions", json=mission_body(PAPER)).json()["id"]
    before = _stored(client)
    answers = {
        "create": client.post("/api/missions", json=body),
        "replace": client.put(f"/api/missions/{mid}", json=body, params={"expected_revision": 1}),
        "preview": client.post("/api/missions/preview", json=body, params={"samples": "false"}),
        "import .json": client.post(
            "/api/missions/import", params={"filename": "m.json"}, content=_file_of(body)
        ),
        "import .plan": client.post(
            "/api/missions/import",
            params={"filename": "m.plan"},
            content=_plan_file_with(**{name: limit}),
        ),
    }
    for what, answer in answers.items():
        assert answer.status_code == 422, (what, answer.status_code, answer.text)
        problems = answer.json()["problems"]
        assert [(p["item"], p["field"]) for p in problems] == [(None, f"settings.{name}")], what
        assert problems[0]["reason"] == f"{name} {limit:g} deg is outside [0.5, 30] deg", what
    assert _stored(client) == before
    # A draft is the file with what to fix, as for any other setting out of range.
    draft = client.post(
        "/api/missions/import/draft", params={"filename": "m.json"}, content=_file_of(body)
    )
    assert draft.status_code == 200, draft.text
    assert [p["field"] for p in draft.json()["problems"]] == [f"settings.{name}"]


# ----------------------------------------------------------------------------------------
# The name and file name an import is given
# ----------------------------------------------------------------------------------------

UNPRINTABLE = {
    "NUL": "n\x00ul",
    "right-to-left override": "ok\u202egpj.exe",
    "tab": "a\tb",
    "newline": "a\nb",
    "private use": "a\ue000b",
}


@pytest.mark.parametrize("text", list(UNPRINTABLE.values()), ids=list(UNPRINTABLE))
def test_an_import_named_what_a_body_could_not_be_named_is_a_422_on_name(
    client: httpx.Client, text: str
) -> None:
    # The name was put in after the file's mission was validated: stored with the NUL,
    # then a 422 wherever the mission was used (export, preview, flights).
    before = _stored(client)
    answer = client.post(
        "/api/missions/import",
        params={"filename": "a.plan", "name": text},
        content=PAPER.read_bytes(),
    )
    assert answer.status_code == 422, answer.text
    problems = answer.json()["problems"]
    assert [(p["item"], p["field"]) for p in problems] == [(None, "name")]
    assert "unprintable character" in problems[0]["reason"]
    # The same rule as a name in the body.
    body = client.post("/api/missions", json={**mission_body(PAPER), "name": text})
    assert body.status_code == 422 and body.json()["problems"] == problems
    assert _stored(client) == before


@pytest.mark.parametrize("endpoint", ["/api/missions/import", "/api/missions/import/draft"])
@pytest.mark.parametrize("filename", ["a\x00\u202e.plan", "a\n.plan", "a\ue000.plan"])
def test_an_import_of_a_file_name_an_operator_cannot_read_is_a_422_on_filename(
    client: httpx.Client, endpoint: str, filename: str
) -> None:
    # It was kept raw as the mission's source ("import:a\u0000\u202e.plan").
    before = _stored(client)
    answer = client.post(endpoint, params={"filename": filename}, content=PAPER.read_bytes())
    assert answer.status_code == 422, answer.text
    problems = answer.json()["problems"]
    assert [(p["item"], p["field"]) for p in problems] == [(None, "filename")]
    assert "unprintable character U+" in problems[0]["reason"]
    assert _stored(client) == before


def test_an_import_with_a_readable_name_and_file_name_keeps_both(client: httpx.Client) -> None:
    answer = client.post(
        "/api/missions/import",
        params={"filename": "field day (2).plan", "name": "Field day, 2nd – ünïcode ok"},
        content=PAPER.read_bytes(),
    )
    assert answer.status_code == 201, answer.text
    record = answer.json()
    assert record["name"] == record["mission"]["name"] == "Field day, 2nd – ünïcode ok"
    assert record["source"] == "import:field day (2).plan"


# ----------------------------------------------------------------------------------------
# Previews whose client went away
# ----------------------------------------------------------------------------------------


def _long_plan_body() -> dict[str, Any]:
    """Within every limit, and tens of seconds to plan: 2,000 items, one leg."""
    home = Home(40.592, -73.999, 3.0)
    items: list[Waypoint | Loiter] = [Loiter.at_enu(home, 0.0, -200.0, 60.0, 45.0)]
    items += [Waypoint.at_enu(home, 60.0 * (k % 2), 40.0 * (k + 1), 60.0) for k in range(1999)]
    data = json.loads(dumps_json(Mission("long to plan", home, tuple(items), MissionSettings())))
    del data["format"], data["version"]
    return data


def _send(port: int, method: str, target: str, body: bytes = b"") -> socket.socket:
    """A request sent whole, its answer not read: a client that is about to give up."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=10.0)
    head = (
        f"{method} {target} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    sock.sendall(head.encode() + body)
    return sock


def test_previews_whose_clients_left_do_not_hold_up_the_next(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    # Each abandoned preview of a large mission used to run to its end in the one
    # planning worker: the page's next preview (and a flight's start) waited behind all.
    config = server_config(tmp_path_factory.mktemp("previews"), preview_workers=1)
    with LiveServer(config) as live, httpx.Client(base_url=live.url, timeout=60.0) as client:
        long_body = _long_plan_body()
        created = client.post("/api/missions", json=long_body)
        assert created.status_code == 201, created.text
        paper = mission_body(PAPER)
        warm = client.post("/api/missions/preview", json=paper, params={"samples": "false"})
        assert warm.status_code == 200, warm.text  # a worker is up
        port = live.config.port
        stored = f"/api/missions/{created.json()['id']}/preview"
        leaving = [_send(port, "GET", stored) for _ in range(2)] + [
            _send(port, "POST", "/api/missions/preview", json.dumps(long_body).encode())
            for _ in range(2)
        ]
        time.sleep(1.5)  # the first is planning, the others wait for the worker
        for sock in leaving:
            sock.close()
        t0 = time.monotonic()
        answer = client.post("/api/missions/preview", json=paper, params={"samples": "false"})
        waited_s = time.monotonic() - t0
        assert answer.status_code == 200, answer.text
        # Four plans of tens of seconds each before; now the one running is stopped,
        # the others are dropped unplanned, and a fresh worker takes this one.
        assert waited_s < 20.0, waited_s


def test_a_plan_whose_client_left_while_it_waited_is_not_made() -> None:
    # In-process pool (workers=0) too: it used to plan without asking is_gone once.
    calls: list[str] = []

    async def gone() -> bool:
        calls.append("asked")
        return True

    pool = PreviewPool(workers=0)
    with contextlib.closing(pool), pytest.raises(PlanningError, match="client went away"):
        asyncio.run(pool.compute(_file_of(mission_body(PAPER)).decode(), 0.1, False, gone))
    assert calls == ["asked"]


# ----------------------------------------------------------------------------------------
# A body that is not JSON
# ----------------------------------------------------------------------------------------

MALFORMED = [
    (b'{"name":', "line 1, column 9 (character 8): Expecting value"),
    (b'{"name": "m",\n  "home": }', "line 2, column 11 (character 24): Expecting value"),
    (b'{"name" "m"}', "line 1, column 9 (character 8): Expecting ':' delimiter"),
    (b"{'name': 'm'}", "line 1, column 2 (character 1): Expecting property name enclosed in"),
]


@pytest.mark.parametrize(("text", "where"), MALFORMED, ids=[m[1][:22] for m in MALFORMED])
@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("POST", "/api/missions"),
        ("POST", "/api/missions/preview"),
        ("PUT", "/api/missions/1?expected_revision=1"),
        ("POST", "/api/flights"),
        ("POST", "/api/campaigns"),
        ("POST", "/api/vehicle/connect"),
    ],
)
def test_a_body_that_is_not_json_is_a_422_on_body_saying_where(
    client: httpx.Client, method: str, path: str, text: bytes, where: str
) -> None:
    # It was {"field": "8", "reason": "8: JSON decode error"}: an offset for a field.
    answer = client.request(
        method, path, content=text, headers={"Content-Type": "application/json"}
    )
    assert answer.status_code == 422, answer.text
    problems = answer.json()["problems"]
    assert [(p["item"], p["field"]) for p in problems] == [(None, "body")]
    assert problems[0]["reason"].startswith(f"body: malformed JSON at {where}"), problems
    assert answer.json()["detail"] == problems[0]["reason"]


# ----------------------------------------------------------------------------------------
# Numbers that are not finite
# ----------------------------------------------------------------------------------------


def _number_queries(schema: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(method, path, name) of every query parameter the API documents as a number."""
    out = []
    for path, operations in schema["paths"].items():
        for method, operation in operations.items():
            for parameter in operation.get("parameters", []):
                types = [parameter["schema"], *parameter["schema"].get("anyOf", [])]
                if parameter["in"] == "query" and any(t.get("type") == "number" for t in types):
                    out.append((method.upper(), path, parameter["name"]))
    return out


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf", "Infinity", "1e400"])
def test_a_number_query_that_is_not_finite_is_refused_as_such(
    client: httpx.Client, value: str
) -> None:
    # "dt_s=nan" was refused as "less than or equal to 5" (NaN fails every bound).
    queries = _number_queries(client.get("/openapi.json").json())
    assert {(m, p, n) for m, p, n in queries} >= {
        ("GET", "/api/missions/{mission_id}/preview", "dt_s"),
        ("POST", "/api/missions/preview", "dt_s"),
    }
    mid = client.get("/api/missions").json()[0]["id"]
    for method, path, name in queries:
        answer = client.request(
            method,
            path.replace("{mission_id}", str(mid)),
            params={name: value},
            json=mission_body(PAPER) if method in ("POST", "PUT") else None,
        )
        assert answer.status_code == 422, (method, path, answer.text)
        problems = answer.json()["problems"]
        assert problems == [
            {
                "item": None,
                "field": f"query.{name}",
                "reason": f"query.{name}: Input should be a finite number",
                "kind": None,
            }
        ], (method, path)


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/api/flights", {"speed": "NaN"}, "speed"),
        ("/api/flights", {"duration_s": "Infinity"}, "duration_s"),
        ("/api/flights", {"wind": {"speed_m_s": "NaN", "from_deg": 0.0}}, "wind.speed_m_s"),
        ("/api/campaigns", {"wind_speeds_m_s": ["NaN"]}, "wind_speeds_m_s.0"),
        ("/api/campaigns", {"field_alts_m": ["-Infinity"]}, "field_alts_m.0"),
    ],
)
def test_a_body_number_that_is_not_finite_is_refused_as_such(
    client: httpx.Client, path: str, body: dict[str, Any], field: str
) -> None:
    # Python's JSON reads NaN and Infinity: the bodies' models say what they are.
    mid = client.get("/api/missions").json()[0]["id"]
    text = json.dumps({"mission_id": mid, **body}).replace('"NaN"', "NaN")
    text = text.replace('"Infinity"', "Infinity").replace('"-Infinity"', "-Infinity")
    answer = client.post(path, content=text, headers={"Content-Type": "application/json"})
    assert answer.status_code == 422, answer.text
    assert answer.json()["problems"][0]["field"] == field
    assert answer.json()["problems"][0]["reason"] == f"{field}: Input should be a finite number"


# ----------------------------------------------------------------------------------------
# What a telemetry client sends
# ----------------------------------------------------------------------------------------


def test_a_telemetry_client_that_sends_binary_or_text_frames_keeps_its_feed(
    live: LiveServer,
) -> None:
    # A binary frame made receive_text() fail: the client was dropped without a close.
    with websockets.sync.client.connect(live.ws_url + "/ws/telemetry") as ws:
        assert json.loads(ws.recv(timeout=10.0))["type"] == "status"
        ws.send(b"\x00\x01 binary")
        ws.send("text")
        ws.send(b"")
        # Status goes out at least once a second: two more prove the feed goes on.
        for _ in range(2):
            assert json.loads(ws.recv(timeout=5.0))["type"] == "status"
        ws.close()
    assert ws.close_code == 1000  # a clean close both ways, the server's answer included
