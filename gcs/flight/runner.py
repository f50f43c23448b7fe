"""The flight loop: mission -> replanner (10 Hz) -> controller (100 Hz) -> vehicle (paper Fig. 3).

:class:`FlightRunner` plans the mission, starts a simulated aircraft on its first piece,
and then, tick by tick, samples the reference, runs the flatness controller and sends
its command. Every ``1 / replan_rate`` seconds the replanner re-plans the leg being
flown from the reference's state at ``t + t_opt`` (paper Sec. IV-B), off the control
path: with a paced clock (real time, or real time times k) it runs in a worker thread
and the control loop never waits for it; as fast as possible, it runs between ticks and
the switch time accounts for its measured solve time, as if it had run beside them.

The loop owns the clock, the pacing and the replan schedule; everything else is asked of
a module of its own: operator requests are edits of the reference
(:mod:`gcs.planner.interventions`), progress and the stop condition are
:mod:`gcs.flight.progress`, log rows are :mod:`gcs.flight.log`, and what listeners hear
is :mod:`gcs.flight.events`.

Safety: a replanner failure keeps the last plan (the replanner never raises), an
exception anywhere in planning is logged and flown through, a plan that comes too late or
would switch before the last one applied is dropped, pause and abort swap in a loiter
where the aircraft is. The controller protects the envelope (:mod:`gcs.control.envelope`);
after a recovery the loop plans a leg from where the aircraft is back onto the mission.
Every flight ends with one status and a reason (:mod:`gcs.flight.outcome`): the judge of
:mod:`gcs.flight.safety` ends it as soon as it crashed, lost control, diverged or lost
its vehicle; an exception is an error (or, a simulator that blew up on the ground, a
crash).
"""

from __future__ import annotations

import enum
import functools
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from gcs.aircraft.airframe import DEFAULT_AIRFRAME, Airframe
from gcs.control import (
    ControllerParams,
    EnvelopeLimits,
    EnvelopeMode,
    FlatnessController,
    ModeChange,
    aircraft_over_field,
    flat_state,
)
from gcs.control.airframe import controller_params_of
from gcs.core.frames import euler_from_R_world
from gcs.core.units import G_M_S2
from gcs.core.vehicle import (
    AttitudeCommand,
    InitialCondition,
    OffboardControl,
    OffboardStatus,
    SessionRecording,
    Vehicle,
    VehicleEvent,
    VehicleEvents,
    VehicleState,
)
from gcs.core.wind import ground_speed_along_m_s
from gcs.mission import Mission, validate
from gcs.planner.airframe import check_mission
from gcs.planner.interventions import (
    extend_hold,
    held_loiter,
    pause_loiter,
    rejoin,
    release_hold,
)
from gcs.planner.join import joined
from gcs.planner.pieces import (
    LegPiece,
    Piece,
    horizontal_turn,
    loiter_at,
    positions,
    sharpest_segment_turn,
    warm_up,
)
from gcs.planner.plan import MissionPlan, plan_mission
from gcs.planner.reference import MissionReference, PieceInfo, Scheduled
from gcs.planner.replanner import ReplanDiagnostics, Replanner, ReplanResult

from .config import FlightConfig
from .events import (
    RESUME_REFUSED,
    WIND_OVER_PLAN,
    DoneEvent,
    FlightEvent,
    FlightSnapshot,
    NoticeEvent,
    ReplanEvent,
    StatusEvent,
)
from .listeners import ListenerThread, call_listeners
from .log import (
    EVENT_COLUMNS,
    REPLAN_COLUMNS,
    TICK_COLUMNS,
    CsvLog,
    EventRow,
    replan_error_row,
    replan_row,
    tick_row,
    write_metadata,
)
from .metrics import FlightMetrics
from .outcome import FlightOutcome, Outcome
from .progress import (
    FlightStatus,
    flight_status,
    is_completed,
    reached_end,
    should_stop,
    status_changed,
)
from .result import FlightResult
from .safety import OutcomeJudge
from .windwatch import WindWatch

#: Reference seconds past its switch time after which a replan is not applied.
MAX_LATE_S = 0.3
#: Samples of a replanned piece where its curvature is checked before it is flown.
SHARPNESS_SAMPLES = 1000
#: Holding a loiter after a recovery with no leg back, the leg back is tried again every
#: this many flight seconds (the loiter moves the start of the leg round the circle)...
REJOIN_RETRY_S = 5.0
#: ... for this long after the first try; then the flight ends (aborted) with the
#: aircraft in its loiter, for an operator to take over, rather than hold until the
#: flight's time limit (4 h by default) with nobody told.
REJOIN_GIVE_UP_S = 120.0
#: A paced flight plans a leg back (resume, a hold after a recovery) off the control
#: thread, to start this many reference seconds ahead: the loop keeps flying the loiter
#: meanwhile, and a solve that takes seconds on a busy machine never holds back the
#: commands (a real aircraft's link hands it to Hold after 1 s without one). A leg that
#: comes too late for its start is planned again from twice as far ahead as the solve
#: took (at least twice the last lead), up to ...
REJOIN_LEAD_S = 1.0
#: ... this far (a flight paced far faster than the machine can solve).
REJOIN_LEAD_MAX_S = 120.0


_log = logging.getLogger(__name__)

#: The vehicle events that end OFFBOARD from this side (the link's command watchdog,
#: the link's loss) or take the last one back (the link restored): what a flight that
#: left OFFBOARD is reported for, rather than the autopilot's own switch.
_OFFBOARD_ENDERS = frozenset({"command_timeout", "link_lost", "link_restored"})


@dataclass
class _Stranded:
    """Holding a loiter after a recovery because no leg back could be planned."""

    before: MissionReference  # the reference flown when the (first) recovery began
    t_from_s: float  # its reference time then
    since_s: float  # flight time of the first failed try
    next_try_s: float  # flight time of the next try
    tries: int = 1


#: Whose leg back: the operator's resume, or a try from the hold after a recovery.
_RejoinKind = Literal["resume", "retry"]


@dataclass(frozen=True)
class _RejoinJob:
    """A leg back onto the mission being planned off the control thread."""

    future: Future[MissionReference | None]
    kind: _RejoinKind
    splice_s: float  # the reference time it starts at
    generation: int  # of the reference it was planned from
    lead_s: float  # how far ahead of the request it starts

    def next_lead_s(self, t_ref_s: float) -> float:
        """The lead for the next try of one that came late at ``t_ref_s``: twice the
        reference time its solve took, and at least twice its own lead."""
        took_s = t_ref_s - (self.splice_s - self.lead_s)
        return min(max(2.0 * self.lead_s, 2.0 * took_s), REJOIN_LEAD_MAX_S)

    def result(self, generation: int, t_ref_s: float) -> tuple[bool, MissionReference | None]:
        """(still applicable, the reference to fly or None when none was planned): not
        applicable once the reference has been replaced since, or its start has passed."""
        if generation != self.generation or t_ref_s >= self.splice_s:
            return False, None
        try:
            return True, self.future.result()
        except Exception:  # rejoin returns None for a planning failure; belt and braces
            return True, None


