"""The review store's automatic checks in SQL: writing one episode's check (its row in ``checks`` and its
quality flags in ``check_flags``, replacing the previous ones) and reading them back, sorted.

Every function runs inside a transaction the caller holds (:class:`~.connection.StoreHandle`), so a check and
its flags are replaced together or not at all.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping, Sequence
from pathlib import Path

from .check_records import (
    CHECK_COLUMNS,
    MAX_CHECK_FLAGS,
    MAX_DETAILS_CHARS,
    SORTABLE_CHECK_COLUMNS,
    CheckFlag,
    CheckRecord,
    check_from_row,
    column_values,
    summary_json,
)
from .history import record_change
from .limits import check_frame, check_text
from .records import Change

__all__ = ["read_check", "read_check_flags", "read_checks", "write_check"]


def _brief(outcome: str, values: Mapping[str, object], n_flags: int, preset: str | None) -> dict[str, str]:
    """What the history keeps of a check (text values: the history holds strings)."""
    out = {"outcome": outcome, "quality_flags": str(n_flags)}
    for column in ("success", "contact_error_mm", "pos_dev_max_mm"):
        value = values.get(column)
        if value is not None:
            out[column] = f"{value:.3f}" if isinstance(value, float) else str(bool(value) if column == "success"
                                                                              else value)  # fmt: skip
    if preset is not None:
        out["preset"] = preset
    return out


def _checked_flags(flags: Sequence[CheckFlag]) -> list[tuple[int, int, str, str]]:
    if len(flags) > MAX_CHECK_FLAGS:
        raise ValueError(f"quality flags: {len(flags)} given, at most {MAX_CHECK_FLAGS} are kept per episode")
    rows = []
    for flag in flags:
        frame, end = check_frame(flag.frame), check_frame(flag.end_frame)
        if end < frame:
            raise ValueError(f"quality flag at frame {frame}: end_frame {end} is before it")
        rows.append((frame, end, check_text("kind", flag.kind, empty=False), check_text("detail", flag.detail,
                                                                                         empty=True)))  # fmt: skip
    return sorted(rows)


def write_check(
    db: sqlite3.Connection,
    path: Path,
    key: str,
    summary: Mapping[str, object],
    flags: Sequence[CheckFlag],
    *,
    user: str,
    error: str | None,
    params_hash: str | None,
    physics_hash: str | None,
    preset: str | None,
    file_size: int | None,
    file_mtime_ns: int | None,
    details: Mapping[str, object] | None = None,
) -> Change:
    """Inside a write transaction with episode ``key``'s row present: replace its check and quality flags and
    record the change (action ``check``) in the history; ``details``: JSON-able text of the check (anomalies,
notes, options). ValueError (nothing written) for bad flags or text."""
    rows = _checked_flags(flags)
    details_json = json.dumps(dict(details or {}), sort_keys=True, ensure_ascii=False, allow_nan=False)
    if len(details_json) > MAX_DETAILS_CHARS:
        raise ValueError(f"check details: {len(details_json)} characters, at most {MAX_DETAILS_CHARS} are kept")
    outcome = "failed" if error is not None else "checked"
    if error is not None:
        error = check_text("error", error, empty=False, strip=False)
    if preset is not None:
        preset = check_text("preset", preset, empty=False)
    values = column_values(summary)
    old = db.execute("SELECT * FROM checks WHERE episode = ?", (key,)).fetchone()
    before = None
    if old is not None:
        previous = check_from_row(old)
        before = _brief(previous.outcome, {c: getattr(previous, c) for c in CHECK_COLUMNS}, previous.quality_flags,
                        previous.preset)  # fmt: skip
    after = _brief(outcome, values, len(rows), preset)
    change = record_change(db, path, key, "check", None, before, after, user, params_hash)
    at, epoch = change.at, change.epoch
    db.execute("DELETE FROM check_flags WHERE episode = ?", (key,))
    db.execute("DELETE FROM checks WHERE episode = ?", (key,))
    columns = {
        "episode": key, "outcome": outcome, "error": error, **values, "quality_flags": len(rows),
        "params_hash": params_hash, "physics_hash": physics_hash, "preset": preset, "file_size": file_size,
        "file_mtime_ns": file_mtime_ns, "checked_by": user, "checked_at": at, "checked_epoch": epoch,
        "summary": summary_json(summary), "details": details_json,
    }  # fmt: skip
    names = ", ".join(columns)
    marks = ", ".join("?" for _ in columns)
    db.execute(f"INSERT INTO checks ({names}) VALUES ({marks})", tuple(columns.values()))
    db.executemany(
        "INSERT INTO check_flags (episode, frame, end_frame, kind, detail) VALUES (?, ?, ?, ?, ?)",
        [(key, *row) for row in rows],
    )
    return change


def read_check(db: sqlite3.Connection, key: str) -> CheckRecord | None:
    """The last check of episode ``key``, None when it has none."""
    row = db.execute("SELECT * FROM checks WHERE episode = ?", (key,)).fetchone()
    return None if row is None else check_from_row(row)


def read_checks(db: sqlite3.Connection, *, order_by: str = "episode", descending: bool = False) -> list[CheckRecord]:
    """Every episode's last check, ordered by the column ``order_by`` (one of :data:`SORTABLE_CHECK_COLUMNS`;
    ValueError naming them otherwise), unmeasured values (NULL) last either way, then by episode."""
    if order_by not in SORTABLE_CHECK_COLUMNS:
        raise ValueError(f"order_by {order_by!r}: expected one of {', '.join(SORTABLE_CHECK_COLUMNS)}")
    direction = "DESC" if descending else "ASC"
    # the column name is one of a fixed set (checked above), never text from a caller
    rows = db.execute(
        f"SELECT * FROM checks ORDER BY {order_by} IS NULL, {order_by} {direction}, episode ASC"
    ).fetchall()
    return [check_from_row(r) for r in rows]


def read_check_flags(db: sqlite3.Connection, key: str) -> list[CheckFlag]:
    """The quality flags of episode ``key``'s last check, by frame."""
    rows = db.execute(
        "SELECT frame, kind, detail, end_frame FROM check_flags WHERE episode = ? ORDER BY frame, end_frame, kind, id",
        (key,),
    ).fetchall()
    return [CheckFlag(int(f), str(k), str(d), int(e)) for f, k, d, e in rows]
