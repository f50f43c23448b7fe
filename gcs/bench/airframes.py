"""Airframes: each built-in flies the paper mission on JSBSim with its own profile and the other's.

The paper mission in 2 m/s of wind from the north-east on the JSBSim model of each
built-in airframe, path form, one lap, as fast as possible. The Bixler-3 flies it as
drawn (14 m/s); the Aerosonde flies it scaled to its 25 m/s cruise with the same bank
angles (:func:`gcs.planner.airframe.scaled_for`). Each is flown twice: with the
controller's model from its own profile, and from the *other* airframe's (the wrong
lift, drag, mass and thrust), so the value of the right profile is measured.
"""

from __future__ import annotations

import dataclasses
import platform
import time
from pathlib import Path
from typing import Any

from gcs.aircraft.airframe import Airframe, load_airframe
from gcs.campaign.worker import outcome_of
from gcs.control.airframe import controller_params_of
from gcs.core.resources import resolve_mission
from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner
from gcs.mission import Mission, load_mission
from gcs.planner.airframe import scaled_for
from gcs.vehicle.registry import make_vehicle

BUILTINS = ("bixler3", "aerosonde")
WIND = "2@45"


def paper_mission_for(airframe: Airframe) -> Mission:
    """The paper mission, scaled to the airframe's cruise speed if it is not 14 m/s."""
    mission = load_mission(resolve_mission("paper_mission"))
    if airframe.envelope.cruise_airspeed_m_s == mission.settings.cruise_airspeed_m_s:
        return mission
    return scaled_for(mission, airframe)


def fly(aircraft: Airframe, model: Airframe, laps: int = 1, seed: int = 0) -> dict[str, Any]:
    """One flight of ``aircraft`` (its JSBSim model) with ``model``'s profile in the
    controller; the flight report with the wall time."""
    mission = paper_mission_for(aircraft)
    vehicle = make_vehicle("jsbsim", mission.home, parse_wind(WIND), seed=seed, airframe=aircraft)
    # The aircraft's envelope (speeds, bank) with the other profile's aerodynamic model.
    params = controller_params_of(
        dataclasses.replace(aircraft, aero=dataclasses.replace(
            model.aero, cruise_airspeed_m_s=aircraft.aero.cruise_airspeed_m_s
        )),
        cruise_airspeed_m_s=mission.settings.cruise_airspeed_m_s,
    )  # fmt: skip
    runner = FlightRunner(
        mission,
        vehicle,
        FlightConfig(laps=laps, controller_mode="path"),
        controller_params=params,
        airframe=aircraft,
    )
    t0 = time.perf_counter()
    report = runner.run().report
    vehicle.close()
    report["wall_s"] = time.perf_counter() - t0
    return report


def run(out_dir: Path = Path("out/bench"), quick: bool = False) -> dict[str, Any]:
    rows = []
    for name in BUILTINS:
        aircraft = load_airframe(name)
        for model_name in BUILTINS:
            r = fly(aircraft, load_airframe(model_name))
            # What the flight came to, in the flight outcome's words (as a campaign's row).
            outcome, reason = outcome_of(r)
            rows.append(
                {
                    "aircraft": name,
                    "profile": model_name,
                    "right_profile": name == model_name,
                    "outcome": outcome.value,
                    "reason": reason,
                    "rmse_pos_m": r["rmse_pos_m"],
                    "rmse_vel_m_s": r["rmse_vel_m_s"],
                    "airspeed_min_m_s": r["airspeed_min_m_s"],
                    "thrust_mean_n": r["thrust_mean_n"],
                    "flight_time_s": r["flight_time_s"],
                    "wall_s": r["wall_s"],
                }
            )
    return {"wind": WIND, "machine": platform.machine(), "flights": rows}


def format_table(result: dict[str, Any]) -> str:
    lines = [
        f"paper mission, JSBSim, wind {result['wind']}, path form, one lap",
        f"{'aircraft':<10} {'profile':<10} {'RMSE m':>7} {'RMSE m/s':>8} {'min V':>6} "
        f"{'thrust N':>8}  outcome",
    ]
    for r in result["flights"]:
        lines.append(
            f"{r['aircraft']:<10} {r['profile']:<10} {r['rmse_pos_m']:>7.2f} "
            f"{r['rmse_vel_m_s']:>8.2f} {r['airspeed_min_m_s']:>6.1f} {r['thrust_mean_n']:>8.2f}"
            f"  {r['outcome']}{'  ' + r['reason'] if r['reason'] else ''}"
        )
    return "\n".join(lines) + "\n"
