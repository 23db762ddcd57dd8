"""Opening a review store file with SQLite: read-write (checked, WAL, schema created or migrated) or read-only.

Read-write: WAL journal, ``synchronous=FULL`` (a commit is on disk when the call returns) and a busy timeout,
so several processes can write at once; a file that is not a review store is refused without being written
to. WAL needs a local file system (not NFS/SMB). The file is only ever opened by SQLite (see
:mod:`.connection` for why).

Read-only (where the state cannot be written: data on a read-only mount): SQLite ``mode=ro``, or
``immutable=1`` when not even its ``-shm`` can be created beside a store that has no write-ahead log left, so
the file alone holds every commit; a folder without a store gets an empty one in memory.
"""

from __future__ import annotations

import contextlib
import sqlite3
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from .schema import SCHEMA_VERSION, check_schema, read_only_statements, schema_statements, upgrade_statements
from .store_errors import ReadOnlyStoreError, ReviewStoreError

__all__ = ["BUSY_TIMEOUT_MS", "check_not_folder", "connect", "connect_read_only"]

BUSY_TIMEOUT_MS = 15_000
T = TypeVar("T")


def check_not_folder(path: Path) -> None:
    """Refuse a store path that is not a file (stat only: the file itself is opened by SQLite alone, see
    :mod:`.connection`; SQLite refuses a file that is not a database without writing to it)."""
    if path.exists() and not path.is_file():
        raise ReviewStoreError(
            f"{path}: expected a SQLite review store file, found a {'folder' if path.is_dir() else 'non-file'}"
        )


def connect(path: Path) -> sqlite3.Connection:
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


def connect_read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection to ``path`` (nothing created or written; :class:`ReviewStoreError` naming the file
    when it is not a usable review store): ``mode=ro``, which reads the write-ahead log when there is one; where
    not even the ``-shm`` index can be created (a read-only folder) and there is no log left, the file alone
    holds every commit and is read as ``immutable``; a missing store is an empty one in memory."""
    if not path.exists():
        db = sqlite3.connect(":memory:", isolation_level=None, check_same_thread=False)
        db.row_factory = sqlite3.Row
        for statement in schema_statements():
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
            version = check_schema(db, path)
        finally:
            db.execute("COMMIT")
        shims = read_only_statements(version)  # an older store that reads as the current one (no checks yet)
        for statement in shims:
            db.execute(statement)
        if version != SCHEMA_VERSION and not shims:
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
        check_schema(db, path)
    finally:
        db.execute("COMMIT")
    mode = _retry_busy(lambda: db.execute("PRAGMA journal_mode = WAL").fetchone()[0])
    if str(mode).lower() != "wal":
        raise ReviewStoreError(f"{path}: cannot use a write-ahead log here (journal mode {mode}); use a local folder")
    db.execute("PRAGMA synchronous = FULL")
    db.execute("PRAGMA foreign_keys = ON")
    _retry_busy(lambda: db.execute("BEGIN IMMEDIATE"))
    try:
        version = check_schema(db, path)  # again: another process may have created it meanwhile
        for statement in upgrade_statements(version):
            db.execute(statement)
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        db.execute("COMMIT")
    except BaseException:
        with contextlib.suppress(sqlite3.Error):
            db.execute("ROLLBACK")
        raise


def _retry_busy(fn: Callable[[], T]) -> T:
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
