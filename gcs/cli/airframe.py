"""``gcs airframe list|show|fit``, and the ``--aircraft`` option of plan, fly, sitl, serve.

An aircraft is named by a built-in's name (``bixler3``, ``aerosonde``), the name of a
profile saved in the data directory (``DATA/airframes/NAME.toml``, as the server stores
them), or the path of a TOML profile. A bad profile is one line on stderr naming the
key, exit code 2. ``gcs plan`` and ``gcs fly`` fly the airframe the mission names
(``settings.airframe``) unless ``--aircraft`` names another, which is said on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.aircraft.airframe import (
    DEFAULT_AIRFRAME,
    Airframe,
    AirframeError,
    builtin_names,
    dump_airframe,
    dumps_airframe,
    load_airframe,
    parse_airframe_text,
)
from gcs.cli import UsageError, write_report
from gcs.core.units import G_M_S2

if TYPE_CHECKING:
    from gcs.mission import Mission

__all__ = [
    "add_aircraft_argument",
    "add_arguments",
    "add_scale_argument",
    "airframe_dirs",
    "load_aircraft",
    "mission_aircraft",
    "run",
]

AIRCRAFT_HELP = (
    "the aircraft flown: a built-in ({}), a profile saved in the data directory, or a "
    "TOML profile's path"
)


def airframe_dirs(data_dir: Path | None = None) -> tuple[Path, ...]:
    """Where saved profiles are looked up by name: the data directory's ``airframes/``."""
    from gcs.server.config import default_data_dir

    return ((data_dir or default_data_dir()) / "airframes",)


def add_aircraft_argument(p: argparse.ArgumentParser, *, of_mission: bool = False) -> None:
    """``--aircraft NAME|PATH.toml`` (default: the Bixler-3; with ``of_mission``, the
    mission's airframe, else the Bixler-3: resolve it with :func:`mission_aircraft`)."""
    help_text = AIRCRAFT_HELP.format(", ".join(builtin_names()))
    if of_mission:
        help_text += f" (default: the mission's airframe, else {DEFAULT_AIRFRAME})"
    p.add_argument(
        "--aircraft",
        default=None if of_mission else DEFAULT_AIRFRAME,
        metavar="NAME|PATH.toml",
        help=help_text,
    )


def add_scale_argument(p: argparse.ArgumentParser) -> None:
    """``--scale-to-aircraft``: the mission's shape at the aircraft's cruise speed."""
    p.add_argument(
        "--scale-to-aircraft",
        action="store_true",
        help="fly the mission at the aircraft's cruise airspeed with the same bank angles "
        "(distances and radii times (V_aircraft / V_mission)^2)",
    )


def load_aircraft(
    name_or_path: str,
    prog: str,
    data_dir: Path | None = None,
    *,
    check_jsbsim: bool = False,
    flag: str | None = "--aircraft",
) -> Airframe:
    """The airframe ``--aircraft`` names, or UsageError (one line, key named).

    ``check_jsbsim``: also load its JSBSim model in JSBSim, for commands that simulate it.
    ``flag``: the option named in errors; None for a command's own argument
    (`gcs airframe show NAME`), where an airframe not found is said without a key.
    """
    is_builtin = name_or_path in builtin_names() or name_or_path.endswith(".toml")
    try:
        # Only a saved profile's name needs the data directory (and the server's config).
        airframe = load_airframe(name_or_path, () if is_builtin else airframe_dirs(data_dir))
    except AirframeError as exc:
        if flag is None:
            # Not found: the key ("name", "file") would read as a field of a profile.
            missing = exc.key == "file" or exc.reason.startswith("no airframe named")
            why = exc.reason if missing else str(exc)
            raise UsageError(f"{prog}: {why}") from None
        raise UsageError(f"{prog}: {flag}: {exc}") from None
    if check_jsbsim:
        from gcs.vehicle.jsbsim_vehicle import ModelLoadError, check_model

        try:
            check_model(airframe.jsbsim())
        except (AirframeError, ModelLoadError) as exc:
            raise UsageError(f"{prog}: --aircraft: jsbsim.model: {exc}") from None
    return airframe


