"""Review decisions for the episodes of one folder, saved as they are made: ``<folder>/.robopaint/review.sqlite``.

Per episode (keyed by its path relative to the folder, POSIX style): a status, tags, notes and per-frame flags
(one flag per frame: a label and a note). Every change is one committed SQLite transaction that updates the
current-state tables and appends a row to ``history`` (who, when in UTC ISO 8601 and epoch seconds, the
retargeting parameter hash, the value before and after); ``history`` is append-only (triggers refuse UPDATE and
DELETE). Each episode has a ``revision`` (its number of changes) and the store a global change counter
(:meth:`ReviewStore.store_revision`, the last history id) that GUI clients poll to see that something changed.

A status change also keeps what it was decided under: the retargeting parameters themselves (JSON), their
preset's name, who and when (``status_*``), so an export can use exactly the approved parameters and report
the approval time apart from the last edit.

Concurrency: WAL journal, ``synchronous=FULL`` (a commit is on disk when the call returns), a busy timeout,
and ``BEGIN IMMEDIATE`` for every write, so several processes can write at once. Within a process there is
one SQLite connection per store file, shared by every :meth:`ReviewStore.open` of it (reference counted) under
one lock, so any thread (viser callbacks, an export) may call any method. Why one: SQLite's locks are POSIX
advisory locks, and closing *any* descriptor of the database file drops every lock the process holds on it;
a second connection closed, or the file opened with ``open()`` to sniff its header, left the live connection
unlocked, and an outside reader then deleted its write-ahead log with the decisions in it. So the file is
never opened here except through that one connection, and every commit checks that its log is still the one
it writes to. WAL needs a local file system (not NFS/SMB).

Where the file is: :class:`~.state.StateDir` (``--state-dir DIR``: ``DIR/review.sqlite``). Read-only: where the
state cannot be written (data on a read-only mount), :func:`open_store` opens it read-only (SQLite
``mode=ro``, or ``immutable=1`` when not even its ``-shm`` can be created beside a store that has no write-ahead
log left, so the file alone holds every commit); a folder without a store gets an empty one in memory. Every
mutator of a read-only handle raises :class:`ReadOnlyStoreError` saying how to review the folder.
"""

from __future__ import annotations

import contextlib
import json
import operator
import os
import sqlite3
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path, PurePath, PurePosixPath
from typing import Any, Literal, get_args

from ..errors import RobopaintError
from .state import STORE_DIR, STORE_NAME, ReadOnlyError, StateDir, is_read_only_error  # noqa: F401 (re-exported)

Status = Literal["unreviewed", "approved", "rejected", "needs_work"]
STATUSES: tuple[str, ...] = get_args(Status)
Action = Literal["status", "tag_add", "tag_remove", "notes", "flag_set", "flag_clear"]

#: ``PRAGMA user_version`` of the schema below (1: before the ``status_*`` decision columns).
SCHEMA_VERSION = 2
BUSY_TIMEOUT_MS = 15_000
#: the longest text kept per field, in characters: a page (or a crafted client) can send any length, and
#: every change is kept for ever in the history
TEXT_LIMITS: dict[str, int] = {"tag": 64, "label": 128, "note": 2_000, "notes": 20_000, "user": 64, "preset": 128}
#: most tags one episode may carry
MAX_TAGS = 100
#: an episode's history takes no more changes past this many rows or this many bytes of values
HISTORY_LIMIT_ROWS = 20_000
HISTORY_LIMIT_BYTES = 16 * 1024 * 1024

_SCHEMA = f"""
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
"""
_TABLES = {"episodes", "tags", "flags", "history"}
# schema 1 -> 2: the decision's own columns, filled from the history for decisions made before
_MIGRATE_1_2 = (
    "ALTER TABLE episodes ADD COLUMN status_params TEXT",
    "ALTER TABLE episodes ADD COLUMN status_preset TEXT",
    "ALTER TABLE episodes ADD COLUMN status_by TEXT",
    "ALTER TABLE episodes ADD COLUMN status_at TEXT",
    "ALTER TABLE episodes ADD COLUMN status_epoch REAL",
    "UPDATE episodes SET (status_by, status_at, status_epoch) = (SELECT h.user, h.at, h.epoch FROM history h "
    "WHERE h.episode = episodes.episode AND h.action = 'status' ORDER BY h.id DESC LIMIT 1)",
)


