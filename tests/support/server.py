"""The server tests' helpers: a live server on a free port, a fake flight runner.

:class:`LiveServer` runs the real app on uvicorn in a thread (real HTTP
and websockets on 127.0.0.1); :func:`spawn_server` runs `gcs serve` as a process, for
the tests that kill it. :class:`FakeRun` flies the planned reference perfectly, with
the runner's interface, for the tests that need a flight but not its physics.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

import httpx
import numpy as np
import uvicorn

from gcs.core.vehicle import VehicleState
from gcs.flight import DoneEvent, FlightSnapshot, FlightStatus
from gcs.mission import dumps_json, load_mission
from gcs.planner.plan import plan_mission
from gcs.server import ServerConfig, create_app
from gcs.server.storage import ENDED_FLIGHT_STATES
from gcs.server.workers import FlightRequest, RunnerFactory, real_runner
from tests.support.wait import wait_until

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
DATA = ROOT / "tests" / "data" / "missions"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mission_id(client: httpx.Client, name: str) -> int:
    """The id of the stored mission called ``name``."""
    return next(m["id"] for m in client.get("/api/missions").json() if m["name"] == name)


def wait_flight_ended(client: httpx.Client, flight_id: int, timeout_s: float = 120.0) -> Any:
    """The flight's record once it has ended, whatever the status."""
    return wait_until(
        lambda: (
            (f := client.get(f"/api/flights/{flight_id}").json())["state"] in ENDED_FLIGHT_STATES
            and f
        ),
        timeout_s,
        f"flight {flight_id} to end",
    )


def mission_body(path: Path) -> dict[str, Any]:
    """A mission file as the API's mission body."""
    data = json.loads(dumps_json(load_mission(path)))
    data.pop("format")
    data.pop("version")
    return data


class LiveServer:
    """The app on uvicorn in a thread; ``with LiveServer(config) as s: s.url``."""

    def __init__(self, config: ServerConfig, runner_factory: RunnerFactory = real_runner):
        self.config = replace(config, port=config.port or free_port())
        self.app = create_app(self.config, runner_factory=runner_factory)
        self._server = uvicorn.Server(
            uvicorn.Config(
                self.app,
                host=self.config.host,
                port=self.config.port,
                log_level="warning",
            )
        )
        self._thread = threading.Thread(target=self._server.run, name="uvicorn", daemon=True)

    @property
    def url(self) -> str:
        return f"http://{self.config.host}:{self.config.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://{self.config.host}:{self.config.port}"

    @property
    def services(self) -> Any:
        return self.app.state.services

    def __enter__(self) -> LiveServer:
        self._thread.start()

        def started() -> bool:
            if not self._thread.is_alive():
                raise RuntimeError("the server's thread ended before it started serving")
            return bool(self._server.started)

        wait_until(started, 60.0, "uvicorn to start")
        return self

    def __exit__(self, *exc: object) -> None:
        self._server.should_exit = True
        self._thread.join(30.0)

    def client(self, **kwargs: Any) -> httpx.Client:
        kwargs.setdefault("timeout", 30.0)
        return httpx.Client(base_url=self.url, **kwargs)


@contextlib.contextmanager
def spawn_server(data_dir: Path, *args: str) -> Iterator[tuple[subprocess.Popen[bytes], str]]:
    """`gcs serve` as a child process on a free port; yields (process, base URL).

    Its stderr goes to a file (:func:`stderr_file`), not a pipe: nobody reads a pipe
    while the server runs, and once its 64 KiB filled, the server's next log line would
    block the thread writing it (a flight loop among them) for the rest of the test.
    """
    port = free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with stderr_file("gcs-serve") as (log, tail):
        proc = subprocess.Popen(
            [sys.executable, "-m", "gcs", "serve", "--port", str(port), "--data", str(data_dir),
             *args],
            stdout=subprocess.DEVNULL,
            stderr=log,
            env=env,
            cwd=ROOT,
        )  # fmt: skip
        url = f"http://127.0.0.1:{port}"

        def answers() -> bool:
            if proc.poll() is not None:
                raise RuntimeError(f"gcs serve exited: {tail()}")
            try:
                return httpx.get(url + "/api/server", timeout=5.0).status_code == 200
            except httpx.HTTPError:
                return False

        try:
            wait_until(answers, 120.0, "gcs serve to answer on /api/server", poll_s=0.1)
            yield proc, url
        finally:
            end_process(proc)


def end_process(proc: subprocess.Popen[bytes], timeout_s: float = 15.0) -> None:
    """SIGTERM a child process started by a test, and SIGKILL it if it has not gone
    within ``timeout_s``."""
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@contextlib.contextmanager
def stderr_file(prefix: str) -> Iterator[tuple[IO[bytes], Callable[[], str]]]:
    """A file for a child process's stderr, and a function giving its last 2000 characters.

    Opened for appending, so the child's writes always go to its end whatever the reader
    does; removed afterwards.
    """
    fd, name = tempfile.mkstemp(prefix=f"{prefix}-", suffix=".stderr")
    os.close(fd)
    path = Path(name)

    def tail() -> str:
        return path.read_bytes().decode(errors="replace")[-2000:]

    try:
        with path.open("ab") as log:
            yield log, tail
    finally:
        path.unlink(missing_ok=True)


# --------------------------------------------------------------------------- fake runner
@dataclass(frozen=True)
class _Result:
    report: dict[str, Any]
    log_path: Path | None
    replans_path: Path | None


