"""`gcs campaign MISSION [MISSION ...]`: fly a grid of simulated flights and tabulate them.

Every combination of the axes (missions, ``--aircraft``, ``--field-alt``,
``--controller``, winds, ``--turbulence``, ``--seeds``) is one flight, flown as fast as
possible on ``--workers`` local processes or a Ray cluster (``--ray``). ``--out DIR``
gets one row per flight (``results.csv``), ``summary.json``, polar plots and
``worst.md``; a campaign killed half way goes on with ``--resume``. Progress goes to
stderr, the summary to stdout (``--json`` for scripts: the ``summary.json`` object).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from gcs.aircraft.airframe import DEFAULT_AIRFRAME, builtin_names
from gcs.campaign import (
    CAMPAIGN_VEHICLES,
    MAX_FLIGHTS,
    AirframeSource,
    Campaign,
    CampaignGrid,
    LocalExecutor,
    MissionSource,
    Progress,
    RayExecutor,
    StoreError,
    grid_size,
    parse_float_axis,
    parse_wind_options,
    wind_product,
)
from gcs.cli import UsageError, write_report
from gcs.cli.airframe import load_aircraft
from gcs.cli.outputs import check_outputs
from gcs.core.resources import resolve_mission
from gcs.mission import MissionError, load_mission
from gcs.vehicle.registry import TURBULENCE_LEVELS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "missions",
        nargs="+",
        metavar="MISSION",
        help=".plan, .waypoints or JSON file, or a bundled example's name",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder of results")
    p.add_argument("--resume", action="store_true", help="continue the campaign in --out")
    wind = p.add_argument_group("wind (default calm)")
    wind.add_argument(
        "--wind",
        action="append",
        metavar="SPEED@FROM[,...]",
        help="steady winds, e.g. 2@45,4@90 (repeatable)",
    )
    wind.add_argument("--wind-speed", metavar="LIST|A:B:STEP", help="m/s, e.g. 0:8:2")
    wind.add_argument(
        "--wind-from", metavar="LIST|A:B:STEP", help="deg the wind blows from, e.g. 0:360:45"
    )
    p.add_argument(
        "--turbulence",
        default="none",
        metavar="LEVELS",
        help=f"comma list of {', '.join(TURBULENCE_LEVELS)} (default none)",
    )
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="seeds 0..N-1 (default 1)")
    p.add_argument(
        "--aircraft",
        default=DEFAULT_AIRFRAME,
        metavar="A,B",
        help="comma list of airframes: built-ins ("
        + ", ".join(builtin_names())
        + "), profiles saved in the data directory, or TOML paths",
    )
    p.add_argument(
        "--field-alt",
        metavar="LIST",
        help="field (home) altitudes AMSL in m, e.g. 0,500,1500 (default: the mission's)",
    )
    p.add_argument("--controller", default="path", metavar="FORMS", help="path,time (default path)")
    p.add_argument(
        "--vehicle",
        default="jsbsim",
        choices=CAMPAIGN_VEHICLES,
        help="simulator (default jsbsim)",
    )
    stop = p.add_mutually_exclusive_group()
    stop.add_argument("--laps", type=int, default=None, metavar="N", help="laps per flight (1)")
    stop.add_argument("--duration", type=float, default=None, metavar="S", help="s per flight")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help=f"local processes (default: all cores, {os.cpu_count() or 1} here)",
    )
    where.add_argument(
        "--ray", metavar="ADDRESS", help="run on a Ray cluster: auto, HOST:PORT or ray://..."
    )
    p.add_argument("--no-plots", action="store_true", help="write no plots")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def _list(text: str, option: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
    values = tuple(dict.fromkeys(v.strip() for v in text.split(",")))
    for v in values:
        if v not in allowed:
            raise UsageError(f"gcs campaign: {option} {v!r}: expected {', '.join(allowed)}")
    return values


def _aircraft_names(text: str) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(v.strip() for v in text.split(",") if v.strip()))
    if not names:
        raise UsageError("gcs campaign: --aircraft: no airframe named")
    return names


def _aircraft(names: tuple[str, ...], vehicle: str) -> tuple[AirframeSource, ...]:
    return tuple(
        AirframeSource.of(
            load_aircraft(name, "gcs campaign", check_jsbsim=vehicle == "jsbsim"), name
        )
        for name in names
    )


def build_grid(args: argparse.Namespace) -> CampaignGrid:
    """The grid the options describe; UsageError with the option and reason otherwise."""
    if args.seeds is not None and not 1 <= args.seeds <= 10_000:
        raise UsageError("gcs campaign: --seeds must be in [1, 10000]")
    if args.laps is not None and not 1 <= args.laps <= 1000:
        raise UsageError("gcs campaign: --laps must be in [1, 1000]")
    if args.duration is not None and not 0 < args.duration <= 24 * 3600:
        raise UsageError("gcs campaign: --duration must be in (0, 86400] seconds")
    try:
        pairs, speeds, directions = parse_wind_options(args.wind, args.wind_speed, args.wind_from)
        alts: tuple[float | None, ...] = (
            tuple(parse_float_axis(args.field_alt, "--field-alt", -500.0, 5000.0))
            if args.field_alt
            else (None,)
        )
    except ValueError as exc:
        raise UsageError(f"gcs campaign: {exc}") from None
    turbulence = _list(args.turbulence, "--turbulence", TURBULENCE_LEVELS)
    if args.vehicle == "pointmass" and turbulence != ("none",):
        raise UsageError(
            "gcs campaign: the point-mass vehicle has no turbulence model; use --vehicle jsbsim"
        )
    controllers = _list(args.controller, "--controller", ("path", "time"))
    aircraft = _aircraft_names(args.aircraft)
    # Counted from the axes before a mission, an airframe or a wind list is loaded or
    # multiplied out: a few short options can make 10^8 flights, which would fill the
    # memory long before a list of them could be measured.
    size = grid_size(
        missions=len(args.missions),
        aircraft=len(aircraft),
        field_alts=len(alts),
        controllers=len(controllers),
        wind_speeds_m_s=speeds,
        wind_from_deg=directions,
        winds=pairs,
        turbulence=turbulence,
        seeds=args.seeds,
    )
    try:
        size.check(MAX_FLIGHTS)
    except ValueError as exc:
        raise UsageError(f"gcs campaign: {exc}") from None
    missions = []
    for path in args.missions:
        try:
            missions.append(MissionSource.of(load_mission(resolve_mission(path)), str(path)))
        except (MissionError, FileNotFoundError) as exc:
            raise UsageError(f"gcs campaign: {path}: {exc}") from None
    if len({m.digest for m in missions}) < len(missions):
        raise UsageError("gcs campaign: the same mission is given twice")
    return CampaignGrid(
        missions=tuple(missions),
        winds=pairs if pairs is not None else wind_product(speeds, directions),
        turbulence=turbulence,
        seeds=args.seeds,
        aircraft=_aircraft(aircraft, args.vehicle),
        field_alts_m=alts,
        controllers=controllers,
        vehicle=args.vehicle,
        laps=(args.laps or 1) if args.duration is None else None,
        duration_s=args.duration,
    )


class _ProgressPrinter:
    """done/total, flights/s and ETA on stderr: one line rewritten on a terminal, else a
    line every few seconds."""

    def __init__(self, every_s: float = 5.0) -> None:
        self.tty = sys.stderr.isatty()
        self.every_s = 0.5 if self.tty else every_s
        self._last = 0.0

    def __call__(self, progress: Progress) -> None:
        now = time.monotonic()
        if now - self._last < self.every_s and progress.done < progress.total:
            return
        self._last = now
        end = "\r" if self.tty and progress.done < progress.total else "\n"
        sys.stderr.write(f"campaign: {progress.line()}" + (" " * 8 if self.tty else "") + end)
        sys.stderr.flush()


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _stop_on_signals() -> None:
    """SIGINT and SIGTERM stop the campaign after the flights in the air, tables written.

    A process started in the background by a shell without job control (a script's
    ``&``) inherits SIGINT ignored, and SIGTERM would end it without its tables: both are
    handled here, so ``kill PID`` and the server's stop both leave a resumable folder.
    """
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)


def run(args: argparse.Namespace) -> int:
    # A file there ended in a traceback, after the grid was read and the executor started.
    check_outputs("gcs campaign", folders=[("--out", args.out)])
    grid = build_grid(args)
    if args.ray is not None:
        try:
            import ray  # noqa: F401  (only to say now, not after the folder is made)
        except ImportError:
            raise UsageError("gcs campaign: --ray needs Ray: pip install 'gcs[cluster]'") from None
        executor: LocalExecutor | RayExecutor = RayExecutor(args.ray)
        where = f"on Ray at {args.ray}"
    else:
        workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
        if not 1 <= workers <= 1024:
            raise UsageError("gcs campaign: --workers must be in [1, 1024]")
        executor = LocalExecutor(workers)
        where = f"on {workers} local worker{'s' if workers > 1 else ''}"
    try:
        # Before the folder is made: a cluster that cannot be reached leaves nothing behind.
        executor.connect()
    except (ConnectionError, RuntimeError) as exc:
        raise UsageError(f"gcs campaign: --ray {args.ray}: {exc}") from None
    campaign = Campaign(
        grid,
        args.out,
        executor,
        resume=args.resume,
        plots=not args.no_plots,
    )
    try:
        left = campaign.open()
    except StoreError as exc:
        raise UsageError(f"gcs campaign: {exc}") from None
    total = len(campaign.specs)
    sys.stderr.write(
        f"campaign: {total} flights, {total - left} already flown, {left} to fly {where}\n"
    )
    printer = _ProgressPrinter()
    campaign.add_listener(printer)
    _stop_on_signals()
    result = campaign.run()
    summary = dict(result.summary)
    summary["out_dir"] = str(result.out_dir)
    write_report(summary, args.json, format_summary)
    return 0 if not result.stopped else 1


def format_summary(s: dict[str, Any]) -> str:
    def stat(d: dict[str, Any] | None, key: str) -> str:
        v = (d or {}).get(key)
        return "-" if v is None else f"{v:.2f}"

    by_status = ", ".join(f"{k} {v}" for k, v in s["by_status"].items()) or "none"
    rate = s.get("realtime_factor_per_flight")
    lines = [
        f"{s['flown']}/{s['flights']} flights: {by_status}",
        f"position RMSE of completed flights: median {stat(s['rmse_pos_m'], 'median')} m, "
        f"p95 {stat(s['rmse_pos_m'], 'p95')} m, max {stat(s['rmse_pos_m'], 'max')} m",
        f"{s['simulated_s']:.0f} s flown in {s['campaign_wall_s'] or 0:.1f} s"
        + (f" ({rate:.0f}x real time per flight)" if rate else ""),
    ]
    refused = s.get("refused") or []
    if refused:
        lines.append("refused, not flown (the mission cannot be flown so):")
        lines += [f"  {r['flights']:>4} x {r['reason']}  e.g. {r['fly_command']}" for r in refused]
    lines.append("worst flights:" if s["worst"] else "worst flights: none flown")
    for c in s["worst"][:5]:
        rmse = c.get("rmse_pos_m")
        rmse_text = "-" if rmse is None else f"{rmse:.2f} m"
        lines.append(f"  {c['status']:<12} RMSE {rmse_text:<9} {c['fly_command']}")
    lines.append(f"results: {s.get('out_dir', '')}")
    return "\n".join(lines) + "\n"
