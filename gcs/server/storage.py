"""SQLite storage: missions with their revision history, flights and their files.

One database file (``gcs.sqlite3``, WAL journal) in the data directory, schema versioned
by :mod:`gcs.server.migrations`. Missions are stored as the project's mission JSON
(``gcs-mission``), one row per revision; a mission row points at its latest revision.
Deleting a mission hides it but keeps its revisions, so the flights flown with it still
say what they flew. Flight logs and plots are files under ``flights/<id>/``, referenced
by rows of ``flight_files`` with paths relative to the data directory.

Every write is one transaction: a mission that fails validation never reaches this
module, and a write that fails half-way leaves nothing behind.

A flight is described once, by :class:`FlightBase`: the stored record adds its files,
the HTTP response (:class:`gcs.server.models.FlightOut`) their URLs and the progress of
a flight in the air, and is validated from the record's attributes.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import math
import sqlite3
import threading
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import BaseModel, ConfigDict

from gcs.flight.outcome import Outcome
from gcs.mission import Mission, MissionError, dumps_json, load_mission, loads_json

from .lock import DataDirLock
from .migrations import migrate

__all__ = [
    "ACTIVE_FLIGHT_STATES",
    "ENDED_FLIGHT_STATES",
    "ConflictError",
    "FlightBase",
    "FlightFile",
    "FlightRecord",
    "FlightState",
    "MissionRecord",
    "NotFoundError",
    "RevisionRecord",
    "Store",
]

_log = logging.getLogger(__name__)

DB_NAME = "gcs.sqlite3"
#: A flight's state: in the air (the first three), then how it ended: the runner's
#: status (gcs.flight.outcome, :func:`ended_state`; ``error`` also when the server itself
#: could not fly it), or ``interrupted`` (the server stopped). Records of older servers
#: hold only the first seven, and ``failed`` for ``error``. ``reflying``: a campaign's
#: flight being flown again for History by a `gcs fly` process of its own, as fast as
#: possible; it is not the live flight, so it cannot be paused or aborted.
FlightState = Literal[
    "starting",
    "flying",
    "paused",
    "completed",
    "aborted",
    "error",
    "crashed",
    "lost_control",
    "diverged",
    "vehicle_lost",
    "interrupted",
    "reflying",
    "failed",  # before flight outcomes had names of their own (now "error")
]
#: Flight states of a flight still in the air; on open, such a flight was cut short.
ACTIVE_FLIGHT_STATES = ("starting", "flying", "paused", "reflying")
#: How a flight can have ended (every state but the active ones).
ENDED_FLIGHT_STATES: tuple[str, ...] = tuple(
    s for s in get_args(FlightState) if s not in ACTIVE_FLIGHT_STATES
)
_EXAMPLE_SUFFIXES = (".plan", ".waypoints", ".json")


def ended_state(report: Mapping[str, Any]) -> tuple[str, str]:
    """The state and error a flight's report files it with (see :data:`FlightState`).

    The runner's status is the state (``crashed``, ``diverged``, ...), its reason the
    error; a report without one (an older runner's) says only error, aborted or completed.
    """
    error = str(report.get("error") or "")
    status = str(report.get("status") or "")
    if status:
        return status, error or str(report.get("reason") or "")
    if error:
        return Outcome.ERROR.value, error
    if report.get("aborted") or not report.get("completed", True):
        return "aborted", ""
    return "completed", ""


class NotFoundError(KeyError):
    """No such mission, revision or flight."""


class ConflictError(RuntimeError):
    """The write was based on a revision that is no longer the latest."""


def utc_now() -> str:
    """Now as ISO 8601 UTC with milliseconds (sorts as text)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


@dataclass(frozen=True)
class MissionRecord:
    """A stored mission at its latest revision."""

    id: int
    name: str
    revision: int
    created_at: str
    updated_at: str
    document: str
    #: Where the latest revision came from: api, import:<file>, example:<file>.
    source: str = ""

    @functools.cached_property
    def mission(self) -> Mission:
        """The mission (validated again: the stored text is only ever a valid mission)."""
        return loads_json(self.document)

    @functools.cached_property
    def summary(self) -> dict[str, Any]:
        """Item counts and loop flag, read from the JSON without building the model."""
        doc = json.loads(self.document)
        items = doc.get("items", [])
        return {
            "items": len(items),
            "waypoints": sum(1 for i in items if i.get("kind") == "waypoint"),
            "loiters": sum(1 for i in items if i.get("kind") == "loiter"),
            "loops": doc.get("settings", {}).get("loop_to") is not None,
        }


@dataclass(frozen=True)
class RevisionRecord:
    """One revision of a mission; ``source`` says where it came from."""

    mission_id: int
    revision: int
    created_at: str
    source: str
    name: str
    document: str


@dataclass(frozen=True)
class FlightFile:
    """A file of flight ``flight_id``: ``kind`` is ``log``, ``replans``, ``events`` or ``plot``."""

    flight_id: int
    kind: str
    name: str
    path: str  # relative to the data directory


class FlightBase(BaseModel):
    """A flight: what flew, on what, how it went (one row of ``flights``).

    ``speed`` is simulated seconds per real second (null: as fast as possible);
    ``laps`` or ``duration_s`` ended it; ``metrics`` is the flight report, once filed.
    """

    id: int
    mission_id: int | None
    mission_revision: int | None
    mission_name: str
    vehicle: str
    simulated: bool
    speed: float | None
    laps: int | None
    duration_s: float | None
    state: FlightState
    error: str
    created_at: str
    started_at: str | None
    ended_at: str | None
    metrics: dict[str, Any] | None


class FlightRecord(FlightBase):
    """A stored flight and its files (a value: frozen, and every column accounted for)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    files: tuple[FlightFile, ...] = ()

    def file(self, kind: str, name: str | None = None) -> FlightFile | None:
        return next(
            (f for f in self.files if f.kind == kind and (name is None or f.name == name)),
            None,
        )


_FLIGHT_FIELDS = frozenset(
    {"state", "error", "started_at", "ended_at", "metrics", "speed", "laps", "duration_s"}
)


class Store:
    """The database of one data directory; safe to share between threads.

    One connection behind a lock: every operation is a handful of small statements,
    and SQLite serialises writers anyway.
    """

    def __init__(self, data_dir: Path, owner: str = "") -> None:
        """Open (and lock: :mod:`gcs.server.lock`) ``data_dir``; ``owner`` is who we are
        (the server's address), for the message a second opener gets."""
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.path = self.data_dir / DB_NAME
        self._lock = threading.RLock()
        # Before anything is read: a second server must not see the first's flight in
        # the air and mark it interrupted.
        self._dir_lock = DataDirLock(self.data_dir, owner)
        try:
            self._open()
        except BaseException:
            self._dir_lock.release()
            raise

    def _open(self) -> None:
        # isolation_level=None: transactions are explicit (BEGIN IMMEDIATE ... COMMIT).
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode = WAL")
        # NORMAL is durable across a process kill in WAL mode (only a power cut can
        # lose the last transactions) and keeps writes fast.
        self._db.execute("PRAGMA synchronous = NORMAL")
        self._db.execute("PRAGMA foreign_keys = ON")
        self._db.execute("PRAGMA busy_timeout = 5000")
        self.schema_version_before = migrate(self._db)
        self.interrupted_flights = self._mark_interrupted()

    # ------------------------------------------------------------------ plumbing
    def close(self) -> None:
        with self._lock:
            self._db.close()
            self._dir_lock.release()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def _query(self, sql: str, args: tuple = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    def get_meta(self, key: str) -> str | None:
        rows = self._query("SELECT value FROM meta WHERE key = ?", (key,))
        return rows[0]["value"] if rows else None

    def set_meta(self, key: str, value: str) -> None:
        with self._transaction() as db:
            db.execute(
                "INSERT INTO meta (key, value) VALUES (?, ?) "
                "ON CONFLICT(key) DO UPDATE SET value = excluded.value",
                (key, value),
            )

    def flight_dir(self, flight_id: int) -> Path:
        return self.data_dir / "flights" / str(flight_id)

    def resolve(self, relative: str) -> Path:
        """A stored relative path as a path on disk (refusing anything outside the data dir)."""
        path = (self.data_dir / relative).resolve()
        if not path.is_relative_to(self.data_dir.resolve()):
            raise NotFoundError(relative)
        return path

    # ------------------------------------------------------------------ missions
    def list_missions(self) -> list[MissionRecord]:
        rows = self._query(
            "SELECT m.id, m.name, m.revision, m.created_at, m.updated_at, r.document, r.source "
            "FROM missions m JOIN mission_revisions r "
            "ON r.mission_id = m.id AND r.revision = m.revision "
            "WHERE m.deleted_at IS NULL ORDER BY m.id"
        )
        return [MissionRecord(**dict(row)) for row in rows]

    def get_mission(self, mission_id: int) -> MissionRecord:
        rows = self._query(
            "SELECT m.id, m.name, m.revision, m.created_at, m.updated_at, r.document, r.source "
            "FROM missions m JOIN mission_revisions r "
            "ON r.mission_id = m.id AND r.revision = m.revision "
            "WHERE m.id = ? AND m.deleted_at IS NULL",
            (mission_id,),
        )
        if not rows:
            raise NotFoundError(f"mission {mission_id}")
        return MissionRecord(**dict(rows[0]))

    def create_mission(self, mission: Mission, source: str = "api") -> MissionRecord:
        """Store a (validated) mission as revision 1 of a new mission."""
        document = dumps_json(mission)
        now = utc_now()
        with self._transaction() as db:
            cur = db.execute(
                "INSERT INTO missions (name, revision, created_at, updated_at) VALUES (?, 1, ?, ?)",
                (mission.name, now, now),
            )
            mission_id = int(cur.lastrowid or 0)
            db.execute(
                "INSERT INTO mission_revisions (mission_id, revision, created_at, source, document)"
                " VALUES (?, 1, ?, ?, ?)",
                (mission_id, now, source, document),
            )
        return MissionRecord(mission_id, mission.name, 1, now, now, document, source)

    def update_mission(
        self,
        mission_id: int,
        mission: Mission,
        source: str = "api",
        expected_revision: int | None = None,
    ) -> MissionRecord:
        """Store a new revision; ``expected_revision`` guards against lost updates."""
        document = dumps_json(mission)
        now = utc_now()
        with self._transaction() as db:
            row = db.execute(
                "SELECT revision, created_at FROM missions WHERE id = ? AND deleted_at IS NULL",
                (mission_id,),
            ).fetchone()
            if row is None:
                raise NotFoundError(f"mission {mission_id}")
            if expected_revision is not None and row["revision"] != expected_revision:
                raise ConflictError(
                    f"mission {mission_id} is at revision {row['revision']}, "
                    f"not {expected_revision}: reload it and apply the change again"
                )
            revision = row["revision"] + 1
            db.execute(
                "INSERT INTO mission_revisions (mission_id, revision, created_at, source, document)"
                " VALUES (?, ?, ?, ?, ?)",
                (mission_id, revision, now, source, document),
            )
            db.execute(
                "UPDATE missions SET name = ?, revision = ?, updated_at = ? WHERE id = ?",
                (mission.name, revision, now, mission_id),
            )
        return MissionRecord(
            mission_id, mission.name, revision, row["created_at"], now, document, source
        )

    def delete_mission(self, mission_id: int) -> None:
        with self._transaction() as db:
            cur = db.execute(
                "UPDATE missions SET deleted_at = ? WHERE id = ? AND deleted_at IS NULL",
                (utc_now(), mission_id),
            )
            if cur.rowcount == 0:
                raise NotFoundError(f"mission {mission_id}")

    def revisions(self, mission_id: int) -> list[RevisionRecord]:
        self.get_mission(mission_id)  # 404 for a deleted or unknown mission
        rows = self._query(
            "SELECT mission_id, revision, created_at, source, document FROM mission_revisions "
            "WHERE mission_id = ? ORDER BY revision",
            (mission_id,),
        )
        return [_revision(row) for row in rows]

    def get_revision(self, mission_id: int, revision: int) -> RevisionRecord:
        """A revision, also of a deleted mission (a flight's record points at it)."""
        rows = self._query(
            "SELECT mission_id, revision, created_at, source, document FROM mission_revisions "
            "WHERE mission_id = ? AND revision = ?",
            (mission_id, revision),
        )
        if not rows:
            raise NotFoundError(f"mission {mission_id} revision {revision}")
        return _revision(rows[0])

    def seed_examples(self, examples_dir: Path | None) -> list[MissionRecord]:
        """Load the example missions once, on the first start of a data directory."""
        if examples_dir is None or self.get_meta("examples_loaded"):
            return []
        added = []
        for path in sorted(Path(examples_dir).iterdir()):
            if path.suffix.lower() not in _EXAMPLE_SUFFIXES:
                continue
            try:
                mission = load_mission(path)
            except MissionError as err:  # a broken example must not stop the server
                _log.warning("example mission not loaded: %s", err)
                continue
            added.append(self.create_mission(mission, source=f"example:{path.name}"))
        self.set_meta("examples_loaded", utc_now())
        return added

    # ------------------------------------------------------------------ flights
    def create_flight(
        self,
        *,
        mission_id: int | None,
        mission_revision: int | None,
        mission_name: str,
        vehicle: str,
        simulated: bool,
        speed: float | None,
        laps: int | None,
        duration_s: float | None,
    ) -> FlightRecord:
        now = utc_now()
        with self._transaction() as db:
            cur = db.execute(
                "INSERT INTO flights (mission_id, mission_revision, mission_name, vehicle, "
                "simulated, speed, laps, duration_s, state, created_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'starting', ?)",
                (
                    mission_id,
                    mission_revision,
                    mission_name,
                    vehicle,
                    int(simulated),
                    speed,
                    laps,
                    duration_s,
                    now,
                ),
            )
            flight_id = int(cur.lastrowid or 0)
        return self.get_flight(flight_id)

    def update_flight(self, flight_id: int, **fields: Any) -> FlightRecord:
        unknown = set(fields) - _FLIGHT_FIELDS
        if unknown:
            raise ValueError(f"not flight fields: {sorted(unknown)}")
        if "metrics" in fields and fields["metrics"] is not None:
            fields["metrics"] = json.dumps(
                finite_json(fields["metrics"]), allow_nan=False, default=_jsonable
            )
        if fields:
            assignments = ", ".join(f"{name} = ?" for name in fields)
            with self._transaction() as db:
                db.execute(
                    f"UPDATE flights SET {assignments} WHERE id = ?",
                    (*fields.values(), flight_id),
                )
        return self.get_flight(flight_id)

    def add_flight_file(self, flight_id: int, kind: str, name: str, path: Path) -> None:
        relative = Path(path).resolve().relative_to(self.data_dir.resolve()).as_posix()
        with self._transaction() as db:
            db.execute(
                "INSERT OR REPLACE INTO flight_files (flight_id, kind, name, path) "
                "VALUES (?, ?, ?, ?)",
                (flight_id, kind, name, relative),
            )

    def get_flight(self, flight_id: int) -> FlightRecord:
        rows = self._query("SELECT * FROM flights WHERE id = ?", (flight_id,))
        if not rows:
            raise NotFoundError(f"flight {flight_id}")
        files = self._query(
            "SELECT flight_id, kind, name, path FROM flight_files WHERE flight_id = ? "
            "ORDER BY kind, name",
            (flight_id,),
        )
        return _flight(rows[0], files)

    def list_flights(self) -> list[FlightRecord]:
        rows = self._query("SELECT * FROM flights ORDER BY id")
        files: dict[int, list[sqlite3.Row]] = {}
        for f in self._query(
            "SELECT flight_id, kind, name, path FROM flight_files ORDER BY kind, name"
        ):
            files.setdefault(f["flight_id"], []).append(f)
        return [_flight(row, files.get(row["id"], [])) for row in rows]

    def _mark_interrupted(self) -> list[int]:
        """Flights left "in the air" by a killed server: say so, keep their logs.

        A flight ended when its log last grew (the runner flushes it at least once a
        second), not when the server came back, which can be days later.
        """
        marks = ",".join("?" * len(ACTIVE_FLIGHT_STATES))
        with self._transaction() as db:
            rows = db.execute(
                f"SELECT id, started_at, created_at FROM flights WHERE state IN ({marks})",
                ACTIVE_FLIGHT_STATES,
            ).fetchall()
            for row in rows:
                ended_at = self._last_log_time(int(row[0])) or row[1] or row[2]
                db.execute(
                    "UPDATE flights SET state = 'interrupted', "
                    "error = 'the server stopped during the flight', "
                    "ended_at = COALESCE(ended_at, ?) WHERE id = ?",
                    (ended_at, int(row[0])),
                )
        return [int(row[0]) for row in rows]

    def _last_log_time(self, flight_id: int) -> str | None:
        """When the flight's logs were last written (ISO 8601 UTC), if it has any."""
        times = []
        for path in self.flight_dir(flight_id).glob("*.csv"):
            with contextlib.suppress(OSError):
                times.append(path.stat().st_mtime)
        if not times:
            return None
        stamp = datetime.fromtimestamp(max(times), UTC).isoformat(timespec="milliseconds")
        return stamp.replace("+00:00", "Z")


def _revision(row: sqlite3.Row) -> RevisionRecord:
    name = json.loads(row["document"]).get("name", "")
    return RevisionRecord(
        row["mission_id"], row["revision"], row["created_at"], row["source"], name, row["document"]
    )


def _flight(row: sqlite3.Row, files: list[sqlite3.Row]) -> FlightRecord:
    data = dict(row)
    data["simulated"] = bool(data["simulated"])
    data["metrics"] = json.loads(data["metrics"]) if data["metrics"] else None
    return FlightRecord(
        **data,
        files=tuple(FlightFile(f["flight_id"], f["kind"], f["name"], f["path"]) for f in files),
    )


def finite_json(value: Any) -> Any:
    """A JSON-ready copy with NaN and infinities as None (JSON has no such numbers)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        return finite_json(value.item())
    return value


def _jsonable(value: object) -> object:
    """numpy scalars and paths in a metrics report, as JSON values."""
    if hasattr(value, "item"):
        return value.item()
    return str(value)
