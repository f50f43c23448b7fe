"""Missions over real HTTP: CRUD, revisions, import/export round trips, 422s, preview."""

from __future__ import annotations

import copy
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from gcs.mission import dumps_json, load_mission, loads_mission
from tests.support.server import DATA, EXAMPLES, LiveServer, mission_body, server_config

#: Written by Mission Planner with a 7.9 deg climb to a loiter: refused on import by the
#: default 7 deg climb limit (test_import_refuses_a_climb_steeper_than_the_limit).
STEEP = "mission_planner.waypoints"
MISSION_FILES = sorted(
    [p for p in EXAMPLES.iterdir() if p.suffix in (".plan", ".waypoints", ".json")]
    + [
        p
        for p in DATA.iterdir()
        if p.suffix in (".plan", ".waypoints", ".json") and p.name != STEEP
    ]
)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    config = server_config(tmp_path_factory.mktemp("missions"), preview_workers=1)
    with LiveServer(config) as live:
        yield live


@pytest.fixture
def client(server: LiveServer) -> Iterator[httpx.Client]:
    with server.client() as c:
        yield c


def _stored_state(client: httpx.Client) -> list[tuple[int, int]]:
    """(id, revision) of every mission: what a failed write must leave unchanged."""
    return [(m["id"], m["revision"]) for m in client.get("/api/missions").json()]


def test_examples_are_loaded_on_first_start(client: httpx.Client) -> None:
    names = {m["name"] for m in client.get("/api/missions").json()}
    assert {"paper_mission", "figure_eight", "simple", "survey_loop"} <= names
    paper = next(m for m in client.get("/api/missions").json() if m["name"] == "paper_mission")
    assert (paper["waypoints"], paper["loiters"], paper["loops"]) == (7, 2, True)
    revisions = client.get(f"/api/missions/{paper['id']}/revisions").json()
    assert revisions[0]["source"] == "example:paper_mission.plan"


def test_crud_and_revision_history(client: httpx.Client) -> None:
    body = mission_body(EXAMPLES / "paper_mission.plan")
    body["name"] = "crud"
    created = client.post("/api/missions", json=body)
    assert created.status_code == 201, created.text
    mission = created.json()
    mid = mission["id"]
    assert mission["revision"] == 1 and mission["mission"] == body

    got = client.get(f"/api/missions/{mid}").json()
    assert got["mission"] == body
    assert any(m["id"] == mid for m in client.get("/api/missions").json())

    changed = copy.deepcopy(body)
    changed["name"] = "crud v2"
    changed["settings"]["cruise_airspeed_m_s"] = 15.0
    updated = client.put(f"/api/missions/{mid}", json=changed, params={"expected_revision": 1})
    assert updated.status_code == 200, updated.text
    assert updated.json()["revision"] == 2
    assert client.get(f"/api/missions/{mid}").json()["mission"] == changed

    stale = client.put(f"/api/missions/{mid}", json=body, params={"expected_revision": 1})
    assert stale.status_code == 409 and "revision 2" in stale.json()["detail"]

    history = client.get(f"/api/missions/{mid}/revisions").json()
    assert [(r["revision"], r["name"]) for r in history] == [(1, "crud"), (2, "crud v2")]
    assert client.get(f"/api/missions/{mid}/revisions/1").json()["mission"] == body

    assert client.delete(f"/api/missions/{mid}").status_code == 204
    assert client.get(f"/api/missions/{mid}").status_code == 404
    assert client.delete(f"/api/missions/{mid}").status_code == 404
    assert all(m["id"] != mid for m in client.get("/api/missions").json())


def test_import_refuses_a_climb_steeper_than_the_limit(client: httpx.Client) -> None:
    r = client.post(
        "/api/missions/import", params={"filename": STEEP}, content=(DATA / STEEP).read_bytes()
    )
    assert r.status_code == 422
    problems = r.json()["problems"]
    assert [(p["item"], p["field"]) for p in problems] == [(3, "altitude_m")]
    assert "7.9 deg, steeper than max_climb_deg 7 deg" in problems[0]["reason"]


