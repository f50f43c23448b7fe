"""GeoJSON (RFC 7946) and KML 2.2 of a mission, its planned path and flown tracks.

For a GIS, Google Earth, or to line a flight up with the aircraft's own log: the
mission's items (points, loiter circles as rings), the route through them, the
geofence and rally points kept from its ``.plan``, and any number of paths given in
the world frame (ENU metres around home, DESIGN 2): the planned reference, each flown
track. Coordinates are longitude, latitude (degrees, WGS 84) and altitude above mean
sea level (m), as both formats want.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

from gcs.core.geodesy import enu_from_geodetic, geodetic_from_enu

from .model import Home, Loiter, Mission

__all__ = ["Path3D", "geojson", "kml"]

#: Vertices of a loiter circle drawn as a ring.
CIRCLE_VERTICES = 72
#: Points of a path kept at most (a 100 Hz log of an hour is 360,000): evenly thinned.
MAX_PATH_POINTS = 20_000


@dataclass(frozen=True)
class Path3D:
    """A path to export: ``enu_m`` of shape (N, 3), world frame; ``kind`` is ``planned``
    or ``flown``; ``name`` is shown. ``home`` is the origin of ``enu_m`` when it is not
    the mission's: a flight flown from another field (``--field-alt``) or place records
    its own in its log's metadata."""

    name: str
    kind: str
    enu_m: np.ndarray
    home: Home | None = None


def _thin(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) <= MAX_PATH_POINTS:
        return points
    keep = np.unique(np.linspace(0, len(points) - 1, MAX_PATH_POINTS).round().astype(int))
    return points[keep]


def _lon_lat_alt(
    mission: Mission, enu_m: np.ndarray, home: Home | None = None
) -> list[list[float]]:
    origin = mission.home if home is None else home
    lat, lon, alt = geodetic_from_enu(origin, enu_m[:, 0], enu_m[:, 1], enu_m[:, 2])
    return [
        [round(float(a), 8), round(float(b), 8), round(float(c), 3)]
        for a, b, c in zip(np.atleast_1d(lon), np.atleast_1d(lat), np.atleast_1d(alt), strict=True)
    ]


def _circle(center_enu: np.ndarray, radius_m: float) -> np.ndarray:
    """A closed ring, counter-clockwise seen from above (RFC 7946's right-hand rule)."""
    angle = np.linspace(0.0, 2.0 * math.pi, CIRCLE_VERTICES + 1)
    ring = np.column_stack(
        [
            center_enu[0] + radius_m * np.cos(angle),
            center_enu[1] + radius_m * np.sin(angle),
            np.full(angle.shape, center_enu[2]),
        ]
    )
    ring[-1] = ring[0]
    return ring


def _features(mission: Mission, paths: Sequence[Path3D]) -> list[dict[str, Any]]:
    """The GeoJSON features; KML is written from the same list."""
    features: list[dict[str, Any]] = []
    positions = mission.enu_positions()
    for index, item in enumerate(mission.items):
        (coords,) = _lon_lat_alt(mission, positions[index : index + 1])
        props: dict[str, Any] = {
            "role": "item",
            "index": index,
            "kind": item.kind,
            "altitude_m": float(item.altitude_m),
            "altitude_frame": str(item.altitude_frame),
        }
        if isinstance(item, Loiter):
            props.update(radius_m=float(item.radius_m), clockwise=item.clockwise)
        features.append(_feature({"type": "Point", "coordinates": coords}, props))
        if isinstance(item, Loiter):
            ring = _lon_lat_alt(mission, _circle(positions[index], float(item.radius_m)))
            features.append(
                _feature(
                    {"type": "Polygon", "coordinates": [ring]},
                    {"role": "loiter circle", "index": index, "radius_m": float(item.radius_m)},
                )
            )
    if len(positions) >= 2:
        order = [i for i, _ in mission.flight_order()]
        order.append(mission.flight_order()[-1][1])
        route = _lon_lat_alt(mission, positions[order])
        features.append(_feature({"type": "LineString", "coordinates": route}, {"role": "route"}))
    features += _kept_features(mission)
    for path in paths:
        points = _thin(path.enu_m)
        if len(points) >= 2:
            features.append(
                _feature(
                    {
                        "type": "LineString",
                        "coordinates": _lon_lat_alt(mission, points, path.home),
                    },
                    {"role": path.kind, "name": path.name},
                )
            )
    return features


