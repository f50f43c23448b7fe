"""What the server serves from the one source of each thing: the vehicle kinds of the
registry, the mission settings' defaults of :class:`gcs.mission.MissionSettings` and g."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from gcs.core.units import G_M_S2
from gcs.mission import MissionSettings
from gcs.vehicle.registry import KINDS
from tests.support.server import EXAMPLES, LiveServer, mission_body, server_config


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    with LiveServer(server_config(tmp_path_factory.mktemp("registry"))) as live:
        yield live


@pytest.fixture
def client(server: LiveServer) -> Iterator[httpx.Client]:
    with server.client() as c:
        yield c


def _schema(client: httpx.Client, name: str) -> dict[str, Any]:
    return client.get("/openapi.json").json()["components"]["schemas"][name]


def test_the_backends_are_exactly_the_registrys_kinds(client: httpx.Client) -> None:
    backends = client.get("/api/vehicle/backends").json()
    assert backends == [
        {
            "id": k.name,
            "label": k.label,
            "simulated": k.simulated,
            "description": k.description,
            "needs_connection": k.needs_connection,
            "example": k.example,
        }
        for k in KINDS
    ]
    # The connect request's schema lists the same names.
    backend = _schema(client, "ConnectRequest")["properties"]["backend"]
    assert backend["enum"] == [k.name for k in KINDS]


def test_each_simulated_kind_connects_and_reports_its_kind(client: httpx.Client) -> None:
    for kind in (k for k in KINDS if k.simulated):
        r = client.post("/api/vehicle/connect", json={"backend": kind.name})
        assert r.status_code == 200, r.text
        status = r.json()
        assert (status["spec"], status["backend"]) == (kind.name, kind.name)
        assert status["simulated"] is True and status["connected"] is True
    client.post("/api/vehicle/connect", json={"backend": "pointmass"})


@pytest.mark.parametrize("backend", ["submarine", "", "JSBSIM", 5, None])
def test_an_unknown_backend_is_the_same_422_as_ever(client: httpx.Client, backend: Any) -> None:
    before = client.get("/api/vehicle/status").json()["spec"]
    r = client.post("/api/vehicle/connect", json={"backend": backend})
    assert r.status_code == 422
    problem = r.json()["problems"][0]
    assert problem["field"] == "backend" and problem["item"] is None
    if isinstance(backend, str):
        expected = ", ".join(repr(k.name) for k in KINDS[:-1]) + f" or {KINDS[-1].name!r}"
        assert problem["reason"] == f"backend: Input should be {expected}"
    assert client.get("/api/vehicle/status").json()["spec"] == before


def test_server_info_serves_the_settings_defaults_and_g(client: httpx.Client) -> None:
    info = client.get("/api/server").json()
    defaults = dataclasses.asdict(MissionSettings())
    # A mission names no airframe by default, and a setting that is None is not served;
    # nor is still air (plan_wind_m_s 0), so that missions are served as before it was.
    assert defaults.pop("airframe") is None
    assert defaults.pop("plan_wind_m_s") == 0.0
    assert info["settings_defaults"] == defaults
    assert info["gravity_m_s2"] == G_M_S2


def test_the_settings_schema_shows_the_mission_models_defaults(client: httpx.Client) -> None:
    properties = _schema(client, "SettingsModel")["properties"]
    defaults = dataclasses.asdict(MissionSettings())
    assert set(properties) == set(defaults)
    # (A null default is left out of the schema: it reads as null.)
    assert {name: p.get("default") for name, p in properties.items()} == defaults


def test_a_mission_sent_without_settings_is_stored_with_the_defaults(
    client: httpx.Client,
) -> None:
    body = mission_body(EXAMPLES / "simple.waypoints")
    body.pop("settings")
    body["name"] = "no settings"
    created = client.post("/api/missions", json=body)
    assert created.status_code == 201, created.text
    defaults = dataclasses.asdict(MissionSettings())
    assert defaults.pop("airframe") is None  # not served when the mission names none
    assert defaults.pop("plan_wind_m_s") == 0.0  # nor still air
    assert created.json()["mission"]["settings"] == defaults
