"""`gcs plan MISSION`: plan a mission file and print its report (paper Sec. V)."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs.cli import UsageError, write_report
from gcs.cli.airframe import add_aircraft_argument, add_scale_argument, mission_aircraft
from gcs.cli.missionfile import add_mission_arguments, read_mission
from gcs.cli.outputs import check_outputs, make_parent, mission_input
from gcs.mission import Mission, MissionError
from gcs.planner.airframe import check_mission, scaled_for
from gcs.planner.plan import PlanningError, plan_mission
from gcs.planner.replanner import ReplanDiagnostics
from gcs.planner.report import plan_report, replan_legs, samples_document

if TYPE_CHECKING:
    from gcs.aircraft import Airframe

#: Most reference samples `--samples` writes (about 2 KB each on the way to JSON).
MAX_SAMPLES = 1_000_000
#: Most replans of each leg `--replan-iterations` runs: 40 times what a flight makes on
#: a leg of the paper mission (25 s at 10 Hz); every replan is kept for the report
#: (100,000 took 800 MB).
MAX_REPLAN_ITERATIONS = 10_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_mission_arguments(p)
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.add_argument(
        "--replan-iterations",
        type=int,
        default=0,
        metavar="N",
        help="run N successive replans of each leg first, as the flight would "
        f"(at most {MAX_REPLAN_ITERATIONS})",
    )
    p.add_argument("--samples", type=Path, metavar="OUT.json", help="write reference samples")
    p.add_argument("--dt", type=float, default=0.05, metavar="S", help="sample step (s)")
    p.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="give up planning, replans included, after S seconds (default 60)",
    )
    add_aircraft_argument(p, of_mission=True)
    add_scale_argument(p)


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.replan_iterations <= MAX_REPLAN_ITERATIONS:
        raise UsageError(f"gcs plan: --replan-iterations must be in [0, {MAX_REPLAN_ITERATIONS}]")
    if not args.dt > 0 or args.dt > 10:
        raise UsageError("gcs plan: --dt must be in (0, 10] seconds")
    if not 0 < args.timeout <= 24 * 3600:
        raise UsageError("gcs plan: --timeout must be in (0, 86400] seconds")
    if args.samples is not None:
        check_outputs("gcs plan", [("--samples", args.samples)], inputs=mission_input(args.mission))
    mission = read_mission(args, "plan")
    airframe = mission_aircraft(args.aircraft, mission, "gcs plan")
    expired: list[str] = []
    try:
        with deadline(args.timeout, expired), np.errstate(all="ignore"):
            report = _plan(args, mission, airframe, expired)
    except (MissionError, PlanningError, FileNotFoundError) as exc:
        raise UsageError(f"gcs plan: {exc}") from None
    except MemoryError:  # before Exception, which it is one of
        raise UsageError("gcs plan: out of memory while planning") from None
    except Exception:
        # The alarm can fire inside the solver, whose wrapper raises its own exception
        # over ours: the deadline, not the solver, is the reason then.
        if expired:
            raise UsageError(f"gcs plan: {expired[0]}") from None
        raise
    write_report(report, args.json, format_report)
    # Planned but not flyable as planned (a leg over a limit): a script must not read
    # that as a plan to fly.
    return 1 if report["violations"] else 0


def _plan(
    args: argparse.Namespace, mission: Mission, airframe: Airframe, expired: list[str]
) -> dict[str, Any]:
    if args.scale_to_aircraft:
        mission = scaled_for(mission, airframe)
    mission = check_mission(mission, airframe)
    # A leg steeper than the climb limits, or turning tighter than the bank limit, is
    # shown, flagged, not refused: this is the preview (a flight refuses it).
    plan = plan_mission(mission, check_climb=False, check_turns=False)
    ref = plan.reference()
    replans: dict[int, list[ReplanDiagnostics]] = {}
    if args.replan_iterations:

        def check() -> None:
            # The deadline's exception, raised in a replan, is caught there (a replan
            # never raises, for the flights): it is looked for between replans.
            if expired:
                raise PlanningError(expired[0])

        ref, replans = replan_legs(plan, args.replan_iterations, check=check)
    report = plan_report(plan, ref, replans, args.replan_iterations)
    report["aircraft"] = airframe.name
    if args.samples:
        count = plan.lap_duration_s() / args.dt
        if count > MAX_SAMPLES:
            raise PlanningError(
                f"--samples: a lap of {plan.lap_duration_s():.0f} s every {args.dt:g} s is "
                f"{count:.0f} samples, more than {MAX_SAMPLES}: use a larger --dt"
            )
        try:
            make_parent(args.samples)  # as `gcs fly --report` and `gcs export -o` do
            args.samples.write_text(json.dumps(samples_document(plan, ref, args.dt)))
        except OSError as exc:
            raise UsageError(f"gcs plan: cannot write {args.samples}: {exc.strerror}") from None
    return report


@contextlib.contextmanager
def deadline(seconds: float, expired: list[str] | None = None) -> Iterator[None]:
    """Raise PlanningError in the main thread if the block runs longer than ``seconds``.

    The mission's limits already bound planning's work; this is the last guard, so that
    a script never waits on `gcs plan` for ever. The reason is also appended to
    ``expired``, for a caller whose exception the solver replaced.
    """

    def on_alarm(signum: int, frame: FrameType | None) -> None:
        reason = f"planning took longer than {seconds:g} s (--timeout) and was stopped"
        if expired is not None:
            expired.append(reason)
        raise PlanningError(reason)

    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only (a test calling run() elsewhere)
        return
    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def format_report(r: dict[str, Any]) -> str:
    lines = [
        f"mission {r['mission']!r}: {r['length_m']:.1f} m per lap, {r['duration_s']:.1f} s at "
        f"{r['cruise_airspeed_m_s']:.1f} m/s, kappa_max {r['kappa_max']:.4f} 1/m "
        f"(bank limit {r['bank_limit_deg']:.1f} deg allows {r['kappa_bank']:.4f}"
        + (f" in {r['plan_wind_m_s']:g} m/s of wind)" if r.get("plan_wind_m_s") else ")"),
        f"{'leg':>3}  {'kind':<9} {'wps':>3} {'length m':>9} {'max|k| 1/m':>11} "
        f"{'max bank':>9} {'solve ms':>9}  status",
    ]
    for leg in r["legs"]:
        status = leg.get("status", "")
        flags = ("exceeds_kappa_max", "exceeds_bank_limit", "exceeds_climb_limit")
        if any(leg.get(flag) for flag in (*flags, "exceeds_descent_limit")):
            status += "  VIOLATION"
        lines.append(
            f"{leg['index']:>3}  {leg['kind']:<9} {leg['waypoints']:>3} {leg['length_m']:>9.1f} "
            f"{leg['max_abs_kappa']:>11.5f} {leg['max_bank_deg']:>8.1f}d {leg['solve_ms']:>9.2f}  "
            f"{status}"
        )
    lines.append(
        f"climb up to {r['max_climb_deg']:.1f} deg (limit {r['climb_limit_deg']:g}), descent up "
        f"to {r['max_descent_deg']:.1f} deg (limit {r['descent_limit_deg']:g})"
    )
    lines.append(f"planned in {r['solve_ms']:.1f} ms; violations: {len(r['violations'])}")
    return "\n".join(lines) + "\n"