def test_a_file_that_cannot_be_flown_opens_as_a_draft_to_fix(client: httpx.Client) -> None:
    before = _stored_state(client)
    text = (DATA / STEEP).read_bytes()
    r = client.post("/api/missions/import/draft", params={"filename": STEEP}, content=text)
    assert r.status_code == 200, r.text
    draft = r.json()
    # The file as written, with what to change; nothing stored.
    assert [(p["item"], p["field"]) for p in draft["problems"]] == [(3, "altitude_m")]
    assert draft["mission"]["name"] == Path(STEEP).stem
    assert _stored_state(client) == before
    # The draft with that item brought down to its neighbours is a mission to plan.
    mission = draft["mission"]
    mission["items"][3]["altitude_m"] = mission["items"][2]["altitude_m"]
    fixed = client.post("/api/missions/preview", json=mission)
    assert fixed.status_code == 200, fixed.text


def test_a_draft_of_a_valid_file_is_what_import_stores(client: httpx.Client) -> None:
    text = (EXAMPLES / "paper_mission.plan").read_text()
    r = client.post("/api/missions/import/draft", params={"filename": "p.plan"}, content=text)
    assert r.status_code == 200 and r.json()["problems"] == []
    stored = client.post("/api/missions/import", params={"filename": "p.plan"}, content=text)
    assert stored.status_code == 201
    assert r.json()["mission"] == stored.json()["mission"]
    client.delete(f"/api/missions/{stored.json()['id']}")


def test_a_file_that_is_no_mission_is_422_as_a_draft_too(client: httpx.Client) -> None:
    # A latitude of 200 deg is a broken file, not a mission to fix.
    plan = json.loads((EXAMPLES / "paper_mission.plan").read_text())
    plan["mission"]["items"][2]["params"][4] = 200.0
    broken = json.dumps(plan).encode()
    r = client.post("/api/missions/import/draft", params={"filename": "b.plan"}, content=broken)
    assert r.status_code == 422, r.text
    assert "latitude_deg 200" in r.json()["problems"][0]["reason"]
    for name, content in (("x.plan", b'{"fileType": "Plan", "mission": 3}'), ("x.plan", b"\xff")):
        r = client.post("/api/missions/import/draft", params={"filename": name}, content=content)
        assert r.status_code == 422, r.text
        assert r.json()["problems"][0]["item"] is None  # the file's, not an item's


def test_a_file_the_api_would_refuse_is_422_as_a_draft_never_500(client: httpx.Client) -> None:
    # An item whose command no MAVLink command has (a uint16): the draft answered 500
    # (the API's model refused the kept item the mission layer had let through).
    plan = json.loads((EXAMPLES / "paper_mission.plan").read_text())
    plan["mission"]["items"][2]["command"] = 70000
    for endpoint in ("/api/missions/import/draft", "/api/missions/import"):
        r = client.post(endpoint, params={"filename": "c.plan"}, content=json.dumps(plan))
        assert r.status_code == 422, r.text
        (problem,) = r.json()["problems"]
        assert (problem["item"], problem["field"]) == (2, "command")
        assert "command 70000 is not a MAVLink command (0 to 65535)" in problem["reason"]
    # A ComplexItem of QGroundControl's with a type name longer than a label may be.
    plan = json.loads((EXAMPLES / "paper_mission.plan").read_text())
    plan["mission"]["items"].insert(1, {"type": "ComplexItem", "complexItemType": "s" * 500})
    r = client.post(
        "/api/missions/import/draft", params={"filename": "s.plan"}, content=json.dumps(plan)
    )
    assert r.status_code == 200, r.text
    (kept,) = r.json()["mission"]["kept"]["items"]
    assert kept["label"].startswith("ComplexItem (sss") and len(kept["label"]) <= 200


