"""The flight loop: mission -> replanner (10 Hz) -> controller (100 Hz) -> vehicle (paper Fig. 3).

:class:`FlightRunner` plans the mission, starts a simulated aircraft on its first piece,
and then, tick by tick, samples the reference, runs the flatness controller and sends
its command. Every ``1 / replan_rate`` seconds the replanner re-plans the leg being
flown from the reference's state at ``t + t_opt`` (paper Sec. IV-B), off the control
path: with a paced clock (real time, or real time times k) it runs in a worker thread
and the control loop never waits for it; as fast as possible, it runs between ticks and
the switch time accounts for its measured solve time, as if it had run beside them.

Safety: a replanner failure keeps the last plan (the replanner never raises), an
exception anywhere in planning is logged and flown through, pause and abort swap in a
loiter where the aircraft is, and a diverged simulation ends the flight with a reason.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from gcs.control import ControllerParams, FlatnessController, flat_state
from gcs.core.frames import euler_from_R_world
from gcs.core.reference import ReferenceSample
from gcs.core.units import G_M_S2
from gcs.core.vehicle import AttitudeCommand, InitialCondition, Vehicle, VehicleState
from gcs.mission import Mission, validate
from gcs.planner.join import JOIN_LEG, joined
from gcs.planner.pieces import LegPiece, LoiterPiece, horizontal_curvature
from gcs.planner.plan import MissionPlan, plan_mission, refine_leg
from gcs.planner.reference import MissionReference, Scheduled
from gcs.planner.replanner import ReplanDiagnostics, Replanner, safe_loiter

from .log import REPLAN_COLUMNS, TICK_COLUMNS, CsvLog
from .metrics import FlightMetrics

KIND_CODE = {"loiter": 0, "bernstein": 1, "hold": 2}
#: Reference seconds past its switch time after which a replan is not applied.
MAX_LATE_S = 0.3


@dataclass(frozen=True)
class FlightConfig:
    """How to fly: clock, stop condition, rates and the controller's form.

    ``speed=None`` runs a simulated aircraft as fast as possible; ``speed=k`` paces the
    loop at k times real time (a real vehicle always flies at 1). The flight ends after
    ``laps`` laps of a looping mission, after ``duration_s`` seconds, or, for a mission
    that does not loop, once it reaches its final loiter (and one turn of it).
    """

    speed: float | None = None
    laps: int | None = 1
    duration_s: float | None = None
    control_rate_hz: float = 100.0
    replan: bool = True
    controller_mode: str = "path"
    t_opt_margin_s: float = 0.002
    # As fast as possible, the switch time assumes this solve time instead of the one
    # measured, so that a seeded flight is the same on every run and every machine.
    t_opt_unpaced_s: float = 0.01
    # A simulated aircraft starts on the mission; given this, it starts here instead and
    # joins the mission as a real one does (to compare with a flight over MAVLink).
    start_from: InitialCondition | None = None
    # An unlimited loiter (NAV_LOITER_UNLIM) holds until `continue_mission()`, as PX4
    # does; with nobody to ask (the command line), it is flown as one turn instead.
    hold_unlimited: bool = True
    max_duration_s: float = 4 * 3600.0


@dataclass(frozen=True)
class FlightStatus:
    """Mission progress at a tick."""

    t_s: float
    lap: int
    laps_completed: int
    leg: int
    kind: str
    items: tuple[int, ...]
    paused: bool = False
    aborted: bool = False
    done: bool = False
    completed: bool = False
    error: str = ""


@dataclass(frozen=True)
class FlightSnapshot:
    """The latest tick, for telemetry: state, reference, command, progress.

    ``t_s`` is the flight clock; ``t_ref_s`` the reference time flown (equal to it in
    time mode; ``s / V`` in path mode, where the aircraft keeps its airspeed and the
    reference point follows it along the path).
    """

    t_s: float
    t_ref_s: float
    wall_s: float
    state: VehicleState
    reference: ReferenceSample
    command: AttitudeCommand | None
    status: FlightStatus
    last_replan: ReplanDiagnostics | None
    replan_count: int
    ticks: int
    late_ticks: int


@dataclass(frozen=True)
class FlightEvent:
    kind: str  # "replan" | "status" | "done"
    data: object


@dataclass(frozen=True)
class FlightResult:
    report: dict
    log_path: Path | None
    replans_path: Path | None
    metrics: FlightMetrics = field(repr=False)

    def plots(self, out_dir: Path) -> list[Path]:
        from .plots import write_plots

        return write_plots(self, Path(out_dir))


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
    ) -> None:
        self.mission = validate(mission)
        self.vehicle = vehicle
        self.config = config or FlightConfig()
        self.log_path = Path(log_path) if log_path else None
        self.plan: MissionPlan = plan_mission(self.mission)
        s = self.mission.settings
        self._V = s.cruise_airspeed_m_s
        self._replanner = replanner or Replanner(self.plan.solver, t_opt_s=0.005)
        params = controller_params or ControllerParams(
            mode=self.config.controller_mode,  # type: ignore[arg-type]
            cruise_airspeed_m_s=self._V,
        )
        self._controller = FlatnessController(params)
        self._ref: MissionReference = self.plan.reference()
        self._generation = 0  # bumped whenever the reference is replaced
        self._lock = threading.RLock()
        self._listeners: list[Callable[[FlightEvent], None]] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._requests: deque[str] = deque()
        self._paused_from: tuple[MissionReference, float] | None = None
        self._released: set[tuple[int, int]] = set()  # unlimited loiters told to go on
        self._aborted = False
        self._snapshot: FlightSnapshot | None = None
        self._replans: deque[tuple[ReplanDiagnostics, np.ndarray]] = deque(maxlen=8)
        self._replan_count = 0
        self._last_replan: ReplanDiagnostics | None = None
        self._result: FlightResult | None = None
        self._done = threading.Event()
        self._t_opt_est_s = 0.005
        self.metrics = FlightMetrics(self.plan)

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
        return self._done.wait(timeout)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def pause(self) -> None:
        self._requests.append("pause")

    def resume(self) -> None:
        self._requests.append("resume")

    def abort(self) -> None:
        self._requests.append("abort")

    def continue_mission(self) -> None:
        """Leave an unlimited loiter (NAV_LOITER_UNLIM) for the next leg."""
        self._requests.append("continue")

    def stop(self) -> None:
        """End the flight loop now (the server's shutdown); a real vehicle is put in hold."""
        self._stop.set()

    def snapshot(self) -> FlightSnapshot | None:
        return self._snapshot

    def reference(self) -> MissionReference:
        with self._lock:
            return self._ref

    def recent_replans(self, n: int = 5) -> list[tuple[ReplanDiagnostics, np.ndarray]]:
        with self._lock:
            return list(self._replans)[-n:]

    def result(self) -> FlightResult | None:
        return self._result

    # ------------------------------------------------------------------ loop
    def _emit(self, kind: str, data: object) -> None:
        for cb in list(self._listeners):
            # A listener's bug must not stop the flight.
            with contextlib.suppress(Exception):
                cb(FlightEvent(kind, data))

    def _run_safely(self) -> None:
        error = ""
        try:
            self._loop()
        except Exception as exc:  # the vehicle diverged, the link died: end with a reason
            error = f"{type(exc).__name__}: {exc}"
        finally:
            self._finish(error)

    def _initial_condition(self) -> InitialCondition:
        s = self._ref.sample(0.0)
        att = flat_state(s.v_enu_m_s, s.a_enu_m_s2)
        roll, _, _ = euler_from_R_world(att.R_world_vel)
        return InitialCondition(p_enu_m=s.p_enu_m, v_enu_m_s=s.v_enu_m_s, roll_rad=float(roll))

    def _loop(self) -> None:
        cfg = self.config
        dt = 1.0 / cfg.control_rate_hz
        replan_dt = 1.0 / self.mission.settings.replan_rate_hz
        simulated = self.vehicle.info.simulated
        # A real vehicle flies in real time; behind a simulator on MAVLink (`gcs sitl
        # --speed K`) the flight clock must run at the simulator's K.
        speed = cfg.speed if simulated else (cfg.speed or 1.0)
        paced = speed is not None
        if simulated and cfg.start_from is None:
            state = self.vehicle.reset(self._initial_condition())
        elif simulated:
            state = self.vehicle.reset(cfg.start_from)
            with self._lock:
                self._ref = joined(self._ref, self.plan.solver, state.p_enu_m, state.v_enu_m_s)
                self._generation += 1
        else:
            state = self._take_control()
            with self._lock:
                self._ref = joined(self._ref, self.plan.solver, state.p_enu_m, state.v_enu_m_s)
                self._generation += 1
        self._controller.reset(0.0, state, self._ref)
        tick_log = CsvLog(self.log_path, TICK_COLUMNS) if self.log_path else None
        replan_log = (
            CsvLog(self.log_path.with_suffix(".replans.csv"), REPLAN_COLUMNS)
            if self.log_path
            else None
        )
        self._logs = (tick_log, replan_log)
        executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="replan") if paced else None
        pending: Future | None = None
        next_replan = replan_dt
        t = 0.0
        k = 0
        wall0 = time.perf_counter()
        late = 0
        status = self._status(0.0)
        self._emit("status", status)
        tr = 0.0  # reference time: the clock in time mode, s / V in path mode
        path_mode = self._controller.params.mode == "path"
        try:
            while not self._stop.is_set():
                self._handle_requests(tr, state)
                ref = self._ref
                # Commands from the reference the controller flies now.
                cmd = self._controller.update(t, state, ref)
                self.vehicle.send(cmd)
                d = self._controller.diagnostics if path_mode else None
                if d is not None:
                    # The reference point is x_r(s(t)), its velocity x_s s_dot; the
                    # timetable's point x_r(t) is only for a figure: every 5th tick.
                    tr = d.t_ref_s
                    sample = ref.sample(tr)
                    v_ref = sample.v_enu_m_s * (d.s_dot_m_s / ref.speed_m_s)
                    clock_sample = ref.sample(t) if k % 5 == 0 else None
                else:
                    tr = t
                    sample = clock_sample = ref.sample(t)
                    v_ref = sample.v_enu_m_s
                entry = ref.entry_at(tr)
                self.metrics.add(t, tr, state, cmd, sample, v_ref, entry, clock_sample)
                if tick_log is not None:
                    tick_log.write(self._tick_row(t, tr, state, cmd, sample, v_ref, entry))
                new_status = self._status(tr, entry)
                if (new_status.leg, new_status.lap, new_status.paused) != (
                    status.leg,
                    status.lap,
                    status.paused,
                ):
                    self._emit("status", new_status)
                status = new_status
                self._snapshot = FlightSnapshot(
                    t, tr, time.perf_counter() - wall0, state, sample, cmd, status,
                    self._last_replan, self._replan_count, k, late,
                )  # fmt: skip
                if self._should_stop(t, tr, entry, status):
                    break
                # Replanning, off the control path.
                if cfg.replan and self._paused_from is None and not self._aborted:
                    if pending is not None and pending.done():
                        self._apply_replan(pending.result(), tr, replan_log)
                        pending = None
                    if t >= next_replan:
                        next_replan += replan_dt
                        if executor is None:
                            outcome = self._replan_now(ref, tr, None, self._generation)
                            self._apply_replan(outcome, tr, replan_log)
                        elif pending is None:
                            pending = executor.submit(
                                self._replan_now, ref, tr, speed, self._generation
                            )
                # Advance.
                state = self.vehicle.step(dt)
                k += 1
                t = k * dt
                self._hold_loiters(tr)
                if paced:
                    target = wall0 + t / speed
                    now = time.perf_counter()
                    if now < target:
                        time.sleep(target - now)
                    elif now - target > dt / speed:
                        late += 1
        finally:
            if executor is not None:
                executor.shutdown(wait=True, cancel_futures=True)
            self._wall_s = time.perf_counter() - wall0
            self._t_end = t
            self._tr_end = tr
            self._ticks, self._late = k, late
            if not simulated:
                # Whatever ended the loop (mission done, abort, shutdown, an error), a
                # real aircraft is handed back to the autopilot's own loiter.
                hold = getattr(self.vehicle, "hold", None)
                if callable(hold):
                    with contextlib.suppress(Exception):
                        hold()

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
        self.vehicle.send(hold)
        start_offboard = getattr(self.vehicle, "start_offboard", None)
        if callable(start_offboard):
            start_offboard()
        return self.vehicle.state()

    def _replan_now(
        self, ref: MissionReference, t: float, clock_ratio: float | None, generation: int
    ):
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
            return None, f"error: {exc!r}", (time.perf_counter() - w0) * 1e3, generation
        return result, "", (time.perf_counter() - w0) * 1e3, generation

    def _apply_replan(self, outcome, t: float, replan_log: CsvLog | None) -> None:
        result, error, wall_ms, generation = outcome
        self._t_opt_est_s = 0.8 * self._t_opt_est_s + 0.2 * wall_ms / 1e3
        stale = False
        if result is None:
            d = None
        else:
            d = result.diagnostics
            late = d.t_switch_s < t
            # A plan that comes back long after its switch time (a loaded machine, a
            # fast clock) would make the reference jump where it is flown: drop it.
            stale = t - d.t_switch_s > MAX_LATE_S
            with self._lock:
                current = generation == self._generation and not stale
                if current and self._paused_from is None and not self._aborted:
                    self._ref = result.reference
                    self._generation += 1
                    if result.piece is not None:
                        taus = np.linspace(0.0, result.piece.duration_s, 200)
                        self._replans.append((d, result.piece.evaluate(taus)[0]))
            self._last_replan = d
            self._replan_count += 1
            self.metrics.add_replan(d, wall_ms)
            if d.action != "skipped":
                self._emit("replan", d)
        if replan_log is not None:
            if d is None:
                replan_log.write(
                    [t, t, -1, "error", "", wall_ms, 0.0, 0.0, 0, 0.0, 0.0, "", 0, error]
                )
            else:
                replan_log.write(
                    [
                        d.t_s, d.t_switch_s, d.leg, "dropped" if stale else d.action,
                        d.status, d.solve_ms, d.core_ms,
                        d.osqp_ms, d.iterations, d.max_abs_kappa, d.worst_violation, d.fallback,
                        int(late), d.reason,
                    ]
                )  # fmt: skip

    def _tick_row(
        self, t, tr, state: VehicleState, cmd: AttitudeCommand, sample, v_ref, entry
    ) -> list:
        kappa = float(horizontal_curvature(sample.v_enu_m_s, sample.a_enu_m_s2))
        kind = 2 if entry.info.leg < 0 else KIND_CODE.get(entry.info.kind, 0)
        p, v, w, om = state.p_enu_m, state.v_enu_m_s, state.wind_enu_m_s, state.omega_frd_rad_s
        rp, rv = sample.p_enu_m, v_ref
        return [
            t, tr, entry.info.lap, entry.info.leg, kind,
            float(rp[0]), float(rp[1]), float(rp[2]),
            float(rv[0]), float(rv[1]), float(rv[2]), kappa,
            float(p[0]), float(p[1]), float(p[2]), float(v[0]), float(v[1]), float(v[2]),
            cmd.roll_rad, cmd.pitch_rad, state.roll_rad, state.pitch_rad, state.yaw_rad,
            cmd.roll_rate_rad_s, cmd.pitch_rate_rad_s, float(om[0]), float(om[1]), float(om[2]),
            cmd.thrust_n, state.throttle, state.airspeed_m_s, float(w[0]), float(w[1]), float(w[2]),
        ]  # fmt: skip

    # ------------------------------------------------------------------ progress
    def _status(self, t: float, entry: Scheduled | None = None) -> FlightStatus:
        entry = entry or self._ref.entry_at(t)
        lap = entry.info.lap
        loops = bool(self.plan.cycle)
        laps_completed = max(lap - 1, 0) if loops else 0
        return FlightStatus(
            t_s=t,
            lap=lap,
            laps_completed=laps_completed,
            leg=entry.info.leg,
            kind={-1: "hold", JOIN_LEG: "join"}.get(entry.info.leg, entry.info.kind),
            items=entry.info.items,
            paused=self._paused_from is not None,
            aborted=self._aborted,
        )

    def _should_stop(self, t: float, tr: float, entry: Scheduled, status: FlightStatus) -> bool:
        """Clock ``t`` for durations, reference time ``tr`` for mission progress."""
        cfg = self.config
        if self._aborted and (self.vehicle.info.simulated or tr > self._abort_t + 1.0):
            return True
        if cfg.duration_s is not None:
            return t >= cfg.duration_s
        if t >= cfg.max_duration_s:
            return True
        if self.plan.cycle:
            return cfg.laps is not None and status.laps_completed >= cfg.laps
        # A mission without a loop: done one turn into its final loiter.
        if math.isinf(entry.duration_s) and isinstance(entry.piece, LoiterPiece):
            turn = 2 * math.pi / entry.piece.circle.rate_rad_s
            return tr >= entry.t0_s + turn and entry.info.leg >= 0
        return False

    def _hold_loiters(self, t: float) -> None:
        """An unlimited loiter holds until `continue_mission` (one more turn at a time)."""
        if not self.config.hold_unlimited:
            return
        entry = self._ref.entry_at(t)
        if not entry.info.hold or not isinstance(entry.piece, LoiterPiece):
            return
        if (entry.info.leg, entry.info.lap) in self._released:
            return
        if math.isinf(entry.duration_s) or t < entry.t1_s - 1.0:
            return
        piece = entry.piece
        tau = t - entry.t0_s
        turn = 2 * math.pi / piece.circle.rate_rad_s
        longer = LoiterPiece(piece.circle, float(piece.angle_at(tau)), entry.t1_s - t + turn)
        with self._lock:
            self._ref = self._ref.spliced(t, longer)
            self._generation += 1

    # ------------------------------------------------------------------ pause/resume/abort
    def _handle_requests(self, t: float, state: VehicleState) -> None:
        while self._requests:
            request = self._requests.popleft()
            if request == "pause" and self._paused_from is None and not self._aborted:
                with self._lock:
                    self._paused_from = (self._ref, t)
                    self._ref = safe_loiter(self._ref, t, self.mission.settings.kappa_max, self._V)
                    self._generation += 1
            elif request == "resume" and self._paused_from is not None and not self._aborted:
                self._resume(t)
            elif request == "abort" and not self._aborted:
                with self._lock:
                    self._aborted = True
                    self._abort_t = t
                    if self._paused_from is None:
                        self._ref = safe_loiter(
                            self._ref, t, self.mission.settings.kappa_max, self._V
                        )
                        self._generation += 1
            elif request == "continue":
                self._continue(t)
            self._emit("status", self._status(t))

    def _continue(self, t: float) -> None:
        entry = self._ref.entry_at(t)
        if entry.info.hold and isinstance(entry.piece, LoiterPiece):
            self._released.add((entry.info.leg, entry.info.lap))
            # Finish the current turn's way to the exit, then on: drop the extra turns.
            piece = entry.piece
            turn = 2 * math.pi / piece.circle.rate_rad_s
            remaining = (entry.t1_s - t) % turn
            shorter = LoiterPiece(piece.circle, float(piece.angle_at(t - entry.t0_s)), remaining)
            with self._lock:
                self._ref = self._ref.spliced(t, shorter)
                self._generation += 1

    def _resume(self, t: float) -> None:
        """Join the mission again: a leg from the pause loiter to the interrupted leg's rest."""
        before, t_pause = self._paused_from  # type: ignore[misc]
        before = before.extended(t_pause + 2 * self.plan.lap_duration_s() + 10.0)
        entries = before.entries
        i = next(k for k, e in enumerate(entries) if e.t0_s <= t_pause < e.t1_s)
        # The leg to rejoin: the one interrupted, else the next one.
        j = i if entries[i].info.kind == "bernstein" else i + 1
        while j < len(entries) and entries[j].info.kind != "bernstein":
            j += 1
        if j >= len(entries):
            return
        # The whole leg (its head and replanned pieces share its number and lap).
        group = [
            e
            for e in entries
            if e.info.leg == entries[j].info.leg and e.info.lap == entries[j].info.lap
        ]
        last = group[-1]
        leg: LegPiece = last.piece  # type: ignore[assignment]
        tau_cut = max(t_pause - last.t0_s, 0.0) if j == i else 0.0
        J = leg.junction_tau_s
        ahead = leg.points_enu_m[1:][J[1:] > tau_cut + 1.0]
        s = self._ref.sample(t)
        start = s.flat_state()
        points = np.vstack([s.p_enu_m[None, :], ahead])
        try:
            piece, _ = refine_leg(self.plan.solver, points, start, leg.end, 4, label="rejoin")
        except Exception:
            return  # stay in the pause loiter: it is safe
        shift = (t + piece.duration_s) - last.t1_s
        tail = tuple(
            Scheduled(e.t0_s + shift, e.duration_s, e.piece, e.info)
            for e in entries
            if e.t0_s >= last.t1_s - 1e-9
        )
        head = self._ref.extended(t + 1.0)
        keep = tuple(e for e in head.entries if e.t0_s < t)
        if keep:  # nothing flown yet when paused and resumed at the first tick
            cut = keep[-1]
            keep = (*keep[:-1], replace(cut, duration_s=t - cut.t0_s))
        new = Scheduled(t, piece.duration_s, piece, last.info)
        with self._lock:
            self._ref = MissionReference((*keep, new, *tail), before.cycle, self._V)
            self._generation += 1
            self._paused_from = None

    # ------------------------------------------------------------------ end
    def _finish(self, error: str) -> None:
        for log in getattr(self, "_logs", ()):
            if log is not None:
                log.close()
        t_end = getattr(self, "_t_end", 0.0)
        tr_end = getattr(self, "_tr_end", t_end)
        wall = getattr(self, "_wall_s", 0.0)
        status = self._status(tr_end)
        completed = not error and not self._aborted and self._completed(t_end, tr_end, status)
        report = self.metrics.report(
            wall_s=wall,
            t_end_s=t_end,
            laps_completed=status.laps_completed if self.plan.cycle else int(completed),
            completed=completed,
            aborted=self._aborted,
            error=error,
            ticks=getattr(self, "_ticks", 0),
            late_ticks=getattr(self, "_late", 0),
        )
        logs = getattr(self, "_logs", (None, None))
        self._result = FlightResult(
            report=report,
            log_path=logs[0].path if logs[0] is not None else None,
            replans_path=logs[1].path if logs[1] is not None else None,
            metrics=self.metrics,
        )
        final = replace(status, done=True, completed=completed, error=error)
        self._done.set()
        self._emit("done", final)

    def _completed(self, t: float, tr: float, status: FlightStatus) -> bool:
        cfg = self.config
        if cfg.duration_s is not None:
            return t >= cfg.duration_s - 1e-9
        if self.plan.cycle:
            return cfg.laps is None or status.laps_completed >= cfg.laps
        entry = self._ref.entry_at(tr)
        return math.isinf(entry.duration_s)
