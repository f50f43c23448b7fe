"""`gcs fly MISSION`: fly a mission on a simulated or real aircraft and report (paper Sec. V)."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from gcs.campaign import with_field_altitude
from gcs.cli import UsageError, write_report
from gcs.cli.airframe import add_aircraft_argument, add_scale_argument, mission_aircraft
from gcs.cli.missionfile import add_mission_arguments, read_mission
from gcs.cli.outputs import check_outputs, make_parent, mission_input
from gcs.cli.progress import Progress
from gcs.core.wind import parse_wind
from gcs.flight import FlightConfig, FlightRunner, NoticeEvent, Outcome, write_plots
from gcs.flight.config import laps_of_file, laps_refusal
from gcs.mission import MissionError, placed_in_file
from gcs.planner.airframe import check_mission, scaled_for
from gcs.planner.join import join_refusal
from gcs.planner.plan import PlanningError
from gcs.vehicle.ground import ground_problem, path_ground_problem
from gcs.vehicle.registry import (
    DEFAULT_SPEC,
    TURBULENCE_LEVELS,
    kind_of,
    make_vehicle,
    spec_help,
)
from gcs.vehicle.trim_check import flight_problem


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_mission_arguments(p)
    p.add_argument(
        "--vehicle",
        default=DEFAULT_SPEC,
        metavar="SPEC",
        help=spec_help(DEFAULT_SPEC),
    )
    p.add_argument("--wind", default="0@0", metavar="SPEED@FROM_DEG", help="steady wind, e.g. 2@45")
    p.add_argument(
        "--turbulence",
        default="none",
        choices=TURBULENCE_LEVELS,
        help="turbulence intensity (MIL-F-8785C) on a simulated aircraft",
    )
    p.add_argument(
        "--field-alt",
        type=float,
        default=None,
        metavar="M",
        help="fly from a field (home) this high above sea level (default: the mission's)",
    )
    stop = p.add_mutually_exclusive_group()
    stop.add_argument(
        "--laps",
        type=int,
        default=None,
        metavar="N",
        help="laps to fly (default: what the file's DO_JUMP asks for, its repeat count + 1; "
        "else 1)",
    )
    stop.add_argument("--duration", type=float, default=None, metavar="S", help="seconds to fly")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--speed", type=float, default=None, metavar="K", help="K times real time")
    clock.add_argument("--realtime", action="store_true", help="real time (K = 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of turbulence and sensor noise")
    p.add_argument(
        "--controller",
        choices=("path", "time"),
        default="path",
        help="flatness controller form: path (reference follows the aircraft) or time",
    )
    p.add_argument("--log", type=Path, metavar="OUT.csv", help="write the flight log (CSV)")
    p.add_argument("--report", type=Path, metavar="OUT.json", help="write the report (JSON)")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write the paper's figures (PNG)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "--compare-paper",
        action="store_true",
        help="show the paper's figures (PX4 SITL, real flight) beside this flight's",
    )
    p.add_argument(
        "--yes",
        action="store_true",
        help="fly a real aircraft (--vehicle mavlink:...) without asking: the ground station "
        "takes it in OFFBOARD at once",
    )
    p.add_argument(
        "--baud",
        type=int,
        default=None,
        metavar="RATE",
        help="serial rate of a mavlink:/dev/... vehicle named without one (default 57600)",
    )
    p.add_argument(
        "--gcs-sysid",
        type=int,
        default=None,
        metavar="ID",
        help="this ground station's MAVLink system id (default 250; QGroundControl is 255)",
    )
    p.add_argument(
        "--gcs-compid",
        type=int,
        default=None,
        metavar="ID",
        help="this ground station's MAVLink component id (default 190)",
    )
    add_aircraft_argument(p, of_mission=True)
    add_scale_argument(p)


def run(args: argparse.Namespace) -> int:
    if args.laps is not None and args.laps < 1:
        raise UsageError("gcs fly: --laps must be 1 or more")
    if args.duration is not None and not (0 < args.duration <= 24 * 3600):
        raise UsageError("gcs fly: --duration must be in (0, 86400] seconds")
    if args.speed is not None and not (math.isfinite(args.speed) and 0 < args.speed <= 1000):
        raise UsageError("gcs fly: --speed must be in (0, 1000]")
    if args.seed < 0:  # numpy's own message named no option
        raise UsageError(f"gcs fly: --seed must be 0 or more (got {args.seed})")
    _check_outputs(args)
    try:
        wind = parse_wind(args.wind)
    except ValueError as exc:
        raise UsageError(f"gcs fly: {exc}") from None
    args.vehicle = _mavlink_spec(args)
    simulated_jsbsim = args.vehicle.partition(":")[0] == "jsbsim"
    mission = read_mission(args, "fly")
    airframe = mission_aircraft(args.aircraft, mission, "gcs fly", check_jsbsim=simulated_jsbsim)
    try:
        if args.field_alt is not None:
            if not (math.isfinite(args.field_alt) and -500.0 <= args.field_alt <= 5000.0):
                raise UsageError("gcs fly: --field-alt must be in [-500, 5000] m")
            mission = with_field_altitude(mission, args.field_alt)
        if args.scale_to_aircraft:
            mission = scaled_for(mission, airframe)
        mission = check_mission(mission, airframe)
        if kind_of(args.vehicle).simulated and (below := ground_problem(mission)) is not None:
            raise UsageError(f"gcs fly: refused: {below}")
        if (unflyable := flight_problem(args.vehicle, mission, airframe)) is not None:
            raise UsageError(f"gcs fly: refused: {unflyable}")
        vehicle = make_vehicle(
            args.vehicle, mission.home, wind, args.turbulence, args.seed, airframe=airframe
        )
    except MissionError as exc:
        raise UsageError(f"gcs fly: {placed_in_file(exc, mission)}") from None
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(f"gcs fly: {exc}") from None
    config = FlightConfig(
        speed=1.0 if args.realtime else args.speed,
        laps=args.laps if args.duration is None else None,
        duration_s=args.duration,
        controller_mode=args.controller,
        hold_unlimited=False,  # no operator here to say "continue"
    )
    if config.laps is None and config.duration_s is None:
        # The laps the file's DO_JUMP asks for, as PX4 would fly them.
        config = FlightConfig(**{**config.__dict__, "laps": laps_of_file(mission) or 1})
    if (refusal := laps_refusal(mission, config.laps)) is not None:
        raise UsageError(f"gcs fly: --laps: {refusal}")
    _set_gcs_ids(vehicle, args)
    try:
        vehicle.connect()
    except Exception as exc:
        raise UsageError(f"gcs fly: cannot connect to {args.vehicle}: {exc}") from None
    try:
        runner = FlightRunner(
            mission,
            vehicle,
            config,
            log_path=args.log,
            airframe=airframe,
            log_metadata={
                "command_line": getattr(args, "command_line", None),
                "flight": {"wind": args.wind, "turbulence": args.turbulence, "seed": args.seed},
            },
        )
        if vehicle.info.simulated and (low := path_ground_problem(runner.plan)) is not None:
            raise UsageError(f"gcs fly: refused: {low}")
        if not vehicle.info.simulated:
            # Refused before anyone is asked and before control is taken: an aircraft far
            # from the mission (a wrong home, a simulator at its default position) or too
            # far below or above its start is not flown there.
            reason = join_refusal(mission, runner.plan.reference(), vehicle.state().p_enu_m)
            if reason is not None:
                raise UsageError(f"gcs fly: refused: {reason}")
            _confirm(vehicle, mission.name, args)
        with Progress("fly", total=args.duration, unit="s", enabled=not args.json) as progress:
            listen = _progress_listener(runner, progress)
            runner.add_listener(listen)
            with _every(1.0, lambda: listen(None)):
                result = runner.run()
    except MissionError as exc:
        raise UsageError(f"gcs fly: {placed_in_file(exc, mission)}") from None
    except PlanningError as exc:
        raise UsageError(f"gcs fly: {exc}") from None
    finally:
        vehicle.close()
    report = result.report
    report["aircraft"] = airframe.name
    if args.report:
        _write(args.report, json.dumps(report, indent=1) + "\n")
    if args.plots:
        try:
            report["plots"] = [str(p) for p in write_plots(result, args.plots)]
        except OSError as exc:
            raise UsageError(f"gcs fly: cannot write plots to {args.plots}: {exc}") from None
    if args.compare_paper:
        report["paper"] = {
            "rmse_pos_m": {"px4_sitl": 6.031, "real_flight": 13.441},
            "rmse_vel_m_s": {"px4_sitl": 3.316, "real_flight": 10.895},
            "t_opt_ms_in_flight": 62.3,
        }
    write_report(report, args.json, lambda r: format_report(r, args.compare_paper))
    # Only a completed or aborted flight is a good end; a crash, a loss of control, a
    # divergence, a lost vehicle or an error exits 1 (usage errors exit 2).
    return 0 if Outcome(report["status"]).ok else 1


#: Notices that are not a warning: PX4's informational STATUSTEXT ("Takeoff detected").
_INFO_SEVERITIES = ("INFO", "NOTICE", "DEBUG")


@contextlib.contextmanager
def _every(period_s: float, call: Callable[[], None]) -> Iterator[None]:
    """``call()`` every ``period_s`` on a thread of its own while the block runs."""
    stop = threading.Event()

    def run() -> None:
        while not stop.wait(period_s):
            call()

    thread = threading.Thread(target=run, name="progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def _progress_listener(runner: FlightRunner, progress: Progress) -> Callable[[object], None]:
    """Flight time, lap, leg, tracking error and replans, from the runner's events and
    from a clock (an aircraft settled in a loiter sends no events for minutes); what the
    vehicle or the flight says (a failsafe, a link lost, a wind stronger than the turns
    were planned for), as it comes."""
    lock = threading.Lock()  # the clock's thread and the listeners' thread both call

    def listen(event: object) -> None:
        with lock:
            tell(event)

    def tell(event: object) -> None:
        if isinstance(event, NoticeEvent):
            info = event.kind == "statustext" and event.detail.startswith(_INFO_SEVERITIES)
            progress.note(
                f"T+{event.t_s:.1f} s {event.kind}: {event.detail}",
                logging.INFO if info else logging.WARNING,
            )
        snap = runner.snapshot()
        if snap is None:
            return
        error_m = float(np.linalg.norm(snap.state.p_enu_m - snap.reference.p_enu_m))
        progress.update(
            completed=snap.t_s,
            t=f"{snap.t_s:.0f} s",
            lap=snap.status.lap,
            leg=f"{snap.status.leg} ({snap.status.kind})",
            error=f"{error_m:.1f} m",
            replans=snap.replan_count,
        )

    return listen


def _mavlink_spec(args: argparse.Namespace) -> str:
    """``--vehicle`` with its connection checked (and ``--baud`` applied): exit 2 if bad."""
    name, sep, connection = args.vehicle.partition(":")
    ids = (args.baud, args.gcs_sysid, args.gcs_compid)
    if name != "mavlink" or not sep:
        if any(v is not None for v in ids):
            raise UsageError(
                "gcs fly: --baud, --gcs-sysid and --gcs-compid need --vehicle mavlink:..."
            )
        return str(args.vehicle)
    from gcs.mavlink import ConnectionStringError, parse_connection

    for flag, value in (("--gcs-sysid", args.gcs_sysid), ("--gcs-compid", args.gcs_compid)):
        if value is not None and not 1 <= value <= 255:
            raise UsageError(f"gcs fly: {flag} {value} is outside 1..255")
    try:
        spec = parse_connection(connection, baud=args.baud)
    except ConnectionStringError as exc:
        raise UsageError(f"gcs fly: --vehicle: {exc}") from None
    return f"mavlink:{spec}"


def _set_gcs_ids(vehicle: object, args: argparse.Namespace) -> None:
    from gcs.vehicle.px4 import MavlinkVehicle

    if isinstance(vehicle, MavlinkVehicle):
        if args.gcs_sysid is not None:
            vehicle.system_id = args.gcs_sysid
        if args.gcs_compid is not None:
            vehicle.component_id = args.gcs_compid


def _confirm(vehicle: object, mission_name: str, args: argparse.Namespace) -> None:
    """A real aircraft is taken in OFFBOARD only when the operator says so (as the
    server's ``confirm``): ``--yes``, or ``yes`` typed at the prompt. PX4's failsafes are
    told first, with a warning for each that would not end in Hold."""
    import sys

    from gcs.vehicle.px4 import MavlinkVehicle

    if isinstance(vehicle, MavlinkVehicle) and vehicle.link_loss is not None:
        print(f"gcs fly: PX4 {vehicle.link_loss.describe()}", file=sys.stderr)
        for warning in vehicle.link_loss.warnings:
            print(f"gcs fly: warning: {warning}", file=sys.stderr)
    if args.yes:
        return
    question = (
        f"gcs fly: fly {mission_name!r} on the real aircraft at {args.vehicle}? The ground "
        "station will switch it to OFFBOARD now. Type yes to fly: "
    )
    if not sys.stdin.isatty():
        raise UsageError(
            f"gcs fly: {args.vehicle} is a real aircraft: add --yes to fly it in OFFBOARD "
            "(no terminal to ask on)"
        )
    print(question, end="", file=sys.stderr, flush=True)
    if sys.stdin.readline().strip().lower() != "yes":
        raise UsageError("gcs fly: not confirmed; the aircraft was left in its mode")


def _check_outputs(args: argparse.Namespace) -> None:
    """Every path the flight will write, checked before it flies: a report that cannot
    be written must not cost the flight (its figures were lost at the end)."""
    files: list[tuple[str, Path]] = []
    if args.log is not None:
        # The runner writes these beside the log (gcs.flight.runner, docs/flight-log.md);
        # the MAVLink telemetry log only for an aircraft on MAVLink.
        siblings: tuple[str, ...] = (".replans.csv", ".events.csv", ".meta.json")
        if str(args.vehicle).startswith("mavlink:"):
            siblings += (".tlog",)
        files.append(("--log", args.log))
        if args.log.name not in ("", ".", ".."):
            files += [("--log", args.log.with_suffix(suffix)) for suffix in siblings]
    if args.report is not None:
        files.append(("--report", args.report))
    folders = [("--plots", args.plots)] if args.plots is not None else []
    check_outputs("gcs fly", files, folders, mission_input(args.mission))


def _write(path: Path, text: str) -> None:
    try:
        make_parent(path)
        path.write_text(text)
    except OSError as exc:
        raise UsageError(f"gcs fly: cannot write {path}: {exc.strerror}") from None


#: The paper's figures (Morando et al., Sec. V), shown with --compare-paper.
PAPER_FIGURES = (
    "paper: RMSE position 6.031 m, velocity 3.316 m/s in PX4 SITL; 13.441 m, 10.895 m/s in "
    "real flight; t_opt 62.3 ms in flight"
)


def _f(value: object, digits: int, unit: str = "") -> str:
    """A figure, or ``n/a`` when the flight did not produce it (None, NaN)."""
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        return "n/a"
    return f"{value:.{digits}f}" + (f" {unit}" if unit else "")


def _replans(counts: object) -> str:
    if not isinstance(counts, dict) or not counts:
        return "none"
    return ", ".join(f"{n} {action}" for action, n in sorted(counts.items(), key=lambda kv: -kv[1]))


def past_limits(r: dict) -> list[str]:
    """Lines for where the flight went past its limits (none if it stayed within, or
    the report is from before reports carried them): a flight can complete its mission
    banked past the bank limit or slow under the envelope's minimum, and must say so."""
    lines = []
    over = r.get("over_bank_fraction")
    limit = r.get("bank_limit_deg")
    if over and limit is not None and r.get("roll_min_rad") is not None:
        peak = math.degrees(max(abs(r["roll_min_rad"]), abs(r["roll_max_rad"])))
        lines.append(
            f"past the bank limit: banked over {limit:g} deg for {100 * over:.1f} % of the "
            f"flight, up to {peak:.1f} deg"
        )
    lowest, minimum = r.get("airspeed_min_m_s"), r.get("min_airspeed_m_s")
    if lowest is not None and minimum is not None and lowest < minimum:
        lines.append(
            f"under the minimum airspeed: down to {lowest:.2f} m/s, under the "
            f"{minimum:.1f} m/s the envelope keeps (stall {r['stall_speed_m_s']:.1f} m/s)"
        )
    return lines


def format_report(r: dict, compare_paper: bool = False) -> str:
    # Reports written before flights had a status (old server records) say only completed.
    status = r.get("status") or ("completed" if r.get("completed") else "not completed")
    lines = [
        f"status: {status}" + (f": {r['reason']}" if r.get("reason") else ""),
        f"flew {r['flight_time_s']:.1f} s in {r['wall_time_s']:.1f} s "
        f"({_f(r.get('realtime_factor'), 1)}x real time), laps completed: "
        f"{r['laps_completed']}, completed: {'yes' if r['completed'] else 'no'}"
        + (f", error: {r['error']}" if r.get("error") and not r.get("reason") else ""),
        f"RMSE position {_f(r.get('rmse_pos_m'), 3, 'm')}, "
        f"velocity {_f(r.get('rmse_vel_m_s'), 3, 'm/s')}",
        f"roll {_f(r.get('roll_min_rad'), 3)} .. {_f(r.get('roll_max_rad'), 3)} rad, lowest "
        f"airspeed {_f(r.get('airspeed_min_m_s'), 2, 'm/s')}, thrust "
        f"{_f(r.get('thrust_mean_n'), 2)} +/- {_f(r.get('thrust_std_n'), 2, 'N')}",
        f"reference |kappa| on legs <= {_f(r.get('max_abs_kappa_ref'), 5, '1/m')} (kappa_max "
        f"{_f(r.get('kappa_max'), 4)}; {_f(r.get('max_abs_kappa_ref_with_joins'), 5)} with the "
        "loiter joins)",
        f"replans: {_replans(r.get('replans'))}; t_opt mean {_f(r.get('t_opt_mean_ms'), 2, 'ms')}"
        f", p95 {_f(r.get('t_opt_p95_ms'), 2, 'ms')}",
    ]
    lines.extend(past_limits(r))
    if compare_paper:
        lines.append(PAPER_FIGURES)
    if r.get("plots"):
        lines.append("plots: " + ", ".join(r["plots"]))
    return "\n".join(lines) + "\n"
