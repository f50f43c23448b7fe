"""Flight campaigns: a grid flown to one row per flight, resumed after a kill, on Ray too."""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import shlex
import signal
import socket
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from gcs.aircraft.airframe import dumps_airframe, load_airframe
from gcs.campaign import (
    AirframeSource,
    Campaign,
    CampaignGrid,
    FlightSpec,
    LocalExecutor,
    MissionSource,
    RayExecutor,
    fly,
    grid_size,
    parse_float_axis,
    parse_winds,
    read_results,
    with_field_altitude,
)
from gcs.campaign.engine import SINGLE_THREAD_ENV, Progress, _worker_environment
from gcs.campaign.worker import outcome_of
from gcs.cli import main
from gcs.core.wind import Wind
from gcs.flight import Outcome
from gcs.mission import AltitudeFrame, load_mission
from tests.support.wait import wait_until

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"

#: A 2 x 2 x 2 grid: wind speed x wind direction x controller form, short point-mass flights.
GRID_ARGS = (
    "campaign", str(PAPER), "--vehicle", "pointmass", "--duration", "6",
    "--wind-speed", "2,5", "--wind-from", "0,90", "--controller", "path,time",
)  # fmt: skip
#: Columns that depend on the machine, not on the flight.
WALL_COLUMNS = ("wall_time_s", "realtime_factor")


def gcs(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=600
    )


