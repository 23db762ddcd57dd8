"""The review store's SQL schema (version :data:`SCHEMA_VERSION`, in ``PRAGMA user_version``), its migrations,
and the check that a file is a review store.

Tables: ``episodes`` (the current state per episode, keyed by its path relative to the folder, POSIX style; the
status decision's own parameters, preset, who and when in ``status_*``), ``tags``, ``flags`` (one per frame: a
label and a note) and ``history`` (every change: :mod:`.history`), append-only (triggers refuse UPDATE and
DELETE); ``checks`` (the last automatic check of each episode: ``robopaint-studio check``, its numbers as real
columns to sort on and its whole summary as JSON) and ``check_flags`` (that check's per-frame quality flags,
apart from the reviewers' own ``flags``). Schema 1 had no ``status_*`` decision columns, schema 2 no checks;
opening an older store where it can be written migrates it; read-only, a schema-2 store reads as one without
checks (:func:`read_only_statements`).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from pathlib import Path

from .records import STATUSES
from .store_errors import ReviewStoreError

__all__ = [
    "CHECKS_SCHEMA",
    "CHECK_TABLES",
    "MIGRATE_1_2",
    "SCHEMA",
    "SCHEMA_VERSION",
    "TABLES",
    "check_schema",
    "read_only_statements",
    "schema_statements",
    "split_statements",
    "upgrade_statements",
]

#: ``PRAGMA user_version`` of the schema below (1: before the ``status_*`` decision columns; 2: before the
#: ``checks`` and ``check_flags`` tables).
SCHEMA_VERSION = 3

#: the automatic checks (schema 3): one row per episode, replaced by each new check of it. Every number a
#: table sorts on is a real column (NULL where not measured); ``summary`` holds all of them and more (JSON);
#: ``details`` what else the check found, as text (JSON: anomalies, notes, how it was run).
#: ``outcome``: 'checked', or 'failed' (the episode could not be checked: ``error`` says why).
CHECKS_SCHEMA = """
CREATE TABLE {prefix}checks (
    episode TEXT PRIMARY KEY{references},
    outcome TEXT NOT NULL CHECK (outcome IN ('checked', 'failed')),
    error TEXT,
    success INTEGER,
    contact_error_mm REAL,
    pos_dev_mean_mm REAL,
    pos_dev_max_mm REAL,
    rot_dev_max_deg REAL,
    final_pos_dev_mm REAL,
    penetration_max_mm REAL,
    pad_agreement REAL,
    drop_frame INTEGER,
    retarget_contact_error_mm REAL,
    tip_pos_mean_mm REAL,
    unreachable_frames INTEGER,
    anomalies INTEGER,
    quality_flags INTEGER,
    seconds REAL,
    params_hash TEXT,
    physics_hash TEXT,
    preset TEXT,
    file_size INTEGER,
    file_mtime_ns INTEGER,
    checked_by TEXT NOT NULL,
    checked_at TEXT NOT NULL,
    checked_epoch REAL NOT NULL,
    summary TEXT NOT NULL,
    details TEXT NOT NULL DEFAULT '{{}}'
);
CREATE TABLE {prefix}check_flags (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    episode TEXT NOT NULL{references},
    frame INTEGER NOT NULL CHECK (frame >= 0),
    end_frame INTEGER NOT NULL CHECK (end_frame >= frame),
    kind TEXT NOT NULL,
    detail TEXT NOT NULL DEFAULT ''
);
CREATE INDEX {prefix}check_flags_by_episode ON check_flags (episode, frame);
"""

SCHEMA = f"""
CREATE TABLE episodes (
    episode TEXT PRIMARY KEY,
    status TEXT NOT NULL DEFAULT 'unreviewed' CHECK (status IN ({", ".join(repr(s) for s in STATUSES)})),
    notes TEXT NOT NULL DEFAULT '',
    revision INTEGER NOT NULL DEFAULT 0,
    updated_by TEXT,
    updated_at TEXT,
    updated_epoch REAL,
    params_hash TEXT,
    status_params_hash TEXT,
    status_params TEXT,
    status_preset TEXT,
    status_by TEXT,
    status_at TEXT,
    status_epoch REAL
);
CREATE TABLE tags (
    episode TEXT NOT NULL REFERENCES episodes(episode),
    tag TEXT NOT NULL,
    PRIMARY KEY (episode, tag)
);
CREATE TABLE flags (
    episode TEXT NOT NULL REFERENCES episodes(episode),
    frame INTEGER NOT NULL CHECK (frame >= 0),
    label TEXT NOT NULL,
    note TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (episode, frame)
);
CREATE TABLE history (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    episode TEXT NOT NULL,
    revision INTEGER NOT NULL,
    action TEXT NOT NULL,
    frame INTEGER,
    before TEXT,
    after TEXT,
    user TEXT NOT NULL,
    at TEXT NOT NULL,
    epoch REAL NOT NULL,
    params_hash TEXT
);
CREATE INDEX history_by_episode ON history (episode, id);
CREATE TRIGGER history_no_update BEFORE UPDATE ON history BEGIN SELECT RAISE(ABORT, 'history is append-only'); END;
CREATE TRIGGER history_no_delete BEFORE DELETE ON history BEGIN SELECT RAISE(ABORT, 'history is append-only'); END;
""" + CHECKS_SCHEMA.format(prefix="", references=" REFERENCES episodes(episode)")
#: the tables every review store has (schema 3 adds :data:`CHECK_TABLES`)
TABLES = {"episodes", "tags", "flags", "history"}
CHECK_TABLES = {"checks", "check_flags"}
# schema 1 -> 2: the decision's own columns, filled from the history for decisions made before
MIGRATE_1_2 = (
    "ALTER TABLE episodes ADD COLUMN status_params TEXT",
    "ALTER TABLE episodes ADD COLUMN status_preset TEXT",
    "ALTER TABLE episodes ADD COLUMN status_by TEXT",
    "ALTER TABLE episodes ADD COLUMN status_at TEXT",
    "ALTER TABLE episodes ADD COLUMN status_epoch REAL",
    "UPDATE episodes SET (status_by, status_at, status_epoch) = (SELECT h.user, h.at, h.epoch FROM history h "
    "WHERE h.episode = episodes.episode AND h.action = 'status' ORDER BY h.id DESC LIMIT 1)",
)


def check_schema(db: sqlite3.Connection, path: Path) -> int:
    """The store's schema version, 0 for an empty database; :class:`ReviewStoreError` for anything else."""
    version = int(db.execute("PRAGMA user_version").fetchone()[0])
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")} - {"sqlite_sequence"}
    if version == 0 and not tables:
        return 0
    if version > SCHEMA_VERSION:
        raise ReviewStoreError(
            f"{path}: review store schema {version} is newer than this program's ({SCHEMA_VERSION}); update it"
        )
    needed = TABLES | CHECK_TABLES if version >= 3 else TABLES
    if version not in (1, 2, SCHEMA_VERSION) or not needed.issubset(tables):
        raise ReviewStoreError(
            f"{path}: a SQLite file that is not a review store (schema {version}, tables {sorted(tables)}); "
            "it was left untouched"
        )
    return version


