"""Checks that a mission can be planned and flown (DESIGN 3 and 4).

:func:`validate` collects every problem before raising, so that the editor can mark all
offending items at once. Geometry is checked in the world frame W (local ENU around
home): Bernstein legs leave and join loiters at tangent points (paper Sec. V), so a
waypoint next to a loiter must lie outside its circle, and every leg between two loiters
needs at least one waypoint.
"""

from __future__ import annotations

import math
import numbers
import re
import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeGuard

import numpy as np

from gcs.core.geodesy import geodetic_from_enu

from .errors import MissionError, Problem
from .model import AltitudeFrame, Home, Loiter, LoiterExit, Mission, MissionSettings, Waypoint

__all__ = [
    "LIMITS",
    "MAX_ITEMS",
    "MIN_POINT_SPACING_M",
    "Limits",
    "MissionError",
    "Problem",
    "find_problems",
    "name_problems",
    "unprintable_character",
    "validate",
]

#: Consecutive points closer than this (horizontally) give a degenerate Bernstein segment.
MIN_POINT_SPACING_M = 1.0


@dataclass(frozen=True)
class Limits:
    """The bounds every mission is held to, whatever it came from (API, file, CLI).

    They are wide for a small fixed-wing aircraft and tight for the planner: each one
    bounds the work of planning a lap (its length, its pieces), so a mission that passes
    them plans in seconds, never hours (a 5,000 km leg or ``turns: 1e6`` once asked the
    planner for gigabytes). docs/server.md lists them.
    """

    max_items: int = 2000
    name_max_chars: int = 200
    #: Horizontal distance of any item from home: far beyond a small aircraft's radio range.
    max_distance_from_home_m: float = 100_000.0
    #: The estimated length of one lap (legs and loiters): 4 h at 14 m/s.
    max_lap_length_m: float = 200_000.0
    max_loiter_radius_m: float = 10_000.0
    max_loiter_turns: float = 100.0
    max_loiter_time_s: float = 3600.0
    max_hold_s: float = 3600.0
    max_acceptance_radius_m: float = 1000.0
    #: Airspeeds any small fixed-wing aircraft can cruise at (the airframe may narrow it).
    min_airspeed_m_s: float = 5.0
    max_airspeed_m_s: float = 60.0
    min_bank_deg: float = 1.0
    max_bank_deg: float = 75.0  # exclusive
    #: Smallest curvature bound: a 10 km turn radius.
    min_kappa_max: float = 1.0e-4
    degree_range: tuple[int, int] = (7, 15)
    min_replan_rate_hz: float = 0.5
    max_replan_rate_hz: float = 50.0
    #: Flight-path angle limits (``max_climb_deg``, ``max_descent_deg``), as an airframe
    #: profile's: below 0.5 deg a limit is no climb at all (it asks for 115 m of run per
    #: metre of height, and a near-zero one for absurd runs), above 30 deg it is a typo.
    min_path_angle_deg: float = 0.5
    max_path_angle_deg: float = 30.0
    max_loop_repeat: int = 10_000


#: The limits in force (one value: the API's models and docs read them from here).
LIMITS = Limits()
#: Largest mission accepted (QGroundControl and PX4 keep missions well below this).
MAX_ITEMS = LIMITS.max_items

#: An airframe's name, as profiles spell it (gcs.aircraft: it names a file). Whether
#: such an airframe exists is for who flies the mission to say (the mission layer knows
#: no airframes).
_AIRFRAME_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

# Ranges of the settings (exclusive/inclusive as the names say).
_MAX_AIRSPEED_M_S = LIMITS.max_airspeed_m_s
_MAX_BANK_DEG = LIMITS.max_bank_deg
_DEGREE_RANGE = LIMITS.degree_range
_MAX_REPLAN_RATE_HZ = LIMITS.max_replan_rate_hz
#: Largest join distance accepted (m).
_MAX_JOIN_DISTANCE_M = 1_000_000.0
#: Strongest wind a mission may be planned for (m/s): a gale, beyond any small
#: aircraft's cruise.
_MAX_PLAN_WIND_M_S = 30.0


