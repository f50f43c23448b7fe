"""Schema migrations of the server's SQLite database.

The database holds one row in ``schema_version``. Each migration takes the schema from
version ``n - 1`` to ``n``; :func:`migrate` applies the missing ones in order, each in
its own transaction, so a crash half-way leaves the database at the last whole version.
Add a migration by appending to :data:`MIGRATIONS`; never edit one that has shipped.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Sequence

Migration = Callable[[sqlite3.Connection], None]


class SchemaError(RuntimeError):
    """The database was written by a newer version of the ground station."""


def _v1_initial(db: sqlite3.Connection) -> None:
    db.executescript(
        """
        CREATE TABLE meta (
            key TEXT PRIMARY KEY,
            value TEXT NOT NULL
        );
        CREATE TABLE missions (
            id INTEGER PRIMARY KEY AUTOINCREMENT,
            name TEXT NOT NULL,
            revision INTEGER NOT NULL,
            created_at TEXT NOT NULL,
            updated_at TEXT NOT NULL,
            deleted_at TEXT
        );
        CREATE TABLE mission_revisions (
            mission_id INTEGER NOT NULL REFERENCES missions(id),
            revision INTEGER NOT NULL,
            created_at TEXT NOT NULL,
            source TEXT NOT NULL,
            document TEXT NOT NULL,
            PRIMARY KEY (mission_id, revision)
        );
        CREATE TABLE flights (
            id INTEGER PRIMARY KEY AUTOINCREMENT,
            mission_id INTEGER REFERENCES missions(id),
            mission_revision INTEGER,
            mission_name TEXT NOT NULL,
            vehicle TEXT NOT NULL,
            simulated INTEGER NOT NULL,
            speed REAL,
            laps INTEGER,
            duration_s REAL,
            state TEXT NOT NULL,
            error TEXT NOT NULL DEFAULT '',
            created_at TEXT NOT NULL,
            started_at TEXT,
            ended_at TEXT,
            metrics TEXT
        );
        CREATE TABLE flight_files (
            flight_id INTEGER NOT NULL REFERENCES flights(id),
            kind TEXT NOT NULL,
            name TEXT NOT NULL,
            path TEXT NOT NULL,
            PRIMARY KEY (flight_id, kind, name)
        );
        CREATE INDEX flights_by_mission ON flights(mission_id);
        """
    )


#: Migration ``i`` (0-based) takes the schema to version ``i + 1``.
MIGRATIONS: tuple[Migration, ...] = (_v1_initial,)


def schema_version(db: sqlite3.Connection) -> int:
    """The database's schema version; 0 for an empty database."""
    row = db.execute(
        "SELECT name FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'"
    ).fetchone()
    if row is None:
        return 0
    version = db.execute("SELECT version FROM schema_version").fetchone()
    return int(version[0]) if version else 0


def migrate(db: sqlite3.Connection, migrations: Sequence[Migration] = MIGRATIONS) -> int:
    """Bring the schema up to date; returns the version it had before (0: new database)."""
    before = schema_version(db)
    if before > len(migrations):
        raise SchemaError(
            f"the database has schema version {before}; this ground station knows "
            f"{len(migrations)}: upgrade the ground station"
        )
    for version in range(before + 1, len(migrations) + 1):
        # executescript() commits first; BEGIN IMMEDIATE makes the migration and its
        # version bump one transaction.
        db.execute("BEGIN IMMEDIATE")
        try:
            if version == 1:
                db.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
            _run_in_transaction(db, migrations[version - 1])
            db.execute("DELETE FROM schema_version")
            db.execute("INSERT INTO schema_version (version) VALUES (?)", (version,))
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise
    return before


def _run_in_transaction(db: sqlite3.Connection, migration: Migration) -> None:
    # executescript() would COMMIT the open transaction; run its statements one by one.
    class _NoScript:
        def __init__(self, inner: sqlite3.Connection) -> None:
            self._inner = inner

        def executescript(self, script: str) -> None:
            for statement in _split_sql(script):
                self._inner.execute(statement)

        def execute(self, *args: object) -> sqlite3.Cursor:
            return self._inner.execute(*args)  # type: ignore[arg-type]

    migration(_NoScript(db))  # type: ignore[arg-type]


def _split_sql(script: str) -> list[str]:
    """Statements of a script (ours contain no semicolons inside strings or triggers)."""
    statements, current = [], []
    for line in script.splitlines():
        current.append(line)
        if sqlite3.complete_statement("\n".join(current)):
            statements.append("\n".join(current).strip())
            current = []
    tail = "\n".join(current).strip()
    if tail:
        statements.append(tail)
    return [s for s in statements if s]
