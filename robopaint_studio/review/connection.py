"""The one SQLite connection of this process to a review store file, and the handles that share it.

Within a process there is one SQLite connection per store file (keyed by the file's real path), shared by every
:meth:`StoreHandle.open` of it (reference counted) under one lock, so any thread (viser callbacks, an export)
may use any handle. Why one: SQLite's locks are POSIX advisory locks, and closing *any* descriptor of the
database file drops every lock the process holds on it; a second connection closed, or the file opened with
``open()`` to sniff its header, left the live connection unlocked, and an outside reader then deleted its
write-ahead log with the decisions in it. So the file is never opened here except through that one connection
(:mod:`.database`), and every commit checks that its log is still the one it writes to.

Every write is one ``BEGIN IMMEDIATE`` ... ``COMMIT`` transaction (several processes can write at once: the
busy timeout waits for the others); every read one transaction that sees one committed snapshot.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .database import check_not_folder, connect, connect_read_only
from .store_errors import ReviewStoreError

__all__ = ["StoreHandle"]


def _file_id(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino


class _Connection:
    """The one SQLite connection of this process to one store file, shared by its :class:`StoreHandle` handles.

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


class StoreHandle:
    """One handle on this process's one connection to the store file ``path``: its transactions, until
    :meth:`close`. Open with :meth:`open`; thread-safe."""

    def __init__(self, path: Path, connection: _Connection) -> None:
        self.path = path
        self._shared: _Connection | None = connection
        self._lock = connection.lock

    @classmethod
    def open(cls, path: Path, *, read_only: bool = False) -> StoreHandle:
        """A handle on this process's connection to ``path``, connecting first when there is none
        (:func:`~.database.connect`, or :func:`~.database.connect_read_only` with ``read_only``).
        :class:`ReviewStoreError` when ``path`` is a folder, or is connected read-only and ``read_only`` is not
        asked for."""
        check_not_folder(path)
        key = os.path.realpath(path)
        with _CONNECTIONS_LOCK:
            shared = _CONNECTIONS.get(key)
            if shared is not None and shared.read_only and not read_only:
                raise ReviewStoreError(f"{path}: opened read-only by this process; it cannot be written now")
            if shared is None:
                db = connect_read_only(path) if read_only else connect(path)
                shared = _Connection(key, path, db, read_only=read_only)
                _CONNECTIONS[key] = shared
            shared.handles += 1
        return cls(path, shared)

    def close(self) -> None:
        """Close this handle (idempotent; later transactions raise ``ReviewStoreError``); the connection closes
        with the process's last handle on the store."""
        with _CONNECTIONS_LOCK:
            shared, self._shared = self._shared, None
            if shared is None:
                return
            shared.handles -= 1
            if shared.handles == 0:
                del _CONNECTIONS[shared.key]
                with shared.lock:
                    shared.db.close()

    @contextmanager
    def read(self) -> Iterator[sqlite3.Connection]:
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
    def write(self) -> Iterator[sqlite3.Connection]:
        """One ``BEGIN IMMEDIATE`` ... ``COMMIT`` transaction, rolled back on error; after the commit, the
        write-ahead log it went to must still be the file on disk (:class:`ReviewStoreError` if not)."""
        with self._lock:
            db = self._conn()
            try:
                db.execute("BEGIN IMMEDIATE")
            except sqlite3.DatabaseError as exc:
                raise ReviewStoreError(f"{self.path}: cannot write the review store ({exc})") from exc
            try:
                yield db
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