def mission_aircraft(
    name_or_path: str | None,
    mission: Mission,
    prog: str,
    data_dir: Path | None = None,
    *,
    check_jsbsim: bool = False,
) -> Airframe:
    """The airframe a mission is flown with: ``--aircraft`` when given, else the one the
    mission names (``settings.airframe``), else the Bixler-3 (missions from before they
    named one). An ``--aircraft`` other than the mission's is flown, and said on stderr.
    """
    named = mission.settings.airframe
    if name_or_path is None:
        try:
            return load_aircraft(
                named or DEFAULT_AIRFRAME, prog, data_dir, check_jsbsim=check_jsbsim
            )
        except UsageError as exc:
            # The same reason, told as the mission's, not as an option never typed.
            raise UsageError(
                str(exc).replace(f"{prog}: --aircraft:", f"{prog}: the mission's airframe:", 1)
            ) from None
    airframe = load_aircraft(name_or_path, prog, data_dir, check_jsbsim=check_jsbsim)
    if named is not None and airframe.name != named:
        print(
            f"{prog}: --aircraft {airframe.name} overrides the mission's airframe {named}",
            file=sys.stderr,
        )
    return airframe


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(
        dest="action",
        required=True,
        parser_class=type(p),
        metavar="ACTION",
        help="list, show or fit",
    )
    ls = sub.add_parser("list", help="built-in airframes and those in the data directory")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    ls.add_argument("--data", type=Path, default=None, metavar="DIR", help="data directory")
    show = sub.add_parser("show", help="print an airframe's profile (TOML) and limits")
    show.add_argument(
        "name", metavar="NAME|PATH.toml", help="a built-in or saved airframe, or a profile file"
    )
    show.add_argument("--json", action="store_true", help="print its limits as JSON")
    show.add_argument("--data", type=Path, default=None, metavar="DIR", help="data directory")
    fit = sub.add_parser(
        "fit",
        help="estimate lift, drag and thrust coefficients from a flight log (least squares)",
    )
    fit.add_argument(
        "log",
        type=Path,
        metavar="LOG",
        help="a flight log (gcs fly --log), a MAVLink .tlog or a PX4 .ulg",
    )
    fit.add_argument(
        "--aircraft",
        default=DEFAULT_AIRFRAME,
        metavar="NAME|PATH.toml",
        help="the profile to start from: its mass and wing area, and the values kept for "
        "what the flight did not excite",
    )
    fit.add_argument(
        "--out", type=Path, default=None, metavar="FILE.toml", help="write the profile"
    )
    fit.add_argument("--name", default=None, help="name of the written profile")
    fit.add_argument(
        "--altitude",
        type=float,
        default=None,
        metavar="M",
        help="altitude AMSL of the log's origin (the field) for the air density, ISA's at "
        "each sample's height above it (default: the log's, e.g. the flight log's home; "
        "else the profile's density at the origin)",
    )
    fit.add_argument("--json", action="store_true", help="print the fit's report as JSON")
    fit.add_argument("--data", type=Path, default=None, metavar="DIR", help="data directory")


def _entry(airframe: Airframe, origin: str) -> dict[str, Any]:
    return {
        "name": airframe.name,
        "origin": origin,
        "description": airframe.description,
        "jsbsim_model": airframe.jsbsim_model,
        "limits": airframe.limits(),
    }


def list_airframes(data_dir: Path | None = None) -> tuple[list[dict[str, Any]], list[str]]:
    """Built-ins, then saved profiles; and a line per saved file that does not load."""
    entries = [_entry(load_airframe(name), "builtin") for name in builtin_names()]
    bad: list[str] = []
    for folder in airframe_dirs(data_dir):
        for path in sorted(folder.glob("*.toml")) if folder.is_dir() else ():
            try:
                entries.append(_entry(load_airframe(str(path)), str(path)))
            except AirframeError as exc:
                bad.append(str(exc))
    return entries, bad


