"""Missions written in local ENU metres around a fixed home."""

from __future__ import annotations

from typing import Any

from gcs.core.geodesy import geodetic_from_enu
from gcs.mission import Home, Loiter, Mission, MissionSettings, Waypoint

HOME = Home(latitude_deg=40.5920, longitude_deg=-73.9990, altitude_amsl_m=3.0)


def enu_mission(items: list[tuple[Any, ...]], name: str = "test", **settings: Any) -> Mission:
    """A mission from ``("wp", e, n, alt)`` and ``("loiter", e, n, alt, r, cw, turns)``.

    Altitudes are relative to home, so item z in ENU is ``alt`` (within the earth's
    curvature over the distances used, millimetres).
    """
    built: list[Waypoint | Loiter] = []
    for spec in items:
        kind, e, n, alt = spec[:4]
        lat, lon = (float(c) for c in geodetic_from_enu(HOME, e, n, alt)[:2])
        if kind == "wp":
            built.append(Waypoint(latitude_deg=lat, longitude_deg=lon, altitude_m=alt))
        else:
            radius, cw, turns = spec[4:7]
            built.append(
                Loiter(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    altitude_m=alt,
                    radius_m=radius,
                    clockwise=cw,
                    turns=turns,
                )
            )
    return Mission(name=name, home=HOME, items=tuple(built), settings=MissionSettings(**settings))
