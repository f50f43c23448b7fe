"""MAVLink mission items <-> mission items (DESIGN 4).

Every file format here stores MAVLink commands (QGroundControl ``.plan``, ``QGC WPL``),
and the MAVLink mission protocol (MISSION_ITEM_INT) sends the same commands, so the
mapping lives once, in this module:

=====================  ===  ========================================================
command                id   parameters used
=====================  ===  ========================================================
NAV_WAYPOINT           16   p1 hold (s), p2 acceptance radius (m)
NAV_LOITER_UNLIM       17   p3 radius (m, sign = direction, positive = clockwise)
NAV_LOITER_TURNS       18   p1 turns, p2 heading required, p3 radius
NAV_LOITER_TIME        19   p1 time (s), p2 heading required, p3 radius
NAV_LOITER_TO_ALT      31   p1 heading required, p2 radius
DO_JUMP                177  p1 target, p2 repeat count (-1 = forever); last item only
=====================  ===  ========================================================

Frames: 3 (GLOBAL_RELATIVE_ALT) and 6 (its ``_INT`` twin) are altitudes above home;
0 (GLOBAL) and 5 (GLOBAL_INT) are altitudes above mean sea level. Anything else is
refused with its MAVLink name, so that a mission the planner cannot fly never loads.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from functools import cache

from pymavlink import mavutil

from ..errors import MissionError, Problem
from ..model import (
    AltitudeFrame,
    Home,
    Item,
    Loiter,
    LoiterExit,
    Mission,
    MissionSettings,
    Waypoint,
)
from ..validate import LIMITS, validate

__all__ = [
    "DO_JUMP",
    "FLOWN_COMMANDS",
    "FRAME_GLOBAL",
    "FRAME_GLOBAL_INT",
    "FRAME_GLOBAL_RELATIVE_ALT",
    "FRAME_GLOBAL_RELATIVE_ALT_INT",
    "FRAME_MISSION",
    "NAV_LOITER_TIME",
    "NAV_LOITER_TO_ALT",
    "NAV_LOITER_TURNS",
    "NAV_LOITER_UNLIM",
    "NAV_WAYPOINT",
    "MavMissionItem",
    "command_from_item",
    "command_name",
    "command_problem",
    "default_radii",
    "frame_name",
    "from_mav_items",
    "item_from_command",
    "to_mav_items",
]

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_LOITER_TO_ALT = 31
DO_JUMP = 177

FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6

_FRAMES_IN: dict[int, AltitudeFrame] = {
    FRAME_GLOBAL_RELATIVE_ALT: AltitudeFrame.RELATIVE,
    FRAME_GLOBAL_RELATIVE_ALT_INT: AltitudeFrame.RELATIVE,
    FRAME_GLOBAL: AltitudeFrame.AMSL,
    FRAME_GLOBAL_INT: AltitudeFrame.AMSL,
}
_FRAMES_OUT: dict[AltitudeFrame, int] = {
    AltitudeFrame.RELATIVE: FRAME_GLOBAL_RELATIVE_ALT,
    AltitudeFrame.AMSL: FRAME_GLOBAL,
}
_LOITER_COMMANDS: dict[int, LoiterExit] = {
    NAV_LOITER_UNLIM: LoiterExit.UNLIMITED,
    NAV_LOITER_TURNS: LoiterExit.TURNS,
    NAV_LOITER_TIME: LoiterExit.TIME,
    NAV_LOITER_TO_ALT: LoiterExit.ALTITUDE,
}
_EXIT_COMMANDS: dict[LoiterExit, int] = {exit_: cmd for cmd, exit_ in _LOITER_COMMANDS.items()}
#: The commands the planner flies; files keep any other (see formats/kept.py).
FLOWN_COMMANDS = frozenset({NAV_WAYPOINT, *_LOITER_COMMANDS})

Params = tuple[float, float, float, float]


@cache
def command_name(command: int) -> str:
    """MAVLink name of a command without the ``MAV_CMD_`` prefix, e.g. ``NAV_VTOL_TAKEOFF``."""
    entry = mavutil.mavlink.enums["MAV_CMD"].get(command)
    if entry is None:
        return "unknown command"
    return entry.name.removeprefix("MAV_CMD_")


@cache
def frame_name(frame: int) -> str:
    """MAVLink name of a frame, e.g. ``MAV_FRAME_GLOBAL_TERRAIN_ALT``."""
    entry = mavutil.mavlink.enums["MAV_FRAME"].get(frame)
    return "unknown frame" if entry is None else entry.name


def _g(value: float) -> str:
    """A parameter as short as it reads: 3, 2.5, nan."""
    return f"{value:g}"


def _given(value: float | None) -> float | None:
    """A parameter as a float, None when unset.

    QGroundControl writes NaN (JSON null) for a parameter it leaves to the autopilot.
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return float(value)