def _format_list(report: dict[str, Any]) -> str:
    lines = [f"{'name':<16} {'mass kg':>8} {'cruise m/s':>10} {'stall m/s':>9} "
             f"{'bank deg':>8} {'r_min m':>7}  origin"]  # fmt: skip
    for e in report["airframes"]:
        lim = e["limits"]
        lines.append(
            f"{e['name']:<16} {lim['mass_kg']:>8.2f} {lim['cruise_airspeed_m_s']:>10.1f} "
            f"{lim['stall_speed_m_s']:>9.1f} {lim['bank_limit_deg']:>8.0f} "
            f"{lim['min_turn_radius_m']:>7.1f}  {e['origin']}"
        )
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    if args.action == "list":
        entries, bad = list_airframes(args.data)
        for line in bad:
            print(f"gcs airframe list: skipped {line}", file=sys.stderr)
        write_report({"airframes": entries}, args.json, _format_list)
        return 0
    if args.action == "show":
        airframe = load_aircraft(args.name, "gcs airframe show", args.data, flag=None)
        if args.json:
            json.dump(_entry(airframe, airframe.source or "builtin"), sys.stdout)
            sys.stdout.write("\n")
        else:
            sys.stdout.write(dumps_airframe(airframe))
            limits = ", ".join(f"{k} {v:.4g}" for k, v in airframe.limits().items())
            sys.stdout.write(f"# limits: {limits}\n")
        return 0
    if args.action == "fit":
        return _fit(args)
    raise UsageError(f"gcs airframe: unknown action {args.action!r}")


#: A fit whose lift residual (RMS) is more than this share of the aircraft's weight is
#: told as poor: a good one is a few per cent (0.055 N of the Bixler's 11.8 N).
POOR_FIT_SHARE = 0.25


def _fit(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from gcs.aircraft.identify import fit_airframe, read_log

    prog = "gcs airframe fit"
    if args.name in builtin_names():
        # A fitted profile under a built-in's name would be flown and logged as the
        # built-in it is not.
        raise UsageError(f"{prog}: --name {args.name} is a built-in airframe's (reserved)")
    base = load_aircraft(args.aircraft, prog, args.data)
    if args.altitude is not None and not -500.0 <= args.altitude <= 6000.0:
        raise UsageError(f"{prog}: --altitude must be within -500..6000 m")
    try:
        # Absurd figures (a thrust of 1e300 N) overflow on the way to the refusal that
        # names them: the refusal is the message, not numpy's warnings before it.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            result = fit_airframe(read_log(args.log, base), base, field_altitude_m=args.altitude)
    except AirframeError as exc:
        raise UsageError(f"{prog}: {exc}") from None
    airframe = result.airframe
    name = args.name or f"{base.name}-fit"
    weight_n = base.aero.mass_kg * G_M_S2
    lift_rms_n = result.rms_residual_n[1]
    poor = None
    if lift_rms_n > POOR_FIT_SHARE * weight_n:
        # The model explains little of the flight: a log in other units (attitude in
        # degrees), another aircraft's log, or a flight outside the model's range.
        poor = (
            f"a poor fit: the lift is off by {lift_rms_n:.3g} N RMS, {lift_rms_n / weight_n:.0%} "
            f"of the {base.name}'s weight ({weight_n:.3g} N); check the log's units (angles "
            "in radians) and that it is this aircraft's"
        )
    try:
        airframe = dataclasses.replace(airframe, name=name, description=(
            f"{base.name} with coefficients fitted to {args.log.name}"
        ))  # fmt: skip
        airframe = parse_airframe_text(dumps_airframe(airframe))  # every check, as on load
    except AirframeError as exc:
        # Said with the fit's own verdict: a Cessna's log fitted from the Bixler's profile
        # was refused only for "CL_alpha_per_rad: -16.1 is outside 1..8".
        why = f" ({poor})" if poor else ""
        raise UsageError(f"{prog}: the fitted profile is refused: {exc}{why}") from None
    report = result.report()
    report["aircraft"] = base.name
    if poor:
        report["warning"] = poor
    if args.out is not None:
        try:
            dump_airframe(airframe, args.out)
        except OSError as exc:
            raise UsageError(f"{prog}: cannot write {args.out}: {exc.strerror}") from None
        report["written"] = str(args.out)
    write_report(report, args.json, _format_fit)
    return 0


def _format_fit(r: dict[str, Any]) -> str:
    lines = [f"fit of {r['samples']} samples (starting from {r['aircraft']}):"]
    for name, c in r["coefficients"].items():
        if c["excited"]:
            lines.append(f"  {name:<22} {c['value']:.4g} +/- {c['std_error']:.2g}")
        else:
            lines.append(f"  {name:<22} {c['value']:.4g} kept: {c['why_not']}")
    res = r["rms_residual_n"]
    lines.append(
        f"  residuals (RMS): {res['drag_axis']:.3g} N along, {res['lift_axis']:.3g} N lift"
    )
    if "warning" in r:
        lines.append(f"warning: {r['warning']}")
    if "written" in r:
        lines.append(f"profile written to {r['written']}")
    return "\n".join(lines) + "\n"
