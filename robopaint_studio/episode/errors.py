"""Errors raised for unreadable episodes: each names the file, the HDF5 path and what was expected."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import RobopaintError


class EpisodeError(RobopaintError):
    """An episode (or one part of it) cannot be read.

    ``str(error)`` is one line a person can act on: ``FILE: /hdf5/path: expected ..., found ...``.
    """

    def __init__(self, file: str | Path, h5path: str, expected: str, found: str | None = None) -> None:
        self.file = str(file)
        self.h5path = h5path
        self.expected = expected
        self.found = found
        message = f"{self.file}: {h5path}: expected {expected}"
        if found is not None:
            message += f", found {found}"
        super().__init__(message)


@dataclass(frozen=True)
class Anomaly:
    """Something wrong or unusual in an episode that does not stop it from opening.

    ``where`` is the HDF5 path (or a logical name such as a camera or pad); ``frames`` the affected
    observation frames when known.
    """

    kind: str
    where: str
    message: str
    frames: tuple[int, ...] = ()

    def __str__(self) -> str:
        return f"[{self.kind}] {self.where}: {self.message}"