def validate(mission: Mission) -> Mission:
    """Return ``mission`` unchanged if it can be flown, else raise :class:`MissionError`.

    The error carries every problem found (``err.problems``), not just the first.
    """
    problems = find_problems(mission)
    if problems:
        raise MissionError(problems)
    return mission


def find_problems(mission: Mission) -> list[Problem]:
    """Every problem :func:`validate` would report, in a stable order; empty when fine."""
    problems: list[Problem] = []
    if not isinstance(mission, Mission):
        return [Problem(None, "mission", f"expected a Mission, got {type(mission).__name__}")]
    problems.extend(name_problems(mission.name))
    checked = _check_settings(mission.settings, problems)
    settings_ok = checked.curvature
    home_ok = _check_home(mission.home, problems)
    usable = _check_items(mission, settings_ok, problems)
    _check_loop(mission, problems)
    if home_ok and any(usable):
        _check_geometry(mission, usable, checked, problems)
        if settings_ok and all(usable) and not problems:
            # Only for a mission otherwise fine: one bad item would be counted twice.
            _check_lap_length(mission, problems)
    # A two-item loop flies the same pair of items twice (there and back): report once.
    return list(dict.fromkeys(problems))


# --- numbers ---------------------------------------------------------------------------


def _is_number(value: object) -> TypeGuard[float]:
    # A real number of any kind (int, float, a numpy scalar) is a float to the checks.
    # bool is an int in Python, but True as an altitude is a bug, not a number.
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: object) -> TypeGuard[int]:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _m(value: float) -> str:
    """Metres, speeds and similar to one decimal: 30.0, 35.2."""
    return f"{value:.1f}"


def _g(value: float) -> str:
    """A number as short as it can be read: 35, 0.05, 1e-05."""
    return f"{value:g}"


def _bare(field: str) -> str:
    """``settings.kappa_max`` -> ``kappa_max``: the message already says where."""
    return field.rsplit(".", 1)[-1]


#: Largest item altitude accepted (m, relative or AMSL).
MAX_ALTITUDE_M = 10_000.0


def _number(
    value: object,
    item: int | None,
    field: str,
    problems: list[Problem],
    kind: str | None = None,
) -> TypeGuard[float]:
    """Check that ``value`` is a finite real number; report and return False if not."""
    name = _bare(field)
    if not _is_number(value):
        problems.append(
            Problem(item, field, f"{name} must be a number, not {type(value).__name__}", kind)
        )
        return False
    if not math.isfinite(float(value)):
        problems.append(Problem(item, field, f"{name} is {value}, not a finite number", kind))
        return False
    return True


def _range(
    value: float,
    ok: Callable[[float], bool],
    expected: str,
    item: int | None,
    field: str,
    problems: list[Problem],
    unit: str = "",
    kind: str | None = None,
) -> bool:
    if ok(value):
        return True
    shown = f"{_g(value)} {unit}".rstrip()
    problems.append(Problem(item, field, f"{_bare(field)} {shown} is outside {expected}", kind))
    return False


# --- name, settings and home -----------------------------------------------------------


def name_problems(name: object) -> list[Problem]:
    """What is wrong with a name the ground station shows (a mission's, a name given
    beside one as import's ``name``, a campaign's), by the rule every mission's is held
    to: at most
    :attr:`Limits.name_max_chars` characters an operator can read."""
    if not isinstance(name, str):
        return [Problem(None, "name", "the mission name must be text")]
    problems: list[Problem] = []
    if len(name) > LIMITS.name_max_chars:
        problems.append(
            Problem(
                None,
                "name",
                f"the name has {len(name)} characters, more than {LIMITS.name_max_chars}",
            )
        )
    bad = unprintable_character(name)
    if bad is not None:
        problems.append(Problem(None, "name", f"the name holds the unprintable character {bad}"))
    return problems


def unprintable_character(text: str) -> str | None:
    """The first character of ``text`` an operator cannot read, as ``U+202E
    (RIGHT-TO-LEFT OVERRIDE)``; None when there is none.

    Control, format (the right-to-left override) and private-use characters would make
    a list show one thing and hold another.
    """
    bad = next((c for c in text if not c.isprintable() and c != " "), None)
    if bad is None:
        return None
    return f"U+{ord(bad):04X} ({unicodedata.name(bad, 'unnamed')})"