def _kept_features(mission: Mission) -> list[dict[str, Any]]:
    """The ``.plan``'s geofence (polygons, circles) and rally points, as QGC wrote them."""
    out: list[dict[str, Any]] = []
    fence = json.loads(mission.kept.geofence) if mission.kept.geofence else {}
    for polygon in fence.get("polygons", []) or []:
        vertices = [[float(p[1]), float(p[0])] for p in polygon.get("polygon", [])]
        if len(vertices) >= 3:
            ring = [*vertices, vertices[0]]
            if _signed_area(ring) < 0:  # RFC 7946: exterior rings counter-clockwise
                ring.reverse()
            out.append(
                _feature(
                    {"type": "Polygon", "coordinates": [ring]},
                    {"role": "geofence", "inclusion": bool(polygon.get("inclusion", True))},
                )
            )
    for circle in fence.get("circles", []) or []:
        spec = circle.get("circle", {})
        lat, lon = (float(v) for v in spec.get("center", [math.nan, math.nan])[:2])
        radius = float(spec.get("radius", 0.0))
        if math.isfinite(lat) and math.isfinite(lon) and radius > 0:
            e, n, _u = enu_from_geodetic(mission.home, lat, lon, mission.home.altitude_amsl_m)
            circle_enu = _circle(np.array([float(e), float(n), 0.0]), radius)
            coords = [c[:2] for c in _lon_lat_alt(mission, circle_enu)]
            out.append(
                _feature(
                    {"type": "Polygon", "coordinates": [coords]},
                    {
                        "role": "geofence",
                        "inclusion": bool(circle.get("inclusion", True)),
                        "radius_m": radius,
                    },
                )
            )
    rally = json.loads(mission.kept.rally_points) if mission.kept.rally_points else {}
    for index, point in enumerate(rally.get("points", []) or []):
        lat, lon, alt = (float(v) for v in point[:3])
        out.append(
            _feature(
                {"type": "Point", "coordinates": [lon, lat, alt]},
                {"role": "rally point", "index": index, "altitude_m": alt},
            )
        )
    return out


def _signed_area(ring: list[list[float]]) -> float:
    return 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0, *_), (x1, y1, *_) in pairwise(ring))


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _cut_at_antimeridian(coords: list[list[float]]) -> list[list[list[float]]]:
    """A line as the parts RFC 7946 (section 3.1.9) wants: cut where it crosses the
    antimeridian, each part ending on it at +-180 degrees.

    A step of more than 180 degrees in longitude is taken the short way, across 180
    (a mission's points are kilometres apart, never half the earth): a reader drawing
    the line as it is would draw it around the world.
    """
    parts = [[coords[0]]]
    for a, b in pairwise(coords):
        step = b[0] - a[0]
        if abs(step) > 180.0:
            edge = 180.0 if step < 0 else -180.0  # eastward across +180 when step < 0
            b_lon = b[0] + (360.0 if step < 0 else -360.0)  # b on a's side, unwrapped
            f = (edge - a[0]) / (b_lon - a[0]) if b_lon != a[0] else 0.0
            at = [a[i] + f * (b[i] - a[i]) for i in range(1, len(a))]
            if a[0] != edge:
                parts[-1].append([edge, *at])
            parts.append([] if b[0] == -edge else [[-edge, *at]])
        parts[-1].append(b)
    return [part for part in parts if len(part) >= 2]


def _cut_ring_at_antimeridian(ring: list[list[float]]) -> list[list[list[float]]]:
    """A closed ring (a loiter circle, a fence) as the rings RFC 7946 (section 3.1.9)
    wants: one per side of the antimeridian, each closed along it at +-180 degrees; the
    ring itself when it does not cross.

    Steps are taken the short way, as for lines; each side is the ring clipped to it
    (Sutherland-Hodgman against the meridian, which keeps the ring's orientation).
    """
    unwrapped = [list(ring[0])]
    for a, b in pairwise(ring):
        step = (b[0] - a[0] + 180.0) % 360.0 - 180.0
        unwrapped.append([unwrapped[-1][0] + step, *b[1:]])
    lons = [p[0] for p in unwrapped]
    if min(lons) >= -180.0 and max(lons) <= 180.0:
        return [ring]
    edge = 180.0 if max(lons) > 180.0 else -180.0
    vertices = unwrapped[:-1]  # the closing vertex again is not a vertex of its own

    def crossing(a: list[float], b: list[float]) -> list[float]:
        f = (edge - a[0]) / (b[0] - a[0])
        return [edge, *(a[i] + f * (b[i] - a[i]) for i in range(1, len(a)))]

    def side(inside: Callable[[float], bool], shift_deg: float) -> list[list[float]]:
        out: list[list[float]] = []
        for prev, cur in zip([vertices[-1], *vertices[:-1]], vertices, strict=True):
            if inside(cur[0]) != inside(prev[0]) and edge not in (cur[0], prev[0]):
                out.append(crossing(prev, cur))
            if inside(cur[0]):
                out.append(list(cur))
        return [[p[0] + shift_deg, *p[1:]] for p in out]

    # The side past the edge is brought back by 360 degrees onto the other hemisphere.
    within = side(lambda lon: abs(lon) <= 180.0, 0.0)
    beyond = side(lambda lon: abs(lon) >= 180.0, -360.0 if edge > 0 else 360.0)
    return [[*part, part[0]] for part in (within, beyond) if len(part) >= 3]


