"""The flight log: CSV files that numpy and pandas read directly (docs/flight-log.md).

``<name>.csv`` has one row per control tick (100 Hz): time, mission progress, the
reference and the state (ENU), attitude commanded and flown, rates, thrust, airspeed,
wind, then (last, for readers by position) UTC time, mode, armed, battery, height above
ground and envelope mode. ``<name>.replans.csv`` has one row per replan,
``<name>.events.csv`` one per event (what the vehicle said, envelope mode changes,
rejoins, the outcome). A row is a :class:`TickRow`, :class:`ReplanRow` or
:class:`EventRow`, keyed by the column names (checked by mypy where a row is built, and
by :meth:`CsvLog.write_row`), so a value cannot land under another column's name. The
files start with a header line; ``pandas.read_csv(path)`` or
``numpy.genfromtxt(path, delimiter=",", names=True)`` load them. Rows are flushed every
0.5 s (at least once a second), so a killed process loses at most the last second.
``<name>.meta.json`` (:func:`write_metadata`) says where and what: home, airframe,
mission, project version, command line, start time in UTC.
"""

from __future__ import annotations

import io
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TypedDict

import numpy as np

from gcs.core.reference import ReferenceSample
from gcs.core.vehicle import AttitudeCommand, VehicleState
from gcs.mission.model import Home
from gcs.planner.pieces import horizontal_curvature
from gcs.planner.reference import Scheduled
from gcs.planner.replanner import ReplanDiagnostics


# Rows are dicts typed by key, not dataclasses: one is built every control tick, and a
# frozen dataclass of 34 fields costs ten times a dict to build.
class TickRow(TypedDict):
    """One control tick; the keys are the columns of ``<name>.csv``, in order."""

    t_s: float
    t_ref_s: float  # reference time flown: t_s in time mode, s / V in path mode
    lap: int
    leg: int
    kind: int  # 0 loiter, 1 bernstein, 2 pause/abort loiter (and the joining leg)
    ref_x_m: float
    ref_y_m: float
    ref_z_m: float
    ref_vx_m_s: float  # the reference point's velocity: x_s s_dot in path mode
    ref_vy_m_s: float
    ref_vz_m_s: float
    ref_kappa_1_m: float
    x_m: float
    y_m: float
    z_m: float
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    roll_cmd_rad: float
    pitch_cmd_rad: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_cmd_rad_s: float
    pitch_rate_cmd_rad_s: float
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float
    thrust_cmd_n: float
    throttle: float
    airspeed_m_s: float
    wind_x_m_s: float
    wind_y_m_s: float
    wind_z_m_s: float
    # Last, so that readers by position of the columns above keep working.
    utc_s: float  # UTC (Unix time, s) when the tick ran: lines the log up with a ULog
    mode: str  # the vehicle's flight mode (PX4's, or the simulator's)
    armed: int  # 1 armed, 0 disarmed
    battery_fraction: float  # remaining charge 0..1; nan when the vehicle tells none
    height_agl_m: float  # nan when the vehicle cannot tell (a real aircraft)
    envelope: int  # 0 normal, 1 airspeed priority, 2 recovery (gcs.control.envelope)


class ReplanRow(TypedDict):
    """One replan; the keys are the columns of ``<name>.replans.csv``, in order."""

    t_s: float
    t_switch_s: float
    leg: int
    action: str  # replanned | skipped | kept | loiter | dropped | error
    status: str
    solve_ms: float
    core_ms: float
    osqp_ms: float
    iterations: int
    max_abs_kappa_1_m: float
    worst_violation_1_m: float
    fallback: str
    late: int
    reason: str


class EventRow(TypedDict):
    """One event of ``<name>.events.csv``: what the vehicle said (a PX4 STATUSTEXT, a link
    loss), a change of the controller's envelope mode, a rejoin after a recovery, and, last,
    the flight's outcome (``detail`` "status: reason")."""

    t_s: float
    kind: str  # statustext | warning | link_lost | ... | envelope | rejoin | outcome
    detail: str


#: The columns are the rows' keys: a value is written under its name, never by position.
TICK_COLUMNS: tuple[str, ...] = tuple(TickRow.__annotations__)
REPLAN_COLUMNS: tuple[str, ...] = tuple(ReplanRow.__annotations__)
EVENT_COLUMNS: tuple[str, ...] = tuple(EventRow.__annotations__)
#: ``envelope`` of a tick, by :class:`gcs.control.EnvelopeMode` value.
ENVELOPE_CODE = {"normal": 0, "airspeed": 1, "recovery": 2}