@dataclass(frozen=True)
class _SettingsChecked:
    """Which checks of the items the settings are good enough for."""

    #: The curvature limits can be computed (airspeed, bank limit, plan wind).
    curvature: bool
    #: ``max_climb_deg`` and ``max_descent_deg`` are in range: legs can be held to them.
    path_angles: bool


def _check_settings(settings: MissionSettings, problems: list[Problem]) -> _SettingsChecked:
    """Check the settings; what they are good enough to check the items against."""
    if not isinstance(settings, MissionSettings):
        problems.append(Problem(None, "settings", "settings must be MissionSettings"))
        return _SettingsChecked(curvature=False, path_angles=False)

    def setting(name: str) -> str:
        return f"settings.{name}"

    airspeed_ok = _number(
        settings.cruise_airspeed_m_s, None, setting("cruise_airspeed_m_s"), problems
    ) and _range(
        settings.cruise_airspeed_m_s,
        lambda v: LIMITS.min_airspeed_m_s <= v <= _MAX_AIRSPEED_M_S,
        f"[{_g(LIMITS.min_airspeed_m_s)}, {_g(_MAX_AIRSPEED_M_S)}] m/s",
        None,
        setting("cruise_airspeed_m_s"),
        problems,
        "m/s",
    )
    bank_ok = _number(
        settings.bank_limit_deg, None, setting("bank_limit_deg"), problems
    ) and _range(
        settings.bank_limit_deg,
        lambda v: LIMITS.min_bank_deg <= v < _MAX_BANK_DEG,
        f"[{_g(LIMITS.min_bank_deg)}, {_g(_MAX_BANK_DEG)}) deg",
        None,
        setting("bank_limit_deg"),
        problems,
        "deg",
    )
    wind_ok = _number(settings.plan_wind_m_s, None, setting("plan_wind_m_s"), problems) and _range(
        settings.plan_wind_m_s,
        lambda v: 0.0 <= v <= _MAX_PLAN_WIND_M_S,
        f"[0, {_g(_MAX_PLAN_WIND_M_S)}] m/s",
        None,
        setting("plan_wind_m_s"),
        problems,
        "m/s",
    )
    if wind_ok and airspeed_ok and settings.plan_wind_m_s >= settings.cruise_airspeed_m_s:
        # Upwind, the ground speed is the airspeed less the wind: none, or backwards.
        wind_ok = False
        problems.append(
            Problem(
                None,
                setting("plan_wind_m_s"),
                f"plan_wind_m_s {_g(settings.plan_wind_m_s)} m/s is not below the cruise "
                f"airspeed {_g(settings.cruise_airspeed_m_s)} m/s: upwind the aircraft "
                "would make no headway, so no turn radius flies the mission in that wind",
            )
        )
    if _number(settings.kappa_max, None, setting("kappa_max"), problems):
        if settings.kappa_max < LIMITS.min_kappa_max:
            problems.append(
                Problem(
                    None,
                    setting("kappa_max"),
                    f"kappa_max {_g(settings.kappa_max)} must be at least "
                    f"{_g(LIMITS.min_kappa_max)} (it is a curvature bound in 1/m: "
                    f"{_g(1 / LIMITS.min_kappa_max)} m is the widest turn)",
                )
            )
        elif airspeed_ok and bank_ok and wind_ok and settings.kappa_max > settings.kappa_bank:
            problems.append(
                Problem(
                    None,
                    setting("kappa_max"),
                    f"kappa_max {_g(settings.kappa_max)} is above "
                    f"{settings.kappa_bank:.4f}, the curvature the "
                    f"{_g(settings.bank_limit_deg)} deg bank limit allows at "
                    f"{_m(settings.cruise_airspeed_m_s)} m/s{settings.wind_note}: lower it "
                    f"({settings.fitted_kappa_max():.4f} keeps the default's margin to the "
                    "bank limit)",
                )
            )
    if not _is_int(settings.degree):
        problems.append(
            Problem(
                None,
                setting("degree"),
                f"degree must be an integer, not {type(settings.degree).__name__}",
            )
        )
    else:
        lo, hi = _DEGREE_RANGE
        _range(
            settings.degree,
            lambda v: lo <= v <= hi,
            f"[{lo}, {hi}] (the planner needs degree >= 7 for C3 legs)",
            None,
            setting("degree"),
            problems,
        )
    if _number(settings.replan_rate_hz, None, setting("replan_rate_hz"), problems):
        _range(
            settings.replan_rate_hz,
            lambda v: LIMITS.min_replan_rate_hz <= v <= _MAX_REPLAN_RATE_HZ,
            f"[{_g(LIMITS.min_replan_rate_hz)}, {_g(_MAX_REPLAN_RATE_HZ)}] Hz",
            None,
            setting("replan_rate_hz"),
            problems,
            "Hz",
        )
    path_angles_ok = True
    for name in ("max_climb_deg", "max_descent_deg"):
        value = getattr(settings, name)
        # A leg is only held to a limit in range: 0 divided the distance a climb needs
        # by tan(0), a limit of 1e-300 deg asked for 1e302 m.
        path_angles_ok &= _number(value, None, setting(name), problems) and _range(
            value,
            lambda v: LIMITS.min_path_angle_deg <= v <= LIMITS.max_path_angle_deg,
            f"[{_g(LIMITS.min_path_angle_deg)}, {_g(LIMITS.max_path_angle_deg)}] deg",
            None,
            setting(name),
            problems,
            "deg",
        )
    if _number(settings.max_join_distance_m, None, setting("max_join_distance_m"), problems):
        _range(
            settings.max_join_distance_m,
            lambda v: 0.0 < v <= _MAX_JOIN_DISTANCE_M,
            f"(0, {_g(_MAX_JOIN_DISTANCE_M)}] m",
            None,
            setting("max_join_distance_m"),
            problems,
            "m",
        )
    airframe = settings.airframe
    if airframe is not None and not (
        isinstance(airframe, str) and _AIRFRAME_NAME_RE.match(airframe)
    ):
        problems.append(
            Problem(
                None,
                setting("airframe"),
                f"airframe {airframe!r} is not an airframe's name (1 to 64 letters, digits, "
                "'_', '-' or '.', starting with a letter or digit)",
            )
        )
    if not _is_int(settings.loop_repeat):
        problems.append(
            Problem(
                None,
                setting("loop_repeat"),
                f"loop_repeat must be an integer, not {type(settings.loop_repeat).__name__}",
            )
        )
    elif not -1 <= settings.loop_repeat <= LIMITS.max_loop_repeat:
        problems.append(
            Problem(
                None,
                setting("loop_repeat"),
                f"loop_repeat {settings.loop_repeat} must be -1 (forever) or a count in "
                f"0..{LIMITS.max_loop_repeat}",
            )
        )
    return _SettingsChecked(
        curvature=airspeed_ok and bank_ok and wind_ok, path_angles=path_angles_ok
    )


