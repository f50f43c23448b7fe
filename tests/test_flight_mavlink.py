"""The paper mission flown through MAVLink against the simulated PX4 (real UDP on loopback).

The ground station and the simulated PX4 share this process and run paced, at twice
real time. The whole-flight RMSE is no measure of the link: it is dominated by the join
onto the first loiter (the direct flight's is 16 m), whose geometry depends on where
PX4's Hold circle had the aircraft when the ground station took over, so it moves with
how long the start took, which a loaded machine stretches (17 to 29 m measured over
MAVLink). What the link must not change is how closely the aircraft flies the path most
of the time: the median distance to the path its reference traced. A wrong frame, unit
or sign, or a telemetry lag, pushes it far up; a flight loop that falls behind on a busy
machine (its clock is its tick count, so its reference point lags the aircraft along
the path) leaves it alone unless the aircraft actually leaves the path.
"""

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
from tests.support.flight import legs_flown, path_errors_m, read_ticks

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"
SPEED = 2.0  # simulated seconds per second, on both sides of the link
# Off the path over MAVLink (median) within this of the direct flight's 0.9 m (measured:
# 1.0 m, with the two cores idle and with 4 to 14 busy processes beside the test).
MEDIAN_MARGIN_M = 1.5
# A flight that stays with its reference (the join, above); one that loses it, 90 m and
# more.
RMSE_BOUND_M = 50.0


@pytest.mark.jsbsim
@pytest.mark.slow
def test_paper_mission_through_mavlink_tracks_like_the_direct_flight(tmp_path: Path) -> None:
    mission = load_mission(PAPER)
    home = mission.home
    wind = parse_wind("2@45")
    # Both aircraft start 50 m above home heading north and join the mission from there.
    start = InitialCondition(np.array([0.0, 0.0, 50.0]), np.array([0.0, 14.0, 0.0]))
    direct_runner = FlightRunner(
        mission,
        make_vehicle("jsbsim", home, wind),
        FlightConfig(laps=1, start_from=start),
        log_path=tmp_path / "direct.csv",
    )
    direct = direct_runner.run()
    plan = direct_runner.plan
    planned_legs = {pp.info.leg for pp in (*plan.prefix, *plan.cycle)}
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
            over_mavlink = FlightRunner(
                mission, vehicle, FlightConfig(laps=1, speed=SPEED), log_path=tmp_path / "mav.csv"
            ).run()
        finally:
            vehicle.close()
        modes = [mode for _, mode, _ in sitl.mode_log]
    finally:
        sitl.stop()
    d, m = direct.report, over_mavlink.report
    assert d["completed"] and m["completed"], m.get("error")
    assert m["laps_completed"] == 1
    assert "OFFBOARD" in modes and modes[-1] != "OFFBOARD"  # handed back to PX4 at the end
    direct_ticks, mavlink_ticks = (
        read_ticks(tmp_path / "direct.csv"),
        read_ticks(tmp_path / "mav.csv"),
    )
    assert legs_flown(mavlink_ticks) == legs_flown(direct_ticks) == planned_legs
    off_path_m = float(np.median(path_errors_m(mavlink_ticks)))
    off_path_direct_m = float(np.median(path_errors_m(direct_ticks)))
    assert off_path_m <= off_path_direct_m + MEDIAN_MARGIN_M, (off_path_m, off_path_direct_m)
    assert m["rmse_pos_m"] <= RMSE_BOUND_M, (m["rmse_pos_m"], d["rmse_pos_m"])
