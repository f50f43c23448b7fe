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
        "rmse_pos_m": 1.2595188889911002,
        "rmse_vel_m_s": 0.9119634294958496,
        "rmse_pos_timetable_m": 12.014992240793774,
        "roll_min_rad": -0.4419560195202576,
        "roll_max_rad": 0.688036884983715,
        "airspeed_min_m_s": 12.60483901560231,
        "thrust_mean_n": 2.2868867751073783,
        "thrust_std_n": 0.481934260356753,
        "ticks": 2500,
        "replans": {"skipped": 208, "replanned": 41},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 29387.099855336,
            "ref_x_m": -363305.08316000004,
            "ref_y_m": 122566.31568889,
            "ref_z_m": 125045.70926999999,
            "x_m": -363069.69886,
            "y_m": 121916.18717235202,
            "z_m": 124227.57854999999,
            "roll_cmd_rad": 681.1920916318,
            "pitch_cmd_rad": 25.882887582930003,
            "thrust_cmd_n": 5719.5038277,
            "roll_rate_cmd_rad_s": -55.83974936319001,
            "airspeed_m_s": 34632.05838,
        },
    },
    "jsbsim-time": {
        "rmse_pos_m": 3.7018663824940576,
        "rmse_vel_m_s": 1.5607310896254465,
        "rmse_pos_timetable_m": 3.7018663824940576,
        "roll_min_rad": -0.4186168633364063,
        "roll_max_rad": 0.4802980549542713,
        "airspeed_min_m_s": 10.16735841396891,
        "thrust_mean_n": 2.7154327422488085,
        "thrust_std_n": 1.5799304962144376,
        "ticks": 2500,
        "replans": {"skipped": 201, "replanned": 48},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 31262.5,
            "ref_x_m": -357377.68249000004,
            "ref_y_m": 119455.131431104,
            "ref_z_m": 125045.68149999999,
            "x_m": -357540.75055,
            "y_m": 114565.82507418,
            "z_m": 123558.04419000002,
            "roll_cmd_rad": 647.6848744353,
            "pitch_cmd_rad": 15.718095890299995,
            "thrust_cmd_n": 6791.297284961201,
            "roll_rate_cmd_rad_s": -35.1965747987,
            "airspeed_m_s": 36245.876879999996,
        },
    },
    "pointmass-path": {
        "rmse_pos_m": 0.04525507715901064,
        "rmse_vel_m_s": 0.047176300894970456,
        "rmse_pos_timetable_m": 10.188916015893495,
        "roll_min_rad": -0.12382436943528274,
        "roll_max_rad": 0.5793092353950859,
        "airspeed_min_m_s": 13.994175934952423,
        "thrust_mean_n": 2.1110632292242113,
        "thrust_std_n": 0.035304425077966925,
        "ticks": 2500,
        "replans": {"skipped": 208, "replanned": 41},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 29795.500399106,
            "ref_x_m": -366123.30741999997,
            "ref_y_m": 121707.42465856002,
            "ref_z_m": 125045.71028999999,
            "x_m": -366098.48124,
            "y_m": 121681.50977689,
            "z_m": 125052.28258,
            "roll_cmd_rad": 837.3819808410999,
            "pitch_cmd_rad": -6.906848095547,
            "thrust_cmd_n": 5279.769093999999,
            "roll_rate_cmd_rad_s": -53.97984507536999,
            "airspeed_m_s": 35013.58098,
        },
    },
    "pointmass-time": {
        "rmse_pos_m": 1.2599903858612624,
        "rmse_vel_m_s": 0.7394879177397548,
        "rmse_pos_timetable_m": 1.2599903858612624,
        "roll_min_rad": -0.19859202298193335,
        "roll_max_rad": 0.4517861641314793,
        "airspeed_min_m_s": 10.935031639813447,
        "thrust_mean_n": 2.4778113328326317,
        "thrust_std_n": 1.1233164182084336,
        "ticks": 2500,
        "replans": {"skipped": 201, "replanned": 48},
        "status": "completed",
        "log_rows": 2501,
        "log_sums": {
            "t_ref_s": 31262.5,
            "ref_x_m": -357377.68249000004,
            "ref_y_m": 119455.131431104,
            "ref_z_m": 125045.68149999999,
            "x_m": -358701.66897,
            "y_m": 118734.77670234,
            "z_m": 125062.20397,
            "roll_cmd_rad": 808.2021306759999,
            "pitch_cmd_rad": -8.697004195560002,
            "thrust_cmd_n": 6197.006144000001,
            "roll_rate_cmd_rad_s": -47.699661906157004,
            "airspeed_m_s": 36569.45678,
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
    # Re-pinned when the path parameter's limits and its wait law changed, and when the
    # point's lead on the aircraft's closest point was capped (its corners carry the
    # aircraft wide enough for them; docs/controller.md sections 17 and 18).
    assert report["replans"] == {"skipped": 1029, "replanned": 755, "kept": 263}
    assert report["rmse_pos_m"] == pytest.approx(2.7754550213469704, rel=1e-9)
    assert report["flight_time_s"] == pytest.approx(204.78, abs=1e-6)
