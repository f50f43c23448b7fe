"""The closed loop: mission -> replanner -> controller -> vehicle, on real physics models."""

from __future__ import annotations

import csv
import itertools
import json
import math
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.core.vehicle import (
    AttitudeCommand,
    InitialCondition,
    OffboardControl,
    VehicleInfo,
    VehicleState,
)
from gcs.core.wind import parse_wind
from gcs.flight import (
    DoneEvent,
    FlightConfig,
    FlightEvent,
    FlightRunner,
    FlightSnapshot,
    ReplanEvent,
    StatusEvent,
    write_plots,
)
from gcs.flight.log import REPLAN_COLUMNS, TICK_COLUMNS, CsvLog
from gcs.flight.progress import FlightStatus, flight_status, is_completed, should_stop
from gcs.mission import Mission, load_mission
from gcs.planner.legs import LegSolver
from gcs.planner.pieces import LegPiece
from gcs.planner.plan import plan_mission
from gcs.planner.reference import MissionReference
from gcs.planner.replanner import Replanner, ReplanResult
from gcs.vehicle.registry import make_vehicle
from tests.support.missions import enu_mission, unlimited_loiter_mission
from tests.support.wait import wait_until

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper_mission.plan"
REPORT_KEYS = (
    "rmse_pos_m",
    "rmse_vel_m_s",
    "roll_min_rad",
    "roll_max_rad",
    "airspeed_min_m_s",
    "max_abs_kappa_ref",
    "t_opt_mean_ms",
    "t_opt_p95_ms",
    "realtime_factor",
    "laps_completed",
    "completed",
)


@pytest.fixture(scope="module")
def paper():
    return load_mission(PAPER)