def _check_home(home: Home, problems: list[Problem]) -> bool:
    if not isinstance(home, Home):
        problems.append(Problem(None, "home", "home must be a Home"))
        return False
    ok = _check_lat_lon(home.latitude_deg, home.longitude_deg, None, problems, prefix="home.")
    if _number(home.altitude_amsl_m, None, "home.altitude_amsl_m", problems):
        ok &= _range(
            float(home.altitude_amsl_m),
            lambda a: -500.0 <= a <= 9000.0,
            "[-500, 9000] m",
            None,
            "home.altitude_amsl_m",
            problems,
            "m",
        )
    else:
        ok = False
    return ok


def _check_lat_lon(
    lat: object,
    lon: object,
    item: int | None,
    problems: list[Problem],
    prefix: str = "",
    kind: str | None = None,
) -> bool:
    ok = True
    if _number(lat, item, f"{prefix}latitude_deg", problems, kind):
        ok &= _range(
            lat,
            lambda v: -90.0 <= v <= 90.0,
            "[-90, 90] deg",
            item,
            f"{prefix}latitude_deg",
            problems,
            "deg",
            kind,
        )
    else:
        ok = False
    if _number(lon, item, f"{prefix}longitude_deg", problems, kind):
        ok &= _range(
            lon,
            lambda v: -180.0 <= v <= 180.0,
            "[-180, 180] deg",
            item,
            f"{prefix}longitude_deg",
            problems,
            "deg",
            kind,
        )
    else:
        ok = False
    return ok


