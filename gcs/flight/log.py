"""The flight log: CSV files that numpy and pandas read directly (docs/flight-log.md).

``<name>.csv`` has one row per control tick (100 Hz): time, mission progress, the
reference and the state (ENU), attitude commanded and flown, rates, thrust, airspeed,
wind. ``<name>.replans.csv`` has one row per replan. Both start with a header line;
``pandas.read_csv(path)`` or ``numpy.genfromtxt(path, delimiter=",", names=True)`` load
them. Rows are flushed at least once a second, so a killed process loses at most the
last second.
"""

from __future__ import annotations

import io
import time
from pathlib import Path

TICK_COLUMNS: tuple[str, ...] = (
    "t_s",
    "t_ref_s",  # reference time flown: t_s in time mode, s / V in path mode
    "lap",
    "leg",
    "kind",  # 0 loiter, 1 bernstein, 2 pause/abort loiter
    "ref_x_m",
    "ref_y_m",
    "ref_z_m",
    "ref_vx_m_s",  # the reference point's velocity: x_s s_dot in path mode
    "ref_vy_m_s",
    "ref_vz_m_s",
    "ref_kappa_1_m",
    "x_m",
    "y_m",
    "z_m",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "roll_cmd_rad",
    "pitch_cmd_rad",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "roll_rate_cmd_rad_s",
    "pitch_rate_cmd_rad_s",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "thrust_cmd_n",
    "throttle",
    "airspeed_m_s",
    "wind_x_m_s",
    "wind_y_m_s",
    "wind_z_m_s",
)

REPLAN_COLUMNS: tuple[str, ...] = (
    "t_s",
    "t_switch_s",
    "leg",
    "action",  # replanned | skipped | kept | loiter | error
    "status",
    "solve_ms",
    "core_ms",
    "osqp_ms",
    "iterations",
    "max_abs_kappa_1_m",
    "worst_violation_1_m",
    "fallback",
    "late",
    "reason",
)


class CsvLog:
    """Append-only CSV with a header, flushed to disk at least every ``flush_s`` seconds."""

    def __init__(self, path: Path, columns: tuple[str, ...], flush_s: float = 0.5) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", encoding="utf-8", newline="\n")
        self._file.write(",".join(columns) + "\n")
        self._file.flush()
        self._buffer = io.StringIO()
        self._flush_s = flush_s
        self._last_flush = time.monotonic()
        self.rows = 0

    def write(self, values: list) -> None:
        self._buffer.write(",".join(_fmt(v) for v in values))
        self._buffer.write("\n")
        self.rows += 1
        now = time.monotonic()
        if now - self._last_flush >= self._flush_s:
            self.flush(now)

    def flush(self, now: float | None = None) -> None:
        self._file.write(self._buffer.getvalue())
        self._buffer = io.StringIO()
        self._file.flush()
        self._last_flush = time.monotonic() if now is None else now

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.7g}"
    if isinstance(v, str):
        return '"' + v.replace('"', "'") + '"' if ("," in v or '"' in v) else v
    return str(v)
