"""What `gcs fly`, `gcs plan`, `gcs export` and `gcs campaign` write, checked before they
fly or plan: a bad output path is exit 2 and one line naming the flag, and nothing is
flown, computed or written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper_mission.plan"


def gcs(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def _refused(out: subprocess.CompletedProcess[str], *words: str) -> None:
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert "Traceback" not in out.stderr and out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    for word in words:
        assert word in out.stderr, (word, out.stderr)


@pytest.fixture
def place(tmp_path: Path) -> Path:
    """A folder with a file ``afile``, a folder ``adir`` and a copy of the paper mission."""
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "adir").mkdir()
    (tmp_path / "pm.plan").write_text(PAPER.read_text())
    return tmp_path


FLY_REFUSALS = {
    "report under a file": (["--report", "afile/r.json"], ["--report", "afile", "not a folder"]),
    "report is a folder": (["--report", "adir"], ["--report", "adir", "is a folder"]),
    "log under a file": (["--log", "afile/x.csv"], ["--log", "not a folder"]),
    "log is a folder": (["--log", "adir"], ["--log", "is a folder"]),
    "a log's sibling is a folder": (["--log", "adir/f.csv"], ["--log", "f.events.csv"]),
    "plots is a file": (["--plots", "afile"], ["--plots", "is a file"]),
    "plots under a file": (["--plots", "afile/p"], ["--plots", "not a folder"]),
    "report over the log": (["--report", "outA/flight.csv"], ["--report", "--log"]),
    "report over the mission": (["--report", "pm.plan"], ["--report", "the mission"]),
}


@pytest.mark.parametrize("case", list(FLY_REFUSALS), ids=list(FLY_REFUSALS))
def test_fly_checks_its_outputs_before_it_flies(place: Path, case: str) -> None:
    (place / "adir" / "f.events.csv").mkdir()
    flags, words = FLY_REFUSALS[case]
    mission = place / "pm.plan"
    before = mission.read_text()
    out = gcs(
        "fly", "pm.plan", "--vehicle", "pointmass", "--duration", "10",
        "--log", "outA/flight.csv", *flags, cwd=place,
    )  # fmt: skip
    _refused(out, *words)
    # Nothing was flown: the log the flight would have written first is not there.
    assert not (place / "outA").exists()
    assert mission.read_text() == before


def test_fly_creates_the_folders_of_its_outputs(place: Path) -> None:
    out = gcs(
        "fly", "pm.plan", "--vehicle", "pointmass", "--duration", "3",
        "--log", "a/b/f.csv", "--report", "c/d/r.json", "--plots", "e/f", cwd=place,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (place / "a/b/f.csv").is_file() and (place / "a/b/f.meta.json").is_file()
    assert json.loads((place / "c/d/r.json").read_text())["flight_time_s"] > 2.9
    assert list((place / "e/f").glob("*.png"))


@pytest.mark.parametrize(
    ("path", "words"),
    [("afile/s.json", ["--samples", "not a folder"]), ("adir", ["--samples", "is a folder"]),
     ("pm.plan", ["--samples", "the mission"])],
)  # fmt: skip
def test_plan_checks_samples_before_planning(place: Path, path: str, words: list[str]) -> None:
    # 4000 replans took 25 s: refused at once means refused before planning.
    out = gcs("plan", "pm.plan", "--replan-iterations", "4000", "--samples", path, cwd=place)
    _refused(out, *words)


def test_plan_creates_the_folder_of_samples(place: Path) -> None:
    out = gcs("plan", "pm.plan", "--samples", "nod/s.json", "--dt", "1", cwd=place)
    assert out.returncode == 0, out.stderr
    assert len(json.loads((place / "nod/s.json").read_text())["t"]) > 100


def test_campaign_out_must_be_a_folder(place: Path) -> None:
    for out_dir in ("afile", "afile/c"):
        out = gcs(
            "campaign", "pm.plan", "--vehicle", "pointmass", "--duration", "5",
            "--workers", "1", "--out", out_dir, cwd=place,
        )  # fmt: skip
        _refused(out, "--out", "afile")


def test_export_never_writes_over_what_it_reads(place: Path) -> None:
    mission = place / "pm.plan"
    before = mission.read_text()
    (place / "link.plan").symlink_to(mission)
    for argv in (
        ["pm.plan", "-o", "pm.plan"],
        ["pm.plan", "-o", "nosuch/../pm.plan"],
        ["link.plan", "-o", "pm.plan"],
        ["pm.plan", "-o", str(mission)],
    ):
        _refused(gcs("export", *argv, cwd=place), "-o", "the mission")
    assert mission.read_text() == before
    log = place / "f.csv"
    assert gcs("fly", "pm.plan", "--vehicle", "pointmass", "--duration", "2", "--log", "f.csv",
               cwd=place).returncode == 0  # fmt: skip
    logged = log.read_text()
    _refused(gcs("export", "pm.plan", "--track", "f.csv", "-o", "./f.csv", cwd=place), "--track")
    assert log.read_text() == logged
    _refused(gcs("export", "pm.plan", "-o", "adir", cwd=place), "-o", "is a folder")
    _refused(gcs("export", "pm.plan", "-o", "afile/x.geojson", cwd=place), "-o", "not a folder")
