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

import csv
import functools
import itertools
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from gcs.bench.mavlink import fly_pair
from gcs.core.vehicle import VehicleState
from gcs.flight import (
    DoneEvent,
    FlightConfig,
    FlightResult,
    FlightRunner,
    NoticeEvent,
    ReplanEvent,
)
from gcs.flight.events import WIND_OVER_PLAN, FlightEvent
from gcs.mavlink.relay import UdpRelay
from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.px4 import MavlinkVehicle
from gcs.vehicle.sitl import MavlinkSitl, SitlParams
from tests.support.missions import HOME, enu_mission

pytestmark = pytest.mark.realtime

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
    """Both aircraft start 50 m above home heading north and join the mission from there
    (`gcs bench mavlink` flies the same pair at real time and gives the RMSE ratio)."""
    pair = fly_pair(tmp_path, SPEED)
    d, m = pair["direct"], pair["mavlink"]
    assert d["completed"] and m["completed"], m.get("error")
    assert m["laps_completed"] == 1
    modes = pair["modes"]
    assert "OFFBOARD" in modes and modes[-1] != "OFFBOARD"  # handed back to PX4 at the end
    assert pair["legs_flown"]["mavlink"] == pair["legs_flown"]["direct"] == pair["planned_legs"]
    off_path_m, off_path_direct_m = (
        pair["off_path_median_m"]["mavlink"],
        pair["off_path_median_m"]["direct"],
    )
    assert off_path_m <= off_path_direct_m + MEDIAN_MARGIN_M, (off_path_m, off_path_direct_m)
    assert m["rmse_pos_m"] <= RMSE_BOUND_M, (m["rmse_pos_m"], d["rmse_pos_m"])


class StallingVehicle(MavlinkVehicle):
    """The link, but the loop's thread held for 2 s in its 300th step (as a machine that
    swaps, or a pause of the whole process, would hold it)."""

    steps = 0

    def step(self, dt_s: float) -> VehicleState:
        self.steps += 1
        if self.steps == 300:
            time.sleep(2.0)
        return super().step(dt_s)


def fly_over_mavlink(
    config: FlightConfig,
    log_path: Path | None = None,
    listener: Callable[[FlightEvent], None] | None = None,
    vehicle_type: type[MavlinkVehicle] = MavlinkVehicle,
    loiter_radius_m: float = 80.0,
    wind_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    act: Callable[[FlightRunner, FlightEvent], None] | None = None,
    link: Callable[[MavlinkSitl], str] | None = None,
) -> FlightResult:
    """A racetrack flown by the point mass behind the simulated PX4, both at SPEED;
    ``act(runner, event)`` for each event, as an operator watching it; ``link(sim)``
    the connection string to reach the simulator by (a relay), if not directly."""
    mission = enu_mission(
        [
            ("loiter", 0, 0, 100, loiter_radius_m, True, 1),
            ("wp", 400, 100, 100),
            ("wp", 200, -300, 100),
        ],
        loop_to=0,
    )
    simulator = PointMassVehicle(wind_enu_m_s=wind_enu_m_s)
    with MavlinkSitl(simulator, port=0, speed=SPEED, params=SitlParams(home=HOME)) as sim:
        connection = sim.connection_string if link is None else link(sim)
        vehicle = vehicle_type(connection, home=HOME)
        vehicle.connect()
        try:
            runner = FlightRunner(mission, vehicle, config, log_path=log_path)
            if act is not None:
                runner.add_listener(functools.partial(act, runner))
            if listener is not None:
                runner.add_listener(listener)
            return runner.run()
        finally:
            vehicle.close()


def test_a_flight_on_the_autopilots_clock_keeps_its_tick_rate(tmp_path: Path) -> None:
    """A real aircraft's flight time is the autopilot's clock, but its loop keeps a
    schedule of its own: no more ticks than the control rate allows (a loop paced on the
    telemetry's stamps spun between two of them, and slept through a stamp that jumped
    ahead until the link's 1 s command watchdog put the aircraft in Hold)."""
    config = FlightConfig(duration_s=8.0, speed=SPEED)
    report = fly_over_mavlink(config, log_path=tmp_path / "flight.csv").report
    assert report["status"] == "completed", report
    with (tmp_path / "flight.csv").open() as f:
        utc_s = [float(row["utc_s"]) for row in csv.DictReader(f)]
    assert len(utc_s) == report["ticks"] + 1
    period_s = 1.0 / (config.control_rate_hz * SPEED)
    # One tick per period at most, from the first tick to the last (a busy machine
    # makes fewer, never more) ...
    assert report["ticks"] <= (utc_s[-1] - utc_s[0]) / period_s + 2, report["ticks"]
    # ... and not a fraction of them: paced on the telemetry's stamps, the loop made
    # 31 of 600 ticks in a 6 s flight and 125 of 805 in this one; on its own schedule,
    # 592 of 600 at a load average of 7.
    scheduled = report["flight_time_s"] * config.control_rate_hz
    assert report["ticks"] >= 0.25 * scheduled, (report["ticks"], scheduled)
    assert "command_timeout" not in (tmp_path / "flight.events.csv").read_text()