def _or(value: float | None, default: float) -> float:
    given = _given(value)
    return default if given is None else given


#: MAVLink's command field is a uint16: anything outside is no command at all.
MAX_COMMAND = 65535


def command_problem(index: int, command: int) -> Problem | None:
    """The refusal of a number no MAVLink command has (a typo, a corrupt file), or None.

    Kept items are commands this planner does not fly but an autopilot does; a number
    outside MAVLink's uint16 is neither, and keeping it would skip the item in flight
    (and no autopilot could take the file back).
    """
    if 0 <= command <= MAX_COMMAND:
        return None
    return Problem(
        index,
        "command",
        f"command {_g(float(command))} is not a MAVLink command (0 to {MAX_COMMAND})",
    )


def unsupported_command(index: int, command: int) -> Problem:
    """The refusal of a command the planner cannot fly (shared by every format)."""
    return Problem(
        index, "command", f"command {command} ({command_name(command)}) is not supported"
    )


def item_from_command(
    index: int,
    command: int,
    frame: int,
    params: Sequence[float | None],
    latitude_deg: float | None,
    longitude_deg: float | None,
    altitude_m: float | None,
) -> Item:
    """One mission item from a MAVLink navigation command.

    ``params`` are p1..p4 (None or NaN for unset); ``index`` is the item's 0-based
    position, used in error messages. DO_JUMP is not an item: the containers handle it.
    Raises :class:`MissionError` for an unsupported command or frame, or a missing
    coordinate.
    """
    if command != NAV_WAYPOINT and command not in _LOITER_COMMANDS:
        raise MissionError([unsupported_command(index, command)])
    kind = "waypoint" if command == NAV_WAYPOINT else "loiter"
    problems: list[Problem] = []
    if frame not in _FRAMES_IN:
        problems.append(
            Problem(
                index,
                "frame",
                f"frame {frame} ({frame_name(frame)}) is not supported; use 3 (altitude "
                "above home) or 0 (altitude above mean sea level)",
                kind,
            )
        )
    for value, name in (
        (latitude_deg, "latitude"),
        (longitude_deg, "longitude"),
        (altitude_m, "altitude"),
    ):
        if value is None:
            problems.append(Problem(index, name, f"{name} is missing", kind))
    if problems:
        raise MissionError(problems)
    # Narrowing only: a missing coordinate is one of the problems raised above.
    assert latitude_deg is not None and longitude_deg is not None and altitude_m is not None
    # p4 (yaw, xtrack location) has no meaning for the planner.
    p1, p2, p3, _yaw = (list(params) + [None] * 4)[:4]
    altitude_frame = _FRAMES_IN[frame]
    if command == NAV_WAYPOINT:
        return Waypoint(
            latitude_deg=float(latitude_deg),
            longitude_deg=float(longitude_deg),
            altitude_m=float(altitude_m),
            altitude_frame=altitude_frame,
            hold_s=_or(p1, 0.0),
            acceptance_radius_m=_or(p2, 0.0),
        )
    exit_ = _LOITER_COMMANDS[command]
    signed_radius = p2 if command == NAV_LOITER_TO_ALT else p3
    param = "param2" if command == NAV_LOITER_TO_ALT else "param3"
    radius = _given(signed_radius)
    if radius is None:
        raise MissionError(
            [Problem(index, "radius_m", f"the loiter radius ({param}) is not set", kind)]
        )
    if command == NAV_LOITER_TO_ALT:
        heading_required = _or(p1, 0.0) != 0.0
    elif command in (NAV_LOITER_TURNS, NAV_LOITER_TIME):
        heading_required = _or(p2, 0.0) != 0.0
    else:
        heading_required = False
    return Loiter(
        latitude_deg=float(latitude_deg),
        longitude_deg=float(longitude_deg),
        altitude_m=float(altitude_m),
        radius_m=abs(radius),
        # MAVLink: positive radius = clockwise; a zero radius is the autopilot's default,
        # made the planner's by default_radii once the mission's settings are known.
        clockwise=not radius < 0.0,
        exit=exit_,
        turns=_or(p1, 1.0) if exit_ is LoiterExit.TURNS else 1.0,
        time_s=_or(p1, 0.0) if exit_ is LoiterExit.TIME else 0.0,
        altitude_frame=altitude_frame,
        heading_required=heading_required,
    )


