"""QGroundControl ``.plan`` files (JSON, mission version 2).

A plan holds ``mission.items`` of type ``SimpleItem`` (one MAVLink command each, with
``params`` p1..p7 = p1..p4, latitude, longitude, altitude), ``plannedHomePosition`` as
``[lat, lon, alt_amsl]`` and ``cruiseSpeed``. The loop is a final DO_JUMP whose param1
is the ``doJumpId`` (1-based) of its target. The project's own settings (bank limit,
kappa_max, degree, replan rate, mission name) travel in an extra top-level ``"gcs"``
object, which QGroundControl ignores and keeps out of its way; so do the climb and
descent limits, the join distance and the airframe the mission is for (``airframe``,
written only when it names one: QGroundControl's own plan has no field for it, and a
``.waypoints`` file no place at all).

Items the planner does not fly (take-off, land, RTL, DO_CHANGE_SPEED, ComplexItems, ...)
are kept verbatim in ``Mission.kept`` (formats/kept.py), as are the ``geoFence`` and
``rallyPoints`` objects, and written back in their places on export.

Item indices in messages are positions in ``mission.items`` of the file (0-based).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any

from ..errors import MissionError, Problem
from ..model import AltitudeFrame, Home, Item, Kept, KeptItem, Mission, MissionSettings
from ..validate import validate
from ._json import Reader, is_number, parse_json, type_name
from .kept import interleave, kept_item, raw_object
from .mav import (
    DO_JUMP,
    FLOWN_COMMANDS,
    FRAME_MISSION,
    command_from_item,
    command_problem,
    default_radii,
    item_from_command,
    jump_not_last_problem,
    jump_target_problem,
    repeat_count,
)

__all__ = ["dumps_plan", "loads_plan", "mission_from_plan", "plan_from_mission"]

#: Version of the ``"gcs"`` block this code writes and reads.
GCS_BLOCK_VERSION = 1
# Settings carried in the "gcs" block; cruise airspeed lives in QGC's own cruiseSpeed,
# and the loop in the DO_JUMP item.
_GCS_SETTINGS = (
    "bank_limit_deg",
    "kappa_max",
    "degree",
    "replan_rate_hz",
    "max_climb_deg",
    "max_descent_deg",
    "max_join_distance_m",
)

# QGroundControl's values for a PX4 fixed-wing plan.
_FIRMWARE_PX4 = 12
_VEHICLE_FIXED_WING = 1
_QGC_ALTITUDE_MODE = {AltitudeFrame.RELATIVE: 1, AltitudeFrame.AMSL: 2}  # 0 = mixed
# What QGroundControl writes for a plan with no fence and no rally points.
_NO_FENCE: dict[str, Any] = {"circles": [], "polygons": [], "version": 2}
_NO_RALLY: dict[str, Any] = {"points": [], "version": 2}


def loads_plan(text: str, name: str | None = None) -> Mission:
    """A validated mission from the text of a ``.plan`` file.

    ``name`` is used when the plan has no ``gcs.name`` (e.g. the file's stem).
    """
    return validate(mission_from_plan(parse_json(text), name))


def dumps_plan(mission: Mission) -> str:
    """The mission as a ``.plan`` file QGroundControl opens, in QGroundControl's layout."""
    return _dumps(plan_from_mission(mission))


def _dumps(data: dict[str, Any]) -> str:
    try:
        return json.dumps(data, indent=4, allow_nan=False) + "\n"
    except ValueError:
        # JSON has no NaN or infinity; such a mission is invalid anyway.
        raise MissionError.single(
            None, "file", "cannot write a non-finite number (NaN or infinity) to JSON"
        ) from None


def plan_from_mission(mission: Mission) -> dict[str, Any]:
    """The ``.plan`` JSON object for a mission (kept items back in their places)."""
    items: list[dict[str, Any]] = []
    jump_id_of: dict[int, int] = {}  # flown item index -> its doJumpId in this file
    for entry in interleave(len(mission.items), mission.kept):
        if isinstance(entry, KeptItem):
            obj = raw_object(entry)
            if obj.get("type") == "SimpleItem":
                # Numbered in this file's order, as QGroundControl numbers them.
                obj["doJumpId"] = len(items) + 1
            items.append(obj)
            continue
        index, item = entry, mission.items[entry]
        command, frame, (p1, p2, p3, p4) = command_from_item(item)
        altitude_m = float(item.altitude_m)
        jump_id_of[index] = len(items) + 1
        items.append(
            {
                "AMSLAltAboveTerrain": None,
                "Altitude": altitude_m,
                "AltitudeMode": _QGC_ALTITUDE_MODE[AltitudeFrame(item.altitude_frame)],
                "autoContinue": True,
                "command": command,
                "doJumpId": jump_id_of[index],
                "frame": frame,
                "params": [
                    float(p1),
                    float(p2),
                    float(p3),
                    None if p4 is None else float(p4),
                    float(item.latitude_deg),
                    float(item.longitude_deg),
                    altitude_m,
                ],
                "type": "SimpleItem",
            }
        )
    settings = mission.settings
    if settings.loop_to is not None:
        items.append(
            {
                "autoContinue": True,
                "command": DO_JUMP,
                "doJumpId": len(items) + 1,
                "frame": FRAME_MISSION,
                "params": [jump_id_of[settings.loop_to], settings.loop_repeat, 0, 0, 0, 0, 0],
                "type": "SimpleItem",
            }
        )
    frames = {AltitudeFrame(item.altitude_frame) for item in mission.items}
    global_mode = _QGC_ALTITUDE_MODE[frames.pop()] if len(frames) == 1 else 0
    gcs: dict[str, Any] = {"version": GCS_BLOCK_VERSION, "name": mission.name}
    gcs.update({key: getattr(settings, key) for key in _GCS_SETTINGS})
    if settings.airframe is not None:
        gcs["airframe"] = settings.airframe
    if settings.plan_wind_m_s != 0.0:  # left out in still air, as files were before
        gcs["plan_wind_m_s"] = settings.plan_wind_m_s
    return {
        "fileType": "Plan",
        "gcs": gcs,
        "geoFence": (
            json.loads(mission.kept.geofence)
            if mission.kept.geofence is not None
            else dict(_NO_FENCE)
        ),
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": float(settings.cruise_airspeed_m_s),
            "firmwareType": _FIRMWARE_PX4,
            "globalPlanAltitudeMode": global_mode,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [
                float(mission.home.latitude_deg),
                float(mission.home.longitude_deg),
                float(mission.home.altitude_amsl_m),
            ],
            "vehicleType": _VEHICLE_FIXED_WING,
            "version": 2,
        },
        "rallyPoints": (
            json.loads(mission.kept.rally_points)
            if mission.kept.rally_points is not None
            else dict(_NO_RALLY)
        ),
        "version": 1,
    }


