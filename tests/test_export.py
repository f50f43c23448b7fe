"""GeoJSON and KML exports: the structure their specifications require, read back by a
reader (json / xml.etree) with coordinates where the mission is."""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcs.cli import main
from gcs.core.geodesy import enu_from_geodetic, geodetic_from_enu
from gcs.core.resources import resolve_mission
from gcs.mission import Home, Mission, dumps_plan, load_mission, loads_plan
from gcs.mission.export import Path3D, geojson, kml
from tests.support.missions import HOME, enu_mission
from tests.support.server import LiveServer, fake_runner, server_config
from tests.support.wait import wait_until
from tests.test_mission_kept import qgc_plane_plan

KML_NS = {"k": "http://www.opengis.net/kml/2.2"}
GEOMETRIES = {"Point", "LineString", "Polygon"}


def _position_ok(p: Any, home: tuple[float, float]) -> None:
    assert isinstance(p, list) and len(p) in (2, 3), p
    assert all(isinstance(v, int | float) and math.isfinite(v) for v in p)
    lon, lat = p[0], p[1]
    assert -180 <= lon <= 180 and -90 <= lat <= 90
    # Within 5 km of home: the coordinates are the mission's, in lon, lat order.
    assert abs(lat - home[1]) < 0.05 and abs(lon - home[0]) < 0.06, (p, home)


def _ring_area(ring: list[list[float]]) -> float:
    return 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in pairwise(ring))


def check_geojson(text: str) -> dict[str, Any]:
    """RFC 7946's structure: a FeatureCollection of Features with valid geometries."""
    doc = json.loads(text)
    assert doc["type"] == "FeatureCollection" and "crs" not in doc  # RFC 7946: WGS 84 only
    home = tuple(doc["properties"]["home"][:2])
    assert isinstance(doc["features"], list) and doc["features"]
    for feature in doc["features"]:
        assert feature["type"] == "Feature"
        assert isinstance(feature["properties"], dict)
        geometry = feature["geometry"]
        assert geometry["type"] in GEOMETRIES
        coords = geometry["coordinates"]
        if geometry["type"] == "Point":
            _position_ok(coords, home)
        elif geometry["type"] == "LineString":
            assert len(coords) >= 2
            for p in coords:
                _position_ok(p, home)
        else:
            for ring in coords:
                assert len(ring) >= 4 and ring[0] == ring[-1]  # a closed linear ring
                for p in ring:
                    _position_ok(p, home)
            assert _ring_area(coords[0]) > 0  # exterior ring counter-clockwise
    return doc


def check_kml(text: str) -> list[ET.Element]:
    root = ET.fromstring(text)
    assert root.tag == "{http://www.opengis.net/kml/2.2}kml"
    placemarks = root.findall("k:Document/k:Placemark", KML_NS)
    for placemark in placemarks:
        assert placemark.find("k:name", KML_NS) is not None
        coordinates = placemark.findall(".//k:coordinates", KML_NS)
        assert len(coordinates) == 1
        for tuple_text in (coordinates[0].text or "").split():
            lon, lat, *alt = (float(v) for v in tuple_text.split(","))
            assert -180 <= lon <= 180 and -90 <= lat <= 90 and len(alt) <= 1
    return placemarks


def _roles(doc: dict[str, Any]) -> list[str]:
    return [f["properties"]["role"] for f in doc["features"]]