class ReviewStoreError(RobopaintError):
    """The review store file cannot be used (not SQLite, damaged, newer schema); the message names the file."""


class ReadOnlyStoreError(ReviewStoreError, ReadOnlyError):
    """The store cannot be written here (a read-only handle, or a folder that refuses the write); the message
    names the folder and says how to review it (``--state-dir``); ``where``: why, alone."""

    def __init__(self, where: str) -> None:
        super().__init__(read_only_message(where))
        self.where = where


@dataclass(frozen=True)
class Flag:
    """A flag on one observation frame (0-based index into the reference clock)."""

    frame: int
    label: str
    note: str = ""


@dataclass(frozen=True)
class EpisodeReview:
    """The current review state of one episode.

    ``revision``: number of changes so far (0: never touched). ``updated_*``: the last change of any kind
    (``updated_at`` UTC ISO 8601, ``updated_epoch`` seconds). ``params_hash``: the retargeting parameter hash
    recorded with the last change; ``status_params_hash``: the one recorded with the last status change (what
    an approval was decided under).
    """

    episode: str
    status: Status = "unreviewed"
    tags: frozenset[str] = frozenset()
    notes: str = ""
    flags: tuple[Flag, ...] = ()
    revision: int = 0
    updated_by: str | None = None
    updated_at: str | None = None
    updated_epoch: float | None = None
    params_hash: str | None = None
    status_params_hash: str | None = None
    status_params: dict[str, Any] | None = None
    status_preset: str | None = None
    status_by: str | None = None
    status_at: str | None = None
    status_epoch: float | None = None

    def flag(self, frame: int) -> Flag | None:
        return next((f for f in self.flags if f.frame == frame), None)


@dataclass(frozen=True)
class Change:
    """One row of the audit history. ``before`` / ``after``: the value changed (a status, a tag, the notes,
    or a flag as ``{"label", "note"}``; ``None`` where there was none). ``id`` increases across the store."""

    id: int
    episode: str
    revision: int
    action: Action
    frame: int | None
    before: Any
    after: Any
    user: str
    at: str
    epoch: float
    params_hash: str | None


def store_path(folder: str | Path) -> Path:
    """``<folder>/.robopaint/review.sqlite`` (the default place: :attr:`StateDir.store_path`)."""
    return StateDir(Path(folder)).store_path


def read_only_message(where: str) -> str:
    """What a refused change says: why, and how to review the folder anyway."""
    return (
        f"{where}: review decisions and edits cannot be saved here; to review this folder, serve it with "
        "--state-dir DIR (a writable folder elsewhere that keeps the review store and sidecars)"
    )


def open_store(state: StateDir) -> ReviewStore:
    """The store of ``state``: read-write where it can be written, else read-only (its
    :attr:`ReviewStore.read_only_reason` says why). A state with a root (``--state-dir``) must be writable:
    :meth:`StateDir.prepare` first."""
    reason = state.read_only_reason()
    if reason is None:
        try:
            return ReviewStore.open(state)
        except ReadOnlyStoreError as exc:  # os.access said yes, the file system said no (EROFS, chattr +i, ...)
            if state.root is not None:
                raise
            reason = exc.where
    return ReviewStore.open(state, read_only=True, reason=reason)


def episode_key(episode: str | PurePath) -> str:
    """The store's key of an episode: its path relative to the folder, POSIX style (``a/b.hdf5``).

    Raises ``ValueError`` for an empty, absolute or ``..`` path.
    """
    text = episode.as_posix() if isinstance(episode, PurePath) else str(episode)
    path = PurePosixPath(text)
    if not text or path.is_absolute() or ".." in path.parts or str(path) == ".":
        raise ValueError(f"episode {str(episode)!r}: expected a path relative to the review folder, e.g. 'a/b.hdf5'")
    return str(path)


def _now() -> tuple[str, float]:
    epoch = time.time()
    return datetime.fromtimestamp(epoch, UTC).isoformat(timespec="milliseconds"), epoch


def _check_user(user: str) -> str:
    if not isinstance(user, str) or not user.strip():
        raise ValueError(f"user: expected a non-empty user name, got {str(user)[:80]!r}")
    _check_text("user", user, empty=False, strip=False)
    return user


def _check_not_folder(path: Path) -> None:
    """Refuse a store path that is not a file (stat only: the file itself is opened by SQLite alone, see the
    module docstring; SQLite refuses a file that is not a database without writing to it)."""
    if path.exists() and not path.is_file():
        raise ReviewStoreError(
            f"{path}: expected a SQLite review store file, found a {'folder' if path.is_dir() else 'non-file'}"
        )


