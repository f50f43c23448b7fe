"""Items a mission file holds that this planner does not fly, kept verbatim (issue 15).

A QGroundControl plane mission starts with a take-off and ends with a landing or a
return to launch, and may change speed or trigger a camera on the way. The planner
flies waypoints and loiters only; everything else becomes a :class:`KeptItem` in the
mission (``Mission.kept``), shown with a warning, skipped in flight, and written back
where it was when the mission is exported. ``--strict`` (CLI) refuses such a file.

Kept items are stored in one form whatever file they came from: the ``.plan``
``SimpleItem`` object (``command``, ``frame``, ``params`` p1..p7 with p5..p7 latitude,
longitude, altitude, ``autoContinue``), or a ``ComplexItem`` object as read.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from typing import Any

from ..model import Kept, KeptItem
from .mav import command_name

__all__ = ["interleave", "kept_item", "raw_object", "simple_item", "wpl_fields"]


def simple_item(
    command: int, frame: int, params: Sequence[float | None], auto_continue: bool
) -> dict[str, Any]:
    """A ``.plan`` SimpleItem object for a MAVLink item (``params``: p1..p7)."""
    return {
        "autoContinue": bool(auto_continue),
        "command": int(command),
        "frame": int(frame),
        "params": [None if p is None else float(p) for p in params],
        "type": "SimpleItem",
    }


#: Longest name of a ComplexItem's type shown in its label (a label is at most 200
#: characters wherever a mission is stored or sent).
_MAX_TYPE_CHARS = 60


def kept_item(before: int, obj: dict[str, Any]) -> KeptItem:
    """A kept item from a ``.plan`` item object, as read."""
    if obj.get("type") == "ComplexItem":
        kind = str(obj.get("complexItemType", "unknown"))
        if len(kind) > _MAX_TYPE_CHARS:
            kind = kind[: _MAX_TYPE_CHARS - 3] + "..."
        command, label = 0, f"ComplexItem ({kind})"
    else:
        command = int(obj["command"])
        label = f"{command_name(command)} ({command})"
    raw = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return KeptItem(before=before, command=command, label=label, raw=raw)


def raw_object(item: KeptItem) -> dict[str, Any]:
    value = json.loads(item.raw)
    if not isinstance(value, dict):
        raise ValueError("a kept item is a JSON object")
    return value


def wpl_fields(item: KeptItem) -> tuple[int, int, list[float], bool] | None:
    """(command, frame, p1..p7, autocontinue) for a WPL line; None for a ComplexItem,
    which that format cannot hold."""
    obj = raw_object(item)
    if obj.get("type") != "SimpleItem":
        return None
    params = list(obj.get("params") or [])[:7]
    params += [None] * (7 - len(params))
    return (
        int(obj["command"]),
        int(obj.get("frame", 2)),
        [0.0 if p is None else float(p) for p in params],
        bool(obj.get("autoContinue", True)),
    )


def interleave(n_flown: int, kept: Kept) -> Iterator[int | KeptItem]:
    """The file order: flown item indices with the kept items in their places.

    A kept item whose place is past the end (items were deleted since) goes last.
    """
    by_place: dict[int, list[KeptItem]] = {}
    for item in kept.items:
        by_place.setdefault(min(max(item.before, 0), n_flown), []).append(item)
    for index in range(n_flown + 1):
        yield from by_place.get(index, [])
        if index < n_flown:
            yield index