def test_pointmass_lap_with_logs(paper, tmp_path):
    vehicle = make_vehicle("pointmass", paper.home, parse_wind("2@45"))
    runner = FlightRunner(paper, vehicle, FlightConfig(laps=1), log_path=tmp_path / "f.csv")
    events: list[FlightEvent] = []
    runner.add_listener(events.append)
    result = runner.run()
    r = result.report
    for key in REPORT_KEYS:
        assert key in r
    assert r["completed"] and r["laps_completed"] == 1
    assert r["rmse_pos_m"] < 1.0 and r["rmse_vel_m_s"] < 1.0
    assert r["replans"].get("replanned", 0) > 100
    ticks = np.genfromtxt(result.log_path, delimiter=",", names=True)
    assert tuple(ticks.dtype.names) == TICK_COLUMNS
    assert len(ticks) == r["ticks"] + 1
    assert np.all(np.diff(ticks["t_s"]) > 0)
    assert np.all(np.isfinite(ticks["roll_cmd_rad"]))
    replans = np.genfromtxt(
        result.replans_path, delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    assert tuple(replans.dtype.names) == REPLAN_COLUMNS
    assert set(np.unique(replans["action"])) <= {"replanned", "skipped"}
    # Listeners heard every replan applied, each change of leg, and the end, last.
    assert isinstance(events[-1], DoneEvent) and events[-1].status.completed
    assert not any(isinstance(e, DoneEvent) for e in events[:-1])
    replanned = [e.diagnostics for e in events if isinstance(e, ReplanEvent)]
    assert len(replanned) == r["replans"]["replanned"]
    assert all(d.action == "replanned" for d in replanned)
    legs = [e.status.leg for e in events if isinstance(e, StatusEvent)]
    assert legs[0] == 0 and set(legs) == set(np.unique(ticks["leg"]).astype(int))
    plots = write_plots(result, tmp_path / "plots")
    assert [p.name for p in plots] == ["tracking.png", "path.png", "curvature.png"]
    assert all(p.stat().st_size > 10_000 for p in plots)


def test_stop_conditions(paper, make_mission):
    from dataclasses import replace

    from gcs.planner.pieces import LoiterPiece
    from gcs.planner.plan import plan_mission

    ref = plan_mission(paper).reference()  # a loop
    entry = ref.entry_at(30.0)
    lap0 = flight_status(entry, 30.0, loops=True, paused=False, aborted=False)
    lap1 = replace(lap0, laps_completed=1)
    one_lap, endless = FlightConfig(laps=1), FlightConfig(laps=None)
    timed = FlightConfig(duration_s=10.0)
    cases = [
        # config, t, t_ref, status, aborted at (t_ref), simulated: stops?
        (timed, 9.99, 9.99, lap1, None, True, False),  # a duration wins over laps
        (timed, 10.0, 9.5, lap0, None, True, True),  # the clock, not the reference time
        (one_lap, 30.0, 30.0, lap0, None, True, False),
        (one_lap, 30.0, 30.0, lap1, None, True, True),
        (endless, 30.0, 30.0, lap1, None, True, False),
        (endless, 4 * 3600.0, 30.0, lap1, None, True, True),  # the safety limit
        (one_lap, 30.0, 30.0, lap0, 30.0, True, True),  # a simulator stops on abort
        (one_lap, 30.5, 30.5, lap0, 30.0, False, False),  # an aircraft keeps the loiter
        (one_lap, 31.1, 31.1, lap0, 30.0, False, True),  # a second, then hold
    ]
    for config, t, tr, status, aborted_at, simulated, stops in cases:
        got = should_stop(config, t, tr, entry, status, True, aborted_at, simulated)
        assert got == stops, (config, t, tr, status.laps_completed, aborted_at, simulated)
    assert is_completed(one_lap, 99.0, 99.0, ref, lap1, loops=True)
    assert not is_completed(one_lap, 99.0, 99.0, ref, lap0, loops=True)
    assert is_completed(timed, 10.0, 9.0, ref, lap0, loops=True)

    # A mission without a loop ends one turn into its final loiter.
    plain = plan_mission(
        make_mission([("wp", 0, 0, 50), ("wp", 300, 0, 50), ("loiter", 600, 0, 50, 60, True, 1)])
    ).reference()
    final = plain.entries[-1]
    assert isinstance(final.piece, LoiterPiece)
    turn = 2 * math.pi / final.piece.circle.rate_rad_s
    status = flight_status(final, final.t0_s, loops=False, paused=False, aborted=False)
    for tr, stops in ((final.t0_s + turn - 0.1, False), (final.t0_s + turn, True)):
        assert should_stop(one_lap, tr, tr, final, status, False, None, True) == stops
    assert is_completed(one_lap, final.t0_s, final.t0_s + 1.0, plain, status, loops=False)
    assert not is_completed(one_lap, 5.0, 5.0, plain, status, loops=False)


def test_log_rows_are_written_by_column_name(tmp_path):
    log = CsvLog(tmp_path / "r.csv", REPLAN_COLUMNS)
    # Given in reverse order, each value still lands under its own name.
    row = {name: float(i) for i, name in enumerate(REPLAN_COLUMNS)}
    log.write_row(dict(reversed(row.items())))
    with pytest.raises(KeyError):  # a column missing, another one in its place
        log.write_row({**{k: v for k, v in row.items() if k != "late"}, "lat": 0.0})
    with pytest.raises(ValueError):
        log.write_row({**row, "extra": 1.0})
    log.close()
    back = np.genfromtxt(log.path, delimiter=",", names=True)
    assert back.size == 1
    for i, name in enumerate(REPLAN_COLUMNS):
        assert back[name] == float(i)


class FlakySolver(LegSolver):
    """Raises on some solves, as a planner bug would."""

    calls = 0

    def solve(self, *args, **kwargs):
        FlakySolver.calls += 1
        if FlakySolver.calls % 7 == 3:
            raise RuntimeError("injected planner failure")
        return super().solve(*args, **kwargs)


def test_planner_exception_keeps_the_last_plan(paper, tmp_path):
    s = paper.settings
    replanner = Replanner(FlakySolver(s.cruise_airspeed_m_s, s.kappa_max, s.degree))
    vehicle = make_vehicle("pointmass", paper.home)
    runner = FlightRunner(
        paper, vehicle, FlightConfig(laps=1), log_path=tmp_path / "f.csv", replanner=replanner
    )
    result = runner.run()
    assert result.report["completed"]
    replans = np.genfromtxt(
        result.replans_path, delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    kept = replans[replans["action"] == "kept"]
    assert len(kept) > 10
    assert all("injected planner failure" in reason for reason in kept["reason"])
    assert result.report["rmse_pos_m"] < 1.0  # flew on, on the kept plans


class SwingingSolveTime(Replanner):
    """A solve time estimate that swings, as on a loaded machine: every other replan
    switches before the one applied just before it."""

    def __init__(self, solver: LegSolver) -> None:
        super().__init__(solver)
        self._next = itertools.cycle([0.6, 0.05])

    def replan(self, reference: MissionReference, t_s: float) -> ReplanResult:
        self.t_opt_s = next(self._next)
        return super().replan(reference, t_s)


def test_a_replan_switching_before_the_last_one_is_dropped(paper, tmp_path):
    s = paper.settings
    replanner = SwingingSolveTime(LegSolver(s.cruise_airspeed_m_s, s.kappa_max, s.degree))
    runner = FlightRunner(
        paper,
        make_vehicle("pointmass", paper.home),
        FlightConfig(laps=1, max_duration_s=300.0),
        log_path=tmp_path / "f.csv",
        replanner=replanner,
    )
    result = runner.run()
    assert result.report["completed"]
    # The reference point never jumps: it moves on at most the cruise speed.
    ticks = np.genfromtxt(result.log_path, delimiter=",", names=True)
    ref = np.column_stack([ticks["ref_x_m"], ticks["ref_y_m"], ticks["ref_z_m"]])
    steps = np.linalg.norm(np.diff(ref, axis=0), axis=1)
    assert steps.max() <= 1.01 * s.cruise_airspeed_m_s / 100.0
    replans = np.genfromtxt(
        result.replans_path, delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    dropped = replans[replans["action"] == "dropped"]
    assert len(dropped) > 10
    assert set(dropped["reason"]) == {"switches before the last plan applied"}
    # Switch times of the plans applied only go forward; each dropped one went back.
    last_switch = -np.inf
    for row in replans:
        if row["action"] == "replanned":
            assert row["t_switch_s"] >= last_switch
            last_switch = row["t_switch_s"]
        elif row["action"] == "dropped":
            assert row["t_switch_s"] < last_switch


def test_pause_resume_and_abort_in_real_time(paper):
    vehicle = make_vehicle("pointmass", paper.home)
    # Laps to spare: the checks wait for conditions, and a loaded machine may take its
    # time; the flight ends with the abort.
    runner = FlightRunner(paper, vehicle, FlightConfig(speed=20.0, laps=3))
    runner.start()
    try:

        def flown(t_s: float) -> FlightSnapshot | None:
            snap = runner.snapshot()
            return snap if snap is not None and snap.t_s >= t_s else None

        def paused(value: bool) -> FlightSnapshot | None:
            snap = runner.snapshot()
            return snap if snap is not None and snap.status.paused is value else None

        def on_reference() -> bool:
            snap = runner.snapshot()
            assert snap is not None
            return bool(np.linalg.norm(snap.state.p_enu_m - snap.reference.p_enu_m) < 5.0)

        assert wait_until(lambda: flown(30.0), 60.0, "30 s of flight").status.leg >= 0
        runner.pause()
        snap = wait_until(lambda: paused(True), 60.0, "the runner to pause")
        assert snap.status.kind == "hold"
        # Loitering where it was: the reference stays within a circle of 1/kappa_max.
        p0 = snap.reference.p_enu_m
        later = wait_until(lambda: flown(snap.t_s + 20.0), 60.0, "20 s of loiter")
        assert later.status.paused
        assert np.linalg.norm(later.reference.p_enu_m - p0) <= 2 / paper.settings.kappa_max + 1
        runner.resume()
        # The leg back is planned off the control thread, to start a second ahead of the
        # resume: until then the aircraft flies on round the loiter.
        wait_until(
            lambda: (snap := paused(False)) is not None and snap.status.leg >= 0,
            60.0,
            "the runner to resume onto a leg of the mission",
        )
        # Back on the mission: the rejoining leg takes the aircraft to the reference.
        wait_until(on_reference, 60.0, "the aircraft back within 5 m of the reference")
        assert not runner.done
        runner.abort()
        assert runner.join(timeout=60)
    finally:
        runner.stop()
        runner.join(timeout=60)
    result = runner.result()
    assert result is not None
    assert result.report["aborted"] and not result.report["completed"]


class SlowClimbCheck(LegSolver):
    """Its first climb check takes 1.5 s: a leg back solved on a busy machine."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.slow_s = 1.5

    def climb_excess_deg(self, piece: LegPiece) -> float:
        if self.slow_s:
            time.sleep(self.slow_s)
            self.slow_s = 0.0
        return super().climb_excess_deg(piece)


def test_a_resume_planned_for_seconds_never_holds_the_control_loop(tmp_path, paper):
    """The leg back after a pause is planned off the control thread: the loop ticks on
    round the pause loiter meanwhile (planned on it, the commands stopped for as long as
    the solve, and over MAVLink the link's 1 s watchdog put the aircraft in Hold)."""
    plan = plan_mission(paper)
    s = paper.settings
    slow = SlowClimbCheck(s.cruise_airspeed_m_s, s.kappa_max, s.degree)
    log = tmp_path / "flight.csv"
    runner = FlightRunner(
        paper,
        make_vehicle("pointmass", paper.home),
        FlightConfig(speed=2.0, laps=3),
        log_path=log,
        plan=replace(plan, solver=slow),  # the interventions' solver
        replanner=Replanner(plan.solver),  # the replans as usual
    )
    runner.start()
    try:

        def status() -> FlightStatus | None:
            snap = runner.snapshot()
            return snap.status if snap is not None else None

        wait_until(lambda: (st := status()) is not None and st.t_s >= 4.0, 60.0, "4 s of flight")
        runner.pause()
        wait_until(lambda: (st := status()) is not None and st.paused, 60.0, "the pause")
        runner.resume()
        wait_until(
            lambda: (st := status()) is not None and not st.paused and st.leg >= 0,
            60.0,
            "the resume onto a leg of the mission",
        )
        runner.abort()
        assert runner.join(timeout=60)
    finally:
        runner.stop()
        runner.join(timeout=60)
    assert slow.slow_s == 0.0, "the slow check never ran"
    with log.open() as f:
        utc_s = np.array([float(row["utc_s"]) for row in csv.DictReader(f)])
    # Ticks every 5 ms of wall time; a busy machine delays some, never by the solve's 1.5 s.
    assert np.diff(utc_s).max() < 1.0, np.diff(utc_s).max()


def test_join_returns_once_a_slow_listener_has_the_end() -> None:
    """A paced flight's listeners lag behind it; join() waits for them to have every
    event, the end last, as run() does."""
    heard: list[FlightEvent] = []

    def slow(event: FlightEvent) -> None:
        time.sleep(0.3)
        heard.append(event)

    mission = enu_mission([("loiter", 0, 0, 100, 80, True, 1)])
    runner = FlightRunner(
        mission,
        make_vehicle("pointmass", mission.home),
        FlightConfig(duration_s=2.0, speed=4.0, replan=False),
    )
    runner.add_listener(slow)
    runner.start()
    assert runner.join(timeout=60.0)
    assert runner.done and heard and isinstance(heard[-1], DoneEvent)


@pytest.mark.jsbsim
@pytest.mark.slow
def test_paper_mission_in_2_m_s_wind_from_the_north_east(paper):
    vehicle = make_vehicle("jsbsim", paper.home, parse_wind("2@45"))
    r = FlightRunner(paper, vehicle, FlightConfig(laps=1)).run().report
    assert r["completed"] and r["laps_completed"] >= 1
    assert r["rmse_pos_m"] <= 3.0
    assert r["rmse_vel_m_s"] <= 1.5
    bank_limit = math.radians(paper.settings.bank_limit_deg + 10.0)
    assert -bank_limit <= r["roll_min_rad"] and r["roll_max_rad"] <= bank_limit
    assert r["airspeed_min_m_s"] >= 8.5 + 2.0  # the JSBSim Bixler stalls at 8.5 m/s
    assert r["max_abs_kappa_ref"] <= 1.05 * paper.settings.kappa_max


@pytest.mark.jsbsim
@pytest.mark.slow
def test_paper_mission_in_3_4_m_s_wind_with_moderate_turbulence(paper):
    # Seed 0: the gusts this test has always flown (before seeds were shifted by one,
    # seed 1 flew them too). Other seeds spread widely: 2.4 to 17.5 m over seeds 0-3
    # (docs/campaigns.md).
    vehicle = make_vehicle("jsbsim", paper.home, parse_wind("3.4@135"), "moderate", seed=0)
    r = FlightRunner(paper, vehicle, FlightConfig(laps=1)).run().report
    assert r["completed"]
    assert r["rmse_pos_m"] <= 6.0


def gcs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=300
    )


def test_gcs_fly_report(tmp_path):
    out = gcs(
        "fly", str(PAPER), "--vehicle", "pointmass", "--duration", "30",
        "--report", str(tmp_path / "r.json"), "--log", str(tmp_path / "f.csv"),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    for key in REPORT_KEYS:
        assert key in report
    assert report["flight_time_s"] == pytest.approx(30.0, abs=0.02)
    assert "RMSE position" in out.stdout


@pytest.mark.parametrize(
    "args",
    [
        ["fly", str(PAPER), "--vehicle", "glider"],
        ["fly", str(PAPER), "--wind", "strong"],
        ["fly", str(PAPER), "--turbulence", "hurricane"],
        ["fly", str(PAPER), "--laps", "0"],
        ["fly", str(PAPER), "--laps", "2", "--duration", "10"],
        ["fly", str(PAPER), "--speed", "-1"],
        ["fly", "missing.plan"],
        ["fly", str(PAPER), "--vehicle", "mavlink:nonsense"],
        ["fly", str(PAPER), "--vehicle", "pointmass", "--turbulence", "light"],
    ],
)
def test_gcs_fly_bad_input(args):
    out = gcs(*args)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


@pytest.mark.parametrize(
    ("args", "words", "not_said"),
    [
        (["--wind", "5@inf"], ["'5@inf'", "direction"], "speed"),
        (["--seed", "-1"], ["--seed", "0 or more"], "non-negative integer"),
    ],
)
def test_gcs_fly_names_what_is_wrong(args, words, not_said):
    out = gcs("fly", str(PAPER), "--vehicle", "pointmass", "--duration", "1", *args)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    for word in words:
        assert word in out.stderr, (word, out.stderr)
    assert not_said not in out.stderr


@pytest.fixture
def unlimited_mission() -> Mission:
    return unlimited_loiter_mission()


def test_unlimited_loiter_holds_until_told_to_continue(unlimited_mission):
    vehicle = make_vehicle("pointmass", unlimited_mission.home)
    held = FlightRunner(unlimited_mission, vehicle, FlightConfig(duration_s=300)).run()
    assert held.report["laps_completed"] == 0  # still circling item 2 after 300 s

    runner = FlightRunner(
        unlimited_mission, make_vehicle("pointmass", unlimited_mission.home), FlightConfig(laps=1)
    )
    seen: list[float] = []

    def on_event(event: FlightEvent) -> None:
        if isinstance(event, StatusEvent) and event.status.items == (2,) and not seen:
            seen.append(event.status.t_s)
            runner.continue_mission()

    runner.add_listener(on_event)
    report = runner.run().report
    assert seen and report["completed"] and report["laps_completed"] == 1

    # Without anyone to ask (the command line), it is one turn.
    once = FlightRunner(
        unlimited_mission,
        make_vehicle("pointmass", unlimited_mission.home),
        FlightConfig(laps=1, hold_unlimited=False),
    ).run()
    assert once.report["completed"]


class Autopilot:
    """A vehicle that is not simulated, with the PX4 capability to hand control over.

    The point-mass model stands in for the aircraft; ``calls`` records the order of what
    the runner asked. ``fail_at_step`` raises there, as a lost link would.
    """

    def __init__(self, mission, offboard: bool = True, fail_at_step: int | None = None) -> None:
        self.inner = make_vehicle("pointmass", mission.home)
        start = plan_start(mission)
        # Off the mission, as a real aircraft is when the flight starts.
        self.inner.reset(InitialCondition(start.p_enu_m + np.array([40.0, -30.0, 0.0]),
                                          start.v_enu_m_s))  # fmt: skip
        self.calls: list[str] = []
        self.fail_at_step = fail_at_step
        self.offboard = offboard

    @property
    def info(self) -> VehicleInfo:
        return VehicleInfo("autopilot", simulated=False)

    def connect(self) -> None: ...

    def close(self) -> None: ...

    def reset(self, initial: InitialCondition) -> VehicleState:
        raise AssertionError("a real aircraft is not reset")

    def send(self, command: AttitudeCommand) -> None:
        if not self.calls or self.calls[-1] != "send":
            self.calls.append("send")
        self.inner.send(command)

    def step(self, dt_s: float) -> VehicleState:
        self.calls.append("step")
        if self.fail_at_step is not None and self.calls.count("step") >= self.fail_at_step:
            raise ConnectionError("link lost")
        return self.inner.step(dt_s)

    def state(self) -> VehicleState:
        return self.inner.state()


class OffboardAutopilot(Autopilot):
    def start_offboard(self) -> None:
        self.calls.append("start_offboard")

    def hold(self) -> None:
        self.calls.append("hold")


def plan_start(mission):
    from gcs.planner.plan import plan_mission

    return plan_mission(mission).reference().sample(0.0)


def test_offboard_capability_is_asked_for_by_type(paper):
    from gcs.vehicle.px4.vehicle import MavlinkVehicle

    assert issubclass(MavlinkVehicle, OffboardControl)
    assert not isinstance(make_vehicle("pointmass", paper.home), OffboardControl)
    assert not isinstance(Autopilot(paper), OffboardControl)
    assert isinstance(OffboardAutopilot(paper), OffboardControl)


@pytest.mark.parametrize("fail_at_step", [None, 50])
def test_a_real_aircraft_is_taken_over_and_handed_back(paper, fail_at_step):
    vehicle = OffboardAutopilot(paper, fail_at_step=fail_at_step)
    config = FlightConfig(speed=100.0, duration_s=2.0)
    report = FlightRunner(paper, vehicle, config).run().report
    calls = vehicle.calls
    # A holding command streams before OFFBOARD is asked for, and before the first step.
    assert calls[:3] == ["send", "start_offboard", "send"]
    # Whatever ended the flight, the autopilot gets the aircraft back, last.
    assert calls[-1] == "hold" and calls.count("hold") == 1
    assert calls.count("step") == (200 if fail_at_step is None else fail_at_step)
    assert bool(report["error"]) == (fail_at_step is not None)


def test_a_real_vehicle_without_offboard_is_flown_as_it_is(paper):
    vehicle = Autopilot(paper)
    report = FlightRunner(paper, vehicle, FlightConfig(speed=100.0, duration_s=1.0)).run().report
    assert not report["error"] and report["completed"]
    assert set(vehicle.calls) == {"send", "step"}


@pytest.mark.jsbsim
@pytest.mark.slow
def test_no_replan_reverses_the_reference_at_a_corner(tmp_path):
    """The corner mission over a 500 m field in moderate turbulence, seed 16 (path form).

    At its fourth corner a replan's QP made a hairpin between its curvature rows, a metre
    long, in a piece of 110 s: the runner's check sampled that piece every 1.5 m and
    stepped over it, and the reference reversed between two ticks while the aircraft flew
    on (47 m off in 1-2 m/s of wind, 12 m RMSE). The check also samples each segment
    evenly in its own parameter now, which crowds the samples into the hairpin.
    """
    from gcs.bench.robustness import mission as grid_mission
    from gcs.core.wind import Wind

    mission = grid_mission("corners", 500.0)
    vehicle = make_vehicle("jsbsim", mission.home, Wind(3.4, 135.0), "moderate", 16)
    vehicle.connect()
    log_path = tmp_path / "flight.csv"
    try:
        config = FlightConfig(laps=1, hold_unlimited=False)
        report = FlightRunner(mission, vehicle, config, log_path=log_path).run().report
    finally:
        vehicle.close()
    assert report["status"] == "completed"
    ticks = np.genfromtxt(log_path, delimiter=",", names=True, dtype=None, encoding=None)
    heading = np.unwrap(np.arctan2(ticks["ref_vx_m_s"], ticks["ref_vy_m_s"]))
    # A 50 m circle at 14 m/s turns 0.3 deg a tick (50 Hz); a reversal, 180 at once.
    assert np.degrees(np.max(np.abs(np.diff(heading)))) < 20.0
    assert report["rmse_pos_m"] < 6.0


@pytest.mark.jsbsim
def test_the_benchmarks_replayed_controller_flies_the_same_flight() -> None:
    # `gcs bench flight` bounds what a faster controller could give by replaying the
    # controller's steps; the bound means something only if the flight is the same.
    from gcs.bench.flight import controller_free

    free = controller_free(duration_s=20.0)
    assert free["same_flight"], free
    assert free["controller_replayed_x"] > 0 and free["with_controller_x"] > 0
