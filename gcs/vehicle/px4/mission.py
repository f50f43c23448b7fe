"""Missions to and from the vehicle: upload, download, clear (the mission protocol of
:mod:`gcs.mavlink.mission_protocol`, in the project's :class:`~gcs.mission.Mission`).

A mission's relative altitudes are flown above the vehicle's home, not the mission's:
an upload whose home is far from the vehicle's is sent, with a warning.
"""

from __future__ import annotations

import logging
import math

from gcs.core.geodesy import enu_from_geodetic
from gcs.mission import Home, Mission, MissionSettings, from_mav_items, to_mav_items, validate

from .system import System
from .telemetry import Telemetry

__all__ = ["MissionTransfer", "home_offset_m"]

_log = logging.getLogger(__name__)

# Beyond these a mission's home is not the vehicle's (GPS noise and a walk across the
# field stay inside).
_HOME_HORIZONTAL_TOLERANCE_M = 100.0
_HOME_VERTICAL_TOLERANCE_M = 5.0


def home_offset_m(vehicle_home: Home, mission_home: Home) -> tuple[float, float]:
    """Where ``mission_home`` is from ``vehicle_home``: (horizontal, up) in metres."""
    east, north, up = enu_from_geodetic(
        vehicle_home,
        mission_home.latitude_deg,
        mission_home.longitude_deg,
        mission_home.altitude_amsl_m,
    )
    return math.hypot(float(east), float(north)), float(up)


class MissionTransfer:
    """Push, pull and clear the vehicle's mission."""

    def __init__(
        self, system: System, telemetry: Telemetry, settings: MissionSettings | None = None
    ) -> None:
        self._system = system
        self._telemetry = telemetry
        #: Settings a pulled mission gets when the caller names none.
        self.settings = settings

    def pull(self, settings: MissionSettings | None = None, name: str = "vehicle") -> Mission:
        """Download the vehicle's mission; :class:`MissionError` names an unflyable item."""
        home = self._telemetry.home
        if home is None:
            raise RuntimeError("the vehicle has not reported a home position yet")
        items = self._system.link.mission.download()
        return from_mav_items(items, home, settings or self.settings, name=name)

    def push(self, mission: Mission) -> None:
        """Validate and upload a mission (it replaces the vehicle's mission)."""
        validate(mission)
        home = self._telemetry.home
        if home is not None:
            horizontal_m, up_m = home_offset_m(home, mission.home)
            if (
                horizontal_m > _HOME_HORIZONTAL_TOLERANCE_M
                or abs(up_m) > _HOME_VERTICAL_TOLERANCE_M
            ):
                _log.warning(
                    "mission home is %.0f m away and %.1f m above the vehicle's home",
                    horizontal_m,
                    up_m,
                )
        self._system.link.mission.upload(to_mav_items(mission))

    def clear(self) -> None:
        self._system.link.mission.clear()
