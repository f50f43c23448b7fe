"""The project's own mission JSON: a direct, versioned serialisation of the model.

::

    {"format": "gcs-mission", "version": 1, "name": "...",
     "home": {"latitude_deg": ..., "longitude_deg": ..., "altitude_amsl_m": ...},
     "settings": {"cruise_airspeed_m_s": 14.0, ..., "loop_to": 0, "loop_repeat": -1,
                  "airframe": "aerosonde"},
     "items": [{"kind": "loiter", "latitude_deg": ..., "radius_m": 45.0, ...},
               {"kind": "waypoint", ...}]}

Keys are the model's field names. Optional fields may be left out (they take the model's
defaults); unknown keys are refused, so that a typo never silently becomes a default.
``settings.airframe`` (the airframe the mission is for) is written only when the
mission names one; without it the mission is the Bixler-3's, as before missions did.

A mission imported from a file with items this planner does not fly, or with a geofence
or rally points, has a ``"kept"`` object too (written only then)::

    "kept": {"items": [{"before": 0, "command": 22, "label": "NAV_TAKEOFF (22)",
                        "raw": {...the .plan item as read...}}],
             "geofence": {...} or null, "rally_points": {...} or null}
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from ..errors import MissionError, Problem
from ..model import (
    AltitudeFrame,
    Home,
    Item,
    Kept,
    KeptItem,
    Loiter,
    LoiterExit,
    Mission,
    MissionSettings,
    Waypoint,
)
from ..validate import validate
from ._json import Reader, parse_json

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "dumps_json", "loads_json", "mission_from_json"]

FORMAT_NAME = "gcs-mission"
FORMAT_VERSION = 1

_FRAMES = tuple(frame.value for frame in AltitudeFrame)
_EXITS = tuple(exit_.value for exit_ in LoiterExit)


def _as_dict(value: Any) -> dict[str, Any]:
    """A model dataclass as JSON values: enums as their text, float fields as floats.

    Writing ``50.0`` rather than ``50`` for a float field keeps the file's types
    stable however the mission was built (``altitude_m=50`` is legal Python).
    """
    out: dict[str, Any] = {}
    for field in dataclasses.fields(value):
        entry = getattr(value, field.name)
        if isinstance(entry, AltitudeFrame | LoiterExit):
            entry = entry.value
        elif field.type == "float" and isinstance(entry, int) and not isinstance(entry, bool):
            entry = float(entry)
        out[field.name] = entry
    return out


def json_from_mission(mission: Mission) -> dict[str, Any]:
    """The JSON object for a mission."""
    data = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "name": mission.name,
        "home": _as_dict(mission.home),
        "settings": _settings_json(mission.settings),
        "items": [{"kind": item.kind, **_as_dict(item)} for item in mission.items],
    }
    if mission.kept:
        data["kept"] = kept_json(mission.kept)
    return data


def _settings_json(settings: MissionSettings) -> dict[str, Any]:
    out = _as_dict(settings)
    if out["airframe"] is None:
        # Left out: a mission that names no airframe is written as it was before
        # missions could name one.
        del out["airframe"]
    if out["plan_wind_m_s"] == 0.0:
        del out["plan_wind_m_s"]  # still air: written as before the setting was
    return out


def kept_json(kept: Kept) -> dict[str, Any]:
    """``Mission.kept`` as the JSON object of this format (and of the API's body)."""
    return {
        "items": [
            {"before": k.before, "command": k.command, "label": k.label, "raw": json.loads(k.raw)}
            for k in kept.items
        ],
        "geofence": None if kept.geofence is None else json.loads(kept.geofence),
        "rally_points": None if kept.rally_points is None else json.loads(kept.rally_points),
    }


def dumps_json(mission: Mission) -> str:
    """The mission as the project's JSON text."""
    try:
        return json.dumps(json_from_mission(mission), indent=2, allow_nan=False) + "\n"
    except ValueError:
        raise MissionError.single(
            None, "file", "cannot write a non-finite number (NaN or infinity) to JSON"
        ) from None


def loads_json(text: str, name: str | None = None) -> Mission:
    """A validated mission from the project's JSON text.

    ``name`` is used when the file has no ``name`` (e.g. the file's stem).
    """
    return validate(mission_from_json(parse_json(text), name))


def mission_from_json(data: object, name: str | None = None) -> Mission:
    """A mission (not yet validated) from a parsed JSON value in the project's format."""
    top = Reader(data, what="a gcs-mission file")
    if top.raw("format", None) != FORMAT_NAME:
        raise MissionError.single(
            None, "file", f"not a gcs-mission file: 'format' is not '{FORMAT_NAME}'"
        )
    version = top.integer("version")
    if version != FORMAT_VERSION:
        raise MissionError.single(
            None,
            "version",
            f"gcs-mission version {version} is not supported (this version reads {FORMAT_VERSION})",
        )
    top.reject_unknown(("format", "version", "name", "home", "settings", "items", "kept"))
    name = top.string("name", name or "mission")
    home = _home(top.raw("home"))
    settings = _settings(top.raw("settings", {}))
    raw_items = top.raw("items")
    if not isinstance(raw_items, list):
        raise MissionError.single(None, "items", "'items' must be a list")
    problems: list[Problem] = []
    items: list[Item] = []
    for index, raw in enumerate(raw_items):
        try:
            items.append(_item(index, raw))
        except MissionError as err:
            problems.extend(err.problems)
    if problems:
        raise MissionError(problems)
    kept = _kept(top.raw("kept", None))
    return Mission(name=name, home=home, items=tuple(items), settings=settings, kept=kept)


def _canonical(value: object, where: str) -> str:
    try:
        return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except ValueError:
        raise MissionError.single(None, where, "holds a non-finite number") from None


def _kept(raw: object) -> Kept:
    if raw is None:
        return Kept()
    kept = Reader(raw, where="kept.", what="'kept'", quote_where=False)
    kept.reject_unknown(("items", "geofence", "rally_points"))
    raw_items = kept.raw("items", [])
    if not isinstance(raw_items, list):
        raise MissionError.single(None, "kept.items", "'kept.items' must be a list")
    items: list[KeptItem] = []
    for index, entry in enumerate(raw_items):
        reader = Reader(entry, where=f"kept.items[{index}].", what="a kept item")
        reader.reject_unknown(("before", "command", "label", "raw"))
        obj = reader.raw("raw")
        if not isinstance(obj, dict):
            raise MissionError.single(None, f"kept.items[{index}].raw", "must be an object")
        before = reader.integer("before")
        if before < 0:
            raise MissionError.single(None, f"kept.items[{index}].before", "must be 0 or more")
        items.append(
            KeptItem(
                before=before,
                command=reader.integer("command"),
                label=reader.string("label"),
                raw=_canonical(obj, f"kept.items[{index}].raw"),
            )
        )
    objects: dict[str, str | None] = {}
    for key in ("geofence", "rally_points"):
        value = kept.raw(key, None)
        if value is not None and not isinstance(value, dict):
            raise MissionError.single(None, f"kept.{key}", "must be an object or null")
        objects[key] = None if value is None else _canonical(value, f"kept.{key}")
    return Kept(tuple(items), objects["geofence"], objects["rally_points"])


def _home(raw: object) -> Home:
    home = Reader(raw, where="home.", what="'home'", quote_where=False)
    home.reject_unknown(tuple(field.name for field in dataclasses.fields(Home)))
    return Home(
        latitude_deg=home.number("latitude_deg"),
        longitude_deg=home.number("longitude_deg"),
        altitude_amsl_m=home.number("altitude_amsl_m"),
    )


def _settings(raw: object) -> MissionSettings:
    settings = Reader(raw, where="settings.", what="'settings'", quote_where=False)
    settings.reject_unknown(tuple(field.name for field in dataclasses.fields(MissionSettings)))
    defaults = MissionSettings()
    read = MissionSettings(
        cruise_airspeed_m_s=settings.number("cruise_airspeed_m_s", defaults.cruise_airspeed_m_s),
        bank_limit_deg=settings.number("bank_limit_deg", defaults.bank_limit_deg),
        kappa_max=settings.number("kappa_max", defaults.kappa_max),
        degree=settings.integer("degree", defaults.degree),
        replan_rate_hz=settings.number("replan_rate_hz", defaults.replan_rate_hz),
        loop_to=settings.optional_integer("loop_to"),
        loop_repeat=settings.integer("loop_repeat", defaults.loop_repeat),
        max_climb_deg=settings.number("max_climb_deg", defaults.max_climb_deg),
        max_descent_deg=settings.number("max_descent_deg", defaults.max_descent_deg),
        max_join_distance_m=settings.number("max_join_distance_m", defaults.max_join_distance_m),
        airframe=None if settings.raw("airframe", None) is None else settings.string("airframe"),
        plan_wind_m_s=settings.number("plan_wind_m_s", defaults.plan_wind_m_s),
    )
    if settings.raw("kappa_max", None) is None:
        # None named: the one its speeds and bank limit leave room for.
        return dataclasses.replace(read, kappa_max=read.fitted_kappa_max())
    return read


def _item(index: int, raw: object) -> Item:
    reader = Reader(raw, item=index, what="the item")
    kind = reader.choice("kind", (Waypoint.kind, Loiter.kind))
    reader.kind = kind
    cls: type[Waypoint] | type[Loiter] = Waypoint if kind == Waypoint.kind else Loiter
    reader.reject_unknown(("kind", *(field.name for field in dataclasses.fields(cls))))
    common: dict[str, Any] = {
        "latitude_deg": reader.number("latitude_deg"),
        "longitude_deg": reader.number("longitude_deg"),
        "altitude_m": reader.number("altitude_m"),
        "altitude_frame": AltitudeFrame(
            reader.choice("altitude_frame", _FRAMES, AltitudeFrame.RELATIVE.value)
        ),
    }
    if cls is Waypoint:
        return Waypoint(
            **common,
            hold_s=reader.number("hold_s", 0.0),
            acceptance_radius_m=reader.number("acceptance_radius_m", 0.0),
        )
    defaults = Loiter(0.0, 0.0, 0.0, 1.0)
    return Loiter(
        **common,
        radius_m=reader.number("radius_m"),
        clockwise=reader.boolean("clockwise", defaults.clockwise),
        exit=LoiterExit(reader.choice("exit", _EXITS, defaults.exit.value)),
        turns=reader.number("turns", defaults.turns),
        time_s=reader.number("time_s", defaults.time_s),
        heading_required=reader.boolean("heading_required", defaults.heading_required),
    )
