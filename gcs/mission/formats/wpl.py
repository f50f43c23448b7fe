"""Plain-text ``QGC WPL 110`` waypoint files (Mission Planner, QGroundControl, MAVProxy).

After the header line ``QGC WPL 110``, one tab-separated line per MAVLink item::

    index  current  frame  command  p1  p2  p3  p4  latitude  longitude  altitude  autocontinue

By convention line index 0 is home (current 1, altitude AMSL); mission item ``i`` is line
index ``i + 1``, and a DO_JUMP's p1 is a line index. The format carries no planner
settings: a loaded mission gets the settings passed in (the defaults unless given), and
its loop from a final DO_JUMP. Numbers are written at full precision (shortest text that
reads back to the same float), so a round trip is exact.

Lines with a command the planner does not fly (take-off, land, RTL, DO_CHANGE_SPEED, ...)
are kept (``Mission.kept``, formats/kept.py) and written back in their places; a DO_JUMP
target is a line index, so flown items are told from kept ones when it is read.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..errors import MissionError, Problem
from ..model import Home, Item, Kept, KeptItem, Mission, MissionSettings
from ..validate import validate
from ._json import MAX_WHOLE
from .kept import interleave, kept_item, simple_item, wpl_fields
from .mav import (
    DO_JUMP,
    FLOWN_COMMANDS,
    FRAME_GLOBAL,
    FRAME_MISSION,
    NAV_WAYPOINT,
    command_from_item,
    command_problem,
    default_radii,
    item_from_command,
    jump_not_last_problem,
    jump_target_problem,
    repeat_count,
)

__all__ = ["WPL_HEADER", "dumps_wpl", "loads_wpl", "mission_from_wpl"]

WPL_HEADER = "QGC WPL 110"
_COLUMNS = (
    "index",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "latitude",
    "longitude",
    "altitude",
    "autocontinue",
)
_INTEGER_COLUMNS = frozenset({0, 1, 2, 3, 11})


def _number_text(value: float) -> str:
    """Full precision: ``repr`` is the shortest text that reads back to the same float."""
    return repr(float(value))


def dumps_wpl(mission: Mission) -> str:
    """The mission as ``QGC WPL 110`` text (home on line index 0, DO_JUMP for the loop)."""
    home = mission.home
    rows: list[list[str]] = [
        [
            "0",
            "1",
            str(FRAME_GLOBAL),
            str(NAV_WAYPOINT),
            *(["0.0"] * 4),
            _number_text(home.latitude_deg),
            _number_text(home.longitude_deg),
            _number_text(home.altitude_amsl_m),
            "1",
        ]
    ]
    line_of: dict[int, int] = {}  # flown item index -> its line index
    for entry in interleave(len(mission.items), mission.kept):
        if isinstance(entry, KeptItem):
            fields = wpl_fields(entry)
            if fields is None:  # a .plan ComplexItem: this format has no way to hold it
                continue
            command, frame, values, auto = fields
            rows.append(
                [
                    str(len(rows)),
                    "0",
                    str(frame),
                    str(command),
                    *(_number_text(v) for v in values),
                    "1" if auto else "0",
                ]
            )
            continue
        index, item = entry, mission.items[entry]
        command, frame, params = command_from_item(item)
        line_of[index] = len(rows)
        rows.append(
            [
                str(len(rows)),
                "0",
                str(frame),
                str(command),
                # Unset yaw is written 0: many tools cannot read "nan".
                *(_number_text(0.0 if p is None else p) for p in params),
                _number_text(item.latitude_deg),
                _number_text(item.longitude_deg),
                _number_text(item.altitude_m),
                "1",
            ]
        )
    settings = mission.settings
    if settings.loop_to is not None:
        rows.append(
            [
                str(len(rows)),
                "0",
                str(FRAME_MISSION),
                str(DO_JUMP),
                _number_text(line_of[settings.loop_to]),
                _number_text(settings.loop_repeat),
                *(["0.0"] * 5),
                "1",
            ]
        )
    return "\n".join([WPL_HEADER, *("\t".join(row) for row in rows)]) + "\n"


def loads_wpl(
    text: str, name: str | None = None, settings: MissionSettings | None = None
) -> Mission:
    """A validated mission from ``QGC WPL 110`` text."""
    return validate(mission_from_wpl(text, name, settings))


def _parse_row(line_number: int, line: str, item: int | None) -> list[float]:
    """The 12 columns of one line as numbers (integers checked), or a MissionError."""
    columns = line.split()  # tabs by the format; spaces too, as some tools write them
    if len(columns) != len(_COLUMNS):
        raise MissionError(
            [
                Problem(
                    item,
                    "line",
                    f"line {line_number} has {len(columns)} columns, expected "
                    f"{len(_COLUMNS)} (index, current, frame, command, p1..p4, latitude, "
                    "longitude, altitude, autocontinue)",
                )
            ]
        )
    values: list[float] = []
    for position, text in enumerate(columns):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
            valid = False
        else:
            valid = not (position in _INTEGER_COLUMNS and not value.is_integer())
        if not valid:
            what = "an integer" if position in _INTEGER_COLUMNS else "a number"
            raise MissionError(
                [
                    Problem(
                        item,
                        _COLUMNS[position],
                        f"line {line_number}: {_COLUMNS[position]} {text!r} is not {what}",
                    )
                ]
            )
        if position in _INTEGER_COLUMNS and abs(value) > MAX_WHOLE:
            # No index, frame or command is this large; its message would be 309 digits.
            raise MissionError(
                [
                    Problem(
                        item,
                        _COLUMNS[position],
                        f"line {line_number}: {_COLUMNS[position]} {text!r} is out of range "
                        f"(an integer up to {MAX_WHOLE} either way)",
                    )
                ]
            )
        values.append(value)
    return values


def mission_from_wpl(
    text: str, name: str | None = None, settings: MissionSettings | None = None
) -> Mission:
    """A mission (not yet validated) from ``QGC WPL 110`` text."""
    lines = [(number, line.strip()) for number, line in enumerate(text.splitlines(), start=1)]
    lines = [(number, line) for number, line in lines if line]
    if not lines:
        raise MissionError.single(None, "file", f"the file is empty, expected '{WPL_HEADER}'")
    header = lines[0][1].lstrip("\ufeff")
    if header != WPL_HEADER:
        raise MissionError.single(
            None, "file", f"the first line is {header[:40]!r}, expected '{WPL_HEADER}'"
        )
    rows = lines[1:]
    if not rows:
        raise MissionError.single(
            None, "home", "no home line: the first line after the header is home"
        )
    home_line, home_text = rows[0]
    home_values = _parse_row(home_line, home_text, None)
    home = Home(home_values[8], home_values[9], home_values[10])
    problems: list[Problem] = []
    items: list[Item] = []
    kept: list[KeptItem] = []
    item_of_line: dict[int, int] = {}  # line index -> flown item index
    loop: tuple[int, int] | None = None
    for row_index, (line_number, line) in enumerate(rows[1:], start=1):
        item_index = row_index - 1
        try:
            values = _parse_row(line_number, line, item_index)
            index, _current, frame, command = (int(v) for v in values[:4])
            if index != row_index:
                raise MissionError(
                    [
                        Problem(
                            item_index,
                            "index",
                            f"line {line_number}: index {index} is out of order "
                            f"(expected {row_index})",
                        )
                    ]
                )
            params = values[4:8]
            if (bad := command_problem(item_index, command)) is not None:
                raise MissionError([bad])
            if command == DO_JUMP:
                if row_index != len(rows) - 1:
                    raise MissionError([jump_not_last_problem(item_index)])
                target = params[0]
                if not (target.is_integer() and int(target) in item_of_line):
                    raise MissionError(
                        [
                            jump_target_problem(
                                item_index,
                                f"{target:g}",
                                "the line index of a waypoint or loiter"
                                if item_of_line
                                else "there are none",
                            )
                        ]
                    )
                loop = (item_of_line[int(target)], repeat_count(item_index, params[1]))
                continue
            if command not in FLOWN_COMMANDS:
                obj = simple_item(command, frame, [*params, *values[8:11]], values[11] != 0)
                kept.append(kept_item(len(items), obj))
                continue
            item_of_line[row_index] = len(items)
            items.append(
                item_from_command(
                    item_index, command, frame, params, values[8], values[9], values[10]
                )
            )
        except MissionError as err:
            problems.extend(err.problems)
    if problems:
        raise MissionError(problems)
    settings = settings if settings is not None else MissionSettings()
    if loop is not None:
        settings = replace(settings, loop_to=loop[0], loop_repeat=loop[1])
    else:
        settings = replace(settings, loop_to=None)
    return Mission(
        name=name or "mission",
        home=home,
        items=default_radii(items, settings),
        settings=settings,
        kept=Kept(items=tuple(kept)),
    )