class Request(enum.Enum):
    """What the operator asked; handled by the loop at the start of the next tick."""

    PAUSE = "pause"
    RESUME = "resume"
    ABORT = "abort"
    CONTINUE = "continue"


@dataclass(frozen=True)
class _ReplanOutcome:
    """One replan as the loop receives it (from its worker thread, or inline).

    ``generation`` is the reference's generation it started from; ``error`` is set (and
    ``result`` None) when the replanner raised, which it should never do.
    """

    result: ReplanResult | None
    error: str
    wall_ms: float
    generation: int


class _FlightClock:
    """Flight time from a vehicle's own clock (``VehicleState.t_s``).

    It never goes back. A jump of more than ``max_step_s`` (the autopilot rebooted, a
    stale message) advances it by one tick only, and while the vehicle's clock stands
    still for more than ``stall_s`` (no telemetry: a lost link) it counts ticks, so that
    a flight's duration still ends it.
    """

    def __init__(self, vehicle_t0_s: float, max_step_s: float = 0.5, stall_s: float = 1.0) -> None:
        self._last_vehicle_s = vehicle_t0_s
        self.t_s = 0.0
        self._max_step_s = max_step_s
        self._stall_s = stall_s
        self._stalled_s = 0.0

    def flight_time(self, vehicle_t_s: float, tick_s: float) -> float:
        step = vehicle_t_s - self._last_vehicle_s
        if not math.isfinite(step) or abs(step) > self._max_step_s:
            step = tick_s
        self._last_vehicle_s = vehicle_t_s
        if step <= 0.0:
            self._stalled_s += tick_s
            step = tick_s if self._stalled_s > self._stall_s else 0.0
        else:
            self._stalled_s = 0.0
        self.t_s += step
        return self.t_s


@dataclass
class _KeptReplan:
    """A plan applied, kept for :meth:`FlightRunner.recent_replans`: its points are made
    when someone asks for them (the server's telemetry, a few times a second), not at
    every replan on the control thread (200 samples of the leg cost more than a tick)."""

    diagnostics: ReplanDiagnostics
    piece: Piece
    _points: np.ndarray | None = None

    #: Samples of the piece, evenly in time.
    SAMPLES = 200

    def points(self) -> np.ndarray:
        """The piece's points, ``(SAMPLES, 3)``: made once (two threads asking at once
        both make the same array, and one of them is kept)."""
        points = self._points
        if points is None:
            taus = np.linspace(0.0, self.piece.duration_s, self.SAMPLES)
            points = positions(self.piece, taus)
            self._points = points
        return points


@runtime_checkable
class SteadyWind(Protocol):
    """A simulated vehicle that knows the steady wind it flies in (JSBSim, point-mass)."""

    @property
    def wind_enu_m_s(self) -> np.ndarray: ...


