"""A resume that finds no leg back onto the mission: still paused, and said so.

The aircraft holds its pause loiter (safe) when no leg back can be planned; the flight's
record must then say paused, not flying, and the operator hears why. A real point-mass
flight through the flight manager, its interventions' solver refusing every leg as too
steep (the replans fly as usual).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from gcs.core.vehicle import Vehicle
from gcs.flight.events import RESUME_REFUSED
from gcs.mission import load_mission
from gcs.planner.legs import LegSolver
from gcs.planner.pieces import LegPiece
from gcs.server.storage import Store
from gcs.server.workers import (
    FlightManager,
    FlightRequest,
    FlightRun,
    VehicleManager,
    real_runner,
)
from tests.support.server import EXAMPLES
from tests.support.wait import wait_until


class TooSteep(LegSolver):
    """Every leg it checks climbs too steeply: no leg back can be planned."""

    def climb_excess_deg(self, piece: LegPiece) -> float:
        return 30.0


def test_a_resume_with_no_leg_back_leaves_the_flight_paused_and_says_why(
    tmp_path: Path,
) -> None:
    def runner(request: FlightRequest, vehicle: Vehicle, log_path: Path) -> FlightRun:
        run = real_runner(request, vehicle, log_path)
        s = request.mission.settings
        plan = run.plan  # type: ignore[attr-defined]
        run.plan = replace(plan, solver=TooSteep(s.cruise_airspeed_m_s, s.kappa_max, s.degree))  # type: ignore[attr-defined]
        return run

    store = Store(tmp_path)
    flights = FlightManager(store, VehicleManager("pointmass"), runner, write_plots=False)
    try:
        mission = load_mission(EXAMPLES / "paper_mission.plan")
        record = flights.start(FlightRequest(mission, None, None, speed=5.0, laps=20), False)
        wait_until(lambda: store.get_flight(record.id).state == "flying", 60.0, "flying")
        flights.pause(record.id)
        assert store.get_flight(record.id).state == "paused"
        flights.resume(record.id, confirm=False)
        wait_until(
            lambda: store.get_flight(record.id).state == "paused",
            60.0,
            "the record to say paused again",
        )
        active = flights.active
        assert active is not None and active.run is not None
        told = [notice for _, notice in active.notices if notice.kind == RESUME_REFUSED]
        assert told and "no leg back" in told[0].detail, list(active.notices)
        snap = active.run.snapshot()
        assert snap is not None and snap.status.paused and snap.status.kind == "hold"
        # Still the operator's flight: it aborts as any other.
        flights.abort(record.id)
        wait_until(lambda: store.get_flight(record.id).state == "aborted", 60.0, "aborted")
    finally:
        flights.shutdown()
        store.close()
