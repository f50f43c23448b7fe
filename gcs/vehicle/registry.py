"""Vehicles by name: what `--vehicle` and the server's vehicle switch accept."""

from __future__ import annotations

from gcs.core.vehicle import Vehicle
from gcs.core.wind import Wind
from gcs.mission import Home

TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")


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
        from gcs.vehicle.px4.vehicle import MavlinkVehicle

        connection = spec.removeprefix("mavlink:")
        parse_connection(connection)  # a bad string fails here, with its reason
        return MavlinkVehicle(connection, home=home)
    raise ValueError(f"vehicle {spec!r}: expected jsbsim, pointmass or mavlink:CONNECTION")
