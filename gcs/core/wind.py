"""Steady wind as operators give it: a speed and the direction it blows from.

The meteorological "from" direction becomes a vector of the air's motion here and only
here: the air moves towards ``from_deg + 180``, clockwise from north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Wind:
    """Steady wind: speed (m/s) and the direction it blows FROM (deg, clockwise from north)."""

    speed_m_s: float
    from_deg: float

    @property
    def enu_m_s(self) -> np.ndarray:
        """The air's velocity over the ground, ENU (horizontal)."""
        towards = math.radians(self.from_deg + 180.0)
        return np.array(
            [self.speed_m_s * math.sin(towards), self.speed_m_s * math.cos(towards), 0.0]
        )

    @classmethod
    def from_enu(cls, wind_enu_m_s: np.ndarray) -> Wind:
        """The inverse of :attr:`enu_m_s` for the horizontal part of an ENU wind vector."""
        east, north = float(wind_enu_m_s[0]), float(wind_enu_m_s[1])
        speed = math.hypot(east, north)
        if speed == 0.0:
            return cls(0.0, 0.0)
        return cls(speed, (math.degrees(math.atan2(east, north)) + 180.0) % 360.0)


def ground_speed_along_m_s(
    tangent_enu: np.ndarray, airspeed_m_s: float, wind_enu_m_s: np.ndarray
) -> float | None:
    """The ground speed along the unit vector ``tangent_enu`` of an aircraft that flies
    ``airspeed_m_s`` crabbed into the wind so that its track holds that direction:
    ``V_g`` with ``|V_g t - w| = V``, the positive root. None when no crab holds the track
    (a wind at or above the airspeed, blowing across or against it).
    """
    along = float(np.dot(tangent_enu, wind_enu_m_s))
    disc = along * along - float(np.dot(wind_enu_m_s, wind_enu_m_s)) + airspeed_m_s**2
    if disc <= 0.0:
        return None
    v_track = along + math.sqrt(disc)
    return v_track if v_track > 0.0 else None


def parse_wind(text: str) -> Wind:
    """``SPEED@FROM_DEG``, e.g. ``2@45`` (2 m/s from the north-east)."""
    speed_text, sep, from_text = text.partition("@")
    try:
        speed = float(speed_text)
        from_deg = float(from_text) if sep else 0.0
    except ValueError:
        raise ValueError(f"wind {text!r}: expected SPEED@FROM_DEG, e.g. 2@45") from None
    if not (math.isfinite(speed) and 0.0 <= speed <= 30.0):
        raise ValueError(f"wind {text!r}: speed must be a number in [0, 30] m/s")
    if not math.isfinite(from_deg):
        raise ValueError(f"wind {text!r}: FROM_DEG, the direction, must be a finite number")
    return Wind(speed, from_deg % 360.0)
