"""What the review store holds, as values: an episode's review (status, tags, notes, per-frame flags, the
decision's parameters), one change of its history, and the episode key they are filed under."""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from pathlib import PurePath, PurePosixPath
from typing import Any, Literal, get_args

__all__ = [
    "STATUSES",
    "Action",
    "Change",
    "ChangeValue",
    "EpisodeReview",
    "Flag",
    "Status",
    "change_from_row",
    "episode_key",
    "review_from_row",
]

Status = Literal["unreviewed", "approved", "rejected", "needs_work"]
STATUSES: tuple[str, ...] = get_args(Status)
#: ``check``: an automatic check (``robopaint-studio check``) replaced the episode's check record
Action = Literal["status", "tag_add", "tag_remove", "notes", "flag_set", "flag_clear", "check"]
#: the value a change replaced or set: a status, a tag or the notes (str), a flag (``{"label", "note"}``),
#: ``None`` where there was none
ChangeValue = str | dict[str, str] | None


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
    before: ChangeValue
    after: ChangeValue
    user: str
    at: str
    epoch: float
    params_hash: str | None


def episode_key(episode: str | PurePath) -> str:
    """The store's key of an episode: its path relative to the folder, POSIX style (``a/b.hdf5``).

    Raises ``ValueError`` for an empty, absolute or ``..`` path.
    """
    text = episode.as_posix() if isinstance(episode, PurePath) else str(episode)
    path = PurePosixPath(text)
    if not text or path.is_absolute() or ".." in path.parts or str(path) == ".":
        raise ValueError(f"episode {str(episode)!r}: expected a path relative to the review folder, e.g. 'a/b.hdf5'")
    return str(path)


def review_from_row(row: sqlite3.Row, tags: set[str], flags: list[Flag]) -> EpisodeReview:
    """The :class:`EpisodeReview` of an ``episodes`` row, with its ``tags`` and ``flags`` (read beside it)."""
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


def change_from_row(row: sqlite3.Row) -> Change:
    """The :class:`Change` of a ``history`` row (its values JSON-decoded)."""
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