def mission_from_plan(data: object, name: str | None = None) -> Mission:
    """A mission (not yet validated) from a parsed ``.plan`` JSON value."""
    top = Reader(data, what="a .plan file")
    file_type = top.raw("fileType", None)
    if file_type != "Plan":
        shown = "missing" if file_type is None else f"{file_type!r}"
        raise MissionError.single(
            None, "file", f"not a QGroundControl plan: fileType is {shown}, not 'Plan'"
        )
    mission = Reader(top.raw("mission"), where="mission.", what="'mission'")
    version = mission.raw("version", None)
    if version != 2:
        raise MissionError.single(
            None,
            "mission.version",
            f"mission version {version!r} is not supported (only 2, written by "
            "QGroundControl since 2017)",
        )
    home = _home(mission)
    settings, gcs_name = _settings(top, mission)
    raw_items = mission.raw("items")
    if not isinstance(raw_items, list):
        raise MissionError.single(
            None, "mission.items", f"'mission.items' must be a list, not {type_name(raw_items)}"
        )
    items, loop, kept_items = _items(raw_items)
    if loop is not None:
        settings = replace(settings, loop_to=loop[0], loop_repeat=loop[1])
    return Mission(
        name=gcs_name if gcs_name is not None else (name or "mission"),
        home=home,
        items=default_radii(items, settings),
        settings=settings,
        kept=Kept(
            items=tuple(kept_items),
            geofence=_verbatim(top, "geoFence", _NO_FENCE),
            rally_points=_verbatim(top, "rallyPoints", _NO_RALLY),
        ),
    )


def _verbatim(top: Reader, key: str, empty: dict[str, Any]) -> str | None:
    """A top-level object kept as it is (canonical JSON text); None when absent or the
    empty one QGroundControl writes (and this module writes back)."""
    value = top.raw(key, None)
    if value is None or value == empty:
        return None
    if not isinstance(value, dict):
        raise MissionError.single(None, key, f"'{key}' must be an object, not {type_name(value)}")
    try:
        return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except ValueError:
        raise MissionError.single(None, key, f"'{key}' holds a non-finite number") from None


def _home(mission: Reader) -> Home:
    position = mission.raw("plannedHomePosition")
    if (
        not isinstance(position, list)
        or len(position) != 3
        or not all(is_number(value) for value in position)
    ):
        raise MissionError.single(
            None,
            "home",
            "'mission.plannedHomePosition' must be [latitude, longitude, altitude AMSL], "
            f"not {json.dumps(position)[:60]}",
        )
    return Home(float(position[0]), float(position[1]), float(position[2]))


