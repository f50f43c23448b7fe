"""`gcs fly`'s report and the progress of long commands."""

from __future__ import annotations

import io

import pytest

from gcs.cli import main
from gcs.cli import progress as progress_module
from gcs.cli.fly import format_report
from gcs.cli.progress import Progress
from gcs.core.resources import resolve_mission
from gcs.flight.metrics import FlightMetrics
from gcs.mission import load_mission
from gcs.planner.plan import plan_mission


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _empty_report() -> dict:
    """The report of a flight that flew no tick (the runner's own figures)."""
    metrics = FlightMetrics(plan_mission(load_mission(resolve_mission("simple"))))
    report = metrics.report(wall_s=0.5, t_end_s=0.0, laps_completed=0, completed=False)
    reason = "the vehicle did not answer"
    return report | {"aborted": False, "error": reason, "status": "vehicle_lost", "reason": reason}


def test_figures_a_flight_did_not_produce_are_n_a() -> None:
    report = _empty_report()
    assert report["rmse_pos_m"] is None and report["t_opt_mean_ms"] is None
    text = format_report(report)
    assert "RMSE position n/a" in text and "lowest airspeed n/a" in text
    assert "0.000" not in text and "completed: no" in text
    assert text.startswith("status: vehicle_lost: the vehicle did not answer")
    assert "replans: none" in text and "{" not in text  # no dict repr
    assert "paper" not in text
    assert "6.031" in format_report(report, compare_paper=True)


def test_progress_is_plain_lines_off_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(progress_module, "PLAIN_EVERY_S", 0.0)
    out = io.StringIO()
    with Progress("fly", total=10.0, unit="s", stream=out) as p:
        p.update(completed=3.0, lap=1, leg="2 (bernstein)")
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "\x1b" not in out.getvalue()
    assert lines[-1].startswith("fly: ") and "3/10 s" in lines[-1] and "lap 1" in lines[-1]


def test_progress_is_a_live_bar_on_a_terminal() -> None:
    out = _Terminal()
    with Progress("fly", total=10.0, unit="s", stream=out) as p:
        assert p.live
        p.update(completed=5.0, replans=3)
    assert "fly" in out.getvalue() and "replans 3" in out.getvalue()


def test_no_progress_with_json() -> None:
    out = _Terminal()
    with Progress("fly", total=10.0, stream=out, enabled=False) as p:
        p.update(completed=5.0)
    assert out.getvalue() == ""


def test_a_note_shows_above_a_live_bar_and_through_the_log_otherwise(
    caplog: pytest.LogCaptureFixture,
) -> None:
    out = _Terminal()
    with Progress("fly", total=10.0, unit="s", stream=out) as p:
        p.note("T+1.0 s statustext: CRITICAL: Failsafe enabled: no RC [x]")
    assert "CRITICAL: Failsafe enabled: no RC [x]" in out.getvalue()  # no markup eaten
    quiet = Progress("fly", total=10.0, stream=io.StringIO(), enabled=False)
    with caplog.at_level("INFO", logger="gcs.cli"), quiet as p:
        p.note("T+2.0 s wind_over_plan: the wind is 8.0 m/s")
    assert [r.levelname for r in caplog.records] == ["WARNING"]
    assert "wind_over_plan" in caplog.records[0].getMessage()


@pytest.mark.realtime
def test_progress_keeps_coming_while_no_event_does(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A paced flight settled in a loiter sends no event for minutes (its replans are
    skipped, its status does not change): the progress line must come all the same. The
    paper mission's first 4 s are in its first loiter."""
    monkeypatch.setattr(progress_module, "PLAIN_EVERY_S", 0.0)
    argv = ["fly", "paper_mission", "--vehicle", "pointmass", "--duration", "4", "--realtime"]
    assert main(argv) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("fly: ")]
    # One a second from the clock (a busy machine may lose one), the final one after.
    assert len(lines) >= 4, lines


def test_a_flight_past_its_limits_says_so() -> None:
    """A flight can complete its mission banked past the bank limit or slower than the
    envelope keeps: the report says both, and nothing for a flight within them."""
    report = _empty_report() | {
        "roll_min_rad": -0.85,
        "roll_max_rad": 0.80,
        "over_bank_fraction": 0.239,
        "bank_limit_deg": 35.0,
        "airspeed_min_m_s": 8.72,
        "min_airspeed_m_s": 10.66,
        "stall_speed_m_s": 8.2,
    }
    text = format_report(report)
    assert "banked over 35 deg for 23.9 % of the flight, up to 48.7 deg" in text
    assert "down to 8.72 m/s, under the 10.7 m/s the envelope keeps (stall 8.2 m/s)" in text
    within = report | {"over_bank_fraction": 0.0, "airspeed_min_m_s": 13.9}
    assert "past the bank limit" not in format_report(within)
    assert "under the minimum" not in format_report(within)
