"""Flight benchmark: controller step time and the real-time factor of a JSBSim flight.

One lap of the paper mission on the JSBSim aircraft in 2 m/s of wind from the north-east,
as fast as possible, with 10 Hz replanning: the wall time of every controller step
(``FlatnessController.update``, reference sampling included) and of the whole flight;
the JSBSim aircraft alone, a minute of trimmed flight hands-off at the runner's step; one
JSBSim ``run()`` alone (the floor of a physics step); where a tick's time goes, phase
by phase (:func:`phases`), in microseconds per 10 ms tick; and the same flight with the
controller's steps replayed (:func:`controller_free`): the most a faster controller could
give.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gcs.control.controller import ControllerParams, FlatnessController, LastStep
from gcs.core.reference import Reference
from gcs.core.resources import resolve_mission
from gcs.core.vehicle import AttitudeCommand, InitialCondition, VehicleState
from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner
from gcs.mission import load_mission
from gcs.vehicle.jsbsim_vehicle import JsbsimVehicle
from gcs.vehicle.registry import make_vehicle


class _TimedController(FlatnessController):
    """The flight's controller, recording the wall time of every update."""

    def __init__(self, params: ControllerParams) -> None:
        super().__init__(params)
        self.steps_s: list[float] = []

    def update(self, t_s: float, state: VehicleState, reference: Reference) -> AttitudeCommand:
        t0 = time.perf_counter()
        out = super().update(t_s, state, reference)
        self.steps_s.append(time.perf_counter() - t0)
        return out


class _RecordingController(FlatnessController):
    """The flight's controller, keeping every step's command and what the loop reads."""

    def __init__(self, params: ControllerParams) -> None:
        super().__init__(params)
        self.steps: list[tuple[AttitudeCommand, LastStep | None]] = []

    def update(self, t_s: float, state: VehicleState, reference: Reference) -> AttitudeCommand:
        out = super().update(t_s, state, reference)
        self.steps.append((out, self.last_step))
        return out


class _ReplayedController(FlatnessController):
    """Hands back a recorded flight's steps: a controller that costs nothing, so that the
    same flight flown with it shows what the rest of the tick costs."""

    def __init__(self, params: ControllerParams, steps: list[Any]) -> None:
        super().__init__(params)
        self._steps = iter(steps)

    def update(self, t_s: float, state: VehicleState, reference: Reference) -> AttitudeCommand:
        command, self._last_step = next(self._steps)
        return command


def controller_free(laps: int = 1, duration_s: float | None = None) -> dict[str, Any]:
    """The path-form flight's CPU real-time factor with its controller and with the
    controller's steps replayed (the most any faster controller could give), after a
    warm-up flight that records them; ``same_flight``: the replay flew it to the last
    digit (RMSE equal)."""

    def fly(make: Callable[[ControllerParams], FlatnessController]) -> tuple[Any, float, Any]:
        mission = load_mission(resolve_mission("paper_mission"))
        vehicle = make_vehicle("jsbsim", mission.home, parse_wind("2@45"))
        config = FlightConfig(
            laps=laps if duration_s is None else None,
            duration_s=duration_s,
            controller_mode="path",
        )
        runner = FlightRunner(mission, vehicle, config)
        controller = runner._controller = make(runner._controller.params)
        t0 = time.process_time()
        report = runner.run().report
        return report, report["flight_time_s"] / (time.process_time() - t0), controller

    _, _, recorder = fly(_RecordingController)
    report, with_controller, _ = fly(FlatnessController)
    replayed_report, replayed, _ = fly(lambda p: _ReplayedController(p, recorder.steps))
    return {
        "with_controller_x": with_controller,
        "controller_replayed_x": replayed,
        "ratio": replayed / with_controller,
        "same_flight": replayed_report["rmse_pos_m"] == report["rmse_pos_m"],
    }


def _flight(controller_mode: str, laps: int) -> tuple[dict[str, Any], np.ndarray]:
    mission = load_mission(resolve_mission("paper_mission"))
    vehicle = make_vehicle("jsbsim", mission.home, parse_wind("2@45"))
    runner = FlightRunner(
        mission, vehicle, FlightConfig(laps=laps, controller_mode=controller_mode)
    )
    # The runner's own parameters, in a controller that times its steps.
    controller = runner._controller = _TimedController(runner._controller.params)
    report = runner.run().report
    return report, np.array(controller.steps_s) * 1e6


def _vehicle_realtime_factor(seconds: float = 60.0, dt_s: float = 0.02) -> float:
    """Simulated seconds per wall second of the JSBSim aircraft alone, trimmed, hands-off."""
    vehicle = JsbsimVehicle((47.3977, 8.5456, 488.0))
    vehicle.reset(InitialCondition(np.array([0.0, 0.0, 100.0]), np.array([0.0, 14.0, 0.0])))
    t0 = time.perf_counter()
    for _ in range(round(seconds / dt_s)):
        vehicle.step(dt_s)
    wall = time.perf_counter() - t0
    vehicle.close()
    return seconds / wall