@pytest.mark.parametrize("path", MISSION_FILES, ids=lambda p: p.name)
def test_import_export_round_trips(client: httpx.Client, path: Path) -> None:
    original = load_mission(path)
    imported = client.post(
        "/api/missions/import", params={"filename": path.name}, content=path.read_bytes()
    )
    assert imported.status_code == 201, imported.text
    mid = imported.json()["id"]
    assert imported.json()["name"] == original.name
    assert client.get(f"/api/missions/{mid}/revisions").json()[0]["source"] == (
        f"import:{path.name}"
    )
    # The project's JSON keeps everything: exported, it reads back as the same mission.
    exported = client.get(f"/api/missions/{mid}/export", params={"format": "json"})
    assert exported.status_code == 200
    assert 'filename="' in exported.headers["content-disposition"]
    assert loads_mission(exported.text, "m.json") == original
    for fmt, suffix in (("plan", ".plan"), ("waypoints", ".waypoints")):
        text = client.get(f"/api/missions/{mid}/export", params={"format": fmt}).text
        again = client.post(
            "/api/missions/import", params={"filename": f"again{suffix}"}, content=text
        )
        assert again.status_code == 201, (fmt, again.text)
        # Written again in the same format, the text is the same: nothing drifts.
        text2 = client.get(
            f"/api/missions/{again.json()['id']}/export", params={"format": fmt}
        ).text
        assert text2 == text, fmt
        assert loads_mission(text, f"m{suffix}").items.__len__() == len(original.items)


def test_import_takes_a_name_and_reads_format_from_content(client: httpx.Client) -> None:
    text = (EXAMPLES / "simple.waypoints").read_text()
    r = client.post("/api/missions/import", params={"name": "field A"}, content=text)
    assert r.status_code == 201, r.text
    assert r.json()["name"] == "field A" and r.json()["loiters"] == 2


def test_export_of_an_old_revision(client: httpx.Client) -> None:
    body = mission_body(EXAMPLES / "figure_eight.json")
    mid = client.post("/api/missions", json=body).json()["id"]
    body2 = copy.deepcopy(body)
    body2["items"][0]["radius_m"] = 60.0
    assert (
        client.put(f"/api/missions/{mid}", json=body2, params={"expected_revision": 1}).status_code
        == 200
    )
    old = client.get(f"/api/missions/{mid}/export", params={"format": "json", "revision": 1})
    assert loads_mission(old.text, "m.json").items[0].radius_m == 50.0
    new = client.get(f"/api/missions/{mid}/export", params={"format": "json"})
    assert loads_mission(new.text, "m.json").items[0].radius_m == 60.0


def _bad_bodies() -> list[tuple[str, Any, int | None, str, str]]:
    """(case, body, item, field, words in the reason) of missions that must be refused."""
    good = mission_body(EXAMPLES / "paper_mission.plan")
    cases = []
    small = copy.deepcopy(good)
    small["items"][0]["radius_m"] = 5.0
    cases.append(("radius below the bank limit", small, 0, "radius_m", "radius"))
    wrong_type = copy.deepcopy(good)
    wrong_type["items"][3]["altitude_m"] = "high"
    cases.append(("altitude not a number", wrong_type, 3, "altitude_m", "number"))
    unknown = copy.deepcopy(good)
    unknown["items"][2]["radius"] = 40.0
    cases.append(("unknown key", unknown, 2, "radius", "not permitted"))
    far = copy.deepcopy(good)
    far["items"][4]["latitude_deg"] = 95.0
    cases.append(("latitude out of range", far, 4, "latitude_deg", "90"))
    bad_kind = copy.deepcopy(good)
    bad_kind["items"][1]["kind"] = "spiral"
    cases.append(("unknown kind", bad_kind, 1, "body", "tag"))
    bad_loop = copy.deepcopy(good)
    bad_loop["settings"]["loop_to"] = 42
    cases.append(("loop to a missing item", bad_loop, None, "settings.loop_to", "loop"))
    calm = copy.deepcopy(good)
    calm["settings"]["plan_wind_m_s"] = -2.0
    cases.append(("negative wind planned for", calm, None, "settings.plan_wind_m_s", "outside"))
    windy = copy.deepcopy(good)
    windy["settings"]["plan_wind_m_s"] = 8.0  # the 45 m loiters need 70.5 m in 8 m/s
    cases.append(
        ("turns too tight for the wind", windy, None, "settings.kappa_max", "8 m/s of wind")
    )
    return cases