def test_a_stalled_loop_is_told_as_the_ground_stations_failure() -> None:
    """The loop's thread held for 2 s: the link's watchdog hands the aircraft to Hold
    after 1 s without a command, and the flight ends saying that the ground station
    stalled, not that the vehicle was lost."""
    config = FlightConfig(duration_s=60.0, speed=SPEED)
    report = fly_over_mavlink(config, vehicle_type=StallingVehicle).report
    assert report["status"] == "error", report
    reason = str(report["reason"])
    assert "control loop stalled" in reason and "no command for 1 s" in reason, reason
    assert "AUTO.LOITER" in reason, reason


def test_a_slow_listener_never_holds_the_control_loop(tmp_path: Path) -> None:
    """A listener that takes 2 s over one event (a listener held the loop's thread as
    long, and the link's watchdog put the aircraft in Hold after 1 s: the test above's
    stall). Its events come to it all the same, in order, the end last."""
    heard: list[FlightEvent] = []

    def slow(event: FlightEvent) -> None:
        if isinstance(event, ReplanEvent) and not any(isinstance(e, ReplanEvent) for e in heard):
            time.sleep(2.0)
        heard.append(event)

    config = FlightConfig(duration_s=8.0, speed=SPEED)
    report = fly_over_mavlink(config, log_path=tmp_path / "flight.csv", listener=slow).report
    assert report["status"] == "completed", report
    assert "command_timeout" not in (tmp_path / "flight.events.csv").read_text()
    with (tmp_path / "flight.csv").open() as f:
        utc_s = [float(row["utc_s"]) for row in csv.DictReader(f)]
    # Ticks every 5 ms of wall time; a busy machine delays some, never by the listener's 2 s.
    assert max(b - a for a, b in itertools.pairwise(utc_s)) < 1.0
    assert any(isinstance(e, ReplanEvent) for e in heard), "no replan came"
    assert isinstance(heard[-1], DoneEvent) and heard[-1].status.completed
    replan_t_s = [e.diagnostics.t_s for e in heard if isinstance(e, ReplanEvent)]
    assert replan_t_s == sorted(replan_t_s)


def test_the_wind_px4_estimates_is_told_when_the_turns_were_not_planned_for_it() -> None:
    """8 m/s of wind, from PX4's WIND_COV, against a 45 m loiter planned for still air
    (it flies in up to 3.6 m/s): the flight says so, and the operator aborts."""
    told: list[NoticeEvent] = []

    def operator(runner: FlightRunner, event: FlightEvent) -> None:
        if isinstance(event, NoticeEvent) and event.kind == WIND_OVER_PLAN:
            told.append(event)
            runner.abort()

    report = fly_over_mavlink(
        FlightConfig(duration_s=120.0, speed=SPEED),
        loiter_radius_m=45.0,
        wind_enu_m_s=(0.0, -8.0, 0.0),
        act=operator,
    ).report
    assert len(told) == 1, told
    assert "45 m loiter" in told[0].detail and "plan_wind_m_s" in told[0].detail, told[0]
    # The estimate comes with the telemetry before the flight starts, so the notice comes
    # at once (from a first estimate of 0 the 20 s average passes 4.1 m/s in 15 s); the
    # operator's abort then ends the flight long before its 120 s.
    assert report["status"] == "aborted", report
    assert report["flight_time_s"] < 60.0, report["flight_time_s"]


def test_a_link_lost_in_flight_is_told_as_the_link_not_the_autopilot() -> None:
    """The radio cut both ways in flight: the flight ends vehicle_lost for the link, not
    for the autopilot leaving OFFBOARD (nothing was heard from it: it may well still be
    in OFFBOARD); and the Hold that cannot reach it is said to have failed."""
    relays: list[UdpRelay] = []
    told: list[NoticeEvent] = []

    def relayed(sim: MavlinkSitl) -> str:
        relays.append(UdpRelay(sim.port).start())
        return relays[0].connection_string

    def cut(runner: FlightRunner, event: FlightEvent) -> None:
        if isinstance(event, NoticeEvent):
            told.append(event)
        if isinstance(event, ReplanEvent):
            relays[0].block()

    try:
        report = fly_over_mavlink(
            FlightConfig(duration_s=60.0, speed=SPEED), act=cut, link=relayed
        ).report
    finally:
        for relay in relays:
            relay.close()
    assert report["status"] == "vehicle_lost", report
    reason = str(report["reason"])
    assert "link to the aircraft was lost" in reason and "last mode heard" in reason, reason
    assert "left OFFBOARD" not in reason, reason
    assert any(e.kind == "hold_failed" for e in told), [e.kind for e in told]