def _settings(top: Reader, mission: Reader) -> tuple[MissionSettings, str | None]:
    values: dict[str, Any] = {}
    cruise = mission.raw("cruiseSpeed", None)
    if cruise is not None:
        values["cruise_airspeed_m_s"] = mission.number("cruiseSpeed")
    raw_gcs = top.raw("gcs", None)
    if raw_gcs is None:
        return _fitted(MissionSettings(**values)), None
    gcs = Reader(raw_gcs, where="gcs.", what="'gcs'")
    version = gcs.integer("version")
    if version != GCS_BLOCK_VERSION:
        raise MissionError.single(
            None,
            "gcs.version",
            f"'gcs.version' {version} is not supported (this version reads {GCS_BLOCK_VERSION})",
        )
    gcs.reject_unknown(("version", "name", "airframe", "plan_wind_m_s", *_GCS_SETTINGS))
    defaults = MissionSettings()
    for key in _GCS_SETTINGS:
        if key == "degree":
            values[key] = gcs.integer(key, defaults.degree)
        elif key != "kappa_max" or gcs.raw(key, None) is not None:
            values[key] = gcs.number(key, getattr(defaults, key))
    if gcs.raw("airframe", None) is not None:
        values["airframe"] = gcs.string("airframe")
    values["plan_wind_m_s"] = gcs.number("plan_wind_m_s", defaults.plan_wind_m_s)
    name = gcs.string("name") if "name" in gcs.obj else None
    settings = MissionSettings(**values)
    return (settings if "kappa_max" in values else _fitted(settings)), name


def _fitted(settings: MissionSettings) -> MissionSettings:
    """A plan that names no kappa_max gets the one its speeds and bank limit leave room
    for (:meth:`MissionSettings.fitted_kappa_max`)."""
    return replace(settings, kappa_max=settings.fitted_kappa_max())


def _params(reader: Reader) -> list[float | None]:
    params = reader.raw("params")
    if not isinstance(params, list) or len(params) != 7:
        shown = f"{len(params)} entries" if isinstance(params, list) else type_name(params)
        raise MissionError(
            [Problem(reader.item, "params", f"'params' must be a list of 7 numbers, not {shown}")]
        )
    out: list[float | None] = []
    for position, value in enumerate(params):
        if value is not None and not is_number(value):
            raise MissionError(
                [
                    Problem(
                        reader.item,
                        "params",
                        f"params[{position}] must be a number or null, not {type_name(value)}",
                    )
                ]
            )
        out.append(None if value is None else float(value))
    return out


def _id_list(ids: list[int]) -> str:
    """``1, 2, 5`` or ``1..40`` for a long list, for messages."""
    if not ids:
        return "there are none"
    if len(ids) > 6:
        return f"{ids[0]}..{ids[-1]}"
    return ", ".join(str(key) for key in ids)


def _items(
    raw_items: list[Any],
) -> tuple[list[Item], tuple[int, int] | None, list[KeptItem]]:
    """Mission items, the loop ``(loop_to, loop_repeat)`` and the kept items."""
    problems: list[Problem] = []
    items: list[Item] = []
    kept: list[KeptItem] = []
    jump_ids: dict[int, int] = {}
    jump: tuple[int, list[float | None]] | None = None
    count = len(raw_items)
    for index, raw in enumerate(raw_items):
        try:
            reader = Reader(raw, item=index, what="the item")
            item_type = reader.raw("type")
            if item_type == "ComplexItem":
                # A survey or corridor scan: QGroundControl's to fly, ours to keep.
                kept.append(kept_item(len(items), dict(raw)))
                continue
            if item_type != "SimpleItem":
                raise MissionError(
                    [Problem(index, "type", f"item type {item_type!r} is not supported")]
                )
            command = reader.integer("command")
            if (bad := command_problem(index, command)) is not None:
                raise MissionError([bad])
            params = _params(reader)
            reader.boolean("autoContinue", True)
            jump_id = reader.optional_integer("doJumpId")
            if command == DO_JUMP:
                if index != count - 1:
                    raise MissionError([jump_not_last_problem(index)])
                jump = (index, params)
                continue
            if command not in FLOWN_COMMANDS:
                kept.append(kept_item(len(items), dict(raw)))
                continue
            frame = reader.integer("frame")
            item = item_from_command(
                index, command, frame, params[:4], params[4], params[5], params[6]
            )
        except MissionError as err:
            problems.extend(err.problems)
            continue
        # QGroundControl numbers items from 1 (home is 0); without doJumpId, use that.
        key = jump_id if jump_id is not None else index + 1
        if key in jump_ids:
            problems.append(
                Problem(index, "doJumpId", f"doJumpId {key} is also item {jump_ids[key]}'s")
            )
        jump_ids[key] = len(items)
        items.append(item)
    loop = None
    if jump is not None and not problems:
        index, params = jump
        target = params[0]
        valid = _id_list(sorted(jump_ids))
        if target is None or not math.isfinite(target) or int(target) != target:
            problems.append(jump_target_problem(index, target, f"doJumpId {valid}"))
        elif int(target) not in jump_ids:
            # As written (1e+308), not as the integer's 309 digits.
            problems.append(jump_target_problem(index, f"{target:g}", f"doJumpId {valid}"))
        else:
            try:
                loop = (jump_ids[int(target)], repeat_count(index, params[1]))
            except MissionError as err:
                problems.extend(err.problems)
    if problems:
        raise MissionError(problems)
    return items, loop, kept