# --- items -----------------------------------------------------------------------------


def _check_items(mission: Mission, settings_ok: bool, problems: list[Problem]) -> list[bool]:
    """Check each item on its own; per item, whether its position can go into ENU."""
    items = mission.items
    usable: list[bool] = []
    if len(items) == 0:
        problems.append(Problem(None, "items", "the mission has no items"))
        return usable
    if len(items) > MAX_ITEMS:
        problems.append(
            Problem(None, "items", f"the mission has {len(items)} items, more than {MAX_ITEMS}")
        )
    for index, item in enumerate(items):
        positions_ok = True
        if not isinstance(item, Waypoint | Loiter):
            problems.append(
                Problem(
                    index,
                    "kind",
                    f"expected a waypoint or a loiter, got {type(item).__name__}",
                )
            )
            usable.append(False)
            continue
        kind = item.kind
        positions_ok &= _check_lat_lon(
            item.latitude_deg, item.longitude_deg, index, problems, kind=kind
        )
        if _number(item.altitude_m, index, "altitude_m", problems, kind):
            # Far beyond any small aircraft's ceiling: a typo, and it would break the maths.
            positions_ok &= _range(
                float(item.altitude_m),
                lambda a: -1000.0 <= a <= MAX_ALTITUDE_M,
                f"[-1000, {MAX_ALTITUDE_M:g}] m",
                index,
                "altitude_m",
                problems,
                "m",
                kind,
            )
        else:
            positions_ok = False
        if not isinstance(item.altitude_frame, AltitudeFrame):
            problems.append(
                Problem(
                    index,
                    "altitude_frame",
                    f"altitude_frame {item.altitude_frame!r} is not one of "
                    + ", ".join(frame.value for frame in AltitudeFrame),
                    kind,
                )
            )
            positions_ok = False
        if isinstance(item, Waypoint):
            _check_waypoint(index, item, problems)
        else:
            _check_loiter(index, item, mission.settings, settings_ok, problems)
        usable.append(bool(positions_ok))
    return usable


def _check_at_most(
    value: object,
    limit: float,
    index: int,
    field: str,
    unit: str,
    problems: list[Problem],
    kind: str,
) -> None:
    """Non-negative and at most ``limit``; one problem for either."""
    if not _number(value, index, field, problems, kind):
        return
    shown = f"{_g(value)} {unit}".rstrip()
    if value < 0:
        problems.append(Problem(index, field, f"{field} {shown} must not be negative", kind))
    elif value > limit:
        most = f"{_g(limit)} {unit}".rstrip()
        problems.append(Problem(index, field, f"{field} {shown} is above the limit {most}", kind))


def _check_waypoint(index: int, item: Waypoint, problems: list[Problem]) -> None:
    _check_at_most(item.hold_s, LIMITS.max_hold_s, index, "hold_s", "s", problems, item.kind)
    _check_at_most(
        item.acceptance_radius_m,
        LIMITS.max_acceptance_radius_m,
        index,
        "acceptance_radius_m",
        "m",
        problems,
        item.kind,
    )