class FakeRun:
    """Flies the planned reference exactly, ``speed`` times real time, logging each tick.

    ``fail_after_s`` raises inside the worker at that flight time (a crashing runner);
    ``die_after_s`` makes its thread die there without a word, as the runner's did when
    the disk filled up (an OSError escaping even its own end: no result, never done).
    """

    def __init__(
        self,
        request: FlightRequest,
        log_path: Path,
        *,
        rate_hz: float = 50.0,
        fail_after_s: float | None = None,
        die_after_s: float | None = None,
    ) -> None:
        self.request = request
        self.plan = plan_mission(request.mission)
        self._ref = self.plan.reference()
        self.log_path = log_path
        self.rate_hz = rate_hz
        self.fail_after_s = fail_after_s
        self.die_after_s = die_after_s
        speed = request.speed
        self.speed = speed if speed is not None else 1000.0
        self.end_s = request.duration_s or (request.laps or 1) * self.plan.lap_duration_s()
        self._snapshot: FlightSnapshot | None = None
        self._listeners: list[Callable[[Any], None]] = []
        self._stop = threading.Event()
        self._done = threading.Event()
        self._paused = False
        self._aborted = False
        self._result: _Result | None = None
        self._thread = threading.Thread(target=self._loop, daemon=True, name="fake-run")

    def add_listener(self, callback: Callable[[Any], None]) -> None:
        self._listeners.append(callback)

    def start(self) -> FakeRun:
        self._thread.start()
        return self

    def run(self) -> _Result | None:
        """The whole flight in the calling thread, as the server's supervisor calls it."""
        self._loop()
        return self._result

    def snapshot(self) -> FlightSnapshot | None:
        return self._snapshot

    def reference(self) -> Any:
        return self._ref

    def recent_replans(self, n: int = 5) -> list[tuple[Any, np.ndarray]]:
        return []

    def pause(self) -> None:
        self._paused = True

    def resume(self) -> None:
        self._paused = False

    def abort(self) -> None:
        self._aborted = True

    def stop(self) -> None:
        self._stop.set()

    def join(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def result(self) -> _Result | None:
        return self._result

    def _loop(self) -> None:
        error = ""
        dt = 1.0 / self.rate_hz
        t, k = 0.0, 0
        wall0 = time.perf_counter()
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = self.log_path.open("w")
        log.write("t_s,x_m,y_m,z_m\n")
        replans = self.log_path.with_suffix(".replans.csv")
        replans.write_text("t_s\n")
        last_flush = time.monotonic()
        death: OSError | None = None
        try:
            while not self._stop.is_set() and not self._aborted and t < self.end_s:
                if self.fail_after_s is not None and t >= self.fail_after_s:
                    raise RuntimeError("the fake vehicle fell out of the sky")
                if self.die_after_s is not None and t >= self.die_after_s:
                    death = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.log_path))
                    break
                s = self._ref.sample(t)
                state = VehicleState(
                    t_s=t,
                    p_enu_m=s.p_enu_m,
                    v_enu_m_s=s.v_enu_m_s,
                    roll_rad=0.0,
                    pitch_rad=0.0,
                    yaw_rad=0.0,
                    omega_frd_rad_s=np.zeros(3),
                    airspeed_m_s=14.0,
                )
                e = self._ref.entry_at(t)
                status = FlightStatus(
                    t, e.info.lap, 0, e.info.leg, e.info.kind, e.info.items, paused=self._paused
                )
                self._snapshot = FlightSnapshot(t, t, 0.0, state, s, None, status, None, 0, k, 0)
                log.write(f"{t:.3f},{s.p_enu_m[0]:.3f},{s.p_enu_m[1]:.3f},{s.p_enu_m[2]:.3f}\n")
                if time.monotonic() - last_flush > 0.2:
                    log.flush()
                    last_flush = time.monotonic()
                if not self._paused:
                    k += 1
                    t = k * dt
                delay = wall0 + t / self.speed - time.perf_counter()
                time.sleep(max(delay, dt / self.speed if self._paused else 0.0))
        except Exception as exc:
            error = f"{type(exc).__name__}: {exc}"
        finally:
            log.close()
        if death is not None:
            raise death
        completed = not error and not self._aborted and t >= self.end_s
        self._result = _Result(
            {
                "rmse_pos_m": 0.0,
                "flight_time_s": t,
                "laps_completed": int(completed),
                "completed": completed,
                "aborted": self._aborted,
                "error": error,
                "ticks": k,
                "late_ticks": 0,
                "t_opt_mean_ms": float("nan"),  # the real report can hold NaN too
            },
            self.log_path,
            replans,
        )
        self._done.set()
        last = self._snapshot.status if self._snapshot is not None else None
        final = replace(
            last or FlightStatus(t, 0, 0, -1, "", ()),
            done=True,
            completed=completed,
            aborted=self._aborted,
            error=error,
        )
        for cb in self._listeners:
            cb(DoneEvent(final))


def fake_runner(**options: Any) -> RunnerFactory:
    """A runner factory of :class:`FakeRun` (the vehicle is not used)."""

    def build(request: FlightRequest, vehicle: Any, log_path: Path) -> FakeRun:
        return FakeRun(request, log_path, **options)

    return build


def server_config(data_dir: Path, **changes: Any) -> ServerConfig:
    """A server on loopback, pointmass, examples loaded, no plots (they take seconds)."""
    options: dict[str, Any] = {
        "data_dir": data_dir,
        "host": "127.0.0.1",
        "port": 0,
        "vehicle": "pointmass",
        "viser": False,
        "examples_dir": EXAMPLES,
        "web_dir": None,
        "write_plots": False,
        "preview_workers": 0,  # in a thread: no process to spawn for tests that never plan
    }
    options.update(changes)
    return ServerConfig(**options)
