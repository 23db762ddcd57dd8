"""Writing files so that a reader, or a crash, never sees half of one: write to a temporary name in the same
folder, flush to disk, then rename over the target (``os.replace`` is atomic on one file system). On any
failure the old file is left as it was and the temporary file is removed.

A writer killed outright (SIGKILL, power loss) cannot remove its temporary file, so every temporary name says
whose it is: ``.<name>.tmp-robopaint-<pid>-<thread>``. Before writing ``<name>``, :func:`atomic_path` removes
the temporaries of ``<name>`` left by writers that are gone (their process no longer runs, or, in this process,
their thread ended); a live writer's temporary, and any file not named by this pattern, is never touched.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = [
    "atomic_open",
    "atomic_path",
    "atomic_write_text",
    "is_temporary_name",
    "process_alive",
    "remove_stale_temporaries",
    "remove_stale_temporaries_under",
    "temporary_writer",
]

TAG = "robopaint"
#: ``.<name>.tmp-robopaint-<pid>-<thread>``; before the tag was added: ``.<name>.tmp-<pid>-<thread>``
_TEMPORARY = re.compile(rf"^\.(?P<name>.+)\.tmp-(?:{TAG}-)?(?P<pid>\d+)-(?P<thread>\d+)$")


def _temporary_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{TAG}-{os.getpid()}-{threading.get_ident()}")


def temporary_writer(name: str) -> tuple[str, int, int] | None:
    """``(target name, pid, thread id)`` when ``name`` is one of our temporary names, else None."""
    m = _TEMPORARY.match(name)
    return None if m is None else (m["name"], int(m["pid"]), int(m["thread"]))


def is_temporary_name(name: str) -> bool:
    """Whether ``name`` (a file name, no folder) is a temporary name of :func:`atomic_path`."""
    return temporary_writer(name) is not None


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (this one included; a reused pid counts as alive, which keeps a dead
    writer's leftovers one run longer: safe)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it runs, as another user
        return True
    return True


def _writer_alive(pid: int, thread: int) -> bool:
    """Whether the writer of a temporary may still be writing it. In this process: its thread still runs. Another
    process: it exists."""
    if pid == os.getpid():
        return any(t.ident == thread for t in threading.enumerate())
    return process_alive(pid)


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries of ``path`` whose writers are gone (see the module docstring); returns them."""
    path = Path(path)
    removed = []
    with contextlib.suppress(OSError):  # no folder yet, or unreadable: nothing of ours to clean
        for entry in os.scandir(path.parent):
            who = temporary_writer(entry.name)
            if who is None or who[0] != path.name or _writer_alive(who[1], who[2]):
                continue
            with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def remove_stale_temporaries_under(folder: str | Path) -> list[Path]:
    """Remove every stale temporary (any target name) anywhere under ``folder``: for folders that only this
    program writes (a dataset it exports). Returns them."""
    removed = []
    for root, _dirs, files in os.walk(folder):
        for name in files:
            who = temporary_writer(name)
            if who is not None and not _writer_alive(who[1], who[2]):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(os.path.join(root, name))
                    removed.append(Path(root, name))
    return removed


def _sync_folder(folder: Path) -> None:
    """Make the rename itself durable (not possible on every platform or file system)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that opens files by name (h5py); renamed over ``path``
    when the block succeeds, deleted when it raises. The caller closes what it opened inside the block.
    Temporaries of ``path`` left by dead writers are removed first."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = _temporary_name(path)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _sync_folder(path.parent)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """``open(path, mode)`` on a temporary name, flushed, fsync'd and renamed over ``path`` on success.
    ``mode``: ``"w"`` (text, UTF-8 unless ``encoding`` is given) or ``"wb"``."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode 'w' or 'wb', not {mode!r}")
    if mode == "w":
        kwargs.setdefault("encoding", "utf-8")
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as f:
        yield f
        f.flush()


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w") as f:
        f.write(text)