def _check_loiter(
    index: int,
    item: Loiter,
    settings: MissionSettings,
    settings_ok: bool,
    problems: list[Problem],
) -> None:
    kind = item.kind
    if _number(item.radius_m, index, "radius_m", problems, kind):
        if item.radius_m <= 0.0:
            problems.append(
                Problem(
                    index,
                    "radius_m",
                    f"radius_m {_g(item.radius_m)} m must be above 0 (the direction is "
                    "'clockwise', not the sign)",
                    kind,
                )
            )
        elif item.radius_m > LIMITS.max_loiter_radius_m:
            problems.append(
                Problem(
                    index,
                    "radius_m",
                    f"radius_m {_g(item.radius_m)} m is above the limit "
                    f"{_g(LIMITS.max_loiter_radius_m)} m",
                    kind,
                )
            )
        elif settings_ok and item.radius_m < settings.min_loiter_radius_m:
            problems.append(
                Problem(
                    index,
                    "radius_m",
                    f"radius_m {_m(item.radius_m)} m is below the smallest radius "
                    f"{_m(settings.min_loiter_radius_m)} m the "
                    f"{_g(settings.bank_limit_deg)} deg bank limit allows at "
                    f"{_m(settings.cruise_airspeed_m_s)} m/s{settings.wind_note}",
                    kind,
                )
            )
    if not isinstance(item.clockwise, bool):
        problems.append(Problem(index, "clockwise", "clockwise must be true or false", kind))
    if not isinstance(item.heading_required, bool):
        problems.append(
            Problem(index, "heading_required", "heading_required must be true or false", kind)
        )
    if not isinstance(item.exit, LoiterExit):
        problems.append(
            Problem(
                index,
                "exit",
                f"exit {item.exit!r} is not one of "
                + ", ".join(exit_.value for exit_ in LoiterExit),
                kind,
            )
        )
    _check_at_most(item.turns, LIMITS.max_loiter_turns, index, "turns", "", problems, kind)
    _check_at_most(item.time_s, LIMITS.max_loiter_time_s, index, "time_s", "s", problems, kind)


# --- loop and geometry -----------------------------------------------------------------


def _loop_index(mission: Mission) -> int | None:
    """``loop_to`` when it is a usable index, else None (reported by _check_loop)."""
    loop_to = getattr(mission.settings, "loop_to", None)
    if _is_int(loop_to) and 0 <= loop_to < len(mission.items):
        return int(loop_to)
    return None


def _check_loop(mission: Mission, problems: list[Problem]) -> None:
    if not isinstance(mission.settings, MissionSettings):
        return
    loop_to = mission.settings.loop_to
    if loop_to is None:
        return
    count = len(mission.items)
    if not _is_int(loop_to):
        problems.append(
            Problem(
                None,
                "settings.loop_to",
                f"loop_to must be an item index, not {type(loop_to).__name__}",
            )
        )
        return
    if not 0 <= loop_to < count:
        valid = f"0..{count - 1}" if count else "none: the mission is empty"
        problems.append(
            Problem(
                None,
                "settings.loop_to",
                f"loop_to {loop_to} is not an item index (valid: {valid})",
            )
        )
        return
    if not any(isinstance(item, Loiter) for item in mission.items[loop_to:]):
        problems.append(
            Problem(
                None,
                "settings.loop_to",
                f"a loop must contain at least one loiter (items {loop_to}..{count - 1} have none)",
            )
        )


def _enu_positions(mission: Mission, usable: list[bool]) -> np.ndarray:
    """East, north, up (m) of the usable items; NaN rows for the others."""
    enu_m = np.full((len(mission.items), 3), np.nan)
    indices = [index for index, ok in enumerate(usable) if ok]
    if indices:
        usable_mission = mission.with_items(mission.items[index] for index in indices)
        enu_m[indices] = usable_mission.enu_positions()
    return enu_m


def _check_gradient(
    settings: MissionSettings,
    rise_m: float,
    run_m: float,
    at: int,
    other: int,
    wrap: bool,
    kind: str,
    problems: list[Problem],
) -> None:
    """A climb or descent steeper than the limit between two consecutive items.

    The leg between them cannot be flatter than its straight line (it starts and ends
    at their altitudes, and the planner does not lengthen a leg to gain height), so a
    straight line steeper than ``max_climb_deg`` or ``max_descent_deg`` is refused here,
    with the distance it would need. Closer to the limit, the planner's climb rows shape
    the leg and its report says whether it fits.
    """
    if rise_m == 0.0:
        return  # level: neither a climb nor a descent, whatever the limits
    climbing = rise_m > 0.0
    limit_deg = settings.max_climb_deg if climbing else settings.max_descent_deg
    angle_deg = math.degrees(math.atan2(abs(rise_m), run_m))
    if angle_deg <= limit_deg:
        return
    needed_m = abs(rise_m) / math.tan(math.radians(limit_deg))
    verb, name = ("climbs", "max_climb_deg") if climbing else ("descends", "max_descent_deg")
    leg = f"the loop's leg back to item {other} {verb}" if wrap else f"{verb}"
    where = "" if wrap else f" from item {other}"
    problems.append(
        Problem(
            at,
            "altitude_m",
            f"{leg} {_m(abs(rise_m))} m over {_m(run_m)} m{where}: {angle_deg:.1f} deg, "
            f"steeper than {name} {_g(limit_deg)} deg; at that angle it needs "
            f"{needed_m:.0f} m (move the item farther, change its altitude, or spread the "
            "climb over more waypoints)",
            kind,
        )
    )


