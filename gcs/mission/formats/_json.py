"""Reading untrusted JSON: every surprise becomes a MissionError naming where it is."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from ..errors import MissionError, Problem

_MISSING = object()
#: Largest whole number a file's integer field may hold (either sign): every one of them
#: (a MAVLink command or frame, a doJumpId, a version, a degree) is far below it, and a
#: message shows one this size as digits, not 1e+308 as 309 of them.
MAX_WHOLE = 2**31 - 1


def parse_json(text: str) -> Any:
    """``json.loads`` whose failures are MissionErrors with line and column."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise MissionError.single(
            None, "file", f"not valid JSON: {err.msg} at line {err.lineno}, column {err.colno}"
        ) from None
    except (RecursionError, ValueError) as err:  # absurd nesting, huge integers
        raise MissionError.single(None, "file", f"not valid JSON: {err}") from None


def _number_text(value: object) -> str:
    """A number as short as it reads: 70000, 1e+308 (a Python int of any size too)."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except OverflowError:
        return "beyond 1e+308"
    return str(int(number)) if abs(number) < 1e15 else f"{number:g}"


def type_name(value: object) -> str:
    """How a JSON value reads to a person: "a string", "null", "an object"."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def is_number(value: object) -> bool:
    """A JSON number (true/false are not numbers, though Python thinks so)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


class Reader:
    """Typed access to one JSON object, reporting problems against an item or a section.

    ``where`` prefixes field names in messages ("settings.", "home."); ``item`` is the
    mission item index the object belongs to, or None.
    """

    def __init__(
        self,
        obj: object,
        *,
        item: int | None = None,
        where: str = "",
        what: str = "an item",
        kind: str | None = None,
        quote_where: bool = True,
    ) -> None:
        if not isinstance(obj, dict):
            raise MissionError(
                [
                    Problem(
                        item,
                        where.rstrip(".") or "file",
                        f"{what} must be an object, not {type_name(obj)}",
                        kind,
                    )
                ]
            )
        self.obj: Mapping[str, Any] = obj
        self.item = item
        self.where = where
        # Messages about settings and home already start "settings:" or "home:".
        self.shown = where if quote_where else ""
        self.kind = kind

    def _fail(self, key: str, reason: str) -> MissionError:
        return MissionError([Problem(self.item, self.where + key, reason, self.kind)])

    def raw(self, key: str, default: object = _MISSING) -> Any:
        if key in self.obj:
            return self.obj[key]
        if default is _MISSING:
            raise self._fail(key, f"missing key '{self.shown}{key}'")
        return default

    def number(self, key: str, default: object = _MISSING) -> float:
        value = self.raw(key, default)
        if not is_number(value):
            raise self._fail(key, f"'{self.shown}{key}' must be a number, not {type_name(value)}")
        try:
            return float(value)
        except OverflowError:
            raise self._fail(key, f"'{self.shown}{key}' is too large") from None

    def integer(self, key: str, default: object = _MISSING) -> int:
        value = self.raw(key, default)
        whole = (isinstance(value, int) and not isinstance(value, bool)) or (
            isinstance(value, float) and value.is_integer()
        )
        if whole and abs(value) <= MAX_WHOLE:
            return int(value)
        if whole:
            raise self._fail(
                key,
                f"'{self.shown}{key}' {_number_text(value)} is out of range "
                f"(a whole number up to {MAX_WHOLE} either way)",
            )
        shown = type_name(value) if not is_number(value) else repr(value)
        raise self._fail(key, f"'{self.shown}{key}' must be a whole number, not {shown}")

    def optional_integer(self, key: str) -> int | None:
        if self.raw(key, None) is None:
            return None
        return self.integer(key)

    def boolean(self, key: str, default: object = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self._fail(
                key, f"'{self.shown}{key}' must be true or false, not {type_name(value)}"
            )
        return value

    def string(self, key: str, default: object = _MISSING) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self._fail(key, f"'{self.shown}{key}' must be a string, not {type_name(value)}")
        return value

    def choice(self, key: str, choices: tuple[str, ...], default: object = _MISSING) -> str:
        value = self.string(key, default)
        if value not in choices:
            raise self._fail(
                key, f"'{self.shown}{key}' is '{value}', not one of " + ", ".join(choices)
            )
        return value

    def reject_unknown(self, known: tuple[str, ...]) -> None:
        """Refuse keys we do not know: a typo must not silently become a default."""
        unknown = sorted(set(self.obj) - set(known))
        if unknown:
            raise self._fail(
                unknown[0],
                "unknown key"
                + ("s " if len(unknown) > 1 else " ")
                + ", ".join(f"'{self.shown}{key}'" for key in unknown),
            )
