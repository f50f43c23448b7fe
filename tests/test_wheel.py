"""The built wheel, installed into a fresh virtualenv, is a whole ground station.

`pip wheel . --no-deps`, then `pip install --no-deps` of that wheel into a new venv, run
from a folder that is not the checkout and with no PYTHONPATH: the pages, the examples and
the aircraft data must come from the wheel. Its dependencies are the test environment's
own, put on the new venv's path by a ``.pth`` line (a path, not a site folder, so the
checkout's editable install of this project, a ``.pth`` hook there, is not run), and
`pip check` proves they satisfy what the wheel declares. Installing them all again from
the index would prove no more about the wheel and took minutes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from tests.support.server import end_process, free_port
from tests.support.wait import wait_until

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]


@dataclass(frozen=True)
class Installed:
    bin: Path
    cwd: Path
    env: dict[str, str]

    def gcs(self, *args: str, timeout_s: float = 600.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(self.bin / "gcs"), *args],
            cwd=self.cwd,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )


#: Folders of a working checkout that are not the project's sources (at its top only:
#: gcs/aircraft/data is a source folder).
_TOP_LEVEL_JUNK = frozenset({"out", "data", "test-artifacts", "build", "dist", "venv"})


def _not_sources(folder: str, names: list[str]) -> set[str]:
    junk = {n for n in names if n.startswith(".") or n.endswith(".egg-info") or n == "__pycache__"}
    if Path(folder) == ROOT:
        junk |= _TOP_LEVEL_JUNK & set(names)
    return junk


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Installed]:
    root = tmp_path_factory.mktemp("wheel")
    dist = root / "dist"
    # A copy of the sources: building must not depend on (or write into) the checkout.
    src = root / "src"
    shutil.copytree(ROOT, src, ignore=_not_sources)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q", "-w", str(dist)],
        check=True,
        env=env,
        timeout=900,
    )
    (wheel,) = dist.glob("gcs-*.whl")
    target = root / "venv"
    venv.EnvBuilder(with_pip=False, clear=True).create(target)
    bin_dir = target / "bin"
    pip = [sys.executable, "-m", "pip", "--python", str(bin_dir / "python")]
    subprocess.run([*pip, "install", "-q", "--no-deps", str(wheel)], check=True, env=env)
    (site_packages,) = (target / "lib").glob("python3*/site-packages")
    (site_packages / "test-environment.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    checked = subprocess.run([*pip, "check"], capture_output=True, text=True, env=env)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    work = root / "elsewhere"
    work.mkdir()
    yield Installed(bin_dir, work, {**env, "GCS_DATA": str(root / "gcs-data")})


def test_the_installed_package_is_the_wheel(installed: Installed) -> None:
    out = subprocess.run(
        [str(installed.bin / "python"), "-c", "import gcs, sys; print(gcs.__file__)"],
        cwd=installed.cwd,
        env=installed.env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "site-packages" in out and str(ROOT) not in out
    version = installed.gcs("--version")
    assert version.returncode == 0 and version.stdout.startswith("gcs ")


def test_examples_are_listed_planned_and_flown_by_name(installed: Installed) -> None:
    listed = installed.gcs("examples", "--json")
    assert listed.returncode == 0, listed.stderr
    names = {e["name"] for e in json.loads(listed.stdout)["examples"]}
    assert {"paper_mission", "simple", "survey_loop", "figure_eight"} <= names
    planned = installed.gcs("plan", "paper_mission", "--json")
    assert planned.returncode == 0, planned.stderr
    assert json.loads(planned.stdout)["legs"]
    # The JSBSim aircraft's files come from the wheel too.
    flown = installed.gcs("fly", "simple", "--duration", "20", "--json")
    assert flown.returncode == 0, flown.stderr
    report = json.loads(flown.stdout)
    assert report["flight_time_s"] > 19.0


def test_bench_runs_from_the_wheel(installed: Installed) -> None:
    done = installed.gcs("bench", "--help")
    assert done.returncode == 0 and "planner" in done.stdout, done.stderr


def test_serve_serves_the_editor_and_the_examples(installed: Installed, tmp_path: Path) -> None:
    port = free_port()
    proc = subprocess.Popen(
        [str(installed.bin / "gcs"), "serve", "--port", str(port), "--data", str(tmp_path)],
        cwd=installed.cwd,
        env=installed.env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    url = f"http://127.0.0.1:{port}"

    def answers() -> bool:
        if proc.poll() is not None:
            assert proc.stderr is not None
            raise RuntimeError(f"gcs serve exited: {proc.stderr.read().decode()[-2000:]}")
        try:
            return httpx.get(url + "/api/server", timeout=5.0).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        wait_until(answers, 120.0, "gcs serve to answer", poll_s=0.2)
        page = httpx.get(url + "/", timeout=30.0)
        assert page.status_code == 200
        assert "not installed yet" not in page.text and "<script" in page.text
        assert httpx.get(url + "/js/main.js", timeout=30.0).status_code == 200
        names = {m["name"] for m in httpx.get(url + "/api/missions", timeout=30.0).json()}
        assert len(names) >= 4, names
    finally:
        end_process(proc)
        assert proc.stderr is not None
        proc.stderr.close()
