"""The paper mission flown through MAVLink against the simulated PX4 (real UDP on loopback)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.core.vehicle import InitialCondition
from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner
from gcs.mission import load_mission
from gcs.vehicle.jsbsim_vehicle import JsbsimVehicle
from gcs.vehicle.registry import make_vehicle
from gcs.vehicle.sitl import MavlinkSitl, SitlParams

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"
SPEED = 2.0  # simulated seconds per second, on both sides of the link


@pytest.mark.jsbsim
@pytest.mark.slow
def test_paper_mission_through_mavlink_tracks_like_the_direct_flight():
    mission = load_mission(PAPER)
    home = mission.home
    wind = parse_wind("2@45")
    # Both aircraft start 50 m above home heading north and join the mission from there.
    start = InitialCondition(np.array([0.0, 0.0, 50.0]), np.array([0.0, 14.0, 0.0]))
    direct = FlightRunner(
        mission,
        make_vehicle("jsbsim", home, wind),
        FlightConfig(laps=1, start_from=start),
    ).run()
    aircraft = JsbsimVehicle(
        (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m),
        wind_speed_m_s=wind.speed_m_s,
        wind_from_deg=wind.from_deg,
    )
    sitl = MavlinkSitl(
        aircraft, port=0, speed=SPEED, params=SitlParams(home=home, initial_altitude_m=50.0)
    ).start()
    try:
        vehicle = make_vehicle("mavlink:" + sitl.connection_string, home)
        vehicle.connect()
        try:
            over_mavlink = FlightRunner(mission, vehicle, FlightConfig(laps=1, speed=SPEED)).run()
        finally:
            vehicle.close()
        modes = [mode for _, mode, _ in sitl.mode_log]
    finally:
        sitl.stop()
    d, m = direct.report, over_mavlink.report
    assert d["completed"] and m["completed"], m.get("error")
    assert m["laps_completed"] == 1
    assert "OFFBOARD" in modes and modes[-1] != "OFFBOARD"  # handed back to PX4 at the end
    assert m["rmse_pos_m"] <= 1.5 * d["rmse_pos_m"], (m["rmse_pos_m"], d["rmse_pos_m"])