def _file_id(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino


class _Connection:
    """The one SQLite connection of this process to one store file, shared by its :class:`ReviewStore` handles.

    ``wal``: (device, inode) of the write-ahead log it writes to, checked after every commit.
    """

    def __init__(self, key: str, path: Path, db: sqlite3.Connection, *, read_only: bool = False) -> None:
        self.key, self.path, self.db = key, path, db
        self.read_only = read_only
        self.lock = threading.RLock()
        self.handles = 0
        self.wal_path = Path(str(path) + "-wal")
        self.wal = _file_id(self.wal_path)


# The process's connections by the store file's real path (POSIX locks are per process and per file: see the
# module docstring); guarded by _CONNECTIONS_LOCK.
_CONNECTIONS: dict[str, _Connection] = {}
_CONNECTIONS_LOCK = threading.Lock()


class ReviewStore:
    """The review decisions of one folder. Open with :meth:`open`; thread-safe; close with :meth:`close`.

    Every mutator commits before returning and returns the :class:`Change` it recorded, or ``None`` when the
    call changed nothing (tag already there, notes identical, ...). Mutator arguments after ``episode`` (and
    ``frame``) are keyword-only.
    """

    def __init__(self, folder: Path, path: Path, connection: _Connection, *, read_only_reason: str | None = None
                 ) -> None:  # fmt: skip
        self.folder = folder
        self.path = path
        #: why this handle cannot change anything (None: it can); see :func:`open_store`
        self.read_only_reason = read_only_reason
        self._shared: _Connection | None = connection
        self._lock = connection.lock

    @property
    def read_only(self) -> bool:
        return self.read_only_reason is not None

    # -- opening ---------------------------------------------------------------------------------------------
    @classmethod
    def open(cls, folder: str | Path | StateDir, *, read_only: bool = False, reason: str | None = None
             ) -> ReviewStore:  # fmt: skip
        """Open (creating if needed) the store of ``folder`` (a data folder, or a :class:`StateDir` naming where
        its state lives): a handle on this process's one connection to it. ``read_only``: nothing is created or
        written (a missing store reads as empty; ``reason`` says why, for :class:`ReadOnlyStoreError`). Raises
        :class:`ReviewStoreError` naming the file when it is not a usable review store (:class:`ReadOnlyStoreError`
        when its folder refuses the write); ``NotADirectoryError`` when ``folder`` is not a folder."""
        state = folder if isinstance(folder, StateDir) else StateDir(Path(folder))
        if not state.data.is_dir():
            raise NotADirectoryError(f"{state.data}: not a folder (the review store lives in <folder>/{STORE_DIR}/)")
        path = state.store_path
        if path.parent.exists() and not path.parent.is_dir():
            raise ReviewStoreError(f"{path.parent}: expected the folder of the review store, found a file")
        if not read_only:
            try:
                path.parent.mkdir(exist_ok=True)
            except OSError as exc:
                if is_read_only_error(exc):
                    raise ReadOnlyStoreError(f"{path.parent} cannot be created ({exc.strerror})") from None
                raise
        _check_not_folder(path)
        key = os.path.realpath(path)
        with _CONNECTIONS_LOCK:
            shared = _CONNECTIONS.get(key)
            if shared is not None and shared.read_only and not read_only:
                raise ReviewStoreError(f"{path}: opened read-only by this process; it cannot be written now")
            if shared is None:
                db = _connect_read_only(path) if read_only else _connect(path)
                shared = _Connection(key, path, db, read_only=read_only)
                _CONNECTIONS[key] = shared
            shared.handles += 1
        why = (reason or f"{path} is opened read-only") if read_only else None
        return cls(state.data, path, shared, read_only_reason=why)

    def close(self) -> None:
        """Close this handle (idempotent; later calls raise ``ReviewStoreError``); the connection closes with
        the process's last handle on the store."""
        with _CONNECTIONS_LOCK:
            shared, self._shared = self._shared, None
            if shared is None:
                return
            shared.handles -= 1
            if shared.handles == 0:
                del _CONNECTIONS[shared.key]
                with shared.lock:
                    shared.db.close()

    def __enter__(self) -> ReviewStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading ---------------------------------------------------------------------------------------------
    def get(self, episode: str | PurePath) -> EpisodeReview:
        """The current state of ``episode`` (an ``unreviewed`` default when it has none)."""
        key = episode_key(episode)
        with self._read() as db:
            return self._load(db, key)

    def all(self) -> dict[str, EpisodeReview]:
        """Every episode with a recorded state, by key (episodes not in it are ``unreviewed``)."""
        with self._read() as db:
            rows = db.execute("SELECT * FROM episodes ORDER BY episode").fetchall()
            tags: dict[str, set[str]] = {}
            for ep, tag in db.execute("SELECT episode, tag FROM tags"):
                tags.setdefault(ep, set()).add(tag)
            flags: dict[str, list[Flag]] = {}
            for ep, frame, label, note in db.execute("SELECT episode, frame, label, note FROM flags ORDER BY frame"):
                flags.setdefault(ep, []).append(Flag(frame, label, note))
        return {r["episode"]: _review(r, tags.get(r["episode"], set()), flags.get(r["episode"], [])) for r in rows}

    def revision(self, episode: str | PurePath) -> int:
        """How many changes ``episode`` has had (0: none); increases by one with each change."""
        key = episode_key(episode)
        with self._read() as db:
            row = db.execute("SELECT revision FROM episodes WHERE episode = ?", (key,)).fetchone()
        return int(row[0]) if row else 0

    def store_revision(self) -> int:
        """The id of the last change in the whole store (0: none): a cheap poll for "anything changed"."""
        with self._read() as db:
            row = db.execute("SELECT MAX(id) FROM history").fetchone()
        return int(row[0] or 0)

    def history(self, episode: str | PurePath) -> list[Change]:
        """Every change of ``episode``, oldest first."""
        key = episode_key(episode)
        with self._read() as db:
            rows = db.execute("SELECT * FROM history WHERE episode = ? ORDER BY id", (key,)).fetchall()
        return [_change(r) for r in rows]

    def changes_since(self, change_id: int) -> list[Change]:
        """Every change in the store with an id above ``change_id`` (see :meth:`store_revision`), oldest first."""
        with self._read() as db:
            rows = db.execute("SELECT * FROM history WHERE id > ? ORDER BY id", (int(change_id),)).fetchall()
        return [_change(r) for r in rows]

    # -- writing ---------------------------------------------------------------------------------------------
    def set_status(
        self,
        episode: str | PurePath,
        status: Status,
        *,
        user: str,
        params_hash: str | None = None,
        params: Mapping[str, Any] | None = None,
        preset: str | None = None,
    ) -> Change | None:
        """Set the status (one of :data:`STATUSES`); raises ``ValueError`` naming them for anything else.
        ``params`` (the retargeting parameter values, JSON-able) and ``preset`` (their preset's name) are kept
        with the decision beside ``params_hash``. Setting the same status again is recorded when
        ``params_hash`` differs (a re-approval)."""
        if status not in STATUSES:
            raise ValueError(f"status {status!r}: expected one of {', '.join(STATUSES)}")
        if preset is not None:
            _check_text("preset", preset, empty=False)
        params_json = None if params is None else json.dumps(dict(params), sort_keys=True, allow_nan=False)
        with self._write(episode, user) as (db, key):
            old, old_hash = db.execute(
                "SELECT status, status_params_hash FROM episodes WHERE episode = ?", (key,)
            ).fetchone()
            if old == status and old_hash == params_hash:
                return None
            change = self._record(db, key, "status", None, old, status, user, params_hash)
            db.execute(
                "UPDATE episodes SET status = ?, status_params_hash = ?, status_params = ?, status_preset = ?, "
                "status_by = ?, status_at = ?, status_epoch = ? WHERE episode = ?",
                (status, params_hash, params_json, preset, user, change.at, change.epoch, key),
            )
            return change

    def add_tag(self, episode: str | PurePath, tag: str, *, user: str, params_hash: str | None = None) -> Change | None:
        """Add ``tag`` (non-empty, surrounding blanks stripped); ``None`` when it was already there."""
        tag = _check_text("tag", tag, empty=False)
        with self._write(episode, user) as (db, key):
            if db.execute("SELECT 1 FROM tags WHERE episode = ? AND tag = ?", (key, tag)).fetchone():
                return None
            (n_tags,) = db.execute("SELECT COUNT(*) FROM tags WHERE episode = ?", (key,)).fetchone()
            if n_tags >= MAX_TAGS:
                raise ValueError(f"tag: {key!r} has {n_tags} tags already, at most {MAX_TAGS} are kept")
            db.execute("INSERT INTO tags (episode, tag) VALUES (?, ?)", (key, tag))
            return self._record(db, key, "tag_add", None, None, tag, user, params_hash)

    def remove_tag(
        self, episode: str | PurePath, tag: str, *, user: str, params_hash: str | None = None
    ) -> Change | None:
        """Remove ``tag``; ``None`` when it was not there."""
        tag = _check_text("tag", tag, empty=False)
        with self._write(episode, user) as (db, key):
            if db.execute("DELETE FROM tags WHERE episode = ? AND tag = ?", (key, tag)).rowcount == 0:
                return None
            return self._record(db, key, "tag_remove", None, tag, None, user, params_hash)

    def set_notes(
        self, episode: str | PurePath, notes: str, *, user: str, params_hash: str | None = None
    ) -> Change | None:
        """Replace the free-text notes; ``None`` when they are unchanged."""
        notes = _check_text("notes", notes, empty=True, strip=False)
        with self._write(episode, user) as (db, key):
            (old,) = db.execute("SELECT notes FROM episodes WHERE episode = ?", (key,)).fetchone()
            if old == notes:
                return None
            db.execute("UPDATE episodes SET notes = ? WHERE episode = ?", (notes, key))
            return self._record(db, key, "notes", None, old, notes, user, params_hash)

    def set_flag(
        self,
        episode: str | PurePath,
        frame: int,
        *,
        label: str,
        note: str = "",
        user: str,
        params_hash: str | None = None,
    ) -> Change | None:
        """Flag observation frame ``frame`` (>= 0) with ``label`` and ``note`` (replacing its flag, if any)."""
        frame = _check_frame(frame)
        label = _check_text("label", label, empty=False)
        note = _check_text("note", note, empty=True, strip=False)
        with self._write(episode, user) as (db, key):
            row = db.execute("SELECT label, note FROM flags WHERE episode = ? AND frame = ?", (key, frame)).fetchone()
            old = {"label": row[0], "note": row[1]} if row else None
            new = {"label": label, "note": note}
            if old == new:
                return None
            db.execute(
                "INSERT INTO flags (episode, frame, label, note) VALUES (?, ?, ?, ?) "
                "ON CONFLICT (episode, frame) DO UPDATE SET label = excluded.label, note = excluded.note",
                (key, frame, label, note),
            )
            return self._record(db, key, "flag_set", frame, old, new, user, params_hash)

    def clear_flag(
        self, episode: str | PurePath, frame: int, *, user: str, params_hash: str | None = None
    ) -> Change | None:
        """Remove the flag of ``frame``; ``None`` when it had none."""
        frame = _check_frame(frame)
        with self._write(episode, user) as (db, key):
            row = db.execute("SELECT label, note FROM flags WHERE episode = ? AND frame = ?", (key, frame)).fetchone()
            if row is None:
                return None
            db.execute("DELETE FROM flags WHERE episode = ? AND frame = ?", (key, frame))
            return self._record(
                db, key, "flag_clear", frame, {"label": row[0], "note": row[1]}, None, user, params_hash
            )

    # -- internals -------------------------------------------------------------------------------------------
    def _conn(self) -> sqlite3.Connection:
        if self._shared is None:
            raise ReviewStoreError(f"{self.path}: the review store is closed")
        return self._shared.db

    def _check_log(self) -> None:
        """After a commit: the write-ahead log it went to must still be the file on disk. Another program
        that deletes or replaces it (the lost-decisions bug) makes the change unsaved: say so, never "saved"."""
        shared = self._shared
        assert shared is not None
        if shared.wal is None:  # a log SQLite had not made yet when the store was opened
            shared.wal = _file_id(shared.wal_path)
        elif _file_id(shared.wal_path) != shared.wal:
            raise ReviewStoreError(
                f"{self.path}: its write-ahead log {shared.wal_path.name} was deleted or replaced by another "
                "program, so the last change may not be on disk; restart the workstation and check it"
            )

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        """One read transaction: every SELECT inside sees the same committed snapshot."""
        with self._lock:
            db = self._conn()
            try:
                db.execute("BEGIN")
                try:
                    yield db
                finally:
                    db.execute("COMMIT")
            except sqlite3.DatabaseError as exc:
                raise ReviewStoreError(f"{self.path}: cannot read the review store ({exc})") from exc

    @contextmanager
    def _write(self, episode: str | PurePath, user: str) -> Iterator[tuple[sqlite3.Connection, str]]:
        """One ``BEGIN IMMEDIATE`` ... ``COMMIT`` transaction with the episode's row present; rolled back on error."""
        key = episode_key(episode)
        _check_user(user)
        if self.read_only_reason is not None:
            raise ReadOnlyStoreError(self.read_only_reason)
        with self._lock:
            db = self._conn()
            try:
                db.execute("BEGIN IMMEDIATE")
            except sqlite3.DatabaseError as exc:
                raise ReviewStoreError(f"{self.path}: cannot write the review store ({exc})") from exc
            try:
                db.execute("INSERT OR IGNORE INTO episodes (episode) VALUES (?)", (key,))
                yield db, key
            except BaseException as exc:
                with contextlib.suppress(sqlite3.Error):
                    db.execute("ROLLBACK")
                if isinstance(exc, sqlite3.DatabaseError):
                    raise ReviewStoreError(f"{self.path}: cannot write the review store ({exc})") from exc
                raise
            else:
                try:
                    db.execute("COMMIT")
                except sqlite3.DatabaseError as exc:
                    with contextlib.suppress(sqlite3.Error):
                        db.execute("ROLLBACK")
                    raise ReviewStoreError(f"{self.path}: cannot write the review store ({exc})") from exc
                self._check_log()

    def _record(
        self,
        db: sqlite3.Connection,
        key: str,
        action: Action,
        frame: int | None,
        before: Any,
        after: Any,
        user: str,
        params_hash: str | None,
    ) -> Change:
        before_json, after_json = json.dumps(before), json.dumps(after)
        rows, size = db.execute(
            "SELECT COUNT(*), COALESCE(SUM(LENGTH(CAST(before AS BLOB)) + LENGTH(CAST(after AS BLOB))), 0) "
            "FROM history WHERE episode = ?",
            (key,),
        ).fetchone()
        if rows >= HISTORY_LIMIT_ROWS or size + len(before_json) + len(after_json) > HISTORY_LIMIT_BYTES:
            raise ReviewStoreError(
                f"{self.path}: the history of {key!r} is full ({rows} changes, {size / 2**20:.1f} MiB; at most "
                f"{HISTORY_LIMIT_ROWS} changes and {HISTORY_LIMIT_BYTES / 2**20:.0f} MiB are kept per episode): "
                "this change was not saved"
            )
        at, epoch = _now()
        db.execute(
            "UPDATE episodes SET revision = revision + 1, updated_by = ?, updated_at = ?, updated_epoch = ?, "
            "params_hash = ? WHERE episode = ?",
            (user, at, epoch, params_hash, key),
        )
        (revision,) = db.execute("SELECT revision FROM episodes WHERE episode = ?", (key,)).fetchone()
        cur = db.execute(
            "INSERT INTO history (episode, revision, action, frame, before, after, user, at, epoch, params_hash) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (key, revision, action, frame, before_json, after_json, user, at, epoch, params_hash),
        )
        return Change(cur.lastrowid or 0, key, revision, action, frame, before, after, user, at, epoch, params_hash)

    def _load(self, db: sqlite3.Connection, key: str) -> EpisodeReview:
        row = db.execute("SELECT * FROM episodes WHERE episode = ?", (key,)).fetchone()
        if row is None:
            return EpisodeReview(episode=key)
        tags = {t for (t,) in db.execute("SELECT tag FROM tags WHERE episode = ?", (key,))}
        flags = [
            Flag(f, lab, note)
            for f, lab, note in db.execute(
                "SELECT frame, label, note FROM flags WHERE episode = ? ORDER BY frame", (key,)
            )
        ]
        return _review(row, tags, flags)


def _connect(path: Path) -> sqlite3.Connection:
    """The connection to ``path``, checked and prepared (:func:`_prepare`); :class:`ReviewStoreError` naming
    the file when it is not a usable review store."""
    try:
        db = sqlite3.connect(path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None, check_same_thread=False)
    except sqlite3.Error as exc:
        if _refused_by_place(exc):
            raise ReadOnlyStoreError(f"{path} cannot be created ({exc})") from exc
        raise ReviewStoreError(f"{path}: cannot open the review store ({exc})") from exc
    try:
        _prepare(db, path)
    except sqlite3.DatabaseError as exc:
        db.close()
        if _refused_by_place(exc):
            raise ReadOnlyStoreError(f"{path} cannot be written ({exc})") from exc
        raise ReviewStoreError(f"{path}: not a usable review store ({exc}); it was left untouched") from exc
    except BaseException:
        db.close()
        raise
    return db


def _refused_by_place(exc: sqlite3.Error) -> bool:
    """SQLite could not write the store because of where it is, not what it holds: a read-only file, or a file
    it cannot create (the store itself, its ``-wal`` or ``-shm`` in a read-only folder). Not ``os.access``: it
    can say yes where the write is still refused (root on a folder without write permission on some mounts,
    ACLs); the read-only open that follows says what is really wrong when it is something else."""
    code = (getattr(exc, "sqlite_errorcode", 0) or 0) & 0xFF
    return code in (sqlite3.SQLITE_READONLY, sqlite3.SQLITE_CANTOPEN)


def _connect_read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection to ``path`` (nothing created or written; :class:`ReviewStoreError` naming the file
    when it is not a usable review store): ``mode=ro``, which reads the write-ahead log when there is one; where
    not even the ``-shm`` index can be created (a read-only folder) and there is no log left, the file alone
    holds every commit and is read as ``immutable``; a missing store is an empty one in memory."""
    if not path.exists():
        db = sqlite3.connect(":memory:", isolation_level=None, check_same_thread=False)
        db.row_factory = sqlite3.Row
        for statement in _statements(_SCHEMA):
            db.execute(statement)
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        return db
    uri = path.resolve().as_uri()
    try:
        return _open_checked(path, f"{uri}?mode=ro")
    except sqlite3.OperationalError as exc:
        if (getattr(exc, "sqlite_errorcode", 0) or 0) & 0xFF != sqlite3.SQLITE_CANTOPEN:
            raise ReviewStoreError(f"{path}: cannot read the review store ({exc})") from exc
        if Path(f"{path}-wal").exists():  # immutable would not read the log: the last decisions would be missed
            raise ReviewStoreError(
                f"{path}: cannot read the review store here: its write-ahead log {path.name}-wal needs a -shm "
                f"index that cannot be created in this read-only folder ({exc}); open it once where it can be "
                "written (which folds the log into the store)"
            ) from exc
    try:
        return _open_checked(path, f"{uri}?mode=ro&immutable=1")
    except sqlite3.DatabaseError as exc:
        raise ReviewStoreError(f"{path}: cannot read the review store ({exc})") from exc


def _open_checked(path: Path, uri: str) -> sqlite3.Connection:
    """Connect to ``uri`` and check it is a current review store (read only: nothing is migrated)."""
    db = sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None,
                         check_same_thread=False)  # fmt: skip
    try:
        db.row_factory = sqlite3.Row
        problems = [str(r[0]) for r in db.execute("PRAGMA quick_check(5)")]
        if problems != ["ok"]:
            found = "; ".join(" ".join(p.split()) for p in problems)
            raise ReviewStoreError(f"{path}: the review store is damaged ({found})")
        db.execute("BEGIN")
        try:
            version = _check_schema(db, path)
        finally:
            db.execute("COMMIT")
        if version != SCHEMA_VERSION:
            raise ReviewStoreError(
                f"{path}: review store schema {version} is upgraded when opened where it can be written; it cannot "
                "be read here (read-only)"
            )
    except BaseException:
        db.close()
        raise
    return db


def _prepare(db: sqlite3.Connection, path: Path) -> None:
    """Check the file (read only), then set WAL and create or migrate the schema (raises
    ``sqlite3.DatabaseError`` / :class:`ReviewStoreError`). Nothing is written to a file that turns out not to
    be a review store."""
    db.row_factory = sqlite3.Row
    db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
    problems = [str(r[0]) for r in db.execute("PRAGMA quick_check(5)")]
    if problems != ["ok"]:
        found = "; ".join(" ".join(p.split()) for p in problems)
        raise ReviewStoreError(f"{path}: the review store is damaged ({found}); it was left untouched")
    db.execute("BEGIN")  # one snapshot: another process may be creating the schema right now
    try:
        _check_schema(db, path)
    finally:
        db.execute("COMMIT")
    mode = _retry_busy(lambda: db.execute("PRAGMA journal_mode = WAL").fetchone()[0])
    if str(mode).lower() != "wal":
        raise ReviewStoreError(f"{path}: cannot use a write-ahead log here (journal mode {mode}); use a local folder")
    db.execute("PRAGMA synchronous = FULL")
    db.execute("PRAGMA foreign_keys = ON")
    _retry_busy(lambda: db.execute("BEGIN IMMEDIATE"))
    try:
        version = _check_schema(db, path)  # again: another process may have created it meanwhile
        if version == 0:
            for statement in _statements(_SCHEMA):
                db.execute(statement)
        elif version == 1:
            for statement in _MIGRATE_1_2:
                db.execute(statement)
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        db.execute("COMMIT")
    except BaseException:
        with contextlib.suppress(sqlite3.Error):
            db.execute("ROLLBACK")
        raise


def _retry_busy(fn: Any) -> Any:
    """``fn()``, retried while SQLite answers "locked" / "busy" without waiting (switching the journal mode
    and a first write on a new file do not always go through the busy handler), up to the busy timeout."""
    deadline = time.monotonic() + BUSY_TIMEOUT_MS / 1000
    delay = 0.005
    while True:
        try:
            return fn()
        except sqlite3.OperationalError as exc:
            text = str(exc)
            if ("locked" not in text and "busy" not in text) or time.monotonic() > deadline:
                raise
        time.sleep(delay)
        delay = min(0.1, delay * 2)


def _check_schema(db: sqlite3.Connection, path: Path) -> int:
    """The store's schema version, 0 for an empty database; :class:`ReviewStoreError` for anything else."""
    version = int(db.execute("PRAGMA user_version").fetchone()[0])
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")} - {"sqlite_sequence"}
    if version == 0 and not tables:
        return 0
    if version > SCHEMA_VERSION:
        raise ReviewStoreError(
            f"{path}: review store schema {version} is newer than this program's ({SCHEMA_VERSION}); update it"
        )
    if version not in (1, SCHEMA_VERSION) or not _TABLES.issubset(tables):
        raise ReviewStoreError(
            f"{path}: a SQLite file that is not a review store (schema {version}, tables {sorted(tables)}); "
            "it was left untouched"
        )
    return version


def _statements(script: str) -> list[str]:
    """Split the schema into statements (triggers hold ``;`` inside ``BEGIN ... END``)."""
    out, buf = [], ""
    for line in script.strip().splitlines():
        buf += line + "\n"
        if sqlite3.complete_statement(buf):
            out.append(buf.strip())
            buf = ""
    return out


def _check_text(name: str, value: str, *, empty: bool, strip: bool = True) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a str, got {type(value).__name__}")
    text = value.strip() if strip else value
    if not empty and not text:
        raise ValueError(f"{name}: expected a non-empty string")
    limit = TEXT_LIMITS[name]
    if len(text) > limit:
        raise ValueError(f"{name}: {len(text)} characters, at most {limit} are kept")
    return text


def _check_frame(frame: int) -> int:
    try:
        index = operator.index(frame)  # int or numpy integer
    except TypeError:
        index = -1
    if isinstance(frame, bool) or index < 0:
        raise ValueError(f"frame {frame!r}: expected a non-negative int (observation frame index)")
    return index


def _review(row: sqlite3.Row, tags: set[str], flags: list[Flag]) -> EpisodeReview:
    return EpisodeReview(
        episode=row["episode"],
        status=row["status"],
        tags=frozenset(tags),
        notes=row["notes"],
        flags=tuple(flags),
        revision=row["revision"],
        updated_by=row["updated_by"],
        updated_at=row["updated_at"],
        updated_epoch=row["updated_epoch"],
        params_hash=row["params_hash"],
        status_params_hash=row["status_params_hash"],
        status_params=json.loads(row["status_params"]) if row["status_params"] else None,
        status_preset=row["status_preset"],
        status_by=row["status_by"],
        status_at=row["status_at"],
        status_epoch=row["status_epoch"],
    )


def _change(row: sqlite3.Row) -> Change:
    return Change(
        id=row["id"],
        episode=row["episode"],
        revision=row["revision"],
        action=row["action"],
        frame=row["frame"],
        before=json.loads(row["before"]) if row["before"] is not None else None,
        after=json.loads(row["after"]) if row["after"] is not None else None,
        user=row["user"],
        at=row["at"],
        epoch=row["epoch"],
        params_hash=row["params_hash"],
    )