def test_mission_with_fence_rally_and_paths() -> None:
    mission = loads_plan(json.dumps(qgc_plane_plan()))
    circle = np.column_stack(
        [100 * np.cos(np.linspace(0, 6, 50)), 100 * np.sin(np.linspace(0, 6, 50)), np.full(50, 50)]
    )
    paths = [Path3D("planned", "planned", circle), Path3D("flight 1", "flown", circle + 2.0)]
    doc = check_geojson(geojson(mission, paths))
    roles = _roles(doc)
    assert roles.count("item") == len(mission.items)
    assert roles.count("loiter circle") == 2
    assert roles.count("geofence") == 2 and roles.count("rally point") == 2
    assert roles.count("route") == 1 and "planned" in roles and "flown" in roles
    fence = [f for f in doc["features"] if f["properties"]["role"] == "geofence"]
    assert {f["properties"]["inclusion"] for f in fence} == {True, False}
    rally = [f["geometry"]["coordinates"] for f in doc["features"] if "rally" in str(f)]
    assert rally[0] == [-73.9995, 40.593, 30.0]
    # The first item's point is the loiter centre of the file, altitude AMSL = home + 50 m.
    first = doc["features"][0]["geometry"]["coordinates"]
    assert first == pytest.approx([-73.9990, 40.5890, 53.0], abs=1e-6)
    placemarks = check_kml(kml(mission, paths))
    assert len(placemarks) == len(doc["features"])