class FlightRunner:
    """Flies one mission on one vehicle; start() for a thread, run() to block."""

    def __init__(
        self,
        mission: Mission,
        vehicle: Vehicle,
        config: FlightConfig | None = None,
        log_path: Path | None = None,
        controller_params: ControllerParams | None = None,
        replanner: Replanner | None = None,
        airframe: Airframe | None = None,
        log_metadata: Mapping[str, object] | None = None,
        plan: MissionPlan | None = None,
    ) -> None:
        # What the caller adds to the log's metadata file (the server: mission id and
        # revision); home, airframe, version and command line are written anyway.
        self.log_metadata = dict(log_metadata or {})
        # The aircraft flown: the controller's model and limits, and what the mission
        # may ask of it (None: the controller's defaults, the Bixler-3's numbers).
        self.airframe = airframe
        self.mission = validate(mission)
        if airframe is not None:
            self.mission = check_mission(self.mission, airframe)
        self.vehicle = vehicle
        self.config = config or FlightConfig()
        self.log_path = Path(log_path) if log_path else None
        # ``plan``: the mission already planned (the server plans in a worker process,
        # with a deadline, so that no plan is ever made in its own process).
        self.plan: MissionPlan = plan if plan is not None else plan_mission(self.mission)
        s = self.mission.settings
        self._V = s.cruise_airspeed_m_s
        self._loops = bool(self.plan.cycle)
        self._replanner = replanner or Replanner(self.plan.solver, t_opt_s=0.005)
        if controller_params is not None:
            params = controller_params
        else:
            if airframe is not None:
                base = controller_params_of(
                    airframe, mode=self.config.controller_mode, cruise_airspeed_m_s=self._V
                )
            else:
                base = ControllerParams(
                    mode=self.config.controller_mode,  # type: ignore[arg-type]
                    cruise_airspeed_m_s=self._V,
                )
            # The aircraft in the air of the field (its stall speed is a true airspeed),
            # and its envelope within the airframe's limits.
            aircraft = aircraft_over_field(base.aircraft, self.mission.home.altitude_amsl_m)
            params = replace(
                base,
                aircraft=aircraft,
                envelope=EnvelopeLimits.from_aircraft(
                    aircraft,
                    bank_limit_rad=base.bank_limit_rad,
                    pitch_max_rad=base.pitch_max_rad,
                    pitch_min_rad=base.pitch_min_rad,
                    load_factor_max=base.load_factor_max,
                ),
                protect_envelope=self.config.protect_envelope,
            )
        self._controller = FlatnessController(params)
        self._judge = OutcomeJudge(
            self.config, self._controller.envelope, self.vehicle.info.simulated
        )
        self._outcome: FlightOutcome | None = None
        # The reference and its time when a recovery began (the leg to rejoin after).
        self._recovery_from: tuple[MissionReference, float] | None = None
        # Holding a loiter after a recovery, the leg back not planned yet.
        self._stranded: _Stranded | None = None
        self._envelope = EnvelopeMode.NORMAL
        self._ref: MissionReference = self.plan.reference()
        self._generation = 0  # bumped whenever the reference is replaced
        self._lock = threading.RLock()
        self._listeners: list[Callable[[FlightEvent], None]] = []
        # Paced flights call their listeners on a thread of their own (None: at once).
        self._delivery: ListenerThread | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._done = threading.Event()
        self._told = threading.Event()  # done, and the listeners have every event
        # Operator requests and what they left behind.
        self._requests: deque[Request] = deque()
        self._paused_from: tuple[MissionReference, float] | None = None  # (reference, t_ref)
        self._aborted_at_s: float | None = None  # reference time of the abort
        self._released: set[tuple[int, int]] = set()  # (leg, lap) of held loiters let go
        # Paced flights plan legs back off the control thread (None: unpaced, at once).
        self._planner_pool: ThreadPoolExecutor | None = None
        self._rejoin_job: _RejoinJob | None = None
        self._hold_command: AttitudeCommand | None = None  # a real aircraft's, at the start
        # Replanning.
        self._t_opt_est_s = 0.005
        self._replans: deque[_KeptReplan] = deque(maxlen=8)
        self._replan_count = 0
        self._last_replan: ReplanDiagnostics | None = None
        # The reference time from which the reference was last rewritten (a plan spliced
        # in, an intervention): a plan that switches earlier is not applied.
        self._rewritten_from_s = -math.inf
        # What the loop leaves for the end of the flight (its logs are opened when it starts).
        self._tick_log: CsvLog | None = None
        self._replan_log: CsvLog | None = None
        self._event_log: CsvLog | None = None
        self._t_s = 0.0  # flight clock at the last tick
        self._t_ref_s = 0.0  # reference time at the last tick
        self._wall_s = 0.0
        self._ticks = 0
        self._late_ticks = 0
        self._snapshot_args: tuple[Any, ...] | None = None
        self._snapshot: tuple[tuple[Any, ...], FlightSnapshot] | None = None
        self._result: FlightResult | None = None
        self.metrics = FlightMetrics(self.plan)
        self._wind_watch = WindWatch(self.mission)
        # The reference's compiled lookups, ready before anything flies (seconds the first
        # time they are compiled, a third of a second to load them from disk).
        warm_up()

    # ------------------------------------------------------------------ control
    def add_listener(self, callback: Callable[[FlightEvent], None]) -> None:
        self._listeners.append(callback)

    def start(self) -> FlightRunner:
        self._thread = threading.Thread(target=self._run_safely, name="flight", daemon=True)
        self._thread.start()
        return self

    def run(self) -> FlightResult:
        self._run_safely()
        assert self._result is not None
        return self._result

    def join(self, timeout: float | None = None) -> bool:
        """Wait until the flight is done and its listeners have every event."""
        return self._told.wait(timeout)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def pause(self) -> None:
        self._requests.append(Request.PAUSE)

    def resume(self) -> None:
        self._requests.append(Request.RESUME)

    def abort(self) -> None:
        self._requests.append(Request.ABORT)

    def continue_mission(self) -> None:
        """Leave an unlimited loiter (NAV_LOITER_UNLIM) for the next leg."""
        self._requests.append(Request.CONTINUE)

    def stop(self) -> None:
        """End the flight loop now (the server's shutdown); a real vehicle is put in hold."""
        self._stop.set()

    def snapshot(self) -> FlightSnapshot | None:
        """The latest tick (None before the first), made once per tick asked for."""
        args = self._snapshot_args
        if args is None:
            return None
        made = self._snapshot  # (its fields, the value): one assignment, thread-safe
        if made is not None and made[0] is args:
            return made[1]
        t_s, t_ref, wall_s, state, sample, cmd, status, replan, replans, ticks, late = args
        snapshot = FlightSnapshot(
            t_s,
            t_ref,
            wall_s,
            state,
            sample,
            cmd,
            # The loop keeps a status until what it says changes: its time is the tick's.
            replace(status, t_s=t_ref),
            replan,
            replans,
            ticks,
            late,
        )
        self._snapshot = (args, snapshot)
        return snapshot

    def reference(self) -> MissionReference:
        with self._lock:
            return self._ref

    def recent_replans(self, n: int = 5) -> list[tuple[ReplanDiagnostics, np.ndarray]]:
        with self._lock:
            kept = list(self._replans)[-n:]
        return [(r.diagnostics, r.points()) for r in kept]

    def result(self) -> FlightResult | None:
        return self._result

    # ------------------------------------------------------------------ loop
    def _emit(self, event: FlightEvent) -> None:
        delivery = self._delivery
        if delivery is not None:
            delivery.put(event)  # paced: never waits for a listener
        else:
            call_listeners(self._listeners, event)

    def _swap(self, reference: MissionReference, rewritten_from_s: float | None) -> None:
        """Fly ``reference`` from now on; a replan started from the old one is dropped.

        ``rewritten_from_s``: the reference time from which it differs from the old one
        (None: it does not, e.g. more laps made concrete).
        """
        with self._lock:
            self._ref = reference
            self._generation += 1
            if rewritten_from_s is not None:
                self._rewritten_from_s = rewritten_from_s

    @property
    def _paused(self) -> bool:
        return self._paused_from is not None

    @property
    def _aborted(self) -> bool:
        return self._aborted_at_s is not None

    def _run_safely(self) -> None:
        error = ""
        try:
            self._loop()
        except Exception as exc:  # the vehicle diverged, the link died: end with a reason
            error = f"{type(exc).__name__}: {exc}"
            if self._outcome is None:
                self._outcome = self._judge.exception_outcome(self._t_s, exc)
        finally:
            try:
                self._finish(error)
            finally:
                if self._delivery is not None:
                    # The caller of run() has every event once it returns, as unpaced.
                    self._delivery.close()
                self._told.set()

    def _initial_condition(self) -> InitialCondition:
        """Airborne at the reference's start at cruise *airspeed*, crabbed into the
        simulator's steady wind so that its track runs along the path, and banked for the
        path's turn at the ground speed that gives.

        The reference is planned at the cruise speed in still air; in wind its ground
        velocity is an airspeed of anything between cruise - wind and cruise + wind (6 to
        22 m/s in 8 m/s of wind), which the aircraft may not fly or trim. An aircraft
        handed over on the path flies cruise airspeed, heading off the path by its crab
        angle, at the ground speed ``V_g`` along the path that leaves: ``|V_g t - w| = V``.
        Its turn over the ground then needs ``V_g^2 kappa``: started pointing along the
        path and banked for the still-air turn instead, it set off across the path with
        too little bank downwind (in 8 m/s, a roll to 44 deg in the first two seconds).
        A wind at or above cruise leaves no crab that holds the track: then it points
        along the path and is carried by the wind.
        """
        s = self._ref.sample(0.0)
        v_ref = np.asarray(s.v_enu_m_s, dtype=float)
        wind = (
            np.asarray(self.vehicle.wind_enu_m_s, dtype=float).reshape(3)
            if isinstance(self.vehicle, SteadyWind)
            else np.zeros(3)
        )
        speed = float(np.linalg.norm(v_ref))
        tangent = v_ref / max(speed, 1e-9)
        v_track = ground_speed_along_m_s(tangent, speed, wind)
        if v_track is not None and v_track > 0.1 * speed:
            v_ground = v_track * tangent
            a_ground = np.asarray(s.a_enu_m_s2, dtype=float) * (v_track / speed) ** 2
        else:
            v_ground = v_ref + wind
            a_ground = np.asarray(s.a_enu_m_s2, dtype=float)
        att = flat_state(v_ground - wind, a_ground)
        roll, _, _ = euler_from_R_world(att.R_world_vel)
        return InitialCondition(p_enu_m=s.p_enu_m, v_enu_m_s=v_ground, roll_rad=float(roll))

    def _loop(self) -> None:
        cfg = self.config
        dt = 1.0 / cfg.control_rate_hz
        replan_dt = 1.0 / self.mission.settings.replan_rate_hz
        simulated = self.vehicle.info.simulated
        # A real vehicle flies in real time; behind a simulator on MAVLink (`gcs sitl
        # --speed K`) the flight clock must run at the simulator's K.
        speed = cfg.speed if simulated else (cfg.speed or 1.0)
        paced = speed is not None
        if paced:
            self._delivery = ListenerThread(self._listeners)
        # Opened before the vehicle is: a flight that fails at its start (a simulator
        # that cannot trim, a link that refuses OFFBOARD) still leaves its metadata and
        # its events log, which ends with the outcome.
        if self.log_path is not None:
            self._tick_log = CsvLog(self.log_path, TICK_COLUMNS)
            self._replan_log = CsvLog(self.log_path.with_suffix(".replans.csv"), REPLAN_COLUMNS)
            self._event_log = CsvLog(self.log_path.with_suffix(".events.csv"), EVENT_COLUMNS)
            write_metadata(
                self.log_path,
                home=self.mission.home,
                mission_name=self.mission.name,
                airframe=self.airframe.name if self.airframe is not None else None,
                vehicle=type(self.vehicle).__name__,
                extra=self.log_metadata,
            )
            if isinstance(self.vehicle, SessionRecording):
                # The link's own record (a .tlog) is kept with the flight's logs.
                self.vehicle.record_tlog(self.log_path.with_suffix(".tlog"))
        if not simulated:
            state = self._take_control()
        elif cfg.start_from is None:
            state = self.vehicle.reset(self._initial_condition())
        else:
            state = self.vehicle.reset(cfg.start_from)
        if not simulated or cfg.start_from is not None:
            # Not placed on the mission (a real aircraft, or a simulator started elsewhere
            # on purpose): a leg from where it is joins it.
            # Refused (JoinRefusedError) from too far away or too steep to join: the
            # flight ends with the reason and a real aircraft is put in hold.
            join = functools.partial(
                joined,
                self._ref,
                self.plan.solver,
                state.p_enu_m,
                state.v_enu_m_s,
                mission=self.mission,
            )
            self._swap(join() if simulated else self._holding_attitude(join), 0.0)
        self._controller.reset(0.0, state, self._ref)
        # A real aircraft flies on its own clock: a tick that comes late (a busy ground
        # station) must not leave the reference behind the aircraft, so the flight clock
        # follows the autopilot's time instead of counting ticks.
        clock = None if simulated else _FlightClock(state.t_s)
        notices = self.vehicle if isinstance(self.vehicle, VehicleEvents) else None
        watched = (
            self.vehicle if not simulated and isinstance(self.vehicle, OffboardStatus) else None
        )
        tick_log = self._tick_log
        executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="replan") if paced else None
        self._planner_pool = executor
        pending: Future[_ReplanOutcome] | None = None
        next_replan = replan_dt
        t = 0.0
        k = 0
        wall0 = time.perf_counter()
        tick_due = wall0  # when the next tick is due, on a vehicle's own clock
        watchdog: VehicleEvent | None = None  # the link's command watchdog acted, or it was lost
        late = 0
        status = self._status(0.0)
        self._emit(StatusEvent(status))
        # What ``status`` was made from: (piece info, envelope, pause, abort).
        status_of: tuple[object, ...] = (None, None, None, None)
        tr = 0.0  # reference time: the clock in time mode, s / V in path mode
        path_mode = self._controller.params.mode == "path"
        # What the loop calls at every tick, looked up once (none of them is replaced
        # while a flight runs).
        controller, vehicle, judge = self._controller, self.vehicle, self._judge
        stopped, add_metrics, wall_clock = self._stop.is_set, self.metrics.add, time.perf_counter
        try:
            while not stopped():
                if self._requests:
                    self._handle_requests(tr)
                job = self._rejoin_job
                if job is not None and job.kind == "resume" and job.future.done():
                    self._resume_planned(job, tr)
                ref = self._ref
                # Commands from the reference the controller flies now.
                self._t_s = t  # an exception below is told at this time
                cmd = controller.update(t, state, ref)
                vehicle.send(cmd)
                last = controller.last_step
                mode = last.envelope if last is not None else EnvelopeMode.NORMAL
                d = last if path_mode else None
                v_ref: Sequence[float]
                if d is not None:
                    # The reference point is x_r(s(t)), its velocity x_s s_dot (in floats:
                    # numpy's per-call overhead on a 3-vector); the timetable's point
                    # x_r(t) is only for a figure: every 5th tick, without derivatives.
                    tr = d.t_ref_s
                    sample = ref.sample(tr)
                    q = d.s_dot_m_s / ref.speed_m_s
                    vx, vy, vz = sample.v_enu_m_s.tolist()
                    v_ref = (vx * q, vy * q, vz * q)
                    clock_p = ref.position(t) if k % 5 == 0 else None
                else:
                    tr = t
                    sample = ref.sample(t)
                    v_ref = sample.v_enu_m_s.tolist()
                    clock_p = sample.p_enu_m
                entry = ref.entry_at(tr)
                error_m = add_metrics(t, tr, state, cmd, sample, v_ref, entry, clock_p)
                if tick_log is not None:
                    tick_log.write_row(tick_row(t, tr, state, cmd, sample, v_ref, entry, mode))
                changes = controller.guard.take_changes()
                if changes:
                    self._envelope_changed(changes, t, tr, state)
                    ref = self._ref
                    entry = ref.entry_at(tr)
                outcome = judge.judge(t, state, error_m, mode)
                # The status is made again only when what it says may have changed (its
                # time aside, which the snapshot sets when it is made).
                if (
                    entry.info is not status_of[0]
                    or self._envelope is not status_of[1]
                    or self._paused_from is not status_of[2]
                    or self._aborted_at_s is not status_of[3]
                ):
                    new_status = self._status(tr, entry)
                    if status_changed(status, new_status):
                        self._emit(StatusEvent(new_status))
                    status = new_status
                    status_of = (entry.info, self._envelope, self._paused_from, self._aborted_at_s)
                # The snapshot's fields; the value is made when a listener asks for it
                # (telemetry at 10-20 Hz), not at every tick.
                self._snapshot_args = (
                    t, tr, wall_clock() - wall0, state, sample, cmd, status,
                    self._last_replan, self._replan_count, k, late,
                )  # fmt: skip
                if outcome is not None:
                    self._outcome = outcome
                    break
                if should_stop(
                    cfg, t, tr, entry, status, self._loops, self._aborted_at_s, simulated
                ):
                    break
                # Replanning, off the control path (not while recovering: the leg back
                # onto the mission is planned once the aircraft is inside the envelope).
                recovering = self._recovery_from is not None
                # Nor while a leg back is being planned: it is spliced into the reference
                # it was planned from.
                planning = self._rejoin_job is not None
                if (
                    cfg.replan
                    and self._paused_from is None  # not paused (the properties, inlined)
                    and self._aborted_at_s is None  # not aborted
                    and not recovering
                    and not planning
                ):
                    if pending is not None and pending.done():
                        self._apply_replan(pending.result(), tr)
                        pending = None
                    if t >= next_replan:
                        next_replan += replan_dt
                        if executor is None:
                            self._apply_replan(
                                self._replan_now(ref, tr, None, self._generation), tr
                            )
                        elif pending is None:
                            # From the reference now, which a plan applied above may
                            # have replaced since this tick began: its generation.
                            pending = executor.submit(
                                self._replan_now, self._ref, tr, speed, self._generation
                            )
                if self._stranded is not None and not recovering:
                    gave_up = self._retry_rejoin(t, tr)
                    if gave_up is not None:
                        self._outcome = gave_up
                        break
                if notices is not None and k % 10 == 0:
                    watchdog = self._tell_notices(notices, t) or watchdog
                if k % 100 == 0 and not self._wind_watch.told:
                    said = self._wind_watch.update(t, state.wind_enu_m_s)
                    if said is not None:
                        self._event(t, tr, "wind", WIND_OVER_PLAN, said)
                        self._emit(NoticeEvent(t, WIND_OVER_PLAN, said))
                if watched is not None and k % 10 == 0 and not watched.offboard_active:
                    # Flying on would chase an aircraft PX4 (or the pilot) now flies: end
                    # the flight and say so; the aircraft is in PX4's own mode. The mode
                    # as it is now: the heartbeat that ended OFFBOARD may have come after
                    # this tick's state was read; so may the watchdog's event.
                    now_mode = self.vehicle.state().mode
                    if notices is not None:
                        watchdog = self._tell_notices(notices, t) or watchdog
                    if watchdog is not None and watchdog.kind == "command_timeout":
                        # Not the vehicle: this loop sent no command for the link's
                        # timeout, and the link's own watchdog handed the aircraft over.
                        self._outcome = FlightOutcome(
                            Outcome.ERROR,
                            f"the ground station's control loop stalled before t = {t:.1f} s "
                            f"({watchdog.detail}); the aircraft is in {now_mode}",
                            t,
                        )
                    elif watchdog is not None and watchdog.kind == "link_lost":
                        # Nothing is heard from the aircraft: its mode is the last one
                        # heard, and what it does now is its own failsafe's choice.
                        self._outcome = FlightOutcome(
                            Outcome.VEHICLE_LOST,
                            f"the link to the aircraft was lost at t = {t:.1f} s "
                            f"({watchdog.detail}); commands stopped, the aircraft flies its "
                            f"own failsafe (last mode heard: {now_mode})",
                            t,
                        )
                    else:
                        self._outcome = FlightOutcome(
                            Outcome.VEHICLE_LOST,
                            f"the autopilot left OFFBOARD at t = {t:.1f} s (mode {now_mode}: "
                            "its failsafe, the pilot or another ground station); the "
                            "aircraft is in its own mode",
                            t,
                        )
                    break
                # Advance.
                state = vehicle.step(dt)
                k += 1
                t = k * dt if clock is None else clock.flight_time(state.t_s, dt)
                # Only a held loiter is extended: the piece this tick flew says whether it
                # is one, unless the reference was replaced since.
                if cfg.hold_unlimited and (self._ref is not ref or entry.info.hold):
                    self._hold_loiters(tr)
                if speed is not None:  # paced
                    period = dt / speed
                    if clock is None:
                        # A simulator's flight time is the tick count: a late tick is
                        # made up by the next ones, so that the flight keeps its pace.
                        target = wall0 + t / speed
                    else:
                        # On the vehicle's own clock, the ticks keep a schedule of their
                        # own. Sleeping until the vehicle's time would tie the loop to
                        # its telemetry: spinning while no new stamp came, and sleeping
                        # for a whole gap when one jumped ahead (the command stream then
                        # stops, and the link's 1 s watchdog puts the aircraft in Hold).
                        tick_due += period
                        target = tick_due
                    now = time.perf_counter()
                    if now < target:
                        time.sleep(target - now)
                    elif now - target > period:
                        late += 1
                        if clock is not None:
                            tick_due = now  # no burst of ticks to catch up: none is due
        finally:
            if executor is not None:
                executor.shutdown(wait=True, cancel_futures=True)
            self._wall_s = time.perf_counter() - wall0
            self._t_s, self._t_ref_s = t, tr
            self._ticks, self._late_ticks = k, late
            if not simulated and isinstance(self.vehicle, OffboardControl):
                # Whatever ended the loop (mission done, abort, shutdown, an error), a
                # real aircraft is handed back to the autopilot's own loiter; if that
                # fails (the link is gone), the operator must hear it.
                try:
                    self.vehicle.hold()
                except Exception as exc:
                    self._hand_back_failed(t, tr, exc)
            if notices is not None:
                self._tell_notices(notices, t)  # what the hand-back made PX4 say

    def _tell_notices(self, vehicle: VehicleEvents, t_s: float) -> VehicleEvent | None:
        """The vehicle's events since the last look: to the events log and listeners.
        Returns the last of them that says why OFFBOARD may end from this side: the
        link's command watchdog acted, or the link was lost (or is back)."""
        cause = None
        for event in vehicle.events():
            if event.kind in _OFFBOARD_ENDERS:
                cause = event
            if self._event_log is not None:
                detail = event.detail.replace("\n", " ")  # one row per event
                self._event_log.write_row(
                    {"t_s": round(t_s, 3), "kind": event.kind, "detail": detail}
                )
            self._emit(NoticeEvent(t_s, event.kind, event.detail))
        return cause

    def _hand_back_failed(self, t: float, tr: float, exc: Exception) -> None:
        detail = f"could not hand the aircraft to Hold: {exc}; it flies its own failsafe"
        _log.warning("%s", detail)
        self._event(t, tr, "vehicle", "hold_failed", detail)
        self._emit(NoticeEvent(t, "hold_failed", detail))

    def _take_control(self) -> VehicleState:
        """Stream a command that holds the current attitude, then switch to OFFBOARD."""
        state = self.vehicle.state()
        hold = AttitudeCommand(
            t_s=0.0,
            roll_rad=state.roll_rad,
            pitch_rad=state.pitch_rad,
            roll_rate_rad_s=0.0,
            pitch_rate_rad_s=0.0,
            thrust_n=self._controller.params.aircraft.mass_kg * 0.16 * G_M_S2,
        )
        self._hold_command = hold
        self.vehicle.send(hold)
        if isinstance(self.vehicle, OffboardControl):
            self.vehicle.start_offboard()
        return self.vehicle.state()

    def _holding_attitude(self, plan: Callable[[], MissionReference]) -> MissionReference:
        """``plan()`` on a thread of its own while this one repeats the command that holds
        the attitude: a join solved in seconds on a busy machine must not leave the link
        without a command (it hands a real aircraft to Hold after 1 s)."""
        hold = self._hold_command
        assert hold is not None, "control is taken first"
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="join") as pool:
            future = pool.submit(plan)
            while True:
                try:
                    return future.result(timeout=0.02)
                except TimeoutError:
                    self.vehicle.send(hold)

    def _replan_now(
        self, ref: MissionReference, t: float, clock_ratio: float | None, generation: int
    ) -> _ReplanOutcome:
        """One replan, timed; ``t_opt`` is the recent solve time, in flight seconds.

        ``clock_ratio`` is flight seconds per wall second (None: as fast as possible, where
        a fixed nominal solve time keeps seeded flights repeatable). ``generation`` tells
        which reference it started from: a result that comes back after a pause, a resume
        or a held loiter replaced the reference is dropped.
        """
        if clock_ratio is None:
            self._replanner.t_opt_s = self.config.t_opt_unpaced_s
        else:
            self._replanner.t_opt_s = self._t_opt_est_s * clock_ratio + self.config.t_opt_margin_s
        w0 = time.perf_counter()
        try:
            result = self._replanner.replan(ref, t)
        except Exception as exc:  # the replanner never raises; this is belt and braces
            return _ReplanOutcome(
                None, f"error: {exc!r}", (time.perf_counter() - w0) * 1e3, generation
            )
        return _ReplanOutcome(result, "", (time.perf_counter() - w0) * 1e3, generation)

    def _apply_replan(self, outcome: _ReplanOutcome, t: float) -> None:
        result, wall_ms = outcome.result, outcome.wall_ms
        self._t_opt_est_s = 0.8 * self._t_opt_est_s + 0.2 * wall_ms / 1e3
        if result is None:
            if self._replan_log is not None:
                self._replan_log.write_row(replan_error_row(t, wall_ms, outcome.error))
            return
        d = result.diagnostics
        dropped = ""
        if t - d.t_switch_s > MAX_LATE_S:
            # Long after its switch time (a loaded machine, a fast clock), the plan would
            # make the reference jump where it is flown.
            dropped = f"{t - d.t_switch_s:.2f} s after its switch time"
        elif result.piece is not None and (
            sharp := self._too_sharp(result.solved if result.solved is not None else result.piece)
        ):
            dropped = sharp
        elif result.piece is not None and d.t_switch_s < self._rewritten_from_s:
            # Planned from before the last plan's switch (a solve time estimate that fell,
            # paced), it starts inside what is left of the leg there, a piece that still
            # ends at the leg's end: spliced in, the rest of the leg would be flown twice.
            dropped = "switches before the last plan applied"
        with self._lock:
            current = outcome.generation == self._generation and not dropped
            if current and not self._paused and not self._aborted:
                # A new leg or a fallback loiter rewrites it from the switch on.
                rewrites = d.action in ("replanned", "loiter")
                self._swap(result.reference, d.t_switch_s if rewrites else None)
                if result.piece is not None:
                    self._replans.append(_KeptReplan(d, result.piece))
        self._last_replan = d
        self._replan_count += 1
        self.metrics.add_replan(d, wall_ms)
        if d.action != "skipped":
            self._emit(ReplanEvent(d))
        if self._replan_log is not None:
            self._replan_log.write_row(replan_row(d, dropped, late=d.t_switch_s < t))

    def _too_sharp(self, piece: Piece) -> str:
        """Why a replanned piece must not be flown ("" if it may): it turns tighter than
        the bank limit can fly at the reference speed, ``g tan(phi_max) / V^2``.

        The replanner checks curvature at the QP's samples only, and from a start beside
        a sharp corner its linearised rows can let a cusp through between them (seen:
        |kappa| of 0.3 to 1400 1/m against kappa_max 0.02, at 14 m/s everywhere). Flown,
        the path form's nearest point jumps across the cusp and the aircraft leaves the
        path (the corner mission diverged 60-180 m off). Kept instead, the last plan
        still holds (the next replan starts from it).
        """
        bound = max(
            G_M_S2 * math.tan(self._controller.envelope.bank_limit_rad) / self._V**2,
            self.mission.settings.kappa_max,
        )
        # A leg whose curvature is bounded below the limit everywhere passes without being
        # sampled (the bound holds over the whole curve, so over every sample; the margin
        # covers rounding): the same answer, at a tenth of the cost.
        if isinstance(piece, LegPiece) and piece.horizontal_curvature_bound() <= bound * (
            1.0 - 1e-9
        ):
            return ""
        taus = np.linspace(0.0, piece.duration_s, SHARPNESS_SAMPLES)
        speed_xy, curvature = horizontal_turn(piece, taus)
        moving = speed_xy > 0.5 * self._V
        kappa = float(np.max(np.abs(curvature[moving]))) if np.any(moving) else 0.0
        if isinstance(piece, LegPiece):
            # Also even in each segment's parameter: 1000 samples over a 110 s replan
            # fell 1.5 m apart and stepped over a hairpin that reversed the reference
            # (the corner mission over 500 m, seed 16: 47 m off in light wind).
            kappa = max(kappa, sharpest_segment_turn(piece)[0])
        if kappa <= bound:
            return ""
        return f"turns at |kappa| {kappa:.3g} 1/m, beyond the bank limit's {bound:.3g} 1/m"

    # ------------------------------------------------------------------ envelope
    def _event(self, t: float, t_ref: float, event: str, value: str, reason: str) -> None:
        """A row of ``<log>.events.csv``: ``kind`` the event, ``detail`` "value: reason"."""
        if self._event_log is not None:
            detail = f"{value}: {reason}" if reason else value
            self._event_log.write_row(EventRow(t_s=t, kind=event, detail=detail))

    def _envelope_changed(
        self, changes: list[ModeChange], t: float, t_ref: float, state: VehicleState
    ) -> None:
        """Log the controller's mode changes; after a recovery, plan the way back."""
        for change in changes:
            self._envelope = change.after
            self._event(t, t_ref, "envelope", change.after.value, change.reason)
            if change.after is EnvelopeMode.RECOVERY and self._recovery_from is None:
                # From a hold with no leg back, the leg to rejoin is still the one the
                # first recovery interrupted (the hold has none).
                stranded = self._stranded
                self._recovery_from = (
                    (stranded.before, stranded.t_from_s)
                    if stranded is not None
                    else (self._ref, t_ref)
                )
            elif change.before is EnvelopeMode.RECOVERY and self._recovery_from is not None:
                self._rejoin_after_recovery(t, t_ref, state)

    def _rejoin_after_recovery(self, t: float, t_ref: float, state: VehicleState) -> None:
        """Back inside the envelope: a loiter over where the aircraft is, at the height the
        mission had when the recovery began, and from it a planned leg onto the leg the
        recovery interrupted (the pause/resume machinery).

        If no leg can be planned, the aircraft keeps the loiter (safe) and the leg back is
        tried again from it (:meth:`_retry_rejoin`); a pause, an abort or the operator's
        resume takes it from there.
        """
        assert self._recovery_from is not None
        before, t_from = self._recovery_from
        self._recovery_from = None
        kappa_max = self.mission.settings.kappa_max
        v = np.array([state.v_enu_m_s[0], state.v_enu_m_s[1], 0.0])
        if float(np.linalg.norm(v)) < 1.0:
            v = np.array([math.sin(state.yaw_rad), math.cos(state.yaw_rad), 0.0])
        v = v / float(np.linalg.norm(v)) * self._V
        # At the mission's height where the recovery began, not the aircraft's: a
        # recovery gives up 10-15 m, and a loiter held down there made the leg back too
        # steep to plan, so each recovery lowered the hold again, into the ground (seen
        # in the time form: 75, 35, 21, 11 m, then crashed).
        p = np.array(state.p_enu_m, dtype=float)
        p[2] = float(before.sample(t_from).p_enu_m[2])
        circle = loiter_at(p, v, np.zeros(3), 1.0 / kappa_max, self._V)
        here = before.replaced_from(t_ref, circle, PieceInfo("loiter", -1, ()))
        # Paced, the leg back is planned from the loiter off the control thread, at once
        # (:meth:`_retry_rejoin`); unpaced, here.
        at_once = self._planner_pool is None
        self._rejoin_job = None  # planned from before this recovery
        back = None
        if at_once and not self._paused and not self._aborted:
            back = self._plan_back(before, t_from, here, t_ref)
        with self._lock:
            self._swap(back if back is not None else here, t_ref)
        self._controller.reset(t, state, self._ref, t_ref_s=t_ref)
        next_try_s = t + REJOIN_RETRY_S if at_once else t
        if back is not None:
            self._stranded = None
        elif self._stranded is None:
            self._stranded = _Stranded(before, t_from, t, next_try_s, tries=1 if at_once else 0)
        else:  # recovered again while holding: the bound still counts from the first try
            self._stranded.next_try_s = next_try_s
            self._stranded.tries += 1 if at_once else 0
        if back is not None:
            said = ""
        elif at_once:
            said = "; no leg back planned, holding a loiter"
        else:
            said = "; holding a loiter while the leg back is planned"
        self._event(
            t,
            t_ref,
            "rejoin",
            "planned" if back is not None else "loiter",
            f"recovered after {t_ref - t_from:.1f} s{said}",
        )

    def _retry_rejoin(self, t: float, t_ref: float) -> FlightOutcome | None:
        """Holding a loiter after a recovery: try the leg back again, every
        :data:`REJOIN_RETRY_S`; after :data:`REJOIN_GIVE_UP_S` without one, the flight's
        end (the aircraft is safe in its loiter; an operator must take over).

        Not while the operator has paused or aborted: the pause's own rejoin (resume)
        and the abort's loiter are theirs.
        """
        stranded = self._stranded
        assert stranded is not None
        if self._paused or self._aborted:
            return None
        job = self._rejoin_job
        if job is not None:  # a try planned off the control thread
            if not job.future.done():
                return None
            self._rejoin_job = None
            current, back = job.result(self._generation, t_ref)
            t_splice = job.splice_s
            if not current and t - stranded.since_s < REJOIN_GIVE_UP_S:
                # Replaced meanwhile or too late for its start: again, further ahead.
                self._rejoin_job = self._submit_rejoin(
                    "retry", stranded.before, stranded.t_from_s, t_ref, job.next_lead_s(t_ref)
                )
                return None
            # (Late past the bound: a try that failed, and the bound ends the flight.)
        elif t < stranded.next_try_s:
            return None
        elif self._planner_pool is not None:
            self._rejoin_job = self._submit_rejoin(
                "retry", stranded.before, stranded.t_from_s, t_ref, REJOIN_LEAD_S
            )
            return None
        else:
            back = self._plan_back(stranded.before, stranded.t_from_s, self._ref, t_ref)
            t_splice = t_ref
        stranded.tries += 1
        if back is not None:
            with self._lock:
                self._swap(back, t_splice)
            self._stranded = None
            self._event(
                t,
                t_ref,
                "rejoin",
                "planned",
                f"leg back planned from the hold, try {stranded.tries}, "
                f"{t - stranded.since_s:.0f} s after the first",
            )
            return None
        if t - stranded.since_s < REJOIN_GIVE_UP_S:
            stranded.next_try_s = t + REJOIN_RETRY_S
            return None
        p_enu_m = self._ref.sample(t_ref).p_enu_m
        reason = (
            f"no leg back onto the mission could be planned after a recovery "
            f"({stranded.tries} tries over {t - stranded.since_s:.0f} s, straight and by "
            f"detours); the aircraft is safe, holding a loiter {float(p_enu_m[2]):.0f} m "
            "above home: an operator must take over"
        )
        self._event(t, t_ref, "rejoin", "given up", reason)
        return FlightOutcome(Outcome.DIVERGED, reason, t)

    # ------------------------------------------------------------------ progress
    def _status(self, t_ref: float, entry: Scheduled | None = None) -> FlightStatus:
        entry = entry or self._ref.entry_at(t_ref)
        return flight_status(
            entry, t_ref, self._loops, self._paused, self._aborted, self._envelope.value
        )

    def _hold_loiters(self, t_ref: float) -> None:
        """An unlimited loiter holds until `continue_mission` (one more turn at a time)."""
        if not self.config.hold_unlimited:
            return
        entry = held_loiter(self._ref, t_ref)
        if entry is None or (entry.info.leg, entry.info.lap) in self._released:
            return
        longer = extend_hold(self._ref, t_ref)
        if longer is not None:
            self._swap(longer, t_ref)

    # ------------------------------------------------------------------ operator requests
    def _handle_requests(self, t_ref: float) -> None:
        """Apply what the operator asked since the last tick, at reference time ``t_ref``."""
        kappa_max = self.mission.settings.kappa_max
        while self._requests:
            request = self._requests.popleft()
            job = self._rejoin_job
            if request is Request.PAUSE and job is not None and job.kind == "resume":
                self._rejoin_job = None  # a resume not flown yet is taken back: still paused
            elif request is Request.PAUSE and not self._paused and not self._aborted:
                self._rejoin_job = None  # a leg back from a hold: the resume's now
                with self._lock:
                    # Paused in the hold after a recovery (no leg back yet): the resume
                    # goes back to the leg that recovery interrupted (the hold has none).
                    stranded, self._stranded = self._stranded, None
                    self._paused_from = (
                        (stranded.before, stranded.t_from_s)
                        if stranded is not None
                        else (self._ref, t_ref)
                    )
                    self._swap(pause_loiter(self._ref, t_ref, kappa_max), t_ref)
            elif request is Request.RESUME and self._paused_from is not None and not self._aborted:
                if job is None or job.kind != "resume":
                    self._resume(t_ref, REJOIN_LEAD_S)
            elif request is Request.ABORT and not self._aborted:
                self._rejoin_job = None
                with self._lock:
                    self._aborted_at_s = t_ref
                    if not self._paused:
                        self._swap(pause_loiter(self._ref, t_ref, kappa_max), t_ref)
            elif request is Request.CONTINUE:
                held = held_loiter(self._ref, t_ref)
                shorter = release_hold(self._ref, t_ref)
                if held is not None and shorter is not None:
                    self._released.add((held.info.leg, held.info.lap))
                    self._swap(shorter, t_ref)
            self._emit(StatusEvent(self._status(t_ref)))

    def _resume(self, t_ref: float, lead_s: float) -> None:
        """The leg back from the pause loiter onto the leg the pause interrupted: planned
        at once when unpaced, else off the control thread (:meth:`_resume_planned`)."""
        assert self._paused_from is not None
        before, t_pause = self._paused_from
        if self._planner_pool is None:
            self._fly_resume(self._plan_back(before, t_pause, self._ref, t_ref), t_ref)
        else:
            self._rejoin_job = self._submit_rejoin("resume", before, t_pause, t_ref, lead_s)

    def _resume_planned(self, job: _RejoinJob, t_ref: float) -> None:
        self._rejoin_job = None
        current, back = job.result(self._generation, t_ref)
        if not current:  # replaced meanwhile or too late for its start: again, further ahead
            if self._paused_from is not None and not self._aborted:
                self._resume(t_ref, job.next_lead_s(t_ref))
            return
        self._fly_resume(back, job.splice_s)
        self._emit(StatusEvent(self._status(t_ref)))

    def _fly_resume(self, back: MissionReference | None, t_splice: float) -> None:
        if back is not None:
            with self._lock:
                self._swap(back, t_splice)
                self._paused_from = None
            return
        # Stay in the pause loiter (it is safe), and say so: whoever asked to resume
        # must not believe the aircraft is back on the mission.
        detail = (
            "no leg back onto the mission could be planned (straight or by detours): "
            "still holding the pause loiter; resume again, or abort"
        )
        self._event(self._t_s, t_splice, "rejoin", RESUME_REFUSED, detail)
        self._emit(NoticeEvent(self._t_s, RESUME_REFUSED, detail))

    def _plan_back(
        self, before: MissionReference, t_from: float, now: MissionReference, t_splice: float
    ) -> MissionReference | None:
        """:func:`rejoin` onto the leg ``before`` flew at ``t_from``, from ``now`` at
        ``t_splice``, with the mission's solver."""
        return rejoin(before, t_from, now, t_splice, self.plan.solver, self.plan.lap_duration_s())

    def _submit_rejoin(
        self,
        kind: _RejoinKind,
        before: MissionReference,
        t_from: float,
        t_ref: float,
        lead_s: float,
    ) -> _RejoinJob:
        """:meth:`_plan_back` from the reference flown now, to start ``lead_s`` ahead, on
        the planning thread (the one replans use: a replan and a leg back never run at
        once)."""
        assert self._planner_pool is not None
        splice = t_ref + lead_s
        future = self._planner_pool.submit(self._plan_back, before, t_from, self._ref, splice)
        return _RejoinJob(future, kind, splice, self._generation, lead_s)

    # ------------------------------------------------------------------ end
    def _decide_outcome(self, error: str, status: FlightStatus) -> FlightOutcome:
        """The flight's one status: what the judge or an exception decided, else abort,
        a stop, or whether it did what was asked."""
        t_end, tr_end = self._t_s, self._t_ref_s
        if self._outcome is not None:
            return self._outcome
        if error:
            return FlightOutcome(Outcome.ERROR, error, t_end)
        if self._aborted:
            return FlightOutcome(Outcome.ABORTED, "aborted by the operator", t_end)
        if self._stop.is_set():
            return FlightOutcome(Outcome.ABORTED, "stopped by the ground station", t_end)
        if is_completed(self.config, t_end, tr_end, self._ref, status, self._loops):
            return FlightOutcome(Outcome.COMPLETED, "", t_end)
        return FlightOutcome(
            Outcome.ERROR,
            f"the mission did not end within the flight's time limit "
            f"({self.config.max_duration_s:.0f} s)",
            t_end,
        )

    def _finish(self, error: str) -> None:
        t_end, tr_end = self._t_s, self._t_ref_s
        status = self._status(tr_end)
        outcome = self._decide_outcome(error, status)
        completed = outcome.status is Outcome.COMPLETED
        self._event(t_end, tr_end, "outcome", outcome.status.value, outcome.reason)
        for log in (self._tick_log, self._replan_log, self._event_log):
            if log is not None:
                log.close()
        envelope = self._controller.envelope
        report = self.metrics.report(
            aircraft=self.airframe.name if self.airframe is not None else DEFAULT_AIRFRAME,
            wall_s=self._wall_s,
            t_end_s=t_end,
            # A mission that does not loop is one lap once it reached its final loiter: a
            # flight of a set duration can complete before that.
            laps_completed=(
                status.laps_completed
                if self._loops
                else int(completed and reached_end(self._ref, tr_end))
            ),
            status=outcome.status.value,
            reason=outcome.reason,
            completed=completed,
            aborted=self._aborted,
            error=error if outcome.status is Outcome.ERROR else "",
            ticks=self._ticks,
            late_ticks=self._late_ticks,
            # The limits the flight is judged against, beside what it did (`gcs fly`
            # says when it went past them).
            bank_limit_deg=self.mission.settings.bank_limit_deg,
            stall_speed_m_s=envelope.stall_speed_m_s,
            min_airspeed_m_s=envelope.airspeed_margin_ratio * envelope.stall_speed_m_s,
        )
        self._result = FlightResult(
            report=report,
            log_path=self._tick_log.path if self._tick_log is not None else None,
            replans_path=self._replan_log.path if self._replan_log is not None else None,
            metrics=self.metrics,
        )
        final = replace(
            status,
            done=True,
            completed=completed,
            error=error,
            outcome=outcome.status.value,
            reason=outcome.reason,
        )
        self._done.set()
        self._emit(DoneEvent(final))
