"""Review decisions for the episodes of one folder, saved as they are made: ``<folder>/.robopaint/review.sqlite``.

Per episode (keyed by its path relative to the folder, POSIX style: :func:`~.records.episode_key`): a status,
tags, notes and per-frame flags (one flag per frame: a label and a note). Every change is one committed SQLite
transaction that updates the current-state tables and appends a row to the append-only history
(:mod:`.history`). Each episode has a ``revision`` (its number of changes) and the store a global change counter
(:meth:`ReviewStore.store_revision`, the last history id) that GUI clients poll to see that something changed.

A status change also keeps what it was decided under: the retargeting parameters themselves (JSON), their
preset's name, who and when (``status_*``), so an export can use exactly the approved parameters and report
the approval time apart from the last edit.

The parts: the values (:mod:`.records`), what is accepted (:mod:`.limits`), the schema and its migrations
(:mod:`.schema`), opening the file with SQLite, read-write or read-only (:mod:`.database`), and the process's
one connection per store file that every handle shares, with its transactions and the write-ahead-log check on
every commit (:mod:`.connection`: why there is only one).

Where the file is: :class:`~.state.StateDir` (``--state-dir DIR``: ``DIR/review.sqlite``). Read-only: where the
state cannot be written (data on a read-only mount), :func:`open_store` opens it read-only (:mod:`.database`);
every mutator of a read-only handle raises :class:`ReadOnlyStoreError` saying how to review the folder.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path, PurePath
from typing import Any

from .check_records import CheckFlag, CheckRecord
from .checks import read_check, read_check_flags, read_checks, write_check
from .connection import StoreHandle
from .history import record_change
from .limits import MAX_TAGS, check_frame, check_text, check_user
from .records import (
    STATUSES,
    Change,
    EpisodeReview,
    Flag,
    Status,
    change_from_row,
    episode_key,
    review_from_row,
)
from .state import STORE_DIR, StateDir, is_read_only_error
from .store_errors import ReadOnlyStoreError, ReviewStoreError

__all__ = ["ReviewStore", "open_store", "store_path"]


def store_path(folder: str | Path) -> Path:
    """``<folder>/.robopaint/review.sqlite`` (the default place: :attr:`StateDir.store_path`)."""
    return StateDir(Path(folder)).store_path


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


class ReviewStore:
    """The review decisions of one folder. Open with :meth:`open`; thread-safe; close with :meth:`close`.

    Every mutator commits before returning and returns the :class:`Change` it recorded, or ``None`` when the
    call changed nothing (tag already there, notes identical, ...). Mutator arguments after ``episode`` (and
    ``frame``) are keyword-only.
    """

    def __init__(self, folder: Path, handle: StoreHandle, *, read_only_reason: str | None = None) -> None:
        self.folder = folder
        self.path = handle.path
        #: why this handle cannot change anything (None: it can); see :func:`open_store`
        self.read_only_reason = read_only_reason
        self._handle = handle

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
        handle = StoreHandle.open(path, read_only=read_only)
        why = (reason or f"{path} is opened read-only") if read_only else None
        return cls(state.data, handle, read_only_reason=why)

    def close(self) -> None:
        """Close this handle (idempotent; later calls raise ``ReviewStoreError``); the connection closes with
        the process's last handle on the store."""
        self._handle.close()

    def __enter__(self) -> ReviewStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading ---------------------------------------------------------------------------------------------
    def get(self, episode: str | PurePath) -> EpisodeReview:
        """The current state of ``episode`` (an ``unreviewed`` default when it has none)."""
        key = episode_key(episode)
        with self._handle.read() as db:
            return self._load(db, key)

    def all(self) -> dict[str, EpisodeReview]:
        """Every episode with a recorded state, by key (episodes not in it are ``unreviewed``)."""
        with self._handle.read() as db:
            rows = db.execute("SELECT * FROM episodes ORDER BY episode").fetchall()
            tags: dict[str, set[str]] = {}
            for ep, tag in db.execute("SELECT episode, tag FROM tags"):
                tags.setdefault(ep, set()).add(tag)
            flags: dict[str, list[Flag]] = {}
            for ep, frame, label, note in db.execute("SELECT episode, frame, label, note FROM flags ORDER BY frame"):
                flags.setdefault(ep, []).append(Flag(frame, label, note))
        return {
            r["episode"]: review_from_row(r, tags.get(r["episode"], set()), flags.get(r["episode"], [])) for r in rows
        }

    def revision(self, episode: str | PurePath) -> int:
        """How many changes ``episode`` has had (0: none); increases by one with each change."""
        key = episode_key(episode)
        with self._handle.read() as db:
            row = db.execute("SELECT revision FROM episodes WHERE episode = ?", (key,)).fetchone()
        return int(row[0]) if row else 0

    def store_revision(self) -> int:
        """The id of the last change in the whole store (0: none): a cheap poll for "anything changed"."""
        with self._handle.read() as db:
            row = db.execute("SELECT MAX(id) FROM history").fetchone()
        return int(row[0] or 0)

    def history(self, episode: str | PurePath) -> list[Change]:
        """Every change of ``episode``, oldest first."""
        key = episode_key(episode)
        with self._handle.read() as db:
            rows = db.execute("SELECT * FROM history WHERE episode = ? ORDER BY id", (key,)).fetchall()
        return [change_from_row(r) for r in rows]

    def changes_since(self, change_id: int) -> list[Change]:
        """Every change in the store with an id above ``change_id`` (see :meth:`store_revision`), oldest first."""
        with self._handle.read() as db:
            rows = db.execute("SELECT * FROM history WHERE id > ? ORDER BY id", (int(change_id),)).fetchall()
        return [change_from_row(r) for r in rows]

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
            check_text("preset", preset, empty=False)
        params_json = None if params is None else json.dumps(dict(params), sort_keys=True, allow_nan=False)
        with self._write(episode, user) as (db, key):
            old, old_hash = db.execute(
                "SELECT status, status_params_hash FROM episodes WHERE episode = ?", (key,)
            ).fetchone()
            if old == status and old_hash == params_hash:
                return None
            change = record_change(db, self.path, key, "status", None, old, status, user, params_hash)
            db.execute(
                "UPDATE episodes SET status = ?, status_params_hash = ?, status_params = ?, status_preset = ?, "
                "status_by = ?, status_at = ?, status_epoch = ? WHERE episode = ?",
                (status, params_hash, params_json, preset, user, change.at, change.epoch, key),
            )
            return change

    def add_tag(self, episode: str | PurePath, tag: str, *, user: str, params_hash: str | None = None) -> Change | None:
        """Add ``tag`` (non-empty, surrounding blanks stripped); ``None`` when it was already there."""
        tag = check_text("tag", tag, empty=False)
        with self._write(episode, user) as (db, key):
            if db.execute("SELECT 1 FROM tags WHERE episode = ? AND tag = ?", (key, tag)).fetchone():
                return None
            (n_tags,) = db.execute("SELECT COUNT(*) FROM tags WHERE episode = ?", (key,)).fetchone()
            if n_tags >= MAX_TAGS:
                raise ValueError(f"tag: {key!r} has {n_tags} tags already, at most {MAX_TAGS} are kept")
            db.execute("INSERT INTO tags (episode, tag) VALUES (?, ?)", (key, tag))
            return record_change(db, self.path, key, "tag_add", None, None, tag, user, params_hash)

    def remove_tag(
        self, episode: str | PurePath, tag: str, *, user: str, params_hash: str | None = None
    ) -> Change | None:
        """Remove ``tag``; ``None`` when it was not there."""
        tag = check_text("tag", tag, empty=False)
        with self._write(episode, user) as (db, key):
            if db.execute("DELETE FROM tags WHERE episode = ? AND tag = ?", (key, tag)).rowcount == 0:
                return None
            return record_change(db, self.path, key, "tag_remove", None, tag, None, user, params_hash)

    def set_notes(
        self, episode: str | PurePath, notes: str, *, user: str, params_hash: str | None = None
    ) -> Change | None:
        """Replace the free-text notes; ``None`` when they are unchanged."""
        notes = check_text("notes", notes, empty=True, strip=False)
        with self._write(episode, user) as (db, key):
            (old,) = db.execute("SELECT notes FROM episodes WHERE episode = ?", (key,)).fetchone()
            if old == notes:
                return None
            db.execute("UPDATE episodes SET notes = ? WHERE episode = ?", (notes, key))
            return record_change(db, self.path, key, "notes", None, old, notes, user, params_hash)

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
        frame = check_frame(frame)
        label = check_text("label", label, empty=False)
        note = check_text("note", note, empty=True, strip=False)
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
            return record_change(db, self.path, key, "flag_set", frame, old, new, user, params_hash)

    def clear_flag(
        self, episode: str | PurePath, frame: int, *, user: str, params_hash: str | None = None
    ) -> Change | None:
        """Remove the flag of ``frame``; ``None`` when it had none."""
        frame = check_frame(frame)
        with self._write(episode, user) as (db, key):
            row = db.execute("SELECT label, note FROM flags WHERE episode = ? AND frame = ?", (key, frame)).fetchone()
            if row is None:
                return None
            db.execute("DELETE FROM flags WHERE episode = ? AND frame = ?", (key, frame))
            return record_change(
                db, self.path, key, "flag_clear", frame, {"label": row[0], "note": row[1]}, None, user, params_hash
            )

    # -- automatic checks (robopaint-studio check) -----------------------------------------------------------
    def put_check(
        self,
        episode: str | PurePath,
        summary: Mapping[str, object],
        flags: Sequence[CheckFlag],
        *,
        user: str,
        params_hash: str | None,
        preset: str | None,
        physics_hash: str | None = None,
        error: str | None = None,
        file_size: int | None = None,
        file_mtime_ns: int | None = None,
        details: Mapping[str, object] | None = None,
    ) -> Change:
        """Replace the check of ``episode`` and its quality flags (one transaction: the old ones are gone only
        when the new ones are in) and record it in the history (action ``check``). ``summary``: the check's
        numbers by name (:data:`~.check_records.CHECK_COLUMNS` says which become sortable columns; all are kept
        as JSON, NaN as null); ``details``: the check's other findings as JSON-able text (anomalies, notes, the
        options it ran with); ``error``: why the episode could not be checked (outcome ``failed``). The
        reviewers' own flags are not touched. ValueError for bad flags or text (nothing written)."""
        with self._write(episode, user) as (db, key):
            return write_check(db, self.path, key, summary, flags, user=user, error=error, params_hash=params_hash,
                               physics_hash=physics_hash, preset=preset, file_size=file_size,
                               file_mtime_ns=file_mtime_ns, details=details)  # fmt: skip

    def check(self, episode: str | PurePath) -> CheckRecord | None:
        """The last check of ``episode``; None when it was never checked."""
        key = episode_key(episode)
        with self._handle.read() as db:
            return read_check(db, key)

    def checks(self, *, order_by: str = "episode", descending: bool = False) -> list[CheckRecord]:
        """Every checked episode's last check, sorted by the column ``order_by`` (one of
        :data:`~.check_records.SORTABLE_CHECK_COLUMNS`, e.g. ``contact_error_mm``), unmeasured values last."""
        with self._handle.read() as db:
            return read_checks(db, order_by=order_by, descending=descending)

    def check_flags(self, episode: str | PurePath) -> list[CheckFlag]:
        """The quality flags of the last check of ``episode``, by frame (the reviewers' flags: :meth:`get`)."""
        key = episode_key(episode)
        with self._handle.read() as db:
            return read_check_flags(db, key)

    # -- internals -------------------------------------------------------------------------------------------
    @contextmanager
    def _write(self, episode: str | PurePath, user: str) -> Iterator[tuple[sqlite3.Connection, str]]:
        """One ``BEGIN IMMEDIATE`` ... ``COMMIT`` transaction with the episode's row present; rolled back on error."""
        key = episode_key(episode)
        check_user(user)
        if self.read_only_reason is not None:
            raise ReadOnlyStoreError(self.read_only_reason)
        with self._handle.write() as db:
            db.execute("INSERT OR IGNORE INTO episodes (episode) VALUES (?)", (key,))
            yield db, key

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
        return review_from_row(row, tags, flags)
