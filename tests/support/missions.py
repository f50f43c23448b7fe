"""Missions written in local ENU metres around a fixed home."""

from __future__ import annotations

import dataclasses
from typing import Any

from gcs.core.geodesy import geodetic_from_enu
from gcs.mission import Home, Loiter, LoiterExit, Mission, MissionSettings, Waypoint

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


def unlimited_loiter_mission() -> Mission:
    """A loop whose second loiter is NAV_LOITER_UNLIM: it holds until told to go on."""
    mission = enu_mission(
        [
            ("loiter", 0, 0, 50, 60, True, 1),
            ("wp", 300, 50, 50),
            ("loiter", 600, 0, 50, 60, True, 1),
            ("wp", 300, -80, 50),
        ],
        loop_to=0,
    )
    items = list(mission.items)
    held = items[2]
    assert isinstance(held, Loiter)
    items[2] = dataclasses.replace(held, exit=LoiterExit.UNLIMITED)
    return mission.with_items(items)
