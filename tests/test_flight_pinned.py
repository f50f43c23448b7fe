"""Seeded flights pinned figure for figure: a change to the per-tick hot path (controller,
reference sampling, metrics, log, vehicle state, inner loop) that is meant to be faster
must fly the same flights.

Four 25 s flights of the paper mission in 3 m/s of wind from 60 deg, as fast as possible
with 10 Hz replanning: the JSBSim aircraft in light turbulence (seed 3) and the point
mass, each in path and time form. The report's figures must agree to 1e-9 (relative),
and the flight log's columns (written to 7 significant digits) to their written
precision: the sum of a column over the flight to 1e-6 of the sum of its magnitudes.

A change that is *meant* to change these flights (a controller gain, a planner fix)
re-pins them: run this module with ``GCS_PRINT_PINNED=1`` and ``-s`` to print the
figures of the code as it is, and say in the commit why they changed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcs.core.resources import resolve_mission
from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner
from gcs.mission import load_mission
from gcs.vehicle.registry import make_vehicle

REPORT_KEYS = (
    "rmse_pos_m",
    "rmse_vel_m_s",
    "rmse_pos_timetable_m",
    "roll_min_rad",
    "roll_max_rad",
    "airspeed_min_m_s",
    "thrust_mean_n",
    "thrust_std_n",
)
LOG_COLUMNS = (
    "t_ref_s",
    "ref_x_m",
    "ref_y_m",
    "ref_z_m",
    "x_m",
    "y_m",
    "z_m",
    "roll_cmd_rad",
    "pitch_cmd_rad",
    "thrust_cmd_n",
    "roll_rate_cmd_rad_s",
    "airspeed_m_s",
)

PINNED: dict[str, dict[str, Any]] = {
    "jsbsim-path": {
        "rmse_pos_m": 1.1641340652856131,
        "rmse_vel_m_s": 0.84473773945724,
        "rmse_pos_timetable_m": 13.430191767799302,
        "roll_min_rad": -0.43182552218068604,
        "roll_max_rad": 0.7025718147341808,
        "airspeed_min_m_s": 12.63113914355697,
        "thrust_mean_n": 2.2824897854318973,
        "thrust_std_n": 0.48365689999891526,
        "ticks": 2500,
        "replans": {"skipped": 210, "replanned": 39},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 29081.365088865005,
            "ref_x_m": -363538.37494999997,
            "ref_y_m": 121274.13772268,
            "ref_z_m": 125045.71207,
            "x_m": -363488.11902,
            "y_m": 120799.86053028,
            "z_m": 124259.04586,
            "roll_cmd_rad": 758.5530080283,
            "pitch_cmd_rad": 27.354178485589994,
            "thrust_cmd_n": 5708.5069261,
            "roll_rate_cmd_rad_s": -42.320900257592,
            "airspeed_m_s": 34674.98383,
        },
    },
    "jsbsim-time": {
        "rmse_pos_m": 3.4100617519775747,
        "rmse_vel_m_s": 1.4647661014727764,
        "rmse_pos_timetable_m": 3.4100617519775747,
        "roll_min_rad": -0.39412084114704576,
        "roll_max_rad": 0.5160459258733822,
        "airspeed_min_m_s": 10.203699756829476,
        "thrust_mean_n": 2.7096782222778906,
        "thrust_std_n": 1.5469157755762244,
        "ticks": 2500,
        "replans": {"skipped": 201, "replanned": 48},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 31262.5,
            "ref_x_m": -357377.68249000004,
            "ref_y_m": 119455.131431104,
            "ref_z_m": 125045.68149999999,
            "x_m": -357729.13064999995,
            "y_m": 115148.43214932698,
            "z_m": 123699.29685,
            "roll_cmd_rad": 737.224596436,
            "pitch_cmd_rad": 13.589081892700012,
            "thrust_cmd_n": 6776.9052330308,
            "roll_rate_cmd_rad_s": -20.12287985083,
            "airspeed_m_s": 36502.14737,
        },
    },
    "pointmass-path": {
        "rmse_pos_m": 0.027559243872488648,
        "rmse_vel_m_s": 0.015268463272120284,
        "rmse_pos_timetable_m": 10.213425716264462,
        "roll_min_rad": -0.12381188983552915,
        "roll_max_rad": 0.5792717344192551,
        "airspeed_min_m_s": 13.99396399507206,
        "thrust_mean_n": 2.1110275427801697,
        "thrust_std_n": 0.03353006111884686,
        "ticks": 2500,
        "replans": {"skipped": 208, "replanned": 41},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 29792.401502714998,
            "ref_x_m": -366099.67042,
            "ref_y_m": 121700.46523641181,
            "ref_z_m": 125045.71029999999,
            "x_m": -366098.50104,
            "y_m": 121690.67680176001,
            "z_m": 125052.28633999999,
            "roll_cmd_rad": 833.3057948742,
            "pitch_cmd_rad": -6.981554298793,
            "thrust_cmd_n": 5279.67988,
            "roll_rate_cmd_rad_s": -39.051306712616004,
            "airspeed_m_s": 35012.86368,
        },
    },
    "pointmass-time": {
        "rmse_pos_m": 1.2467112004725731,
        "rmse_vel_m_s": 0.7351071200963128,
        "rmse_pos_timetable_m": 1.2467112004725731,
        "roll_min_rad": -0.19859230554365004,
        "roll_max_rad": 0.4515799018798061,
        "airspeed_min_m_s": 10.935751252025701,
        "thrust_mean_n": 2.478111270216292,
        "thrust_std_n": 1.1239549908067308,
        "ticks": 2500,
        "replans": {"skipped": 201, "replanned": 48},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 31262.5,
            "ref_x_m": -357377.68249000004,
            "ref_y_m": 119455.131431104,
            "ref_z_m": 125045.68149999999,
            "x_m": -358695.85603,
            "y_m": 118765.080335653,
            "z_m": 125063.13531000001,
            "roll_cmd_rad": 804.6033419869999,
            "pitch_cmd_rad": -8.915810005160003,
            "thrust_cmd_n": 6197.75630411,
            "roll_rate_cmd_rad_s": -32.759278223929996,
            "airspeed_m_s": 36575.06895,
        },
    },
}


def _fly(vehicle_name: str, mode: str, log_path: Path) -> dict[str, Any]:
    mission = load_mission(resolve_mission("paper_mission"))
    turbulence = "light" if vehicle_name == "jsbsim" else "none"
    vehicle = make_vehicle(vehicle_name, mission.home, parse_wind("3@60"), turbulence, 3)
    vehicle.connect()
    config = FlightConfig(laps=None, duration_s=25.0, controller_mode=mode, hold_unlimited=False)
    try:
        report = FlightRunner(mission, vehicle, config, log_path=log_path).run().report
    finally:
        vehicle.close()
    data = np.genfromtxt(log_path, delimiter=",", names=True, dtype=None, encoding="utf-8")
    figures = {key: report[key] for key in REPORT_KEYS}
    figures.update(ticks=report["ticks"], replans=report["replans"], status=report["status"])
    figures["log_rows"] = len(data)
    figures["log_sums"] = {c: float(np.sum(data[c])) for c in LOG_COLUMNS}
    figures["_log_abs"] = {c: float(np.sum(np.abs(data[c]))) for c in LOG_COLUMNS}
    return figures


@pytest.mark.parametrize(
    "vehicle_name",
    [pytest.param("jsbsim", marks=pytest.mark.jsbsim), "pointmass"],
)
@pytest.mark.parametrize("mode", ["path", "time"])
def test_seeded_flight_is_pinned(vehicle_name: str, mode: str, tmp_path: Path) -> None:
    got = _fly(vehicle_name, mode, tmp_path / "flight.csv")
    magnitudes = got.pop("_log_abs")
    if os.environ.get("GCS_PRINT_PINNED"):
        print(json.dumps({f"{vehicle_name}-{mode}": got}, indent=1))
    want = PINNED[f"{vehicle_name}-{mode}"]
    for key in REPORT_KEYS:
        assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    for key in ("ticks", "replans", "status", "log_rows"):
        assert got[key] == want[key], key
    for column, total in want["log_sums"].items():
        tolerance = 1e-6 * magnitudes[column]
        assert abs(got["log_sums"][column] - total) <= tolerance, column


@pytest.mark.jsbsim
@pytest.mark.slow
def test_a_flight_that_amplifies_rounding_is_pinned() -> None:
    """The zig-zag of the robustness grid over a 500 m field in moderate turbulence
    (seed 0, path form): its replans at the sharp corners sit on their thresholds (a
    quarter of them fail and keep the last plan), so a difference of 1e-12 in the
    reference lookup flew another flight (2.60 m RMSE instead of 2.99 m). The hot path
    must give the same numbers to the last bit, not just to 1e-9, for it to stay pinned."""
    from gcs.bench.robustness import mission as grid_mission
    from gcs.core.wind import Wind

    mission = grid_mission("corners", 500.0)
    vehicle = make_vehicle("jsbsim", mission.home, Wind(3.4, 135.0), "moderate", 0)
    vehicle.connect()
    try:
        config = FlightConfig(laps=1, hold_unlimited=False)
        report = FlightRunner(mission, vehicle, config).run().report
    finally:
        vehicle.close()
    assert report["status"] == "completed"
    # Re-pinned when the path parameter's limits and its wait law changed, when the
    # point's lead on the aircraft's closest point was capped (its corners carry the
    # aircraft wide enough for them; docs/controller.md sections 17 and 18), and when the
    # simulator's start was crabbed into the wind (the runner's _initial_condition).
    assert report["replans"] == {"skipped": 1023, "replanned": 771, "kept": 242}
    assert report["rmse_pos_m"] == pytest.approx(2.465362023717439, rel=1e-9)
    assert report["flight_time_s"] == pytest.approx(203.7, abs=1e-6)