def command_from_item(item: Item) -> tuple[int, int, tuple[float, float, float, float | None]]:
    """``(command, frame, (p1, p2, p3, p4))`` for an item; p4 None means "not set" (yaw)."""
    frame = _FRAMES_OUT[AltitudeFrame(item.altitude_frame)]
    if isinstance(item, Waypoint):
        return NAV_WAYPOINT, frame, (item.hold_s, item.acceptance_radius_m, 0.0, None)
    signed_radius = item.radius_m if item.clockwise else -item.radius_m
    heading = 1.0 if item.heading_required else 0.0
    exit_ = LoiterExit(item.exit)
    command = _EXIT_COMMANDS[exit_]
    if exit_ is LoiterExit.UNLIMITED:
        return command, frame, (0.0, 0.0, signed_radius, None)
    if exit_ is LoiterExit.TURNS:
        return command, frame, (item.turns, heading, signed_radius, 0.0)
    if exit_ is LoiterExit.TIME:
        return command, frame, (item.time_s, heading, signed_radius, 0.0)
    return command, frame, (heading, signed_radius, 0.0, 0.0)


def jump_target_problem(index: int, target: object, valid: str) -> Problem:
    """The refusal of a DO_JUMP target that is not one of the mission's items."""
    return Problem(
        index, "param1", f"DO_JUMP target {target} is not one of the mission's items ({valid})"
    )


def jump_not_last_problem(index: int) -> Problem:
    """DO_JUMP anywhere but at the end cannot be planned (the planner loops whole legs)."""
    return Problem(
        index,
        "command",
        "command 177 (DO_JUMP) is only supported as the last item, as the loop back",
    )


def repeat_count(index: int, value: float | None) -> int:
    """DO_JUMP's repeat count (param2) as an integer; -1 (forever) when unset."""
    count = _given(value)
    if count is None:
        return -1
    if not math.isfinite(count) or count != int(count):
        raise MissionError(
            [Problem(index, "param2", f"DO_JUMP repeat count {value} is not a whole number")]
        )
    if not -1 <= count <= LIMITS.max_loop_repeat:
        # Named here, on the DO_JUMP and as written (1e+308, not its 309 digits).
        raise MissionError(
            [
                Problem(
                    index,
                    "param2",
                    f"DO_JUMP repeat count {_g(count)} must be -1 (forever) or a count in "
                    f"0..{LIMITS.max_loop_repeat}",
                )
            ]
        )
    return int(count)


