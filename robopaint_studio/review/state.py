"""Where a data folder's review state lives: its review store, its episodes' sidecars, the GUI's own outputs.

By default everything is kept in the data folder itself (``<data>/.robopaint/review.sqlite``, a sidecar
``<stem>.robopaint.json`` beside each episode, the GUI's exports in the folder and its Rerun recordings in
``<data>/.robopaint/rerun/``). Data on a read-only mount cannot hold them, so ``--state-dir DIR`` puts them all
in ``DIR`` instead (the data folder is then only read):

- ``DIR/review.sqlite``: the review store (its keys stay the episodes' paths relative to the data folder);
- ``DIR/sidecars/<episode path relative to the data folder, .hdf5 -> .robopaint.json>``: the sidecars; one
  beside the episode is still read while ``DIR`` has none for it (data delivered with its sidecars);
- ``DIR/outputs/``: the GUI's exports; ``DIR/rerun/``: its Rerun recordings; ``DIR/check/``: the reports of
  ``robopaint-studio check`` (in the data folder: ``<data>/.robopaint/check/``);
- ``DIR/state.json``: the data folder the state belongs to (a state folder serves one data folder: the store's
  keys are relative to it), so ``render`` / ``log`` / ``export`` of an episode or a subfolder of it find the
  same state.

Light on purpose (no numpy / h5py): the review store imports it.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import RobopaintError

__all__ = [
    "READ_ONLY_ERRNOS",
    "SIDECAR_SUFFIX",
    "STATE_FILE",
    "STORE_DIR",
    "STORE_NAME",
    "ReadOnlyError",
    "StateDir",
    "StateDirError",
    "is_read_only_error",
    "sidecar_name",
]

STORE_DIR = ".robopaint"
STORE_NAME = "review.sqlite"
SIDECAR_SUFFIX = ".robopaint.json"
STATE_FILE = "state.json"
#: errno values of a write refused by the place rather than by a fault: read-only mount, no permission,
#: immutable file (``chattr +i``: EPERM even for root)
READ_ONLY_ERRNOS = frozenset({errno.EROFS, errno.EACCES, errno.EPERM})


class ReadOnlyError(RobopaintError):
    """A change to the review state was asked for where it cannot be saved (a read-only data folder served
    without ``--state-dir``); the message says why and how to review the folder."""


class StateDirError(RobopaintError, ValueError):
    """A ``--state-dir`` that cannot be used (not a folder, not writable, another data folder's)."""


def is_read_only_error(exc: BaseException) -> bool:
    """``exc`` is a write refused by a read-only place (see :data:`READ_ONLY_ERRNOS`)."""
    return isinstance(exc, OSError) and exc.errno in READ_ONLY_ERRNOS


def sidecar_name(episode: str | Path) -> str:
    """``<stem>.hdf5`` (or ``.h5``) -> ``<stem>.robopaint.json``."""
    name = Path(episode).name
    return name.removesuffix(".hdf5").removesuffix(".h5") + SIDECAR_SUFFIX


@dataclass(frozen=True)
class StateDir:
    """The review state of the data folder ``data``: kept in ``root`` (``--state-dir``) when given, else in
    ``data`` itself. Both are absolute (see :meth:`locate`)."""

    data: Path
    root: Path | None = None

    @classmethod
    def locate(cls, path: str | Path, root: str | Path | None = None) -> StateDir:
        """The state of ``path`` (a data folder, an episode in it: its folder). With ``root``: when ``root``
        already belongs to a data folder holding ``path`` (its ``state.json``), that folder, so an episode or a
        subfolder of the served folder finds the same store keys and sidecars."""
        src = Path(path).expanduser().resolve()
        data = src if src.is_dir() else src.parent
        if root is None:
            return cls(data)
        state_root = Path(root).expanduser().resolve()
        bound = _bound_data(state_root)
        if bound is not None and (data == bound or bound in data.parents):
            data = bound
        return cls(data, state_root)

    # -- where things are ---------------------------------------------------------------------------------
    @property
    def store_path(self) -> Path:
        """The review store file."""
        return self.root / STORE_NAME if self.root is not None else self.data / STORE_DIR / STORE_NAME

    def sidecar_path(self, episode: str | Path) -> Path:
        """Where the sidecar of ``episode`` (a file under :attr:`data`, or a path relative to it) is saved."""
        path = Path(episode)
        if not path.is_absolute():
            path = self.data / path
        if self.root is None:
            return path.with_name(sidecar_name(path))
        relative = self.relative(path)
        return self.root / "sidecars" / Path(relative).with_name(sidecar_name(relative))

    def sidecar_source(self, episode: str | Path) -> Path:
        """The sidecar file to read for ``episode``: the saved one, else (with a root that has none yet) the
        one beside the episode."""
        saved = self.sidecar_path(episode)
        if self.root is None or saved.exists():
            return saved
        path = Path(episode) if Path(episode).is_absolute() else self.data / episode
        return path.with_name(sidecar_name(path))

    @property
    def outputs(self) -> Path:
        """The folder of the GUI's exports (one subfolder each)."""
        return self.root / "outputs" if self.root is not None else self.data

    @property
    def check_reports(self) -> Path:
        """The folder of ``robopaint-studio check``'s reports (``check/`` in the state)."""
        return self.root / "check" if self.root is not None else self.data / STORE_DIR / "check"

    @property
    def rerun_dir(self) -> Path:
        """The folder of the GUI's Rerun recordings."""
        return self.root / "rerun" if self.root is not None else self.data / STORE_DIR / "rerun"

    def relative(self, episode: str | Path) -> str:
        """``episode``'s path relative to :attr:`data`, POSIX style (the review store's key); ValueError when
        it is not under it."""
        path = Path(episode)
        if not path.is_absolute():
            return path.as_posix()
        # as named first: an episode reached through a symlinked folder keeps the key the catalog gave it
        for candidate in (path, path.resolve()):
            with contextlib.suppress(ValueError):
                return candidate.relative_to(self.data).as_posix()
        raise ValueError(f"{path}: not under the data folder {self.data}")

    # -- can it be written --------------------------------------------------------------------------------
    def read_only_reason(self) -> str | None:
        """Why the state cannot be written here (a one-line sentence naming the folder), None when it can.

        ``os.access`` is only a first answer (a write may still be refused: see :data:`READ_ONLY_ERRNOS`,
        which the writers handle too); with a root, :meth:`prepare` decides."""
        if self.root is not None:
            return None
        store_dir = self.store_path.parent
        where = store_dir if store_dir.is_dir() else self.data
        if not os.access(where, os.W_OK) or (self.store_path.exists() and not os.access(self.store_path, os.W_OK)):
            return f"{where} is read-only"
        return None

    def prepare(self) -> None:
        """With a root: create it and bind it to :attr:`data` (``state.json``); StateDirError (one line) when it
        cannot be written or belongs to another data folder. Nothing to do without a root."""
        if self.root is None:
            return
        if self.root.exists() and not self.root.is_dir():
            raise StateDirError(f"--state-dir {self.root}: not a folder")
        bound = _bound_data(self.root)
        if bound is not None and bound != self.data:
            raise StateDirError(
                f"--state-dir {self.root}: holds the review state of {bound}, not of {self.data}; "
                "give each data folder its own state folder"
            )
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            if bound is None:
                from ..atomic import atomic_write_text

                text = json.dumps({"data": str(self.data)}, indent=2, ensure_ascii=False) + "\n"
                atomic_write_text(self.root / STATE_FILE, text)
        except OSError as exc:
            raise StateDirError(f"--state-dir {self.root}: cannot be written ({exc.strerror or exc})") from None

    def describe(self) -> str:
        """Where the state is, for people."""
        return f"in {self.root}" if self.root is not None else f"in {self.data}"


def _bound_data(root: Path) -> Path | None:
    """The data folder recorded in ``root/state.json``, None when there is none (or it cannot be read)."""
    try:
        data = json.loads((root / STATE_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    value = data.get("data") if isinstance(data, dict) else None
    return Path(value) if isinstance(value, str) and value else None