def _geojson_geometry(geometry: dict[str, Any]) -> dict[str, Any]:
    """``geometry``, a LineString or Polygon across the antimeridian made a
    MultiLineString or MultiPolygon cut there."""
    if geometry["type"] == "Polygon":
        # One ring: loiter circles and fences have no holes.
        (exterior,) = geometry["coordinates"]
        pieces = _cut_ring_at_antimeridian(exterior)
        if len(pieces) == 1 and pieces[0] is exterior:
            return geometry
        return {"type": "MultiPolygon", "coordinates": [[piece] for piece in pieces]}
    if geometry["type"] != "LineString":
        return geometry
    parts = _cut_at_antimeridian(geometry["coordinates"])
    if len(parts) == 1:
        return geometry
    return {"type": "MultiLineString", "coordinates": parts}


def geojson(mission: Mission, paths: Sequence[Path3D] = ()) -> str:
    """A GeoJSON FeatureCollection: items, loiter circles, route, fence, rally, paths.

    Lines and rings that cross the antimeridian are MultiLineStrings and MultiPolygons
    cut there (RFC 7946 3.1.9).
    KML keeps them whole: Google Earth draws a LineString's step the short way.
    """
    doc = {
        "type": "FeatureCollection",
        "name": mission.name,
        "properties": {
            "home": [
                mission.home.longitude_deg,
                mission.home.latitude_deg,
                mission.home.altitude_amsl_m,
            ]
        },
        "features": [
            {**f, "geometry": _geojson_geometry(f["geometry"])} for f in _features(mission, paths)
        ],
    }
    return json.dumps(doc, allow_nan=False) + "\n"


_KML_STYLES = {
    "item": "ff00a5ff",
    "loiter circle": "ff00a5ff",
    "route": "ff888888",
    "planned": "ffff7f00",
    "flown": "ff0000ff",
    "geofence": "ff00ffff",
    "rally point": "ff00ff00",
}


def _kml_coords(coords: list[Any]) -> str:
    return " ".join(",".join(f"{v:.8f}".rstrip("0").rstrip(".") for v in c) for c in coords)


def kml(mission: Mission, paths: Sequence[Path3D] = ()) -> str:
    """A KML 2.2 document of the same features as :func:`geojson` (absolute altitudes)."""
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<kml xmlns="http://www.opengis.net/kml/2.2">',
        "<Document>",
        f"<name>{escape(mission.name)}</name>",
    ]
    for role, colour in _KML_STYLES.items():
        out.append(
            f'<Style id="{role.replace(" ", "-")}"><LineStyle><color>{colour}</color>'
            f"<width>2</width></LineStyle><PolyStyle><fill>0</fill></PolyStyle>"
            f"<IconStyle><color>{colour}</color></IconStyle></Style>"
        )
    for feature in _features(mission, paths):
        props = feature["properties"]
        geometry = feature["geometry"]
        role = props["role"]
        name = props.get("name") or (
            f"{props.get('kind', role)} {props['index']}" if "index" in props else role
        )
        mode = "<altitudeMode>absolute</altitudeMode>"
        if geometry["type"] == "Point":
            body = f"<Point>{mode}<coordinates>{_kml_coords([geometry['coordinates']])}"
            body += "</coordinates></Point>"
        elif geometry["type"] == "LineString":
            body = f"<LineString>{mode}<coordinates>{_kml_coords(geometry['coordinates'])}"
            body += "</coordinates></LineString>"
        else:
            ring = _kml_coords(geometry["coordinates"][0])
            mode = mode if role == "loiter circle" else "<altitudeMode>clampToGround</altitudeMode>"
            body = (
                f"<Polygon>{mode}<outerBoundaryIs><LinearRing><coordinates>{ring}"
                "</coordinates></LinearRing></outerBoundaryIs></Polygon>"
            )
        out.append(
            f"<Placemark><name>{escape(str(name))}</name>"
            f"<styleUrl>#{role.replace(' ', '-')}</styleUrl>{body}</Placemark>"
        )
    out += ["</Document>", "</kml>"]
    return "\n".join(out) + "\n"
