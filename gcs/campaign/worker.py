"""One campaign flight, flown to a results row: whatever happens, a row comes back.

:func:`fly` is what every executor runs (a local process, a Ray task): it builds the
mission and the vehicle from a :class:`~gcs.campaign.grid.FlightSpec`, flies it as fast as
possible (so a seeded flight is the same on every run and machine, see
:class:`~gcs.flight.FlightConfig`) and turns the report into a flat row. A flight that
crashes, loses control or fails is a row with that status and its reason, never a hole.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import traceback
from functools import lru_cache
from typing import Any

from gcs.aircraft.airframe import Airframe, parse_airframe_text
from gcs.flight import FlightConfig, FlightRunner, Outcome
from gcs.mission import Mission, MissionError, loads_json
from gcs.planner.airframe import check_mission
from gcs.planner.plan import MissionPlan, PlanningError, plan_mission
from gcs.vehicle.ground import ground_problem, path_ground_problem
from gcs.vehicle.registry import make_vehicle
from gcs.vehicle.trim_check import flight_problem

from .grid import FlightSpec, with_field_altitude

__all__ = ["FIGURE_COLUMNS", "fly", "lower_priority", "outcome_of"]

#: The figures of a row besides its axes, in the results table's order.
FIGURE_COLUMNS = (
    "status",
    "reason",
    "rmse_pos_m",
    "rmse_pos_timetable_m",
    "rmse_vel_m_s",
    "roll_min_rad",
    "roll_max_rad",
    "over_bank_fraction",
    "airspeed_min_m_s",
    "replans",
    "replans_kept",
    "replans_loiter",
    "flight_time_s",
    "laps_completed",
    "wall_time_s",
    "realtime_factor",
)

#: How far below the caller's priority campaign processes run (os.nice), so that a live
#: flight's control loop on the same machine keeps its rate.
NICE_INCREMENT = 10


_niced = False


def lower_priority(increment: int = NICE_INCREMENT) -> None:
    """Run this process below its parent's priority, once (a worker's first task)."""
    global _niced
    if _niced:
        return
    _niced = True
    with contextlib.suppress(OSError):  # not permitted here: run at the same priority
        os.nice(increment)


@lru_cache(maxsize=16)
def _airframe(toml_text: str) -> Airframe:
    return parse_airframe_text(toml_text)


@lru_cache(maxsize=16)
def _mission(json_text: str) -> Mission:
    return loads_json(json_text)


def outcome_of(report: dict[str, Any]) -> tuple[Outcome, str]:
    """The status and reason a report tells.

    A report that carries ``status`` (the runner's own verdict) is taken as it is. An
    older report without one is read from what it has: a JSBSim divergence on the
    ground is a crash, one in the air lost control, any other error is an error.
    """
    if report.get("status"):
        return Outcome(report["status"]), str(report.get("reason", ""))
    error = str(report.get("error") or "")
    if error:
        if error.startswith("VehicleDiverged") and "hitting the ground" in error:
            return Outcome.CRASHED, error
        if error.startswith("VehicleDiverged"):
            return Outcome.LOST_CONTROL, error
        return Outcome.ERROR, error
    if report.get("aborted"):
        return Outcome.ABORTED, ""
    if report.get("completed"):
        return Outcome.COMPLETED, ""
    return Outcome.ERROR, "the flight ended before completing"


def _figures(report: dict[str, Any]) -> dict[str, Any]:
    replans = report.get("replans") or {}
    return {
        "rmse_pos_m": report["rmse_pos_m"],
        "rmse_pos_timetable_m": report["rmse_pos_timetable_m"],
        "rmse_vel_m_s": report["rmse_vel_m_s"],
        "roll_min_rad": report["roll_min_rad"],
        "roll_max_rad": report["roll_max_rad"],
        "over_bank_fraction": report.get("over_bank_fraction"),
        "airspeed_min_m_s": report["airspeed_min_m_s"],
        "replans": int(replans.get("replanned", 0)),
        "replans_kept": int(replans.get("kept", 0)),
        "replans_loiter": int(replans.get("loiter", 0)),
        "flight_time_s": report["flight_time_s"],
        "laps_completed": int(report.get("laps_completed", 0)),
    }


def _empty_figures() -> dict[str, Any]:
    nan = math.nan
    return {
        "rmse_pos_m": nan,
        "rmse_pos_timetable_m": nan,
        "rmse_vel_m_s": nan,
        "roll_min_rad": nan,
        "roll_max_rad": nan,
        "over_bank_fraction": nan,
        "airspeed_min_m_s": nan,
        "replans": 0,
        "replans_kept": 0,
        "replans_loiter": 0,
        "flight_time_s": 0.0,
        "laps_completed": 0,
    }


def _flown(
    spec: FlightSpec, mission: Mission, plan: MissionPlan, airframe: Airframe
) -> dict[str, Any]:
    """The report of the flight ``spec`` names, of ``mission`` as planned."""
    vehicle = make_vehicle(
        spec.vehicle, mission.home, spec.wind, spec.turbulence, spec.seed, airframe=airframe
    )
    config = FlightConfig(
        speed=None,
        laps=spec.laps if spec.duration_s is None else None,
        duration_s=spec.duration_s,
        controller_mode=spec.controller,
        hold_unlimited=False,  # nobody to say "continue": one turn, as `gcs fly` does
    )
    vehicle.connect()
    try:
        return FlightRunner(mission, vehicle, config, plan=plan, airframe=airframe).run().report
    finally:
        vehicle.close()


def fly(spec: FlightSpec) -> dict[str, Any]:
    """Fly one flight of a campaign and return its row (never raises for a bad flight)."""
    wall0 = time.perf_counter()
    row: dict[str, Any] = {
        "flight_id": spec.flight_id,
        **spec.axes(),
        "fly_command": spec.fly_command(),
    }
    try:
        mission = _mission(spec.mission.json_text)
        airframe = _airframe(spec.airframe.toml_text)
        try:
            if spec.field_alt_m is not None:
                mission = with_field_altitude(mission, spec.field_alt_m)
            # As `gcs fly` does, so that its printed command flies the same flight.
            mission = check_mission(mission, airframe)
            below = ground_problem(mission)
            if below is not None:
                raise MissionError((below,))
            unflyable = flight_problem(spec.vehicle, mission, airframe)
            if unflyable is not None:
                raise MissionError((unflyable,))
            plan = plan_mission(mission)
            low = path_ground_problem(plan)
            if low is not None:
                raise MissionError((low,))
        except (MissionError, PlanningError) as exc:
            # This mission cannot be flown with this aircraft at this field, as `gcs fly`
            # says before it flies: no flight failed, none took off.
            row.update(status=Outcome.REFUSED.value, reason=str(exc), **_empty_figures())
        else:
            report = _flown(spec, mission, plan, airframe)
            status, reason = outcome_of(report)
            row.update(status=status.value, reason=reason, **_figures(report))
    except Exception as exc:  # a spec that does not load, JSBSim would not start...
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" ({last[0].filename.rsplit('/', 1)[-1]}:{last[0].lineno})" if last else ""
        row.update(
            status=Outcome.ERROR.value,
            reason=f"{type(exc).__name__}: {exc}{where}",
            **_empty_figures(),
        )
    wall = time.perf_counter() - wall0
    row["wall_time_s"] = wall
    row["realtime_factor"] = row["flight_time_s"] / wall if wall > 0 else 0.0
    return row