def split_statements(script: str) -> list[str]:
    """Split the schema into statements (triggers hold ``;`` inside ``BEGIN ... END``)."""
    out, buf = [], ""
    for line in script.strip().splitlines():
        buf += line + "\n"
        if sqlite3.complete_statement(buf):
            out.append(buf.strip())
            buf = ""
    return out


def schema_statements() -> list[str]:
    """The statements that create the current schema in an empty database."""
    return split_statements(SCHEMA)


def upgrade_statements(version: int) -> Sequence[str]:
    """The statements that bring a store of schema ``version`` (0: an empty database; see :func:`check_schema`)
    to :data:`SCHEMA_VERSION`."""
    if version == 0:
        return schema_statements()
    steps: list[str] = []
    if version <= 1:
        steps += MIGRATE_1_2
    if version <= 2:
        steps += split_statements(CHECKS_SCHEMA.format(prefix="", references=" REFERENCES episodes(episode)"))
    return steps


def read_only_statements(version: int) -> Sequence[str]:
    """On a read-only connection to a store of schema ``version``: the statements that make it read as the current
    schema without writing it (schema 2: empty ``checks`` and ``check_flags`` as temporary tables, which shadow
    nothing and vanish with the connection)."""
    if version == 2:
        return split_statements(CHECKS_SCHEMA.format(prefix="temp.", references=""))
    return ()