def figures(rows: list[dict[str, str]]) -> dict[str, dict[str, str]]:
    """Rows by flight id without their wall-time columns: what must repeat exactly."""
    return {r["flight_id"]: {k: v for k, v in r.items() if k not in WALL_COLUMNS} for r in rows}


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("campaign") / "grid"
    done = gcs(*GRID_ARGS, "--workers", "2", "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    return out


def test_a_2x2x2_grid_gives_one_complete_row_per_flight(grid_run: Path) -> None:
    rows = read_results(grid_run / "results.csv")
    assert len(rows) == 8
    combos = {(r["wind_speed_m_s"], r["wind_from_deg"], r["controller"]) for r in rows}
    assert combos == {
        (s, d, c) for s in ("2.0", "5.0") for d in ("0.0", "90.0") for c in ("path", "time")
    }
    assert len({r["flight_id"] for r in rows}) == 8
    for r in rows:
        assert r["mission"] == "paper_mission"
        assert (r["vehicle"], r["turbulence"], r["seed"]) == ("pointmass", "none", "0")
        assert r["status"] == Outcome.COMPLETED.value, r
        assert float(r["flight_time_s"]) == pytest.approx(6.0, abs=0.02)
        for column in ("rmse_pos_m", "rmse_pos_timetable_m", "rmse_vel_m_s", "wall_time_s"):
            assert math.isfinite(float(r[column])), (column, r)
        # The point mass tracks within metres and banks within what it can fly. It starts
        # at cruise airspeed along the path, so in 5 m/s of wind the first seconds of
        # this 6 s flight close a ground-speed gap of up to 5 m/s.
        assert 0.0 <= float(r["rmse_pos_m"]) < 12.0
        assert -math.radians(60) < float(r["roll_min_rad"]) <= float(r["roll_max_rad"])
        assert float(r["roll_max_rad"]) < math.radians(60)
        assert float(r["airspeed_min_m_s"]) > 10.0
        assert "gcs fly" in r["fly_command"]
    # More wind, more tracking error (time form, which feels it most).
    time_rows = {
        (r["wind_speed_m_s"], r["wind_from_deg"]): r for r in rows if r["controller"] == "time"
    }
    for d in ("0.0", "90.0"):
        assert float(time_rows[("5.0", d)]["rmse_pos_m"]) > float(
            time_rows[("2.0", d)]["rmse_pos_m"]
        )
    summary = json.loads((grid_run / "summary.json").read_text())
    assert summary["flights"] == summary["flown"] == 8
    assert summary["by_status"] == {"completed": 8}
    assert len(summary["worst"]) == 8
    assert (grid_run / "rmse_paper-mission-bixler3-path.png").stat().st_size > 10_000
    assert (grid_run / "loss_paper-mission-bixler3-time.png").stat().st_size > 10_000
    assert (grid_run / "failed_paper-mission-bixler3-path.png").stat().st_size > 10_000
    assert "| 1 | completed |" in (grid_run / "worst.md").read_text()


def test_the_printed_fly_command_repeats_a_flight_to_the_last_digit(grid_run: Path) -> None:
    worst = json.loads((grid_run / "summary.json").read_text())["worst"][0]
    words = shlex.split(worst["fly_command"])
    assert words[:2] == ["gcs", "fly"]
    done = gcs(*words[1:], "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["rmse_pos_m"] == worst["rmse_pos_m"]


def test_a_killed_campaign_resumes_to_the_same_result_set(grid_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs", *GRID_ARGS, "--workers", "1", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its worker processes die with it
    )
    try:
        journal = out / "flights.jsonl"
        wait_until(
            lambda: journal.exists() and journal.read_text().count("\n") >= 2,
            300,
            "two flights in the journal",
        )
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(60)
    flown_before = journal.read_text().count("\n")
    assert flown_before < 8, "the campaign ended before it could be killed"
    assert not (out / "results.csv").exists()

    # Without --resume the folder is refused, and left as it was.
    refused = gcs(*GRID_ARGS, "--workers", "1", "--out", str(out))
    assert refused.returncode == 2
    assert "--resume" in refused.stderr and "Traceback" not in refused.stderr
    assert journal.read_text().count("\n") == flown_before

    resumed = gcs(*GRID_ARGS, "--workers", "1", "--out", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"{flown_before} already flown, {8 - flown_before} to fly" in resumed.stderr
    assert journal.read_text().count("\n") == 8  # no flight flown twice
    assert figures(read_results(out / "results.csv")) == figures(
        read_results(grid_run / "results.csv")
    )


def test_resuming_with_another_grid_is_refused_and_changes_nothing(
    grid_run: Path, tmp_path: Path
) -> None:
    journal = (grid_run / "flights.jsonl").read_text()
    other = list(GRID_ARGS)
    other[other.index("2,5")] = "2,6"
    done = gcs(*other, "--out", str(grid_run), "--resume")
    assert done.returncode == 2
    assert "another grid" in done.stderr and "Traceback" not in done.stderr
    assert (grid_run / "flights.jsonl").read_text() == journal


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--turbulence", "stormy"], "--turbulence 'stormy'"),
        (["--vehicle", "pointmass", "--turbulence", "light"], "no turbulence model"),
        (["--wind-speed", "0:8:-2"], "STEP > 0"),
        (["--wind-speed", "40"], "outside [0, 30]"),
        (["--wind", "2@45", "--wind-speed", "2"], "not both"),
        (["--seeds", "0"], "--seeds"),
        (["--field-alt", "9000"], "--field-alt"),
        (["--aircraft", "cessna"], "no airframe named 'cessna'"),
        (["--controller", "pid"], "--controller 'pid'"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_options_exit_2_with_the_reason(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["campaign", str(PAPER), "--out", str(tmp_path / "c"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err, err
    assert not (tmp_path / "c").exists()


def _grid_listed(self: CampaignGrid) -> list[FlightSpec]:
    raise AssertionError("a list of the grid's flights was made")


def test_a_grid_over_the_limit_exits_2_before_it_is_listed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # 150 million flights from a few short options: once listed in full, filling the
    # memory, before anything was said.
    monkeypatch.setattr(CampaignGrid, "flights", _grid_listed)
    out = tmp_path / "c"
    code = main(["campaign", str(PAPER), "--out", str(out),
                 "--wind-speed", "0:10:1", "--wind-from", "0:315:45",
                 "--turbulence", "none,light,moderate,severe", "--seeds", "10000",
                 "--controller", "path,time", "--aircraft", "bixler3,aerosonde",
                 "--field-alt", "0:1500:100"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip() == (
        "gcs campaign: the grid has 155525184 flights ((1 calm + 10 wind speeds x 8 "
        "directions) x (none + 3 turbulence levels x 10000 seeds) x 2 controllers x "
        "2 aircraft x 16 field altitudes); at most 5000"
    ), err
    assert not out.exists()


def test_the_grid_is_counted_as_it_is_listed() -> None:
    source = MissionSource.of(load_mission(PAPER), str(PAPER))
    speeds, directions = [0.0, 2.0, 4.0], [0.0, 90.0, 450.0, 180.0]
    grid = CampaignGrid(
        missions=(source,),
        winds=parse_winds(None, "0,2,4", "0,90,450,180"),
        turbulence=("none", "light"),
        seeds=3,
        controllers=("path", "time"),
    )
    size = grid_size(
        controllers=2,
        wind_speeds_m_s=speeds,
        wind_from_deg=directions,
        turbulence=("none", "light"),
        seeds=3,
    )
    assert size.flights == len(grid.flights()) == (1 + 2 * 3) * (1 + 1 * 3) * 2
    assert grid_size(winds=grid.winds, turbulence=("none", "light"), seeds=3, controllers=2) == (
        dataclasses.replace(size, factors=("7 winds", "(none + 1 turbulence level x 3 seeds)",
                                           "2 controllers"))
    )  # fmt: skip


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("form", ["{port}", "ray://{port}"])
def test_a_ray_address_where_nothing_answers_exits_2_in_seconds(
    form: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Ray itself retries such an address for minutes; nothing is flown, no folder made.
    address = form.format(port=f"127.0.0.1:{_closed_port()}")
    out = tmp_path / "c"
    code = main(["campaign", str(PAPER), "--vehicle", "pointmass", "--duration", "3",
                 "--ray", address, "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert f"--ray {address}: nothing answers at 127.0.0.1:" in err, err
    assert not out.exists()


def test_a_ray_client_address_without_a_port_is_tried_at_ray_clients(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["campaign", str(PAPER), "--vehicle", "pointmass", "--duration", "3",
                 "--ray", "ray://127.0.0.1", "--out", str(tmp_path / "c")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "nothing answers at 127.0.0.1:10001" in err, err


def test_axes_and_ranges() -> None:
    assert parse_float_axis("0:8:2", "--wind-speed", 0, 30) == [0, 2, 4, 6, 8]
    assert parse_float_axis("1,2,2,5", "--x", 0, 30) == [1, 2, 5]
    winds = parse_winds(None, "0:8:2", "0:360:45")
    assert len(winds) == 5 * 8  # 360 is 0 again
    assert parse_winds(["2@45,4@90", "1@0"], None, None) == (
        Wind(2, 45),
        Wind(4, 90),
        Wind(1, 0),
    )


def test_calm_air_and_unseeded_flights_are_flown_once() -> None:
    source = MissionSource.of(load_mission(PAPER), str(PAPER))
    grid = CampaignGrid(
        missions=(source,),
        winds=parse_winds(None, "0:8:2", "0:360:45"),
        turbulence=("none", "light", "moderate"),
        seeds=2,
    )
    flights = grid.flights()
    # Winds: calm once, 4 speeds x 8 directions; turbulence "none" with seed 0 only.
    assert len(flights) == (1 + 4 * 8) * (1 + 2 * 2)
    assert len({f.flight_id for f in flights}) == len(flights)
    assert grid.flights() == flights  # the same order on every call


def test_field_altitude_moves_home_and_amsl_items_together() -> None:
    mission = load_mission(PAPER)
    high = with_field_altitude(mission, 1500.0)
    assert high.home.altitude_amsl_m == 1500.0
    step = 1500.0 - mission.home.altitude_amsl_m
    for before, after in zip(mission.items, high.items, strict=True):
        if before.altitude_frame is AltitudeFrame.AMSL:
            assert after.altitude_m == pytest.approx(before.altitude_m + step)
        else:
            assert after.altitude_m == before.altitude_m
    # The same latitudes and longitudes 1.5 km further from the Earth's centre are
    # (R + h) / R further apart: 3 cm over 140 m.
    assert high.enu_positions() == pytest.approx(mission.enu_positions(), rel=5e-4, abs=1e-6)


def _spec(source: MissionSource, **axes: object) -> FlightSpec:
    values: dict[str, object] = {
        "mission": source, "vehicle": "pointmass", "airframe": AirframeSource.builtin(),
        "field_alt_m": None,
        "controller": "path", "wind_speed_m_s": 0.0, "wind_from_deg": 0.0,
        "turbulence": "none", "seed": 0, "laps": None, "duration_s": 3.0,
    }  # fmt: skip
    values.update(axes)
    return FlightSpec(**values)  # type: ignore[arg-type]


def test_a_flight_that_fails_is_a_row_with_its_reason() -> None:
    broken = MissionSource("broken", "broken.json", "{not a mission")
    row = fly(_spec(broken))
    assert row["status"] == Outcome.ERROR.value
    assert "MissionError" in row["reason"]
    assert math.isnan(row["rmse_pos_m"])
    # A turbulence level the point mass has no model for: refused, as a row.
    source = MissionSource.of(load_mission(PAPER), str(PAPER))
    row = fly(_spec(source, turbulence="light"))
    assert row["status"] == Outcome.ERROR.value
    assert "no turbulence model" in row["reason"]


def test_a_report_without_a_status_is_read_for_one() -> None:
    ground = {"error": "VehicleDiverged: JSBSim diverged on hitting the ground: p, q, r = ..."}
    assert outcome_of(ground)[0] is Outcome.CRASHED
    air = {"error": "VehicleDiverged: JSBSim diverged at 40 m above ground: p, q, r = ..."}
    assert outcome_of(air)[0] is Outcome.LOST_CONTROL
    assert outcome_of({"error": "RuntimeError: disk full"}) == (
        Outcome.ERROR,
        "RuntimeError: disk full",
    )
    assert outcome_of({"completed": True, "error": ""}) == (Outcome.COMPLETED, "")
    assert outcome_of({"status": "diverged", "reason": "62 m off"}) == (
        Outcome.DIVERGED,
        "62 m off",
    )


@pytest.mark.slow
def test_a_campaign_on_a_local_ray_gives_the_same_rows(grid_run: Path, tmp_path: Path) -> None:
    source = MissionSource.of(load_mission(PAPER), str(PAPER))
    grid = CampaignGrid(
        missions=(source,),
        winds=(Wind(2.0, 0.0), Wind(5.0, 90.0)),
        controllers=("path", "time"),
        vehicle="pointmass",
        laps=None,
        duration_s=6.0,
    )
    result = Campaign(grid, tmp_path / "ray", RayExecutor(None, num_cpus=2), plots=False).run()
    assert result.progress.done == 4 and not result.stopped
    on_ray = figures(read_results(result.results_path))
    local = figures(read_results(grid_run / "results.csv"))
    assert len(on_ray) == 4
    for flight_id, row in on_ray.items():
        assert row == local[flight_id]


def test_local_executor_flies_in_process_pool_and_stops(tmp_path: Path) -> None:
    source = MissionSource.of(load_mission(PAPER), str(PAPER))
    grid = CampaignGrid(
        missions=(source,),
        winds=parse_winds(None, "1:4:1", None),
        vehicle="pointmass",
        laps=None,
        duration_s=3.0,
    )
    campaign = Campaign(grid, tmp_path / "c", LocalExecutor(1), plots=False)
    campaign.add_listener(lambda p: campaign.stop() if p.done >= 1 else None)
    result = campaign.run()
    assert result.stopped and 1 <= result.progress.done < 4
    assert len(read_results(result.results_path)) == result.progress.done


def test_the_aircraft_axis_flies_each_airframe_and_refuses_what_one_cannot_fly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A Bixler whose envelope ends below the mission's 14 m/s cruise: refused, as a row.
    bixler = load_airframe("bixler3")
    slow = dataclasses.replace(
        bixler,
        name="slow",
        envelope=dataclasses.replace(bixler.envelope, cruise_airspeed_m_s=11, max_airspeed_m_s=12),
    )
    profile = tmp_path / "slow.toml"
    profile.write_text(dumps_airframe(slow))
    out = tmp_path / "c"
    code = main(
        ["campaign", str(PAPER), "--vehicle", "pointmass", "--duration", "3",
         "--aircraft", f"bixler3,{profile}", "--workers", "1", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    rows = {r["aircraft"]: r for r in read_results(out / "results.csv")}
    assert set(rows) == {"bixler3", str(profile)}
    assert rows["bixler3"]["status"] == Outcome.COMPLETED.value
    # Refused, not failed: it never took off. The reason is the mission's, as `gcs fly`
    # gives it, without a source line.
    refused = rows[str(profile)]
    assert refused["status"] == Outcome.REFUSED.value
    assert refused["reason"] == (
        "settings: cruise airspeed 14 m/s is outside the slow's 9.5..12 m/s"
    ), refused["reason"]
    assert f"--aircraft {profile}" in refused["fly_command"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["by_status"] == {"completed": 1, "refused": 1}
    assert summary["losses"] == 0
    # No one's worst flight, and no loss: the one condition's rate is of the one flown.
    assert [w["aircraft"] for w in summary["worst"]] == ["bixler3"]
    assert summary["conditions"][0]["loss_rate"] == 0.0
    assert summary["conditions"][0]["refused"] == 1
    assert summary["refused"] == [
        {"reason": refused["reason"], "flights": 1, "fly_command": refused["fly_command"]}
    ]
    printed = capsys.readouterr().out
    assert "refused, not flown" in printed and refused["reason"] in printed
    # Figures of the airframe that flew, none of the one that was refused.
    plots = sorted(p.name for p in out.glob("*.png"))
    assert plots == [
        f"{kind}_paper-mission-bixler3-path.png" for kind in ("failed", "loss", "rmse")
    ]
    worst = (out / "worst.md").read_text()
    assert "| aircraft | field (m) |" in worst and "| bixler3 | mission's |" in worst


def test_local_workers_start_with_one_blas_and_openmp_thread() -> None:
    """Two workers on two cores: numpy's and OSQP's thread pools must not fight for them.
    A process the pool starts inherits the single-thread environment; this one's is left
    as it was."""
    before = {name: os.environ.get(name) for name in SINGLE_THREAD_ENV}
    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
    try:
        with _worker_environment():
            seen = pool.submit(_environment_of, tuple(SINGLE_THREAD_ENV))
        assert seen.result(timeout=120) == SINGLE_THREAD_ENV
    finally:
        pool.shutdown()
    assert {name: os.environ.get(name) for name in SINGLE_THREAD_ENV} == before


def _environment_of(names: tuple[str, ...]) -> dict[str, str | None]:
    return {name: os.environ.get(name) for name in names}


def test_progress_names_each_end_and_never_calls_a_divergence_a_crash() -> None:
    progress = Progress(
        done=7,
        total=10,
        flown_now=7,
        elapsed_s=14.0,
        unfinished=((Outcome.DIVERGED, 3), (Outcome.ERROR, 1)),
    )
    line = progress.line()
    assert line.startswith("7/10 flights, 0.50 flights/s, ETA 0:06")
    assert line.endswith("not completed: 3 diverged, 1 error")
    assert "crash" not in line
    assert Progress(done=1, total=2, flown_now=1, elapsed_s=1.0).line().endswith("all completed")
