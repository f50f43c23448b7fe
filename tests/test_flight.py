"""The closed loop: mission -> replanner -> controller -> vehicle, on real physics models."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner, FlightSnapshot
from gcs.flight.log import REPLAN_COLUMNS, TICK_COLUMNS
from gcs.mission import load_mission
from gcs.planner.legs import LegSolver
from gcs.vehicle.registry import make_vehicle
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
    plots = result.plots(tmp_path / "plots")
    assert [p.name for p in plots] == ["tracking.png", "path.png", "curvature.png"]
    assert all(p.stat().st_size > 10_000 for p in plots)


class FlakySolver(LegSolver):
    """Raises on some solves, as a planner bug would."""

    calls = 0

    def solve(self, *args, **kwargs):
        FlakySolver.calls += 1
        if FlakySolver.calls % 7 == 3:
            raise RuntimeError("injected planner failure")
        return super().solve(*args, **kwargs)


def test_planner_exception_keeps_the_last_plan(paper, tmp_path):
    from gcs.planner.replanner import Replanner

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

        assert wait_until(lambda: flown(30.0), 60.0, "30 s of flight").status.leg >= 0
        runner.pause()
        snap = wait_until(
            lambda: (s := runner.snapshot()).status.paused and s, 60.0, "the runner to pause"
        )
        assert snap.status.kind == "hold"
        # Loitering where it was: the reference stays within a circle of 1/kappa_max.
        p0 = snap.reference.p_enu_m
        later = wait_until(lambda: flown(snap.t_s + 20.0), 60.0, "20 s of loiter")
        assert later.status.paused
        assert np.linalg.norm(later.reference.p_enu_m - p0) <= 2 / paper.settings.kappa_max + 1
        runner.resume()
        snap = wait_until(
            lambda: not (s := runner.snapshot()).status.paused and s, 60.0, "the runner to resume"
        )
        assert snap.status.leg >= 0
        # Back on the mission: the rejoining leg takes the aircraft to the reference.
        wait_until(
            lambda: (
                np.linalg.norm((s := runner.snapshot()).state.p_enu_m - s.reference.p_enu_m) < 5.0
            ),
            60.0,
            "the aircraft back within 5 m of the reference",
        )
        assert not runner.done
        runner.abort()
        assert runner.join(timeout=60)
    finally:
        runner.stop()
        runner.join(timeout=60)
    r = runner.result().report
    assert r["aborted"] and not r["completed"]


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
    vehicle = make_vehicle("jsbsim", paper.home, parse_wind("3.4@135"), "moderate", seed=1)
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


@pytest.fixture
def unlimited_mission(make_mission):
    import dataclasses

    from gcs.mission import LoiterExit

    mission = make_mission(
        [
            ("loiter", 0, 0, 50, 60, True, 1),
            ("wp", 300, 50, 50),
            ("loiter", 600, 0, 50, 60, True, 1),
            ("wp", 300, -80, 50),
        ],
        loop_to=0,
    )
    items = list(mission.items)
    items[2] = dataclasses.replace(items[2], exit=LoiterExit.UNLIMITED)
    return mission.with_items(items)


def test_unlimited_loiter_holds_until_told_to_continue(unlimited_mission):
    vehicle = make_vehicle("pointmass", unlimited_mission.home)
    held = FlightRunner(unlimited_mission, vehicle, FlightConfig(duration_s=300)).run()
    assert held.report["laps_completed"] == 0  # still circling item 2 after 300 s

    runner = FlightRunner(
        unlimited_mission, make_vehicle("pointmass", unlimited_mission.home), FlightConfig(laps=1)
    )
    seen: list[float] = []

    def on_event(event):
        status = event.data
        if event.kind == "status" and status.items == (2,) and not seen:
            seen.append(status.t_s)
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