def test_cli_export_with_a_flown_track(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "flight.csv"
    args = ["fly", "simple", "--vehicle", "pointmass", "--duration", "15", "--log", str(log)]
    assert main([*args, "--json"]) == 0
    capsys.readouterr()
    out = tmp_path / "simple.geojson"
    assert main(["export", "simple", "--track", str(log), "-o", str(out)]) == 0
    doc = check_geojson(out.read_text())
    flown = [f for f in doc["features"] if f["properties"]["role"] == "flown"]
    assert len(flown) == 1 and len(flown[0]["geometry"]["coordinates"]) > 100
    assert _roles(doc).count("planned") == 2  # the planned lap and the reference flown
    assert main(["export", "simple", "--format", "kml", "--track", str(log)]) == 0
    assert len(check_kml(capsys.readouterr().out)) == len(doc["features"])
    assert main(["export", "simple", "--track", str(tmp_path / "nope.csv")]) == 2


def test_server_exports_a_mission_and_a_flight(tmp_path: Path) -> None:
    config = server_config(tmp_path)
    with LiveServer(config, runner_factory=fake_runner()) as live, live.client() as http:
        missions = http.get("/api/missions").json()
        paper = next(m for m in missions if m["name"] == "paper_mission")
        r = http.get(f"/api/missions/{paper['id']}/export", params={"format": "geojson"})
        assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
        assert "planned" in _roles(check_geojson(r.text))
        r = http.get(f"/api/missions/{paper['id']}/export", params={"format": "kml"})
        assert r.status_code == 200 and check_kml(r.text)
        flight = http.post("/api/flights", json={"mission_id": paper["id"], "duration_s": 20})
        assert flight.status_code in (200, 201), flight.text
        fid = flight.json()["id"]
        wait_until(
            lambda: http.get(f"/api/flights/{fid}").json()["ended_at"] is not None,
            120.0,
            "the flight to end",
        )
        r = http.get(f"/api/flights/{fid}/export", params={"format": "geojson"})
        assert r.status_code == 200, r.text
        doc = check_geojson(r.text)
        assert "flown" in _roles(doc)
        r = http.get(f"/api/flights/{fid}/export", params={"format": "kml"})
        assert check_kml(r.text)
        assert http.get("/api/flights/999999/export").status_code == 404


def test_every_example_exports() -> None:
    for name in ("paper_mission", "survey_loop", "figure_eight", "simple"):
        mission = load_mission(resolve_mission(name))
        check_geojson(geojson(mission))
        check_kml(kml(mission))


def _flown(doc: dict[str, Any]) -> list[list[float]]:
    (flown,) = [f for f in doc["features"] if f["properties"]["role"] == "flown"]
    return flown["geometry"]["coordinates"]


def test_a_track_is_drawn_from_the_home_its_log_records(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "high.csv"
    fly = ["fly", "simple", "--vehicle", "pointmass", "--duration", "3", "--log", str(log)]
    assert main([*fly, "--field-alt", "4500", "--json"]) == 0
    mission = load_mission(resolve_mission("simple"))
    out = tmp_path / "high.geojson"
    capsys.readouterr()
    assert main(["export", "simple", "--track", str(log), "-o", str(out)]) == 0
    assert "no home recorded" not in capsys.readouterr().err
    altitudes = [p[2] for p in _flown(json.loads(out.read_text()))]
    # Flown 4500 m above the sea, not at the mission's own field altitude.
    assert mission.home.altitude_amsl_m < 1000 and min(altitudes) > 4500

    # The same log, recorded as flown on the other side of the world.
    meta_path = log.with_suffix(".meta.json")
    meta = json.loads(meta_path.read_text())
    meta["home"] = {"latitude_deg": -16.8, "longitude_deg": 179.9, "altitude_amsl_m": 5.0}
    meta_path.write_text(json.dumps(meta))
    assert main(["export", "simple", "--track", str(log), "-o", str(out)]) == 0
    flown = _flown(json.loads(out.read_text()))
    assert all(abs(p[1] + 16.8) < 0.05 and abs(p[0] - 179.9) < 0.06 for p in flown)

    # Without its metadata: at the mission's home, and said so.
    meta_path.unlink()
    capsys.readouterr()
    assert main(["export", "simple", "--track", str(log), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "--track" in err and "no home recorded" in err and "high.meta.json" in err
    flown = _flown(json.loads(out.read_text()))
    assert abs(flown[0][1] - mission.home.latitude_deg) < 0.05
    assert min(p[2] for p in flown) < 1000


#: Where the international date line runs over Fiji's Taveuni.
TAVEUNI = Home(latitude_deg=-16.8, longitude_deg=179.997, altitude_amsl_m=5.0)


def _antimeridian_mission() -> Mission:
    """The racetrack of tests.support.missions moved to TAVEUNI: its east loiter is 600 m
    east, past 180 degrees."""
    mission = enu_mission(
        [
            ("loiter", 0, 0, 50, 60, True, 1),
            ("wp", 300, 50, 50),
            ("loiter", 600, 0, 50, 60, True, 1),
            ("wp", 300, -80, 50),
        ],
        name="anti",
        loop_to=0,
    )
    items = []
    for item in mission.items:
        e, n, u = enu_from_geodetic(HOME, item.latitude_deg, item.longitude_deg, 0.0)
        lat, lon, _ = geodetic_from_enu(TAVEUNI, e, n, u)
        items.append(dataclasses.replace(item, latitude_deg=float(lat), longitude_deg=float(lon)))
    return dataclasses.replace(mission, home=TAVEUNI, items=tuple(items))


def test_lines_are_cut_at_the_antimeridian(tmp_path: Path) -> None:
    path = tmp_path / "anti.plan"
    path.write_text(dumps_plan(_antimeridian_mission()))
    out = tmp_path / "anti.geojson"
    assert main(["export", str(path), "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    lines = {f["properties"]["role"]: f["geometry"] for f in doc["features"]}
    assert lines["route"]["type"] == "MultiLineString"
    assert lines["planned"]["type"] == "MultiLineString"
    for geometry in (lines["route"], lines["planned"]):
        parts = geometry["coordinates"]
        assert len(parts) >= 2 and all(len(part) >= 2 for part in parts)
        for part in parts:
            # Each part stays on one side; no step jumps around the world.
            assert all(abs(b[0] - a[0]) < 1.0 for a, b in pairwise(part)), part
            assert all(len(p) == 3 and abs(p[1] + 16.8) < 0.01 for p in part)
        for a, b in pairwise(parts):
            # One part ends on the antimeridian where the next begins, at the same place.
            assert abs(a[-1][0]) == 180.0 and b[0][0] == -a[-1][0]
            assert a[-1][1:] == pytest.approx(b[0][1:])
    # The east loiter's ring is whole, east of 180 (its longitudes negative).
    rings = [f for f in doc["features"] if f["properties"]["role"] == "loiter circle"]
    assert [r["geometry"]["type"] for r in rings] == ["Polygon", "Polygon"]
    # KML draws a LineString's step the short way: kept whole.
    kml_text = kml(loads_plan(path.read_text()))
    assert "MultiGeometry" not in kml_text and "<LineString>" in kml_text


def test_a_line_is_cut_where_it_crosses() -> None:
    from gcs.mission.export import _cut_at_antimeridian

    east = [[179.0, 0.0, 10.0], [-179.0, 2.0, 30.0], [-178.0, 2.0, 30.0]]
    assert _cut_at_antimeridian(east) == [
        [[179.0, 0.0, 10.0], [180.0, 1.0, 20.0]],
        [[-180.0, 1.0, 20.0], [-179.0, 2.0, 30.0], [-178.0, 2.0, 30.0]],
    ]
    west = [[-179.5, 0.0, 0.0], [179.5, 1.0, 0.0]]
    assert _cut_at_antimeridian(west) == [
        [[-179.5, 0.0, 0.0], [-180.0, 0.5, 0.0]],
        [[180.0, 0.5, 0.0], [179.5, 1.0, 0.0]],
    ]
    on_it = [[180.0, 0.0, 0.0], [-179.0, 0.0, 0.0], [-178.0, 0.0, 0.0]]
    assert _cut_at_antimeridian(on_it) == [[[-180.0, 0.0, 0.0], *on_it[1:]]]
    plain = [[10.0, 0.0, 0.0], [11.0, 1.0, 0.0]]
    assert _cut_at_antimeridian(plain) == [plain]


def _unwrapped_area(ring: list[list[float]], about_deg: float) -> float:
    """The ring's signed area in degrees squared, its longitudes taken about one meridian
    (so that two halves of one ring add up to the whole)."""
    lons = [(p[0] - about_deg + 180.0) % 360.0 - 180.0 for p in ring]
    return 0.5 * sum(
        x0 * y1 - x1 * y0
        for (x0, y0), (x1, y1) in pairwise(zip(lons, [p[1] for p in ring], strict=True))
    )


def test_a_loiter_ring_across_the_antimeridian_is_cut_there() -> None:
    # The racetrack moved west until its east loiter's centre is on the antimeridian.
    mission = _antimeridian_mission()
    east = mission.items[2]
    shift = 180.0 - east.longitude_deg
    moved = tuple(
        dataclasses.replace(
            item, longitude_deg=(item.longitude_deg + shift + 180.0) % 360.0 - 180.0
        )
        for item in mission.items
    )
    home = dataclasses.replace(
        mission.home, longitude_deg=(mission.home.longitude_deg + shift + 180.0) % 360.0 - 180.0
    )
    straddling = dataclasses.replace(mission, items=moved, home=home)
    whole = json.loads(geojson(mission))
    doc = json.loads(geojson(straddling))
    rings = [f["geometry"] for f in doc["features"] if f["properties"]["role"] == "loiter circle"]
    assert [r["type"] for r in rings] == ["Polygon", "MultiPolygon"]
    halves = [polygon[0] for polygon in rings[1]["coordinates"]]
    assert len(halves) == 2
    for ring in halves:
        assert ring[0] == ring[-1] and len(ring) >= 4
        # Each half on one side, closed along the meridian, none stepping round the world.
        assert all(abs(b[0] - a[0]) < 1.0 for a, b in pairwise(ring)), ring
        assert {abs(p[0]) for p in ring if abs(abs(p[0]) - 180.0) < 1e-9} == {180.0}
        assert _unwrapped_area(ring, 180.0) > 0  # counter-clockwise, as RFC 7946 asks
    assert {math.copysign(1.0, ring[1][0]) for ring in halves} == {1.0, -1.0}
    # The halves are the whole ring, cut: their areas add up to the uncut ring's.
    (uncut,) = [
        f["geometry"]["coordinates"][0]
        for f in whole["features"]
        if f["properties"]["role"] == "loiter circle"
    ][1:]
    assert sum(_unwrapped_area(r, 180.0) for r in halves) == pytest.approx(
        _unwrapped_area(uncut, uncut[0][0]), rel=1e-6
    )