def _check_geometry(
    mission: Mission, usable: list[bool], checked: _SettingsChecked, problems: list[Problem]
) -> None:
    """Spacing, tangent existence and waypoint-free legs, in flight order.

    Pairs with an item whose position is already reported as broken are skipped, so
    that one bad number does not hide the geometry problems elsewhere.
    """
    items = mission.items
    enu_m = _enu_positions(mission, usable)
    xy_m = enu_m[:, :2]
    for index, ok in enumerate(usable):
        from_home_m = float(np.hypot(*xy_m[index])) if ok else 0.0
        if from_home_m > LIMITS.max_distance_from_home_m:
            usable[index] = False  # its legs would be absurd: not checked further
            problems.append(
                Problem(
                    index,
                    "position",
                    f"is {from_home_m / 1000:.1f} km from home, beyond the limit "
                    f"{LIMITS.max_distance_from_home_m / 1000:g} km",
                    items[index].kind,
                )
            )
    for index, item in enumerate(items):
        if usable[index] and isinstance(item, Loiter):
            _check_loiter_level(mission, index, item, enu_m[index], problems)
    last = len(items) - 1
    loop_to = _loop_index(mission)
    pairs = [(i, i + 1) for i in range(last)]
    if loop_to is not None and loop_to < last:
        pairs.append((last, loop_to))
    for i, j in pairs:
        if not (usable[i] and usable[j]):
            continue
        wrap = j < i
        # The problem belongs to the later item in flight order; across the wrap that
        # is the last item (the one the jump leaves from), so indices read naturally.
        at, other = (i, j) if wrap else (j, i)
        via = " it loops back to" if wrap else ""
        a, b = items[i], items[j]
        distance_m = float(np.hypot(*(xy_m[j] - xy_m[i])))
        if distance_m < MIN_POINT_SPACING_M:
            problems.append(
                Problem(
                    at,
                    "position",
                    f"is {distance_m:.2f} m from item {other}{via}; consecutive points must "
                    f"be at least {_g(MIN_POINT_SPACING_M)} m apart",
                    items[at].kind,
                )
            )
            continue
        if isinstance(a, Loiter) and isinstance(b, Loiter):
            problems.append(
                Problem(
                    at,
                    "kind",
                    f"loiter follows loiter {other}{via} with no waypoint between them; "
                    "a leg needs at least one waypoint",
                    "loiter",
                )
            )
            continue
        # Horizontal run of the leg between them: the chord, or from a loiter the
        # tangent from the waypoint to its circle.
        run_m = distance_m
        tangent_ok = True
        for point, circle, point_index, circle_index in ((a, b, i, j), (b, a, j, i)):
            if not (isinstance(point, Waypoint) and isinstance(circle, Loiter)):
                continue
            radius_m = circle.radius_m
            if not (_is_number(radius_m) and 0 < radius_m <= LIMITS.max_loiter_radius_m):
                tangent_ok = False  # a radius out of range is reported as it is
                continue
            centre_m = float(np.hypot(*(xy_m[point_index] - xy_m[circle_index])))
            if centre_m <= radius_m:
                tangent_ok = False
                problems.append(
                    Problem(
                        point_index,
                        "position",
                        f"is {_m(centre_m)} m from the centre of loiter {circle_index}, "
                        f"inside its {_m(radius_m)} m circle: no tangent leg can join them",
                        "waypoint",
                    )
                )
            else:
                run_m = math.sqrt(centre_m**2 - radius_m**2)
        if tangent_ok and checked.path_angles:
            # Climb goes from item i to item j in flight order, whichever is named. It is
            # the difference of their altitudes, not of their ENU heights: those drop
            # with the Earth's curvature away from home (mm at 300 m), so a level leg
            # read as a climb or a descent of a few mm.
            _check_gradient(
                mission.settings,
                mission.altitude_amsl_m(b) - mission.altitude_amsl_m(a),
                run_m,
                at,
                other,
                wrap,
                items[at].kind,
                problems,
            )


