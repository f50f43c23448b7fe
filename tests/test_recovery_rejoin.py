"""After a recovery: the leg back onto the mission is tried again from the hold, and a
flight that can plan none within a bound ends, told as such (issue 11: never hold for
ever with nobody told).

The point-mass aircraft is put into a recovery by a gust its airspeed sensor reports
(a short drop under 1.08 x stall); the leg back is made unplannable by a leg solver
that finds every leg steeper than the climb limits.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.core.vehicle import VehicleState
from gcs.flight import FlightConfig, FlightRunner, Outcome
from gcs.flight.runner import REJOIN_GIVE_UP_S, REJOIN_RETRY_S
from gcs.mission import Mission
from gcs.planner.legs import LegSolver
from gcs.planner.pieces import LegPiece
from gcs.planner.plan import plan_mission
from gcs.planner.replanner import Replanner
from gcs.vehicle.pointmass import PointMassVehicle
from tests.support.missions import enu_mission
from tests.support.vehicles import WrappedVehicle

#: When the airspeed sensor reads low, and for how long (s): long enough for a recovery,
#: shorter than the second under stall that would be a loss of control.
GUST_AT_S, GUST_S = 30.0, 0.4


def racetrack() -> Mission:
    return enu_mission(
        [
            ("loiter", 0, 0, 50.0, 60, True, 1),
            ("wp", 250, 60, 50.0),
            ("loiter", 500, 0, 50.0, 60, True, 1),
            ("wp", 250, -80, 50.0),
        ],
        loop_to=0,
    )


class LowAirspeedReading(WrappedVehicle):
    """A point mass whose airspeed reads 8.5 m/s (under 1.08 x stall) for a moment: a
    tailwind gust in its wind estimate."""

    def __init__(self) -> None:
        super().__init__(PointMassVehicle())

    def _reading(self, state: VehicleState) -> VehicleState:
        if GUST_AT_S <= state.t_s < GUST_AT_S + GUST_S:
            # The controller's airspeed is the ground velocity less the wind estimate.
            speed = float(np.linalg.norm(state.v_enu_m_s))
            wind = state.v_enu_m_s * (1.0 - 8.5 / speed)
            return replace(state, wind_enu_m_s=wind, airspeed_m_s=8.5)
        return state

    def step(self, dt_s: float) -> VehicleState:
        return self._reading(self.inner.step(dt_s))

    def state(self) -> VehicleState:
        return self._reading(self.inner.state())


class SteepUntil(LegSolver):
    """Every leg it is asked to check is too steep, for its first ``refusals`` checks
    (``None``: for ever): the leg back cannot be planned."""

    def __init__(self, *args: object, refusals: int | None = None) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.refusals = refusals
        self.checks = 0

    def climb_excess_deg(self, piece: LegPiece) -> float:
        self.checks += 1
        if self.refusals is None or self.checks <= self.refusals:
            return 30.0
        return super().climb_excess_deg(piece)


def stranding_runner(
    log: Path, refusals: int | None, speed: float | None = None
) -> tuple[FlightRunner, SteepUntil]:
    """The racetrack flown through the gust, its leg backs refused ``refusals`` times;
    paced at ``speed`` (legs back then planned off the control thread)."""
    mission = racetrack()
    plan = plan_mission(mission)
    s = mission.settings
    steep = SteepUntil(s.cruise_airspeed_m_s, s.kappa_max, s.degree, refusals=refusals)
    runner = FlightRunner(
        mission,
        LowAirspeedReading(),
        FlightConfig(laps=1, max_duration_s=1200.0, speed=speed),
        log_path=log,
        plan=replace(plan, solver=steep),
        replanner=Replanner(plan.solver, t_opt_s=0.005),  # the replans as usual
    )
    return runner, steep


def fly(
    tmp_path: Path, refusals: int | None, speed: float | None = None
) -> tuple[dict, list[dict], SteepUntil]:
    log = tmp_path / "flight.csv"
    runner, steep = stranding_runner(log, refusals, speed)
    report = runner.run().report
    with log.with_suffix(".events.csv").open() as f:
        events = list(csv.DictReader(f))
    return report, events, steep


def rejoins(events: list[dict]) -> list[tuple[float, str]]:
    return [(float(e["t_s"]), e["detail"]) for e in events if e["kind"] == "rejoin"]


@pytest.mark.slow
def test_a_leg_back_that_cannot_be_planned_ends_the_flight_told_as_such(tmp_path: Path) -> None:
    report, events, steep = fly(tmp_path, refusals=None)
    assert ("envelope", "recovery") in {(e["kind"], e["detail"].split(":")[0]) for e in events}
    tries = rejoins(events)
    assert tries[0][1].startswith("loiter: recovered after")
    assert tries[-1][1].startswith("given up: no leg back")
    # Tried again from the hold at intervals, then given up at the bound, not at the
    # flight's time limit (1200 s), not as an error, and never as a good end (gcs fly
    # exits 1: the mission was not flown).
    t_first, t_end = tries[0][0], tries[-1][0]
    assert t_end - t_first >= REJOIN_GIVE_UP_S
    assert t_end - t_first < REJOIN_GIVE_UP_S + 2 * REJOIN_RETRY_S
    n_tries = int(REJOIN_GIVE_UP_S / REJOIN_RETRY_S) + 1
    assert f"({n_tries} tries over" in tries[-1][1]
    assert steep.checks >= n_tries  # every try planned legs (straight and by detours)
    assert report["status"] == Outcome.DIVERGED.value and report["completed"] is False
    reason = report["reason"]
    assert "no leg back onto the mission" in reason and "an operator must take over" in reason
    assert report["flight_time_s"] < 1200.0
    last = events[-1]
    assert (last["kind"], last["detail"]) == ("outcome", f"diverged: {reason}")


@pytest.mark.slow
def test_the_leg_back_is_planned_from_the_hold_when_a_later_try_can(tmp_path: Path) -> None:
    # The first tries fail (the recovery's own and a few from the hold), a later one
    # plans: the lap is then flown to its end.
    report, events, _ = fly(tmp_path, refusals=20)
    tries = rejoins(events)
    assert tries[0][1].startswith("loiter: recovered after")
    assert tries[-1][1].startswith("planned: leg back planned from the hold")
    assert report["status"] == Outcome.COMPLETED.value, report["reason"]
    assert np.isfinite(report["rmse_pos_m"])


@pytest.mark.slow
def test_a_pause_in_the_hold_resumes_onto_the_leg_the_recovery_interrupted(
    tmp_path: Path,
) -> None:
    """The operator pauses while the aircraft holds with no leg back, then resumes once a
    leg can be planned: the resume plans it onto the mission (the hold itself has no leg
    to go back to) and the lap is flown to its end."""
    log = tmp_path / "flight.csv"
    runner, steep = stranding_runner(log, refusals=None)
    asked: list[str] = []

    def operator(event: object) -> None:
        status = getattr(event, "status", None)
        if status is None:
            return
        if not asked and runner._stranded is not None:
            asked.append("pause")
            runner.pause()
        elif asked == ["pause"] and status.paused:
            asked.append("resume")
            steep.refusals = 0  # legs can be planned again
            runner.resume()

    runner.add_listener(operator)
    report = runner.run().report
    assert asked == ["pause", "resume"]
    assert report["status"] == Outcome.COMPLETED.value, report["reason"]
    with log.with_suffix(".events.csv").open() as f:
        kinds = [(e["kind"], e["detail"].split(":")[0]) for e in csv.DictReader(f)]
    assert ("rejoin", "loiter") in kinds and ("rejoin", "given up") not in kinds


#: Paced well above real time, so that the hold's two minutes take seconds.
PACED = 20.0


@pytest.mark.slow
def test_paced_the_legs_back_are_planned_off_the_loop_and_still_given_up_at_the_bound(
    tmp_path: Path,
) -> None:
    report, events, steep = fly(tmp_path, refusals=None, speed=PACED)
    tries = rejoins(events)
    assert tries[0][1].startswith("loiter: recovered after")
    assert "while the leg back is planned" in tries[0][1]
    assert tries[-1][1].startswith("given up: no leg back")
    t_first, t_end = tries[0][0], tries[-1][0]
    assert REJOIN_GIVE_UP_S <= t_end - t_first < REJOIN_GIVE_UP_S + 2 * REJOIN_RETRY_S + 5.0
    assert steep.checks >= int(REJOIN_GIVE_UP_S / REJOIN_RETRY_S)
    assert report["status"] == Outcome.DIVERGED.value and report["completed"] is False


@pytest.mark.slow
def test_paced_a_leg_back_planned_off_the_loop_takes_the_lap_to_its_end(tmp_path: Path) -> None:
    report, events, _ = fly(tmp_path, refusals=20, speed=PACED)
    tries = rejoins(events)
    assert tries[-1][1].startswith("planned: leg back planned from the hold")
    assert report["status"] == Outcome.COMPLETED.value, report["reason"]
    assert np.isfinite(report["rmse_pos_m"])