@pytest.mark.parametrize(
    ("case", "body", "item", "field", "words"), _bad_bodies(), ids=[c[0] for c in _bad_bodies()]
)
def test_bad_mission_is_422_naming_item_and_reason_and_nothing_is_saved(
    client: httpx.Client, case: str, body: Any, item: int | None, field: str, words: str
) -> None:
    before = _stored_state(client)
    some = before[0][0]
    for response in (
        client.post("/api/missions", json=body),
        client.put(f"/api/missions/{some}", json=body),
        client.post("/api/missions/preview", json=body),
    ):
        assert response.status_code == 422, (case, response.text)
        answer = response.json()
        assert isinstance(answer["detail"], str) and answer["detail"]
        first = answer["problems"][0]
        assert first["item"] == item, (case, answer)
        assert first["field"] == field, (case, answer)
        assert words.lower() in first["reason"].lower(), (case, answer)
    assert _stored_state(client) == before


def test_bad_import_is_422_and_nothing_is_saved(client: httpx.Client) -> None:
    before = _stored_state(client)
    plan = (EXAMPLES / "paper_mission.plan").read_text()
    # (An unknown command is kept, not refused: tests/test_mission_kept.py.)
    broken = plan.replace('"frame": 3', '"frame": 10', 1)
    r = client.post("/api/missions/import", params={"filename": "x.plan"}, content=broken)
    assert r.status_code == 422
    problem = r.json()["problems"][0]
    assert problem["item"] is not None and "frame 10" in problem["reason"]
    r = client.post("/api/missions/import", params={"filename": "x.plan"}, content=b"\xff\xfe{")
    assert r.status_code == 422 and r.json()["problems"][0]["field"] == "file"
    r = client.post("/api/missions/import", params={"filename": "x.kml"}, content="<kml/>")
    assert r.status_code == 422 and "unknown mission format" in r.json()["detail"]
    # A file passes the same edge bounds as a JSON body (1e16 m is not an altitude).
    absurd = mission_body(EXAMPLES / "paper_mission.plan")
    absurd["items"][3]["altitude_m"] = -2.2e16
    text = json.dumps({"format": "gcs-mission", "version": 1, **absurd})
    r = client.post("/api/missions/import", params={"filename": "x.json"}, content=text)
    assert r.status_code == 422, r.text
    assert (r.json()["problems"][0]["item"], r.json()["problems"][0]["field"]) == (3, "altitude_m")
    assert _stored_state(client) == before


def test_preview_is_complete_repeatable_and_writes_nothing(
    server: LiveServer, client: httpx.Client
) -> None:
    """What an edit gets back. How long it takes (a fraction of a second, planning about
    20 ms) is the server benchmark's figure (`gcs bench server`, "preview")."""
    data_dir = server.config.data_dir
    files_before = {p: p.stat().st_mtime_ns for p in data_dir.rglob("*") if p.is_file()}
    body = mission_body(EXAMPLES / "paper_mission.plan")
    first = client.post("/api/missions/preview", json=body, params={"dt_s": 0.1})
    assert first.status_code == 200, first.text
    # Again, with the solver's caches warm: the same trajectory.
    r = client.post("/api/missions/preview", json=body, params={"dt_s": 0.1})
    assert r.status_code == 200, r.text
    preview = r.json()
    assert preview["samples"] == first.json()["samples"]
    report = preview["report"]
    assert report["mission"] == "paper_mission" and len(report["legs"]) == 4
    assert {leg["kind"] for leg in report["legs"]} == {"loiter", "bernstein"}
    assert preview["violations"] == report["violations"]
    samples = preview["samples"]
    n = len(samples["t"])
    assert n > 100 and all(len(samples[k]) == n for k in ("p", "v", "a", "j", "kappa", "leg"))
    assert len(samples["p"][0]) == 3
    assert samples["t"][1] - samples["t"][0] == pytest.approx(0.1)
    # A stored mission previews the same way, and without samples when asked.
    paper = next(m for m in client.get("/api/missions").json() if m["name"] == "paper_mission")
    lean = client.get(f"/api/missions/{paper['id']}/preview", params={"samples": False}).json()
    assert lean["samples"] is None
    assert [leg["length_m"] for leg in lean["report"]["legs"]] == [
        leg["length_m"] for leg in report["legs"]
    ]
    files_after = {p: p.stat().st_mtime_ns for p in data_dir.rglob("*") if p.is_file()}
    assert files_after == files_before


