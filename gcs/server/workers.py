"""Flights in background workers, and the vehicle they fly (issue: "Workers").

:class:`FlightManager` starts at most one flight at a time. Each flight has a
supervisor thread that builds the vehicle and the flight runner (loading JSBSim and
planning take a moment: the HTTP request does not wait), starts the runner's own
thread, waits for it to end and then files the outcome: metrics, log files, plots. A
failure anywhere in a worker ends that flight as ``failed`` with its reason; it never
reaches the server.

The runner is used through :class:`FlightRun`, the few methods the server needs of
:class:`gcs.flight.FlightRunner`; tests hand the manager other factories.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import gc
import logging
import math
import multiprocessing
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import pebble

from gcs.aircraft.airframe import Airframe
from gcs.core.geodesy import enu_from_geodetic, geodetic_from_enu
from gcs.core.vehicle import OffboardControl, Vehicle
from gcs.flight.events import (
    RESUME_REFUSED,
    FlightEvent,
    FlightSnapshot,
    NoticeEvent,
    ReplanEvent,
)
from gcs.flight.outcome import Outcome
from gcs.flight.plots import PlotData, draw_plots, plot_data
from gcs.mission import Home, Mission
from gcs.planner.plan import MissionPlan
from gcs.vehicle.registry import kind_of, make_vehicle

from .messages import FlightEventKind, FlightLive, flight_live
from .preview import init_worker, worker_memory_limit_bytes
from .storage import FlightRecord, Store, ended_state, utc_now

__all__ = [
    "ConnectCancelledError",
    "FlightBusyError",
    "FlightManager",
    "FlightRequest",
    "FlightRun",
    "NotFlyingError",
    "RunnerFactory",
    "VehicleManager",
    "VehicleRefusedError",
    "real_runner",
]

_log = logging.getLogger(__name__)


class FlightBusyError(RuntimeError):
    """A flight is already in the air (or the vehicle is busy)."""


class ConnectCancelledError(RuntimeError):
    """The operator cancelled a connect before the vehicle answered."""


class NotFlyingError(RuntimeError):
    """The flight named is not the one in the air."""


class VehicleRefusedError(FlightBusyError):
    """The vehicle cannot fly this mission from where it is (the reason is the message)."""


@runtime_checkable
class _WorldOrigin(Protocol):
    """A vehicle link whose positions are around a home of its own (PX4's HOME_POSITION)."""

    @property
    def home(self) -> Home | None: ...


class FlightRun(Protocol):
    """What the server needs of a running flight (:class:`gcs.flight.FlightRunner`)."""

    def add_listener(self, callback: Callable[[FlightEvent], None]) -> None: ...

    def run(self) -> Any:
        """Fly the whole flight in the calling thread (the supervisor's runner thread)."""
        ...

    def snapshot(self) -> FlightSnapshot | None: ...

    def reference(self) -> Any: ...

    def recent_replans(self, n: int = 5) -> list[tuple[Any, np.ndarray]]: ...

    def pause(self) -> None: ...

    def resume(self) -> None: ...

    def abort(self) -> None: ...

    def stop(self) -> None: ...

    def join(self, timeout: float | None = None) -> bool: ...

    @property
    def done(self) -> bool: ...

    def result(self) -> Any | None: ...


@dataclass(frozen=True)
class FlightRequest:
    """What to fly and how (validated at the HTTP edge)."""

    mission: Mission
    mission_id: int | None
    mission_revision: int | None
    speed: float | None = 1.0
    laps: int | None = 1
    duration_s: float | None = None
    controller_mode: str = "path"
    wind_speed_m_s: float = 0.0
    wind_from_deg: float = 0.0
    turbulence: str = "none"
    seed: int = 0
    #: The aircraft flown (None: the Bixler-3's numbers, as before airframes).
    airframe: Airframe | None = None
    #: The mission already planned (in a worker process); None: the runner plans it.
    plan: MissionPlan | None = None


#: What a flight does when its vehicle stops answering: end as ``vehicle_lost``, or pause
#: (the runner loiters; the flight waits for the operator to resume once the link is back).
LinkLossAction = Literal["end", "pause"]
#: How often the supervisor looks at its runner and the vehicle's link (s): a dead runner
#: or a lost link is in the record, and so in the telemetry, within this.
SUPERVISE_PERIOD_S = 0.2

#: Seconds the figures of one flight may take to draw before their worker is stopped.
PLOT_TIMEOUT_S = 120.0
#: Figures a drawing worker draws before a fresh one replaces it: whatever matplotlib
#: keeps between figures (font and text caches) is given back with the process.
PLOTS_PER_WORKER = 20

#: Builds the runner of a flight: (request, vehicle, log path) -> run.
RunnerFactory = Callable[[FlightRequest, Vehicle, Path], FlightRun]
#: Builds the vehicle of a flight: (spec, request) -> vehicle (connected).
VehicleFactory = Callable[[str, FlightRequest], Vehicle]


def real_runner(request: FlightRequest, vehicle: Vehicle, log_path: Path) -> FlightRun:
    """The flight runner of :mod:`gcs.flight`."""
    from gcs.flight import FlightConfig, FlightRunner

    config = FlightConfig(
        speed=request.speed,
        laps=request.laps if request.duration_s is None else None,
        duration_s=request.duration_s,
        controller_mode=request.controller_mode,
    )
    metadata = {
        "mission": {"id": request.mission_id, "revision": request.mission_revision},
        "flight": {
            "speed": request.speed,
            "wind_speed_m_s": request.wind_speed_m_s,
            "wind_from_deg": request.wind_from_deg,
            "turbulence": request.turbulence,
            "seed": request.seed,
        },
    }
    return FlightRunner(
        request.mission,
        vehicle,
        config,
        log_path=log_path,
        airframe=request.airframe,
        log_metadata=metadata,
        plan=request.plan,
    )


def real_vehicle(spec: str, request: FlightRequest) -> Vehicle:
    """A vehicle by spec (:mod:`gcs.vehicle.registry`), its world frame at the mission's
    home, connected."""
    from gcs.core.wind import Wind

    vehicle = make_vehicle(
        spec,
        request.mission.home,
        Wind(request.wind_speed_m_s, request.wind_from_deg),
        request.turbulence,
        request.seed,
        airframe=request.airframe,
    )
    vehicle.connect()
    return vehicle


class VehicleManager:
    """The vehicle the next flight flies: a spec of :mod:`gcs.vehicle.registry`.

    A simulated kind is "connected" at once; a fresh aircraft is built for each flight
    at the mission's home. Any other kind (an aircraft over MAVLink) keeps its link
    between flights so that its status shows; a flight reopens it with the mission's
    home as world origin.
    """

    def __init__(self, spec: str | None) -> None:
        self._lock = threading.Lock()
        self.spec: str | None = None
        self.error = ""
        self._link: Vehicle | None = None
        self._attempt = 0  # connects started or cancelled; the latest one wins
        if spec:
            kind_of(spec)  # ValueError for a spec no kind accepts
            self.spec = spec

    @property
    def simulated(self) -> bool | None:
        if self.spec is None:
            return None
        return kind_of(self.spec).simulated

    @property
    def connected(self) -> bool:
        """A simulator is always there; any other vehicle while its link is open and
        alive (heartbeats coming: a link open on a silent vehicle is not a connection)."""
        if self.spec is None:
            return False
        if self.simulated:
            return True
        link = self._link
        return link is not None and link_alive(link)

    @property
    def link(self) -> Vehicle | None:
        """The open link to a vehicle that is not simulated, if any."""
        return self._link

    def start(self) -> None:
        """Open the link chosen at start, in the background: the server must not wait for
        an aircraft to answer before it serves the operator."""
        if self.spec is not None and not self.simulated:
            spec = self.spec
            threading.Thread(
                target=self._open_quietly, args=(spec,), name="vehicle-connect", daemon=True
            ).start()

    def _open_quietly(self, spec: str) -> None:
        # Not under the lock: an aircraft that never answers must not block a switch.
        try:
            link = _open_link(spec)
        except Exception as exc:
            if self.spec == spec:
                self.error = f"cannot connect: {exc}"
            return
        with self._lock:
            if self.spec == spec and self._link is None:
                self._link = link
                return
        link.close()  # switched meanwhile

    def connect(self, spec: str) -> None:
        """Switch vehicle; a link is opened here (blocks up to its timeout).

        The vehicle connected before stays connected until the new one answers: a
        connect that fails or is cancelled (:meth:`cancel_connect`) leaves it as it was,
        so an operator who mistypes a connection string does not lose the simulator or
        aircraft already on the link.
        """
        simulated = kind_of(spec).simulated  # ValueError before anything changes
        with self._lock:
            self._attempt += 1
            attempt = self._attempt
        link: Vehicle | None = None
        if not simulated:
            # Not under the lock: the status and a cancel must not wait for an aircraft.
            try:
                link = _open_link(spec)
            except Exception as exc:
                if attempt != self._attempt:
                    raise ConnectCancelledError("connection cancelled") from None
                raise ConnectionError(f"cannot connect to {spec}: {exc}") from exc
        with self._lock:
            if attempt != self._attempt:
                if link is not None:
                    link.close()
                raise ConnectCancelledError("connection cancelled")
            self._close_link()
            self.spec, self.error, self._link = spec, "", link

    def cancel_connect(self) -> None:
        """Give up the connect in progress, if any: the current vehicle stays."""
        with self._lock:
            self._attempt += 1

    def disconnect(self) -> None:
        with self._lock:
            self._close_link()
            self.spec, self.error = None, ""

    def position_in(self, home: Home) -> np.ndarray | None:
        """Where the linked vehicle is, in the ENU frame around ``home``; None if unknown.

        The status link's positions are around the vehicle's own home, so they go
        through its geodetic position. A simulator has no link: it starts on the mission.
        """
        link = self._link
        if link is None or not isinstance(link, _WorldOrigin):
            return None
        origin = link.home
        if origin is None:
            return None
        p = np.asarray(link.state().p_enu_m, dtype=float)
        if not np.all(np.isfinite(p)):
            return None
        lat, lon, alt = geodetic_from_enu(origin, float(p[0]), float(p[1]), float(p[2]))
        e, n, u = enu_from_geodetic(home, lat, lon, alt)
        return np.array([float(e), float(n), float(u)])

    def vehicle_for(self, request: FlightRequest, build: VehicleFactory) -> Vehicle:
        """The vehicle a flight flies, connected, its world origin at the mission home."""
        with self._lock:
            if self.spec is None:
                raise FlightBusyError("no vehicle is connected")
            if self.simulated:
                return build(self.spec, request)
            # Reopen with the mission's home as the world origin: the plan is in the
            # mission's frame, the status link's was the vehicle's own home. The link
            # stays open after the flight, for the status.
            self._close_link()
            try:
                self._link = build(self.spec, request)
            except Exception as exc:
                self.error = f"cannot connect: {exc}"
                raise
            self.error = ""
            return self._link

    def _close_link(self) -> None:
        if self._link is not None:
            try:
                self._link.close()
            except Exception:  # closing a dead link must not stop a switch
                _log.exception("closing the vehicle link")
            self._link = None

    def close(self) -> None:
        with self._lock:
            self._close_link()


def link_alive(vehicle: Vehicle) -> bool:
    """Whether the vehicle still answers (its link's own heartbeat and message timeouts)."""
    try:
        return bool(vehicle.state().link.connected)
    except Exception:  # no state at all: not answering
        return False


def _open_link(spec: str) -> Vehicle:
    """The status link of a vehicle that is not simulated, connected: no home is given,
    so its world origin is the vehicle's own home until a flight reopens it."""
    vehicle = make_vehicle(spec, None)
    try:
        vehicle.connect()
    except BaseException:
        vehicle.close()
        raise
    return vehicle


class FigureWorker:
    """A flight's figures drawn in a process of their own.

    Drawing the three figures of a flight is seconds of matplotlib under the interpreter
    lock: in the server's process it stalled every request and the flight in the air
    meanwhile (measured: 5 s of a 20 s profile of the soak), and matplotlib's caches
    stayed in the server for good. The worker starts on first use, runs below the
    server's priority, and is replaced every :data:`PLOTS_PER_WORKER` flights.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pool: pebble.ProcessPool | None = None
        self._closed = False

    def start(self) -> None:
        with self._lock:
            if self._pool is None and not self._closed:
                # spawn, not fork: the server's threads (flights, the event loop) must
                # not be copied mid-flight with their locks held.
                self._pool = pebble.ProcessPool(
                    max_workers=1,
                    max_tasks=PLOTS_PER_WORKER,
                    initializer=init_worker,
                    initargs=(os.getpid(), worker_memory_limit_bytes()),
                    context=multiprocessing.get_context("spawn"),
                )

    def draw(self, data: PlotData, out_dir: Path) -> list[Path]:
        """The figures' files (raises what drawing raised, or TimeoutError)."""
        self.start()
        with self._lock:
            pool = self._pool
        if pool is None:
            raise RuntimeError("the server is shutting down")
        paths: list[Path] = pool.schedule(
            draw_plots, args=(data, out_dir), timeout=PLOT_TIMEOUT_S
        ).result()
        return paths

    def close(self) -> None:
        """Stop now, whatever is being drawn (the server must stop within seconds)."""
        with self._lock:
            self._closed = True
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.stop()
            pool.join(timeout=2.0)


@dataclass
class ActiveFlight:
    """The flight in the air: its row, its runner (once built) and what it reported."""

    id: int
    request: FlightRequest
    vehicle_spec: str
    simulated: bool
    run: FlightRun | None = None
    vehicle: Vehicle | None = None
    state: str = "starting"
    replans: deque[Any] = field(default_factory=lambda: deque(maxlen=256))
    replan_seq: int = 0
    #: What the vehicle said (STATUSTEXT, link losses, failsafe warnings), numbered.
    notices: deque[Any] = field(default_factory=lambda: deque(maxlen=256))
    notice_seq: int = 0
    generation: int = 0  # bumped on every change the scene should redraw
    lost_link: str = ""  # why the vehicle counts as lost, once it does

    def live(self) -> FlightLive:
        """Its progress: a flight's ``live`` over HTTP, the ``flight`` of a status message."""
        run = self.run  # read once: a filed flight lets its runner go
        return flight_live(self.state, run.snapshot() if run is not None else None)


class FlightManager:
    """Starts, steers and files flights; one in the air at a time."""

    def __init__(
        self,
        store: Store,
        vehicles: VehicleManager,
        runner_factory: RunnerFactory = real_runner,
        vehicle_factory: VehicleFactory = real_vehicle,
        write_plots: bool = True,
        on_link_loss: LinkLossAction = "end",
    ) -> None:
        self.store = store
        self.on_link_loss = on_link_loss
        self.vehicles = vehicles
        self.runner_factory = runner_factory
        self.vehicle_factory = vehicle_factory
        self.write_plots = write_plots
        self._figures = FigureWorker()
        self._lock = threading.Lock()
        self._active: ActiveFlight | None = None
        self._supervisors: list[threading.Thread] = []
        self._closing = False
        #: Called (from worker threads) with ("started"|"state"|"done", flight id).
        self.listeners: list[Callable[[FlightEventKind, int], None]] = []
        #: Called from the runner thread with each replan diagnostics.
        self.replan_listeners: list[Callable[[int, Any], None]] = []

    @property
    def active(self) -> ActiveFlight | None:
        return self._active

    # ------------------------------------------------------------------ commands
    def start(self, request: FlightRequest, confirm: bool) -> FlightRecord:
        """Start a flight in the background; raises FlightBusyError, PermissionError."""
        with self._lock:
            if self._closing:
                raise FlightBusyError("the server is shutting down")
            if self._active is not None:
                raise FlightBusyError(f"flight {self._active.id} is in the air: abort it first")
            spec = self.vehicles.spec
            if spec is None:
                raise FlightBusyError("no vehicle is connected: POST /api/vehicle/connect")
            simulated = bool(self.vehicles.simulated)
            if not simulated and not confirm:
                raise PermissionError("flying a real vehicle needs confirm: true")
            if not simulated:
                # An aircraft flies in real time, whatever the request says (the runner
                # would pace a MAVLink vehicle at any speed it is given, for SITL).
                request = replace(request, speed=1.0)
            speed = request.speed
            record = self.store.create_flight(
                mission_id=request.mission_id,
                mission_revision=request.mission_revision,
                mission_name=request.mission.name,
                vehicle=spec,
                simulated=simulated,
                speed=speed,
                laps=request.laps if request.duration_s is None else None,
                duration_s=request.duration_s,
            )
            active = ActiveFlight(record.id, request, spec, simulated)
            self._active = active
            thread = threading.Thread(
                target=self._supervise, args=(active,), name=f"flight-{record.id}", daemon=True
            )
            self._supervisors = [t for t in self._supervisors if t.is_alive()] + [thread]
            thread.start()
        if self.write_plots:
            self._figures.start()  # ready by the time the flight ends
        self._notify("started", record.id)
        return record

    def pause(self, flight_id: int) -> FlightRecord:
        active = self._require(flight_id)
        if active.run is None or active.state != "flying":
            raise FlightBusyError(f"flight {flight_id} is {active.state}: cannot pause")
        active.run.pause()
        return self._set_state(active, "paused")

    def resume(self, flight_id: int, confirm: bool) -> FlightRecord:
        active = self._require(flight_id)
        if not active.simulated and not confirm:
            raise PermissionError("resuming a real vehicle needs confirm: true")
        if active.run is None or active.state != "paused":
            raise FlightBusyError(f"flight {flight_id} is {active.state}: cannot resume")
        active.run.resume()
        return self._set_state(active, "flying")

    def abort(self, flight_id: int) -> FlightRecord:
        """Abort: the aircraft loiters where it is and the flight ends."""
        active = self._require(flight_id)
        if active.run is not None:
            active.run.abort()
        # Without a run yet, the supervisor aborts it as soon as it exists. Either way the
        # live status says "aborting" at once, and holds and resumes are refused; the
        # record changes when the flight is filed: aborted, or whatever ended it first.
        active.state = "aborting"
        return self.store.get_flight(flight_id)

    def stop_flights(self) -> None:
        """Refuse new flights and stop the one in the air now (its runner hands a real
        aircraft to Hold as its loop ends); does not wait. The first thing a signal does."""
        with self._lock:
            self._closing = True
            active = self._active
        if active is not None:
            active.state = "stopping"
            if active.run is not None:
                active.run.stop()

    def shutdown(self, timeout_s: float = 2.0) -> None:
        """Stop the flight in the air (its row says so) and wait for the workers."""
        self.stop_flights()
        self._figures.close()
        deadline = time.monotonic() + timeout_s
        for thread in self._supervisors:
            thread.join(max(deadline - time.monotonic(), 0.1))

    def _require(self, flight_id: int) -> ActiveFlight:
        active = self._active
        if active is None or active.id != flight_id:
            record = self.store.get_flight(flight_id)  # NotFoundError for an unknown flight
            if record.state == "reflying":
                raise NotFlyingError(
                    f"flight {flight_id} is a campaign's flight being flown again, as fast "
                    "as possible in a process of its own: it cannot be paused or aborted"
                )
            raise NotFlyingError(f"flight {flight_id} is not in the air")
        return active

    def _set_state(self, active: ActiveFlight, state: str, **fields: Any) -> FlightRecord:
        active.state = state
        active.generation += 1
        record = self.store.update_flight(active.id, state=state, **fields)
        self._notify("state", active.id)
        return record

    def _notify(self, kind: FlightEventKind, flight_id: int) -> None:
        for callback in list(self.listeners):
            try:
                callback(kind, flight_id)
            except Exception:  # a listener's bug must not stop a flight
                _log.exception("flight listener")

    # ------------------------------------------------------------------ worker
    def _supervise(self, active: ActiveFlight) -> None:
        try:
            self._fly(active)
        except BaseException as exc:  # whatever happens, the server carries on
            _log.exception("flight %s failed", active.id)
            self._hold(active)
            self._end(active, Outcome.ERROR, f"{type(exc).__name__}: {exc}")
        finally:
            with self._lock:
                if self._active is active:
                    self._active = None
            self._notify("done", active.id)
            self._release(active)

    @staticmethod
    def _release(active: ActiveFlight) -> None:
        """Let a filed flight's memory go now.

        The runner holds the listener that holds the flight that holds the runner: a
        reference cycle, which only the collector's rare full pass frees. Until it ran,
        every flight flown kept its reference, solvers (OSQP's workspaces are outside
        Python's accounting) and metrics, and the server grew by megabytes a flight (the
        soak's figures, docs/benchmarks.md). Cut the cycle, then collect once, between
        flights, whatever else a flight left in cycles.
        """
        active.run = None
        active.vehicle = None
        active.replans.clear()
        active.notices.clear()
        gc.collect()
        _trim_heap()

    def _fly(self, active: ActiveFlight) -> None:
        request = active.request
        folder = self.store.flight_dir(active.id)
        folder.mkdir(parents=True, exist_ok=True)
        log_path = folder / "flight.csv"
        vehicle = self.vehicles.vehicle_for(request, self.vehicle_factory)
        active.vehicle = vehicle
        try:
            run = self.runner_factory(request, vehicle, log_path)
            run.add_listener(lambda event: self._on_event(active, event))
            active.run = run
            if active.state in ("aborting", "stopping"):
                self._end(active, "aborted" if active.state == "aborting" else "interrupted", "")
                return
            self.store.add_flight_file(active.id, "log", log_path.name, log_path)
            replans_path = log_path.with_suffix(".replans.csv")
            self.store.add_flight_file(active.id, "replans", replans_path.name, replans_path)
            died: list[str] = []
            # The runner's loop runs in a thread of the supervisor's making, so that its
            # death is seen whatever it died of (an exception even in its own last words,
            # a full disk among them), not only when it says it is done.
            loop = threading.Thread(
                target=self._run_loop, args=(active, run, died), name=f"flight-{active.id}-loop"
            )
            loop.daemon = True
            loop.start()
            # A real aircraft: the runner streams a holding command and enters OFFBOARD.
            aborting = active.state == "aborting"  # asked before the loop began
            self._set_state(active, "flying", started_at=utc_now())
            if aborting:
                active.state = "aborting"
            lost = False
            while loop.is_alive():
                loop.join(SUPERVISE_PERIOD_S)
                if not active.simulated and not lost and loop.is_alive():
                    lost = self._watch_link(active, run)
            # What the vehicle said, and a MAVLink vehicle's .tlog, when there are any.
            kinds = (("events", ".events.csv"), ("tlog", ".tlog"), ("meta", ".meta.json"))
            for kind, suffix in kinds:
                path = log_path.with_suffix(suffix)
                if path.exists():
                    self.store.add_flight_file(active.id, kind, path.name, path)
            if died or not run.done:
                reason = died[0] if died else "the flight loop ended without a result"
                self._hold(active)
                self._end(active, Outcome.ERROR, f"the flight runner died: {reason}")
            elif active.lost_link and self.on_link_loss == "end":
                result = run.result()
                report = dict(result.report) if result is not None else {}
                self._end(active, Outcome.VEHICLE_LOST, active.lost_link, report)
            else:
                self._file_result(active, run)
        finally:
            if active.simulated:
                try:
                    vehicle.close()
                except Exception:
                    _log.exception("closing the simulator")

    @staticmethod
    def _run_loop(active: ActiveFlight, run: FlightRun, died: list[str]) -> None:
        try:
            run.run()
        except BaseException as exc:  # told by the supervisor, with its reason
            _log.exception("the runner of flight %s died", active.id)
            died.append(f"{type(exc).__name__}: {exc}")

    def _watch_link(self, active: ActiveFlight, run: FlightRun) -> bool:
        """True once the vehicle stopped answering; the flight then ends or pauses."""
        vehicle = active.vehicle
        if vehicle is None or link_alive(vehicle):
            return False
        age = None
        with contextlib.suppress(Exception):
            age = vehicle.state().link.last_heartbeat_age_s
        active.lost_link = "the vehicle stopped answering" + (
            f" (no heartbeat for {age:.1f} s)" if age is not None and math.isfinite(age) else ""
        )
        _log.warning("flight %s: %s", active.id, active.lost_link)
        if self.on_link_loss == "pause":
            run.pause()
            self._set_state(active, "paused", error=active.lost_link)
        else:
            run.stop()  # the runner hands the aircraft to Hold as its loop ends
        return True

    def _hold(self, active: ActiveFlight) -> None:
        """A real aircraft whose flight ended badly is handed to the autopilot's Hold."""
        vehicle = active.vehicle
        if vehicle is not None and not active.simulated and isinstance(vehicle, OffboardControl):
            try:
                vehicle.hold()
            except Exception:
                _log.exception("handing flight %s's vehicle to Hold", active.id)

    def _on_event(self, active: ActiveFlight, event: FlightEvent) -> None:
        # Runs on the runner's listener thread (a paced flight's; an unpaced one's own
        # thread): never holds the control loop. Status and the end are read from
        # the runner itself (snapshot, result); only replans are kept here.
        if isinstance(event, NoticeEvent):
            active.notice_seq += 1
            active.notices.append((active.notice_seq, event))
            if event.kind == RESUME_REFUSED and active.state == "flying":
                # The runner holds the pause loiter: the record says paused again.
                self._set_state(active, "paused")
        if isinstance(event, ReplanEvent):
            active.replan_seq += 1
            active.replans.append((active.replan_seq, event.diagnostics))
            for callback in list(self.replan_listeners):
                try:
                    callback(active.id, event.diagnostics)
                except Exception:
                    _log.exception("replan listener")

    def _file_result(self, active: ActiveFlight, run: FlightRun) -> None:
        result = run.result()
        report = dict(result.report) if result is not None else {}
        state, error = ended_state(report)
        if active.state == "stopping":
            error = str(report.get("error") or "") or "the server was stopped during the flight"
            state = "interrupted"
        if result is not None and self.write_plots and active.state != "stopping":
            try:
                folder = self.store.flight_dir(active.id) / "plots"
                plots = self._figures.draw(plot_data(result), folder)
                for path in plots:
                    self.store.add_flight_file(active.id, "plot", Path(path).name, Path(path))
            except Exception as exc:  # plots are a bonus; the flight is filed anyway
                _log.exception("plots of flight %s", active.id)
                report["plots_error"] = f"{type(exc).__name__}: {exc}"
        self._end(active, state, error, report)

    def _end(
        self, active: ActiveFlight, state: str, error: str, metrics: dict | None = None
    ) -> None:
        fields: dict[str, Any] = {"error": error, "ended_at": utc_now()}
        if metrics is not None:
            fields["metrics"] = metrics
        self._set_state(active, state, **fields)


@functools.cache
def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name) if name else None
    except OSError:
        return None


def _trim_heap() -> None:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim``).

    A flight's numpy and OSQP buffers are allocated and freed in its threads' malloc
    arenas; freed, their pages stay in the process (its RSS) unless trimmed, and the next
    flight's threads do not always reuse them. Once a flight, between flights; nothing
    where the C library has no ``malloc_trim`` (musl, macOS).
    """
    libc = _libc()
    trim = getattr(libc, "malloc_trim", None) if libc is not None else None
    if trim is not None:
        trim(0)