#: Farthest (m) a loiter's circle may be from its altitude, either way: PX4's altitude
#: acceptance radius for a fixed-wing (NAV_FW_ALT_RAD, 10 m by default).
MAX_LOITER_LEVEL_ERROR_M = 10.0


def _check_loiter_level(
    mission: Mission, index: int, item: Loiter, centre_enu_m: np.ndarray, problems: list[Problem]
) -> None:
    """A loiter's circle, flown level in the world frame (the planner's: a plane tangent
    at home), departs from its altitude where the Earth curves away under that plane by
    about ``(r^2 +- 2 r d) / 2 R`` (``d`` its centre's distance from home): 0.1 m for a
    45 m loiter 20 km out, 31 m below and 47 m above for a 10 km one 25 km out, which
    would fly through what the operator set it above. Refused past
    ``MAX_LOITER_LEVEL_ERROR_M``, with the figures."""
    radius_m = item.radius_m
    if not (_is_number(radius_m) and 0 < radius_m <= LIMITS.max_loiter_radius_m):
        return  # reported as it is
    theta = np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False)
    e = centre_enu_m[0] + radius_m * np.cos(theta)
    n = centre_enu_m[1] + radius_m * np.sin(theta)
    _, _, h = geodetic_from_enu(mission.home, e, n, np.full_like(e, centre_enu_m[2]))
    error_m = np.asarray(h, dtype=float) - mission.altitude_amsl_m(item)
    below_m, above_m = -float(error_m.min()), float(error_m.max())
    if max(below_m, above_m) <= MAX_LOITER_LEVEL_ERROR_M:
        return
    from_home_km = float(np.hypot(centre_enu_m[0], centre_enu_m[1])) / 1000.0
    problems.append(
        Problem(
            index,
            "radius_m",
            f"its {_m(radius_m)} m circle {from_home_km:.1f} km from home is flown level in "
            "home's horizontal plane, which the Earth curves away under: it would pass "
            f"{max(below_m, 0.0):.0f} m below its altitude and {max(above_m, 0.0):.0f} m "
            f"above it, more than {_g(MAX_LOITER_LEVEL_ERROR_M)} m; make it smaller or "
            "move it nearer home",
            "loiter",
        )
    )


def _check_lap_length(mission: Mission, problems: list[Problem]) -> None:
    """One lap's length, estimated from straight legs and the loiters' arcs, is bounded:
    the planner's work and the reference's size grow with it.

    Straight lines between points underestimate a Bernstein leg by little (the legs are
    smooth and the points far apart compared with a turn), which is enough for a bound.
    """
    items = mission.items
    xyz_m = mission.enu_positions()
    speed_m_s = mission.settings.cruise_airspeed_m_s
    order = list(range(len(items)))
    loop_to = _loop_index(mission)
    if loop_to is not None:
        order.append(loop_to)
    length_m = float(np.sum(np.linalg.norm(np.diff(xyz_m[order], axis=0), axis=1)))
    for item in items:
        if isinstance(item, Loiter):
            circle_m = 2.0 * math.pi * float(item.radius_m)
            if item.exit is LoiterExit.TURNS:
                length_m += circle_m * float(item.turns)
            elif item.exit is LoiterExit.TIME:
                length_m += speed_m_s * float(item.time_s)
            else:
                length_m += circle_m
    if length_m > LIMITS.max_lap_length_m:
        problems.append(
            Problem(
                None,
                "items",
                f"one lap is about {length_m / 1000:.0f} km long (legs and loiters), beyond "
                f"the limit {LIMITS.max_lap_length_m / 1000:g} km",
            )
        )
