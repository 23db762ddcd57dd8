"""The review store's audit history: every change appends one row to ``history`` (who, when in UTC ISO 8601 and
epoch seconds, the retargeting parameter hash, the value before and after) and bumps its episode's ``revision``.

``history`` is append-only (triggers refuse UPDATE and DELETE: :mod:`.schema`), so its growth is bounded per
episode: past :data:`HISTORY_LIMIT_ROWS` rows or :data:`HISTORY_LIMIT_BYTES` bytes of values a change is refused.
"""

from __future__ import annotations

import json
import sqlite3
import time
from datetime import UTC, datetime
from pathlib import Path

from .records import Action, Change, ChangeValue
from .store_errors import ReviewStoreError

__all__ = ["HISTORY_LIMIT_BYTES", "HISTORY_LIMIT_ROWS", "now", "record_change"]

#: an episode's history takes no more changes past this many rows or this many bytes of values
HISTORY_LIMIT_ROWS = 20_000
HISTORY_LIMIT_BYTES = 16 * 1024 * 1024


def now() -> tuple[str, float]:
    """This instant as (UTC ISO 8601 with milliseconds, epoch seconds)."""
    epoch = time.time()
    return datetime.fromtimestamp(epoch, UTC).isoformat(timespec="milliseconds"), epoch


def record_change(
    db: sqlite3.Connection,
    path: Path,
    key: str,
    action: Action,
    frame: int | None,
    before: ChangeValue,
    after: ChangeValue,
    user: str,
    params_hash: str | None,
) -> Change:
    """Inside a write transaction on ``db`` (the store at ``path``): bump episode ``key``'s revision and last
    change, append the change to the history and return it; :class:`ReviewStoreError` (nothing written) when
    the episode's history is full."""
    before_json, after_json = json.dumps(before), json.dumps(after)
    rows, size = db.execute(
        "SELECT COUNT(*), COALESCE(SUM(LENGTH(CAST(before AS BLOB)) + LENGTH(CAST(after AS BLOB))), 0) "
        "FROM history WHERE episode = ?",
        (key,),
    ).fetchone()
    if rows >= HISTORY_LIMIT_ROWS or size + len(before_json) + len(after_json) > HISTORY_LIMIT_BYTES:
        raise ReviewStoreError(
            f"{path}: the history of {key!r} is full ({rows} changes, {size / 2**20:.1f} MiB; at most "
            f"{HISTORY_LIMIT_ROWS} changes and {HISTORY_LIMIT_BYTES / 2**20:.0f} MiB are kept per episode): "
            "this change was not saved"
        )
    at, epoch = now()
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