def test_preview_sends_only_the_sample_arrays_asked_for(client: httpx.Client) -> None:
    body = mission_body(EXAMPLES / "paper_mission.plan")
    full = client.post("/api/missions/preview", json=body, params={"dt_s": 0.5}).json()
    r = client.post("/api/missions/preview", json=body, params={"dt_s": 0.5, "fields": "p,kappa"})
    assert r.status_code == 200, r.text
    lean = r.json()
    assert set(lean["samples"]) == set(full["samples"]) - {"t", "v", "a", "j"}
    for key in ("p", "kappa", "leg", "kind", "home", "waypoints"):
        assert lean["samples"][key] == full["samples"][key], key
    bad = client.post("/api/missions/preview", json=body, params={"fields": "p,speed"})
    assert bad.status_code == 422
    assert "fields" in json.dumps(bad.json())


def test_preview_reports_violations(client: httpx.Client) -> None:
    body = mission_body(EXAMPLES / "paper_mission.plan")
    body["settings"]["kappa_max"] = 0.002  # far tighter than the waypoints allow
    r = client.post("/api/missions/preview", json=body, params={"samples": False})
    assert r.status_code == 200, r.text
    assert r.json()["violations"] == [{"leg": 1, "kind": "kappa"}, {"leg": 3, "kind": "kappa"}]


def test_the_wind_a_mission_is_planned_for_is_kept_and_shows_in_the_preview(
    client: httpx.Client,
) -> None:
    body = mission_body(EXAMPLES / "paper_mission.plan")
    assert "plan_wind_m_s" not in body["settings"]  # still air: left out, as before
    body["settings"]["plan_wind_m_s"] = 3.0  # the 45 m loiters fly up to 3.6 m/s
    mid = client.post("/api/missions", json=body).json()["id"]
    assert client.get(f"/api/missions/{mid}").json()["mission"]["settings"]["plan_wind_m_s"] == 3.0
    for fmt, suffix in (("plan", ".plan"), ("json", ".json")):
        text = client.get(f"/api/missions/{mid}/export", params={"format": fmt}).text
        assert loads_mission(text, f"m{suffix}").settings.plan_wind_m_s == 3.0, fmt
    r = client.post("/api/missions/preview", json=body, params={"samples": False})
    assert r.status_code == 200, r.text
    report = r.json()["report"]
    assert report["plan_wind_m_s"] == 3.0
    # The first loiter's bank downwind at 17 m/s over the ground, not 24 deg at cruise.
    assert report["legs"][0]["max_bank_deg"] == pytest.approx(33.2, abs=0.1)
    assert r.json()["violations"] == []


def test_unknown_ids_are_404(client: httpx.Client) -> None:
    for path in (
        "/api/missions/99999",
        "/api/missions/99999/revisions",
        "/api/missions/99999/export",
        "/api/missions/99999/preview",
        "/api/missions/1/revisions/999",
    ):
        r = client.get(path)
        assert r.status_code == 404, path
        assert "no such" in r.json()["detail"]


def test_mission_json_written_by_the_api_is_the_project_format(client: httpx.Client) -> None:
    mission = load_mission(EXAMPLES / "survey_loop.plan")
    r = client.post(
        "/api/missions/import", params={"filename": "survey.json"}, content=dumps_json(mission)
    )
    text = client.get(f"/api/missions/{r.json()['id']}/export", params={"format": "json"}).text
    assert text == dumps_json(mission)