def _jsbsim_run_us(steps: int = 6000) -> float:
    """Wall time of one ``FGFDMExec.run()`` (a physics step, no inner loop), microseconds."""
    vehicle = JsbsimVehicle((47.3977, 8.5456, 488.0))
    vehicle.reset(InitialCondition(np.array([0.0, 0.0, 100.0]), np.array([0.0, 14.0, 0.0])))
    fdm = vehicle._require_fdm()
    run = fdm.run
    t0 = time.perf_counter()
    for _ in range(steps):
        run()
    wall = time.perf_counter() - t0
    vehicle.close()
    return wall / steps * 1e6


#: The phases of a tick :func:`phases` times: (name, object attribute path, method).
_PHASES = (
    ("controller step", "controller", "update"),
    ("JSBSim + inner loop", "vehicle", "_run"),
    ("vehicle state", "vehicle", "state"),
    ("metrics", "metrics", "add"),
    ("replans", "runner", "_replan_now"),
    ("replan checks", "runner", "_too_sharp"),
)


def phases(controller_mode: str = "path", laps: int = 1) -> dict[str, float]:
    """Microseconds per tick of each phase of one headless JSBSim flight (one lap of the
    paper mission in 2 m/s of wind), and ``other``: the loop itself (reference lookups
    for the log and the judge, status, snapshot, stop conditions).

    Each phase's method is wrapped, on the instances of this flight only, in a timer;
    the timers cost about 0.2 us a call, counted in the phases.
    """
    mission = load_mission(resolve_mission("paper_mission"))
    vehicle = make_vehicle("jsbsim", mission.home, parse_wind("2@45"))
    runner = FlightRunner(
        mission, vehicle, FlightConfig(laps=laps, controller_mode=controller_mode)
    )
    owners = {
        "controller": runner._controller,
        "vehicle": vehicle,
        "metrics": runner.metrics,
        "runner": runner,
    }
    spent = dict.fromkeys([name for name, _, _ in _PHASES], 0.0)
    clock = time.perf_counter

    def timed(name: str, method: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            try:
                return method(*args, **kwargs)
            finally:
                spent[name] += clock() - t0

        return call

    for name, owner, attr in _PHASES:
        setattr(owners[owner], attr, timed(name, getattr(owners[owner], attr)))
    report = runner.run().report
    ticks = max(int(report["ticks"]), 1)
    out = {name: seconds / ticks * 1e6 for name, seconds in spent.items()}
    out["other"] = report["wall_time_s"] / ticks * 1e6 - sum(out.values())
    out["tick"] = report["wall_time_s"] / ticks * 1e6
    return out


def run(out_dir: Path = Path("out/bench"), quick: bool = False) -> dict[str, Any]:
    rows = []
    for mode in ("path", "time"):
        report, steps_us = _flight(mode, 1)
        rows.append(
            {
                "controller": mode,
                "step_median_us": float(np.median(steps_us)),
                "step_p95_us": float(np.percentile(steps_us, 95)),
                "realtime_factor": report["realtime_factor"],
                "flight_s": report["flight_time_s"],
                "wall_s": report["wall_time_s"],
                "replan_mean_ms": report["t_opt_mean_ms"],
                "rmse_pos_m": report["rmse_pos_m"],
            }
        )
        if quick:
            break
    return {
        "machine": f"{platform.machine()} {platform.python_version()}",
        "rows": rows,
        "controller_step_median_us": rows[0]["step_median_us"],
        "realtime_factor": rows[0]["realtime_factor"],
        "vehicle_realtime_factor": _vehicle_realtime_factor(10.0 if quick else 60.0),
        "jsbsim_run_us": _jsbsim_run_us(1200 if quick else 6000),
        "phases_us_per_tick": phases(),
        "controller_free": controller_free(),
    }


def format_table(result: dict[str, Any]) -> str:
    lines = [
        f"{'controller':<10} {'step med us':>11} {'p95 us':>7} {'x real time':>11} "
        f"{'flight s':>8} {'wall s':>7} {'replan ms':>9} {'RMSE m':>7}"
    ]
    for r in result["rows"]:
        lines.append(
            f"{r['controller']:<10} {r['step_median_us']:>11.1f} {r['step_p95_us']:>7.1f} "
            f"{r['realtime_factor']:>11.1f} {r['flight_s']:>8.1f} {r['wall_s']:>7.2f} "
            f"{r['replan_mean_ms']:>9.2f} {r['rmse_pos_m']:>7.2f}"
        )
    lines.append(
        f"JSBSim aircraft alone, hands-off: {result['vehicle_realtime_factor']:.0f} x real time; "
        f"one JSBSim run(): {result['jsbsim_run_us']:.1f} us"
    )
    lines.append("where a tick's time goes (us per 10 ms tick, path form):")
    for name, us in result["phases_us_per_tick"].items():
        lines.append(f"  {name:<20} {us:7.1f}")
    free = result["controller_free"]
    lines.append(
        f"with the controller's steps replayed (it costs nothing): "
        f"{free['controller_replayed_x']:.1f} x real time against "
        f"{free['with_controller_x']:.1f} x (CPU time, x{free['ratio']:.2f}; "
        f"same flight: {free['same_flight']})"
    )
    return "\n".join(lines) + "\n"
