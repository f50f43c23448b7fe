"""Vehicles by name: what `--vehicle` and the server's vehicle switch accept."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.mission import Home
from gcs.vehicle import Vehicle

TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")


@dataclass(frozen=True)
class Wind:
    """Steady wind: speed (m/s) and the direction it blows FROM (deg, clockwise from north)."""

    speed_m_s: float
    from_deg: float

    @property
    def enu_m_s(self) -> np.ndarray:
        towards = math.radians(self.from_deg + 180.0)
        return np.array(
            [self.speed_m_s * math.sin(towards), self.speed_m_s * math.cos(towards), 0.0]
        )


def parse_wind(text: str) -> Wind:
    """``SPEED@FROM_DEG``, e.g. ``2@45`` (2 m/s from the north-east)."""
    speed_text, sep, from_text = text.partition("@")
    try:
        speed = float(speed_text)
        from_deg = float(from_text) if sep else 0.0
    except ValueError:
        raise ValueError(f"wind {text!r}: expected SPEED@FROM_DEG, e.g. 2@45") from None
    if not (math.isfinite(speed) and math.isfinite(from_deg)) or not 0.0 <= speed <= 30.0:
        raise ValueError(f"wind {text!r}: speed must be a number in [0, 30] m/s")
    return Wind(speed, from_deg % 360.0)


def make_vehicle(
    spec: str,
    home: Home,
    wind: Wind | None = None,
    turbulence: str = "none",
    seed: int = 0,
    sensor_noise: bool = False,
) -> Vehicle:
    """``jsbsim``, ``pointmass`` or ``mavlink:CONNECTION`` (e.g. ``mavlink:udpin:0.0.0.0:14540``).

    Raises ValueError with a one-line reason for a spec it does not know.
    """
    wind = wind or Wind(0.0, 0.0)
    if turbulence not in TURBULENCE_LEVELS:
        raise ValueError(
            f"turbulence {turbulence!r}: expected one of {', '.join(TURBULENCE_LEVELS)}"
        )
    if spec == "jsbsim":
        from gcs.vehicle.jsbsim_vehicle import JsbsimVehicle, SensorNoise

        return JsbsimVehicle(
            (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m),
            wind_speed_m_s=wind.speed_m_s,
            wind_from_deg=wind.from_deg,
            turbulence=turbulence,  # type: ignore[arg-type]
            sensor_noise=SensorNoise() if sensor_noise else None,
            seed=seed,
        )
    if spec == "pointmass":
        if turbulence != "none":
            raise ValueError("the point-mass vehicle has no turbulence model; use --vehicle jsbsim")
        from gcs.vehicle.pointmass import PointMassVehicle

        return PointMassVehicle(wind_enu_m_s=wind.enu_m_s)
    if spec.startswith("mavlink:"):
        from gcs.mavlink import parse_connection
        from gcs.vehicle.mavlink_vehicle import MavlinkVehicle

        connection = spec.removeprefix("mavlink:")
        parse_connection(connection)  # a bad string fails here, with its reason
        return MavlinkVehicle(connection, home=home)
    raise ValueError(f"vehicle {spec!r}: expected jsbsim, pointmass or mavlink:CONNECTION")
