"""The review store's errors: a store file that cannot be used, and a change refused where it cannot be saved."""

from __future__ import annotations

from ..errors import RobopaintError
from .state import ReadOnlyError

__all__ = ["ReadOnlyStoreError", "ReviewStoreError", "read_only_message"]


class ReviewStoreError(RobopaintError):
    """The review store file cannot be used (not SQLite, damaged, newer schema); the message names the file."""


class ReadOnlyStoreError(ReviewStoreError, ReadOnlyError):
    """The store cannot be written here (a read-only handle, or a folder that refuses the write); the message
    names the folder and says how to review it (``--state-dir``); ``where``: why, alone."""

    def __init__(self, where: str) -> None:
        super().__init__(read_only_message(where))
        self.where = where


def read_only_message(where: str) -> str:
    """What a refused change says: why, and how to review the folder anyway."""
    return (
        f"{where}: review decisions and edits cannot be saved here; to review this folder, serve it with "
        "--state-dir DIR (a writable folder elsewhere that keeps the review store and sidecars)"
    )
