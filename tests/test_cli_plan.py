"""`gcs plan` as a user runs it: a real process, its output, its exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.mission import dumps_json, dumps_plan
from tests.support.missions import enu_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper_mission.plan"


def gcs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=120
    )


def test_json_report_has_the_documented_keys():
    out = gcs("plan", str(PAPER), "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    for key in ("length_m", "duration_s", "kappa_max", "legs"):
        assert key in report
    assert [leg["kind"] for leg in report["legs"]] == ["loiter", "bernstein", "loiter", "bernstein"]
    assert [leg["waypoints"] for leg in report["legs"] if leg["kind"] == "bernstein"] == [4, 3]
    for leg in report["legs"]:
        for key in ("kind", "waypoints", "length_m", "max_abs_kappa", "max_bank_deg", "solve_ms"):
            assert key in leg
    assert report["duration_s"] == pytest.approx(report["length_m"] / 14.0, rel=1e-3)
    # The paper mission is flown level: no leg climbs.
    assert all(leg["max_climb_deg"] < 0.1 for leg in report["legs"])


def test_text_report_and_replan_iterations():
    out = gcs("plan", str(PAPER))
    assert out.returncode == 0 and "bernstein" in out.stdout
    out = gcs("plan", str(PAPER), "--json", "--replan-iterations", "5")
    report = json.loads(out.stdout)
    assert report["replan_iterations"] == 5
    legs = [leg for leg in report["legs"] if leg["kind"] == "bernstein"]
    assert all(leg["replans"] == 5 for leg in legs)


def test_timeout_stops_the_replan_iterations():
    # 4000 replans of each leg take about 25 s; the deadline's exception used to be
    # caught in each replan (which never raises, for a flight) and the plan went on.
    start = time.monotonic()
    out = gcs("plan", str(PAPER), "--replan-iterations", "4000", "--timeout", "2")
    assert time.monotonic() - start < 15.0
    assert out.returncode == 2 and out.stdout == ""
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert "--timeout" in out.stderr and "2 s" in out.stderr


def test_samples_file(tmp_path):
    out_file = tmp_path / "samples.json"
    out = gcs("plan", str(PAPER), "--samples", str(out_file), "--dt", "0.1")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out_file.read_text())
    n = len(doc["t"])
    assert n > 100
    for key in ("p", "v", "a", "j", "kappa", "leg", "kind"):
        assert len(doc[key]) == n, key
    assert all(len(row) == 3 for row in doc["p"])
    assert doc["t"][1] - doc["t"][0] == pytest.approx(0.1)
    assert set(doc["kind"]) == {"loiter", "bernstein"}
    assert {"latitude_deg", "longitude_deg", "altitude_amsl_m"} <= set(doc["home"])
    assert len(doc["waypoints"]) == 9


LOITER = ("loiter", 0, 0, 50, 60, True, 1)
LOITER_FAR = ("loiter", 600, 0, 50, 60, True, 1)


def _plan_file(tmp_path: Path, items, **settings) -> Path:
    path = tmp_path / "m.plan"
    path.write_text(dumps_plan(enu_mission(items, **settings)))
    return path


BAD_MISSIONS = {
    "loiter radius below the bank limit": (
        [("loiter", 0, 0, 50, 20, True, 1), ("wp", 300, 0, 50), LOITER_FAR],
        {},
        ["item 0", "radius"],
    ),
    "waypoint inside a loiter": ([LOITER, ("wp", 30, 0, 50), LOITER_FAR], {}, ["item 1", "inside"]),
    "consecutive points closer than 1 m": (
        [LOITER, ("wp", 300, 0, 50), ("wp", 300.5, 0, 50), LOITER_FAR],
        {},
        ["item 2", "1 m"],
    ),
    "leg without waypoint": ([LOITER, LOITER_FAR], {}, ["waypoint"]),
    "altitude beyond any ceiling": (
        [LOITER, ("wp", 300, 0, 2.0e7), LOITER_FAR],
        {},
        ["item 1", "altitude_m"],
    ),
    "kappa_max above the bank limit": (
        [LOITER, ("wp", 300, 0, 50), LOITER_FAR],
        {"kappa_max": 0.08},
        ["kappa_max"],
    ),
    # Was a ZeroDivisionError's traceback and exit 1.
    "a climb limit of 0": (
        [LOITER, ("wp", 300, 0, 70), LOITER_FAR],
        {"max_climb_deg": 0.0},
        ["settings: max_climb_deg 0 deg is outside [0.5, 30] deg"],
    ),
    "a descent limit of 1e-300": (
        [LOITER, ("wp", 300, 0, 30), LOITER_FAR],
        {"max_descent_deg": 1e-300},
        ["settings: max_descent_deg 1e-300 deg is outside [0.5, 30] deg"],
    ),
}


@pytest.mark.parametrize("case", list(BAD_MISSIONS), ids=list(BAD_MISSIONS))
def test_bad_missions_get_one_line_and_exit_2(tmp_path, case):
    items, settings, words = BAD_MISSIONS[case]
    path = _plan_file(tmp_path, items, **settings)
    out = gcs("plan", str(path), "--json")
    assert out.returncode == 2
    assert out.stdout == ""
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    for word in words:
        assert word in out.stderr, (word, out.stderr)


def test_too_many_items(tmp_path):
    items = [LOITER] + [("wp", 100 + 2 * i, 0, 50) for i in range(2001)] + [LOITER_FAR]
    path = tmp_path / "big.json"
    path.write_text(dumps_json(enu_mission(items)))
    out = gcs("plan", str(path))
    assert out.returncode == 2 and "2000" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize(
    "content, name, word",
    [
        ("this is not json", "m.plan", "JSON"),
        ('{"fileType": "Plan"}', "m.plan", "mission"),
        ("QGC WPL 999\n", "m.waypoints", "WPL"),
        ("whatever", "m.docx", "format"),
    ],
)
def test_malformed_files(tmp_path, content, name, word):
    path = tmp_path / name
    path.write_text(content)
    out = gcs("plan", str(path))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert word.lower() in out.stderr.lower()


def test_unsupported_command_is_named(tmp_path):
    doc = json.loads(PAPER.read_text())
    doc["mission"]["items"][2]["command"] = 84
    path = tmp_path / "vtol.plan"
    path.write_text(json.dumps(doc))
    out = gcs("plan", str(path), "--strict")  # without --strict: kept, skipped, warned
    assert out.returncode == 2 and "item 2" in out.stderr and "VTOL_TAKEOFF" in out.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["plan", "missing.plan"],
        ["plan", str(PAPER), "--dt", "0"],
        ["plan", str(PAPER), "--replan-iterations", "-1"],
        ["plan", str(PAPER), "--replan-iterations", "many"],
        ["plan", str(PAPER), "--replan-iterations", "100000"],  # ran 150 s, 800 MB
        ["plan", str(PAPER), "--samples", "/dev/null/x.json"],  # under a file
        ["plan"],
        ["fly-to-the-moon"],
    ],
)
def test_bad_arguments(args):
    out = gcs(*args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