@dataclass(frozen=True)
class MavMissionItem:
    """One MAVLink MISSION_ITEM_INT, as the mission protocol sends it.

    ``seq`` counts from 0 at the first mission item (PX4: home is not part of the
    mission). Coordinates are degrees times 1e7 as integers, as on the wire; ``z_alt_m``
    is in the frame's altitude reference.
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x_lat_e7: int
    y_lon_e7: int
    z_alt_m: float


def to_mav_items(mission: Mission) -> list[MavMissionItem]:
    """The mission as MAVLink mission items, with a final DO_JUMP when it loops."""
    out: list[MavMissionItem] = []
    for seq, item in enumerate(mission.items):
        command, frame, (p1, p2, p3, p4) = command_from_item(item)
        out.append(
            MavMissionItem(
                seq=seq,
                frame=frame,
                command=command,
                current=0,
                autocontinue=1,
                param1=float(p1),
                param2=float(p2),
                param3=float(p3),
                # Waypoint yaw is unused by a fixed-wing; 0 keeps the item comparable.
                param4=0.0 if p4 is None else float(p4),
                x_lat_e7=round(item.latitude_deg * 1e7),
                y_lon_e7=round(item.longitude_deg * 1e7),
                z_alt_m=float(item.altitude_m),
            )
        )
    loop_to = mission.settings.loop_to
    if loop_to is not None:
        out.append(
            MavMissionItem(
                seq=len(out),
                frame=FRAME_MISSION,
                command=DO_JUMP,
                current=0,
                autocontinue=1,
                param1=float(loop_to),
                param2=float(mission.settings.loop_repeat),
                param3=0.0,
                param4=0.0,
                x_lat_e7=0,
                y_lon_e7=0,
                z_alt_m=0.0,
            )
        )
    return out


def default_radii(items: Iterable[Item], settings: MissionSettings) -> tuple[Item, ...]:
    """The items with every loiter of radius 0 at the planner's own turn radius.

    Mission Planner and QGroundControl write 0 for "the autopilot's default" (PX4's
    NAV_LOITER_RAD): here that is the circle the planner gives a lone waypoint, 1 /
    kappa_max, or the bank limit's smallest where that is wider. Settings too broken to
    give one leave the 0 for validation to name.
    """
    try:
        radius_m = max(1.0 / settings.kappa_max, settings.min_loiter_radius_m)
    except (ArithmeticError, TypeError, ValueError):
        return tuple(items)
    if not math.isfinite(radius_m):
        return tuple(items)
    return tuple(
        replace(item, radius_m=radius_m)
        if isinstance(item, Loiter) and item.radius_m == 0.0
        else item
        for item in items
    )


def from_mav_items(
    items: Sequence[MavMissionItem],
    home: Home,
    settings: MissionSettings | None = None,
    name: str = "mission",
) -> Mission:
    """A validated mission from MAVLink mission items (as downloaded from a vehicle).

    A final DO_JUMP sets ``settings.loop_to`` and ``loop_repeat`` (its target is a
    ``seq``); otherwise the loop is cleared. Raises :class:`MissionError`.
    """
    settings = settings if settings is not None else MissionSettings()
    problems: list[Problem] = []
    ours: list[Item] = []
    loop_to: int | None = None
    loop_repeat = -1
    count = len(items)
    for index, mav in enumerate(items):
        if mav.seq != index:
            problems.append(
                Problem(index, "seq", f"seq {mav.seq} is out of order (expected {index})")
            )
            continue
        if mav.command == DO_JUMP:
            if index != count - 1:
                problems.append(jump_not_last_problem(index))
                continue
            target = mav.param1
            if not (math.isfinite(target) and target == int(target) and 0 <= target < index):
                valid = f"seq 0..{index - 1}" if index else "there are none"
                problems.append(jump_target_problem(index, _g(target), valid))
                continue
            try:
                loop_repeat = repeat_count(index, mav.param2)
            except MissionError as err:
                problems.extend(err.problems)
                continue
            loop_to = int(target)
            continue
        try:
            ours.append(
                item_from_command(
                    index,
                    mav.command,
                    mav.frame,
                    (mav.param1, mav.param2, mav.param3, mav.param4),
                    mav.x_lat_e7 / 1e7,
                    mav.y_lon_e7 / 1e7,
                    mav.z_alt_m,
                )
            )
        except MissionError as err:
            problems.extend(err.problems)
    if problems:
        raise MissionError(problems)
    settings = replace(settings, loop_to=loop_to, loop_repeat=loop_repeat)
    flown = default_radii(ours, settings)
    return validate(Mission(name=name, home=home, items=flown, settings=settings))