#: ``kind`` of a tick on a mission piece, by ``PieceInfo.kind``.
KIND_CODE = {"loiter": 0, "bernstein": 1, "hold": 2}
#: ``kind`` of a tick off the mission (``PieceInfo.leg`` < 0: pause/abort loiter, join).
KIND_OFF_MISSION = 2


def tick_row(
    t_s: float,
    t_ref_s: float,
    state: VehicleState,
    command: AttitudeCommand,
    reference: ReferenceSample,
    v_ref_enu_m_s: Sequence[float],
    entry: Scheduled,
    envelope: str = "normal",
) -> TickRow:
    """The log row of a tick: ``reference`` is the point flown, ``v_ref`` its velocity."""
    p, v = state.p_enu_m, state.v_enu_m_s
    w, om = state.wind_enu_m_s, state.omega_frd_rad_s
    rp, rv = reference.p_enu_m, v_ref_enu_m_s
    kind = KIND_OFF_MISSION if entry.info.leg < 0 else KIND_CODE.get(entry.info.kind, 0)
    return TickRow(
        t_s=t_s,
        t_ref_s=t_ref_s,
        lap=entry.info.lap,
        leg=entry.info.leg,
        kind=kind,
        ref_x_m=float(rp[0]),
        ref_y_m=float(rp[1]),
        ref_z_m=float(rp[2]),
        ref_vx_m_s=float(rv[0]),
        ref_vy_m_s=float(rv[1]),
        ref_vz_m_s=float(rv[2]),
        ref_kappa_1_m=float(horizontal_curvature(reference.v_enu_m_s, reference.a_enu_m_s2)),
        x_m=float(p[0]),
        y_m=float(p[1]),
        z_m=float(p[2]),
        vx_m_s=float(v[0]),
        vy_m_s=float(v[1]),
        vz_m_s=float(v[2]),
        roll_cmd_rad=command.roll_rad,
        pitch_cmd_rad=command.pitch_rad,
        roll_rad=state.roll_rad,
        pitch_rad=state.pitch_rad,
        yaw_rad=state.yaw_rad,
        roll_rate_cmd_rad_s=command.roll_rate_rad_s,
        pitch_rate_cmd_rad_s=command.pitch_rate_rad_s,
        p_rad_s=float(om[0]),
        q_rad_s=float(om[1]),
        r_rad_s=float(om[2]),
        thrust_cmd_n=command.thrust_n,
        throttle=state.throttle,
        airspeed_m_s=state.airspeed_m_s,
        wind_x_m_s=float(w[0]),
        wind_y_m_s=float(w[1]),
        wind_z_m_s=float(w[2]),
        utc_s=UtcSeconds(time.time()),
        mode=state.mode,
        armed=int(state.armed),
        battery_fraction=(
            math.nan if state.battery_fraction is None else float(state.battery_fraction)
        ),
        height_agl_m=math.nan if state.height_agl_m is None else float(state.height_agl_m),
        envelope=ENVELOPE_CODE.get(envelope, 0),
    )


def replan_row(d: ReplanDiagnostics, dropped_because: str, late: bool) -> ReplanRow:
    """The log row of a replan that ran; ``dropped_because`` says why it was not applied
    (empty: it was)."""
    return ReplanRow(
        t_s=d.t_s,
        t_switch_s=d.t_switch_s,
        leg=d.leg,
        action="dropped" if dropped_because else d.action,
        status=d.status,
        solve_ms=d.solve_ms,
        core_ms=d.core_ms,
        osqp_ms=d.osqp_ms,
        iterations=d.iterations,
        max_abs_kappa_1_m=d.max_abs_kappa,
        worst_violation_1_m=d.worst_violation,
        fallback=d.fallback,
        late=int(late),
        reason=dropped_because or d.reason,
    )


def replan_error_row(t_s: float, wall_ms: float, error: str) -> ReplanRow:
    """The log row of a replan that raised (the replanner never should)."""
    return ReplanRow(
        t_s=t_s,
        t_switch_s=t_s,
        leg=-1,
        action="error",
        status="",
        solve_ms=wall_ms,
        core_ms=0.0,
        osqp_ms=0.0,
        iterations=0,
        max_abs_kappa_1_m=0.0,
        worst_violation_1_m=0.0,
        fallback="",
        late=0,
        reason=error,
    )


class CsvLog:
    """Append-only CSV with a header, flushed to disk at least every ``flush_s`` seconds."""

    def __init__(self, path: Path, columns: tuple[str, ...], flush_s: float = 0.5) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", encoding="utf-8", newline="\n")
        self._file.write(",".join(columns) + "\n")
        self._file.flush()
        self._buffer = io.StringIO()
        self._flush_s = flush_s
        self._last_flush = time.monotonic()
        self.rows = 0

    def write_row(self, row: Mapping[str, object]) -> None:
        """One row by column name: a row with other keys than the columns raises."""
        if len(row) != len(self.columns):
            raise ValueError(f"a row of {len(row)} values for {len(self.columns)} columns")
        self.write([row[name] for name in self.columns])  # KeyError: a column it lacks

    def write(self, values: Sequence[object]) -> None:
        """One row of values in column order."""
        if len(values) != len(self.columns):
            raise ValueError(f"{len(values)} values for {len(self.columns)} columns")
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


