"""The one exception every mission check and every importer raises."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["MAX_LISTED", "MissionError", "Problem"]

#: Problems named in an error's one-line message (all of them are in ``problems``).
MAX_LISTED = 50


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mission or a mission file.

    ``item`` is the 0-based index of the mission item (None for the mission, its home,
    its settings or the file as a whole); ``field`` names what is wrong (``radius_m``,
    ``settings.kappa_max``, ``home.latitude_deg``, ``command``, ``file``); ``reason`` is a
    sentence a pilot can act on. ``kind`` ("waypoint", "loiter") is shown when known.
    ``file_item``: where the item stands among its file's items, when items the planner
    does not fly (a take-off, a camera trigger) put it elsewhere: the position a file's
    read errors name, so that "item 5" of a check and of the file are one item.
    """

    item: int | None
    field: str
    reason: str
    kind: str | None = None
    file_item: int | None = None

    def __str__(self) -> str:
        if self.item is not None:
            notes = [n for n in (self.kind, self._in_file()) if n]
            where = f"item {self.item}" + (f" ({', '.join(notes)})" if notes else "")
        elif self.field.startswith("settings."):
            where = "settings"
        elif self.field.startswith("home."):
            where = "home"
        else:
            # The mission as a whole or the file: the reason says what it is about.
            return self.reason
        return f"{where}: {self.reason}"

    def _in_file(self) -> str:
        if self.file_item is None or self.file_item == self.item:
            return ""
        return f"item {self.file_item} of the file"


class MissionError(ValueError):
    """A mission that cannot be flown or a file that cannot be read.

    ``problems`` holds every problem found, not just the first; ``str(err)`` is one line
    naming every one (up to :data:`MAX_LISTED`), after the file it came from when known.
    """

    problems: tuple[Problem, ...]
    source: str | None

    def __init__(self, problems: Iterable[Problem], source: str | None = None) -> None:
        self.problems = tuple(problems)
        if not self.problems:
            raise ValueError("a MissionError needs at least one problem")
        self.source = source
        super().__init__(self._message())

    @classmethod
    def single(
        cls,
        item: int | None,
        field: str,
        reason: str,
        kind: str | None = None,
        source: str | None = None,
    ) -> MissionError:
        """An error with a single problem."""
        return cls([Problem(item, field, reason, kind)], source=source)

    def with_source(self, source: str) -> MissionError:
        """The same problems, attributed to a file."""
        return MissionError(self.problems, source=source)

    def _message(self) -> str:
        message = "; ".join(str(p) for p in self.problems[:MAX_LISTED])
        if self.source:
            message = f"{self.source}: {message}"
        extra = len(self.problems) - MAX_LISTED
        if extra > 0:
            message += f" (and {extra} more problem{'s' if extra > 1 else ''})"
        return message

    def __str__(self) -> str:
        return self._message()

    def __reduce__(self) -> tuple[type[MissionError], tuple[tuple[Problem, ...], str | None]]:
        # Exceptions pickle through their args by default; ours are built from problems
        # (process pools and worker threads hand errors across).
        return (MissionError, (self.problems, self.source))
