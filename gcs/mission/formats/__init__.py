"""Mission files: QGroundControl ``.plan``, ``QGC WPL 110`` text, and the project's JSON.

:func:`load_mission` picks the format from the file name and its content, reads it and
validates the result; every failure (missing file, bad encoding, malformed content,
unsupported command, invalid mission) is a :class:`~gcs.mission.MissionError` naming the
file, the item and the reason.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from ..errors import MissionError, Problem
from ..model import Mission
from ..validate import validate
from ._json import parse_json
from .mav import MavMissionItem as MavMissionItem
from .mav import from_mav_items as from_mav_items
from .mav import to_mav_items as to_mav_items
from .native import FORMAT_NAME, mission_from_json
from .native import dumps_json as dumps_json
from .native import loads_json as loads_json
from .plan import dumps_plan as dumps_plan
from .plan import loads_plan as loads_plan
from .plan import mission_from_plan
from .wpl import WPL_HEADER, mission_from_wpl
from .wpl import dumps_wpl as dumps_wpl
from .wpl import loads_wpl as loads_wpl

__all__ = [
    "MavMissionItem",
    "dumps_json",
    "dumps_mission",
    "dumps_plan",
    "dumps_wpl",
    "from_mav_items",
    "load_mission",
    "loads_draft",
    "loads_json",
    "loads_mission",
    "loads_plan",
    "loads_wpl",
    "placed_in_file",
    "save_mission",
    "to_mav_items",
    "validate_read",
]

_PLAN_SUFFIXES = (".plan",)
_WPL_SUFFIXES = (".waypoints", ".txt")
_JSON_SUFFIXES = (".json",)
#: Larger than any sane mission file (2000 items of .plan are about 1 MB).
_MAX_FILE_BYTES = 32 * 1024 * 1024


def _name_from_hint(filename_hint: str) -> str | None:
    stem = Path(filename_hint).stem if filename_hint else ""
    return stem or None


def _parse(text: str, filename_hint: str) -> Mission:
    suffix = Path(filename_hint).suffix.lower() if filename_hint else ""
    name = _name_from_hint(filename_hint)
    stripped = text.lstrip("\ufeff \t\r\n")
    if suffix in _WPL_SUFFIXES or stripped.startswith("QGC WPL"):
        return mission_from_wpl(text, name)
    if suffix in _PLAN_SUFFIXES:
        return mission_from_plan(parse_json(text), name)
    if suffix and suffix not in _JSON_SUFFIXES and not stripped.startswith("{"):
        raise MissionError.single(
            None,
            "file",
            f"unknown mission format '{suffix}': expected .plan, .waypoints, .txt "
            f"({WPL_HEADER}) or .json",
        )
    data = parse_json(text)
    if isinstance(data, dict) and data.get("fileType") == "Plan":
        return mission_from_plan(data, name)
    if isinstance(data, dict) and data.get("format") == FORMAT_NAME:
        return mission_from_json(data, name)
    raise MissionError.single(
        None,
        "file",
        f"neither a QGroundControl plan (fileType 'Plan') nor a {FORMAT_NAME} file "
        f"(format '{FORMAT_NAME}')",
    )


def loads_mission(text: str, filename_hint: str = "") -> Mission:
    """A validated mission from file text; ``filename_hint`` picks the format and name.

    Errors name the hint's file name. Without a hint the format comes from the content.
    """
    source = Path(filename_hint).name if filename_hint else None
    try:
        mission = _parse(text, filename_hint)
    except MissionError as err:
        raise err.with_source(source) if source else err from None
    try:
        return validate_read(mission)
    except MissionError as err:
        raise err.with_source(source) if source else err from None


def validate_read(mission: Mission) -> Mission:
    """:func:`~gcs.mission.validate` for a mission read from a file, its problems
    :func:`placed_in_file`."""
    try:
        return validate(mission)
    except MissionError as err:
        raise placed_in_file(err, mission) from None


def placed_in_file(err: MissionError, mission: Mission) -> MissionError:
    """``err`` about ``mission`` (read from a file) with each problem's item also placed
    in the file: checks and the planner number the flown items; a file's reader, and the
    operator reading the file, count every item in it (a take-off, a camera trigger)."""
    kept = mission.kept
    return MissionError(
        [
            p if p.item is None else replace(p, file_item=kept.file_position(p.item))
            for p in err.problems
        ],
        err.source,
    )


def loads_draft(text: str, filename_hint: str = "") -> tuple[Mission, tuple[Problem, ...]]:
    """A mission from file text as it is, and what keeps it from being flown (nothing: a
    valid mission, the one :func:`loads_mission` gives).

    For an editor to open a file that cannot be flown as written (a climb too steep for
    the airframe, loiters too close together) and have it fixed, instead of refusing the
    file. A text that is no mission at all (unreadable, an unknown command) is still a
    MissionError.
    """
    source = Path(filename_hint).name if filename_hint else None
    try:
        mission = _parse(text, filename_hint)
    except MissionError as err:
        raise err.with_source(source) if source else err from None
    try:
        return validate(mission), ()
    except MissionError as err:
        return mission, err.problems


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """A validated mission from a file (``.plan``, ``.waypoints``/``.txt``, ``.json``)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > _MAX_FILE_BYTES:
            raise MissionError.single(
                None, "file", f"{size} bytes is too large for a mission file", source=path.name
            )
        data = path.read_bytes()
    except FileNotFoundError:
        raise MissionError.single(None, "file", "no such file", source=str(path)) from None
    except IsADirectoryError:
        raise MissionError.single(None, "file", "is a directory", source=str(path)) from None
    except OSError as err:
        reason = f"cannot be read ({err.strerror or err})"
        raise MissionError.single(None, "file", reason, source=str(path)) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MissionError.single(
            None, "file", f"is not UTF-8 text (byte {err.start})", source=path.name
        ) from None
    return loads_mission(text, str(path))


def dumps_mission(mission: Mission, filename_hint: str) -> str:
    """The mission as text in the format its file name asks for (default: .plan)."""
    suffix = Path(filename_hint).suffix.lower()
    if suffix in _WPL_SUFFIXES:
        return dumps_wpl(mission)
    if suffix in _JSON_SUFFIXES:
        return dumps_json(mission)
    return dumps_plan(mission)


def save_mission(mission: Mission, path: str | os.PathLike[str]) -> None:
    """Write the mission in the format its extension names (``.plan`` otherwise)."""
    path = Path(path)
    text = dumps_mission(mission, path.name)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as err:
        reason = f"cannot be written ({err.strerror or err})"
        raise MissionError.single(None, "file", reason, source=str(path)) from None
