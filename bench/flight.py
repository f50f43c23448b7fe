"""Flight benchmark: controller step time and the real-time factor of a JSBSim flight.

One lap of the paper mission on the JSBSim aircraft in 2 m/s of wind from the north-east,
as fast as possible, with 10 Hz replanning: the wall time of every controller step
(``FlatnessController.update``, reference sampling included) and of the whole flight.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import numpy as np

from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner
from gcs.mission import load_mission
from gcs.vehicle.registry import make_vehicle

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"


def _flight(controller_mode: str, laps: int) -> tuple[dict, np.ndarray]:
    mission = load_mission(PAPER)
    vehicle = make_vehicle("jsbsim", mission.home, parse_wind("2@45"))
    runner = FlightRunner(
        mission, vehicle, FlightConfig(laps=laps, controller_mode=controller_mode)
    )
    controller = runner._controller
    update = controller.update
    steps: list[float] = []

    def timed(t_s, state, reference):
        t0 = time.perf_counter()
        out = update(t_s, state, reference)
        steps.append(time.perf_counter() - t0)
        return out

    controller.update = timed  # type: ignore[method-assign]
    report = runner.run().report
    return report, np.array(steps) * 1e6


def run(out_dir: Path = Path("out/bench"), quick: bool = False) -> dict:
    rows = []
    for mode in ("path", "time"):
        report, steps_us = _flight(mode, 1)
        rows.append(
            {
                "controller": mode,
                "step_median_us": float(np.median(steps_us)),
                "step_p95_us": float(np.percentile(steps_us, 95)),
                "realtime_factor": report["realtime_factor"],
                "flight_s": report["flight_time_s"],
                "wall_s": report["wall_time_s"],
                "replan_mean_ms": report["t_opt_mean_ms"],
                "rmse_pos_m": report["rmse_pos_m"],
            }
        )
        if quick:
            break
    return {
        "machine": f"{platform.machine()} {platform.python_version()}",
        "rows": rows,
        "controller_step_median_us": rows[0]["step_median_us"],
        "realtime_factor": rows[0]["realtime_factor"],
    }


def format_table(result: dict) -> str:
    lines = [
        f"{'controller':<10} {'step med us':>11} {'p95 us':>7} {'x real time':>11} "
        f"{'flight s':>8} {'wall s':>7} {'replan ms':>9} {'RMSE m':>7}"
    ]
    for r in result["rows"]:
        lines.append(
            f"{r['controller']:<10} {r['step_median_us']:>11.1f} {r['step_p95_us']:>7.1f} "
            f"{r['realtime_factor']:>11.1f} {r['flight_s']:>8.1f} {r['wall_s']:>7.2f} "
            f"{r['replan_mean_ms']:>9.2f} {r['rmse_pos_m']:>7.2f}"
        )
    return "\n".join(lines) + "\n"