class UtcSeconds(float):
    """A Unix time: written to the millisecond (``%.7g`` would round it to 100 s)."""


def _fmt(v: object) -> str:
    if isinstance(v, UtcSeconds):
        return f"{v:.3f}"
    if isinstance(v, float):
        return f"{v:.7g}"
    if isinstance(v, str):
        return '"' + v.replace('"', "'") + '"' if ("," in v or '"' in v) else v
    return str(v)


def _program() -> str:
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "python"
    return "gcs" if name in ("__main__.py", "gcs") else name


def metadata_path(log_path: Path) -> Path:
    """``flight.csv`` -> ``flight.meta.json``."""
    return Path(log_path).with_suffix(".meta.json")


def write_metadata(
    log_path: Path,
    *,
    home: object,
    mission_name: str,
    airframe: str | None,
    vehicle: str,
    extra: Mapping[str, object] | None = None,
) -> Path:
    """The log's metadata beside it: what a reader needs to georeference the ENU columns
    (home: the world frame's origin, DESIGN 2) and to tell which flight this was."""
    import gcs

    doc = {
        "format": "gcs-flight-log",
        "version": 1,
        "started_utc": datetime.now(UTC).isoformat(timespec="milliseconds"),
        "home": {
            "latitude_deg": float(getattr(home, "latitude_deg", math.nan)),
            "longitude_deg": float(getattr(home, "longitude_deg", math.nan)),
            "altitude_amsl_m": float(getattr(home, "altitude_amsl_m", math.nan)),
        },
        "frame": "ENU, metres, origin at home (x east, y north, z up)",
        "mission": {"name": mission_name},
        "airframe": airframe,
        "vehicle": vehicle,
        "gcs_version": gcs.__version__,
        "command_line": [_program(), *sys.argv[1:]],
        "columns": {
            "ticks": list(TICK_COLUMNS),
            "replans": list(REPLAN_COLUMNS),
            "events": list(EVENT_COLUMNS),
        },
    }
    for key, value in (extra or {}).items():
        if value is None:
            continue
        if key == "mission" and isinstance(value, Mapping):
            doc["mission"] = {**doc["mission"], **value}  # type: ignore[dict-item]
        else:
            doc[key] = value
    path = metadata_path(log_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, allow_nan=True) + "\n", encoding="utf-8")
    return path


def read_home(log_path: Path) -> Home | None:
    """The home a log's ENU columns are measured from, as its metadata records it.

    None when the log has no metadata file (logs from before it, or copied without it);
    ValueError when the file is there but records no usable home.
    """
    path = metadata_path(log_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ValueError(f"cannot read {path.name}: {exc.strerror}") from None
    try:
        home = json.loads(text)["home"]
        values = [float(home[key]) for key in ("latitude_deg", "longitude_deg", "altitude_amsl_m")]
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path.name} records no home ({exc!r})") from None
    lat, lon, alt = values
    if not (all(math.isfinite(v) for v in values) and abs(lat) <= 90 and abs(lon) <= 180):
        raise ValueError(f"{path.name} records no usable home ({lat}, {lon}, {alt})")
    return Home(lat, lon, alt)


def read_paths(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The reference flown and the flown track of a tick log: two (N, 3) ENU arrays.

    For exports (GeoJSON, KML). A log cut short by a killed process may end in half a
    line: rows that do not parse are left out; a log without the reference columns
    gives an empty reference. Raises ValueError for a file without ``x_m,y_m,z_m``.
    """
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
        if not {"x_m", "y_m", "z_m"} <= set(header):
            raise ValueError("no x_m, y_m, z_m columns")
        has_ref = {"ref_x_m", "ref_y_m", "ref_z_m"} <= set(header)
        names = ("ref_x_m", "ref_y_m", "ref_z_m") if has_ref else ()
        columns = [header.index(c) for c in (*names, "x_m", "y_m", "z_m")]
        rows = []
        for line in f:
            fields = line.rstrip("\n").split(",")
            if len(fields) != len(header):
                continue
            try:
                rows.append([float(fields[i]) for i in columns])
            except ValueError:
                continue
    data = np.array(rows, dtype=float).reshape(-1, len(columns))
    flown = data[:, -3:]
    reference = data[:, :3] if has_ref else np.zeros((0, 3))
    return reference, flown
