"""Progress of a long command on stderr: a live `rich` bar on a terminal, plain lines
otherwise (a log file or CI gets a line every few seconds, not a bar's redraws)."""

from __future__ import annotations

import logging
import sys
import time
from types import TracebackType
from typing import IO, Any

#: Seconds between two plain progress lines.
PLAIN_EVERY_S = 5.0

_log = logging.getLogger("gcs.cli")


def _fields_text(fields: dict[str, Any]) -> str:
    return "  ".join(f"{k} {v}" for k, v in fields.items() if v is not None and v != "")


class Progress:
    """``with Progress("fly", total=120.0, unit="s") as p: p.update(completed=t, lap=1)``.

    ``total`` None: no bar, only the fields. ``enabled`` False: silent (``--json``).
    """

    def __init__(
        self,
        label: str,
        total: float | None = None,
        unit: str = "",
        stream: IO[str] | None = None,
        enabled: bool = True,
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.completed = 0.0
        self.fields: dict[str, Any] = {}
        self._rich: Any = None
        self._task: Any = None
        self._last_line_s = 0.0
        self._start_s = 0.0

    @property
    def live(self) -> bool:
        return self._rich is not None

    def __enter__(self) -> Progress:
        if self.enabled and self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, SpinnerColumn, TextColumn, TimeElapsedColumn
            from rich.progress import Progress as RichProgress

            amount = (
                TextColumn("{task.completed:.0f}/{task.total:.0f} " + self.unit)
                if self.total
                else SpinnerColumn()
            )
            self._rich = RichProgress(
                TextColumn("[bold]{task.description}"),
                BarColumn() if self.total else TextColumn(""),
                amount,
                TimeElapsedColumn(),
                TextColumn("{task.fields[info]}"),
                console=Console(file=self.stream),
                transient=False,
            )
            self._rich.start()
            self._task = self._rich.add_task(self.label, total=self.total, info="")
        self._start_s = self._last_line_s = time.monotonic()
        return self

    def update(self, completed: float | None = None, advance: float = 0.0, **fields: Any) -> None:
        if completed is not None:
            self.completed = completed
        self.completed += advance
        self.fields.update(fields)
        if not self.enabled:
            return
        if self._rich is not None:
            self._rich.update(self._task, completed=self.completed, info=_fields_text(self.fields))
            return
        now = time.monotonic()
        if now - self._last_line_s >= PLAIN_EVERY_S:
            self._last_line_s = now
            self._line()

    def note(self, text: str, level: int = logging.WARNING) -> None:
        """A line to read beside the progress (a vehicle's failsafe, a warning): above a
        live bar, else through the log on stderr (``--json`` too: stdout stays the
        report)."""
        if self._rich is not None:
            if level >= _log.getEffectiveLevel():
                self._rich.console.print(text, markup=False, highlight=False)
            return
        _log.log(level, "%s", text)

    def _line(self) -> None:
        text = f"{self.label}: {time.monotonic() - self._start_s:.0f} s wall"
        if self.total or self.completed:
            done = f"{self.completed:.0f}" + (f"/{self.total:.0f}" if self.total else "")
            text += f", {done} {self.unit}".rstrip()
        if self.fields:
            text += "  " + _fields_text(self.fields)
        print(text, file=self.stream, flush=True)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._rich is not None:
            self._rich.stop()
        elif self.enabled and exc_type is None:
            self._line()  # the final state, always
